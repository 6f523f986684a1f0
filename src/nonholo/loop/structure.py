"""What fixes one closed loop: its stages, their kernels, the sizes and the packed-parameter layout.

A *stage* is any object with

* ``kernels``: a NamedTuple of allocation-free functions whose field names
  are the kernel names of its role (see :data:`ROLES`), each writing its
  last argument ``out`` and reading its parameters from the argument ``p``;
* ``kernel_parameters()``: its run-time values as one float64 vector
  (validated by the object when it was built).

The loop kernels (:mod:`nonholo.loop.law`, :mod:`~nonholo.loop.plant`, …)
reach the stages through a binding ``k`` by role and name
(``k.pl_mass_matrix``, ``k.fs_offset``, …).  :class:`LoopStructure`
collects the kernels of a case and :class:`Layout` the offsets of every
packed block in the run-time vector ``cfg``; :class:`nonholo.loop.binding.PythonBinding` binds
them for the Python path, and :mod:`nonholo.compiled.codegen` binds the same
names in the generated module.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

from ..motors import ELECTRICAL_PARAMETERS

__all__ = [
    "ROLES",
    "BlockSpec",
    "RESULT_FIELDS",
    "ELECTRIC_PER_MOTOR",
    "LoopStructure",
    "Layout",
    "electric_sizes",
    "prediction_sizes",
    "python_kernel",
]

#: Kernel names of each role.  pl: true plant, cm: controller's model, tr: the
#: controller's chained transform, rt: the reference's transform, rf: a
#: trajectory reference (q_d, q̇_d, q̈_d), rc: a chained reference (x_d, u_d, u̇_d),
#: fr: the desired constraint force λ_d(t), fs: the force sensor (λ_meas − λ).
ROLES = {
    "pl": ("mass_matrix", "coriolis_matrix", "gravity", "input_matrix", "constraint_matrix", "constraint_drift"),
    "cm": ("input_matrix", "constraint_matrix", "regressor", "known_terms"),
    "tr": ("to_chained", "chained_input", "velocity_matrix", "velocity_matrix_rate"),
    "rt": ("to_chained", "from_chained", "chained_input", "velocity_matrix", "velocity_matrix_rate"),
    "rf": ("position", "velocity", "acceleration"),
    "rc": ("chained_state", "chained_input", "chained_input_rate"),
    "fr": ("value",),
    "fs": ("offset",),
}

#: Adapted electrical parameters per motor (L, R, k_b).
ELECTRIC_PER_MOTOR = len(ELECTRICAL_PARAMETERS)

#: Layout of the per-run result vector written by the integrators and the sampled loop.
RESULT_FIELDS = (
    "status",
    "t_end",
    "nfev",
    "steps",
    "rejected",
    "peak",
    "settling",
    "final_position",
    "final_heading",
    "final_chained",
    "records",
    "detail",
    "iae",
    "energy",
    "ise",
)


def python_kernel(fn):
    """The plain-Python function of a kernel (numba dispatchers keep it as ``py_func``)."""
    return getattr(fn, "py_func", fn)


@dataclass(frozen=True)
class BlockSpec:
    """What the loop's structure holds of one active block (made by :meth:`nonholo.blocks.Block.declare`).

    Attributes
    ----------
    name : str
        The block's namespace (an identifier; its names in the binding are ``<name>__<local>``).
    source : tuple of (str, str)
        Module and qualified name of the block's class (its declaration is part of the cache key).
    parameters : tuple of (str, int)
        Its parameter blocks in ``cfg`` by local name, with their lengths.
    kernels : tuple of (str, callable)
        Its kernels by hook (:data:`nonholo.loop.hooks.HOOKS`), in the order they run.
    states, realtime_states, records, workspace : tuple of (str, int)
        Its slices of z, of the real-time state, its record columns and its workspaces by local name, with their
        sizes (:mod:`nonholo.loop.block_states`).
    """

    name: str
    source: tuple
    parameters: tuple = ()
    kernels: tuple = ()
    states: tuple = ()
    realtime_states: tuple = ()
    records: tuple = ()
    workspace: tuple = ()

    def local_names(self) -> dict:
        """Local binding names (``O_bias``, ``L_bias``, ``Z_x``, ``S_x``, ``W_x``) → the namespaced names of the binding."""
        out = {}
        for prefix, table in (
            ("O_", self.parameters),
            ("Z_", self.states),
            ("S_", self.realtime_states),
            ("W_", self.records),
            ("X_", self.workspace),
        ):
            for local, _ in table:
                out[f"{prefix}{local}"] = f"{self.name}__{prefix}{local}"
                out[f"L_{local}"] = f"{self.name}__L_{local}"
        return out


@dataclass(frozen=True)
class LoopStructure:
    """The structure of a closed loop, which fixes one compiled module.

    Attributes
    ----------
    n, m, r, p : int
        Coordinates, constraints, inputs and inertial parameters.
    force_loop : bool
        Whether the force loop (orthogonal split, λ_c) is active.
    ref_chained : bool
        The reference gives x_d, u_d, u̇_d rather than q_d, q̇_d, q̈_d.
    lengths : tuple of (str, int)
        Length of each stage's parameter block (``("PP", 4), …``).
    kernels : tuple of (str, callable or None)
        ``("pl_mass_matrix", f), …``: every kernel by role and name (None for
        a role the structure does not use).
    label : str
        Human-readable description.
    safeguards : bool
        Whether the adaptation safeguards are evaluated (``k.SG``).
    electric : bool
        Whether the inputs are driven by DC motors through the controller's current loop (``k.EL``;
        :mod:`nonholo.loop.electric`): z gains the currents, the command filter and β̂_e.
    known_terms : bool
        Whether the controller's model has known terms Y0 that (27) feeds forward (``k.KT``; docs/derivation.md §11).
    blocks : tuple of BlockSpec
        The case's active blocks (:mod:`nonholo.blocks`): their parameters follow the other blocks of ``cfg``, their
        kernels run at the loop's hooks (``k.H_<HOOK>``).
    friction : bool
        Whether β̂ ends with the 2r friction coefficients (F_v, F_c) of the inputs (``k.FA``;
        :class:`nonholo.models.friction.FrictionAdaptiveModel`): p counts them, the model's regressor kernel
        gives the first ``k.PM = p − 2r`` columns and :func:`nonholo.loop.law.friction_columns` the others.
    prediction : bool
        Whether the sampled law is evaluated at the state predicted over the input delay (``k.PR``;
        :mod:`nonholo.loop.prediction`): the real-time state gains the measured point (2n) the blocks' real-time hooks
        get (the composite filter's).
    """

    n: int
    m: int
    r: int
    p: int
    force_loop: bool
    ref_chained: bool
    lengths: tuple
    kernels: tuple
    label: str = ""
    safeguards: bool = False
    electric: bool = False
    known_terms: bool = False
    blocks: tuple = ()
    friction: bool = False
    prediction: bool = False

    @functools.cached_property
    def layout(self) -> Layout:
        """The offsets of the packed blocks (computed once)."""
        return Layout.of(self)

    def kernel(self, name: str):
        """The kernel bound to ``name`` (e.g. ``"pl_mass_matrix"``)."""
        return dict(self.kernels)[name]


@dataclass(frozen=True)
class Layout:
    """Offsets of the packed parameter vector (``cfg``), the recorded row (``row``) and the rhs aux row (``aux``).

    Each maps a block name to ``(offset, size)``.  The blocks of ``cfg``:

    ======  ==============================================================
    PP      the true plant's kernel parameters
    CP      the controller model's kernel parameters
    TP      the controller's chained transform's parameters
    RTP     the reference's transform's parameters
    RP      the reference's parameters
    FR      the force reference λ_d(t)'s parameters
    FS      the force sensor's parameters
    K1      k1 of (15)
    K       K of (16), (n − 1)
    P       P of (18), (n − 1) × (n − 1), row-major
    KE      K_e (the ξ damping is Kd = R2ᵀ K_e R2), n × n
    GI, G   Γ⁻¹ and Γ, p × p
    KL      K_λ, m × m
    IC      1.0 to keep Yᵀ P g(x) in N1, else 0.0
    FF      1.0 with the force feed-forward λ̂, else 0.0
    BT      the true β of the plant (for β̃ in V only)
    STAB    the plant's Baumgarte gain α
    SGL     projection lower bounds of β̂
    SGU     projection upper bounds of β̂
    SGS     σ of the leakage, 1/s
    SGB     β̂₀, the leakage centre
    SGA     1.0: saturation-aware adaptation (dβ̂/dt frozen while an input is at its torque limit), else 0.0
    FAW     friction adaptation (size 0 without): ω_s of the regressor columns tanh(ω/ω_s), rad/s
    EM      electric drive (size 0 without): the true motors' (L, R, k_t, k_b, N) per input
    EN      the current loop's nominal (N k_t, N) per input
    EK      the current gain K_i per input, V/A
    EGI     Γ_e⁻¹ (diagonal, 3 per input: L, R, k_b)
    EG      Γ_e (diagonal), for V_e
    ETF     the command filter's time constant T_f, s
    EVL     the voltage limit per input, V (inf: none)
    ======  ==============================================================

    The blocks' parameters follow, under ``<block>.<parameter>``: the built-in condition blocks' first
    (:mod:`nonholo.loop.condition_blocks`: the wheel friction's ``wheel_friction.viscous``, ``.coulomb``,
    ``.velocity``; the input disturbance's ``input_disturbance.constant``, …; the torque limits'
    ``torque_limits.limit``, ``.rate_limit``, ``.first_period``; the measurement noise's ``measurement_noise.q_std``,
    ``.dq_std``, ``.seed``; the payload's ``payload.time``, ``.plant_parameters``, ``.beta``), then the case's
    blocks', and SINIT: the initial values of the blocks' real-time states (:mod:`nonholo.loop.block_states`).

    The rows add VOLT (v, V), IREF (i*, A) and VE (V_e) with an electric drive, and the aux
    row VOLT and IREF (all of size 0 without).  Every row ends with PHI, the law's regressor Φ (2 × p,
    row-major) for the excitation diagnostic, and LNAT, λ_nat: the constraint force the recorded motion
    imposes with no commanded input (m; −m v ω for the paper's robot), and then the blocks' record columns
    (``<block>.<record>``).
    """

    cfg: dict
    ncfg: int
    row: dict
    nout: int
    aux: dict
    naux: int

    @classmethod
    def of(cls, st: LoopStructure) -> Layout:
        n, m, r, p = st.n, st.m, st.r, st.p
        ny = n - 1
        blocks = list(st.lengths) + [
            ("K1", 1),
            ("K", ny),
            ("P", ny * ny),
            ("KE", n * n),
            ("GI", p * p),
            ("G", p * p),
            ("KL", m * m),
            ("IC", 1),
            ("FF", 1),
            ("BT", p),
            ("STAB", 1),
            ("SGL", p),
            ("SGU", p),
            ("SGS", 1),
            ("SGB", p),
            ("SGA", 1),
        ]
        blocks += _electric_blocks(st)
        blocks += [("FAW", 1 if st.friction else 0)]
        blocks += [(f"{b.name}.{pname}", size) for b in st.blocks for pname, size in b.parameters]
        blocks += [("SINIT", sum(size for b in st.blocks for _, size in b.realtime_states))]
        rows = [
            ("TAU", r),
            ("LAM", m),
            ("LAMD", m),
            ("LAMC", m),
            ("Y", n),
            ("XI", 2),
            ("V", 1),
            ("RES", m),
            ("QD", n),
            ("XD", n),
            ("DDQ", n),
            ("RATE", p),
            ("VOLT", r if st.electric else 0),
            ("IREF", r if st.electric else 0),
            ("VE", 1 if st.electric else 0),
            ("PHI", 2 * p),
            ("LNAT", m),
        ]
        rows += [(f"{b.name}.{rec}", size) for b in st.blocks for rec, size in b.records]
        aux = [("PEAK", 1), ("PE", 1), ("TT", 1), ("TAU", r), ("LAM", m), ("LAMC", m), ("Y", n), ("XI", 2), ("QD", n), ("XD", n)]
        aux += [("VOLT", r if st.electric else 0), ("IREF", r if st.electric else 0)]
        return cls(*_offsets(blocks), *_offsets(rows), *_offsets(aux))


def _electric_blocks(st: LoopStructure) -> list:
    """The cfg blocks of the electric drive and its current loop (all of size 0 without one)."""
    r = st.r if st.electric else 0
    return [("EM", 5 * r), ("EN", 2 * r), ("EK", r), ("EGI", 3 * r), ("EG", 3 * r), ("ETF", 1 if st.electric else 0), ("EVL", r)]


def electric_sizes(st: LoopStructure) -> dict:
    """Sizes and offsets of the electric states: PE (β̂_e), z = (q, q̇, β̂, i, i_f, β̂_e), the real-time state's tail.

    Without an electric drive PE = 0 and NZ = 2n + p, NSTATE = 2 + 2p + r (the offsets are then unused).
    The real-time state is ``(has_last, t_last, rate (p), β̂ (p), τ_last (r)`` and, electric,
    ``i*_last (r), i_f (r), rate_e (PE), β̂_e (PE))``.
    """
    n, r, p = st.n, st.r, st.p
    pe = ELECTRIC_PER_MOTOR * r if st.electric else 0
    re = r if st.electric else 0
    mech = 2 * n + p
    s0 = 2 + 2 * p + r
    return {
        "PE": pe,
        "NZ": mech + 2 * re + pe,
        "Z_I": mech,
        "Z_IF": mech + r,
        "Z_BE": mech + 2 * r,
        "NSTATE": s0 + 2 * re + 2 * pe,
        "S_IREF": s0,
        "S_IF": s0 + r,
        "S_RE": s0 + 2 * r,
        "S_BE": s0 + 2 * r + ELECTRIC_PER_MOTOR * r,
    }


def prediction_sizes(st: LoopStructure, nstate: int) -> dict:
    """With delay prediction the real-time state continues with the measured point (q, q̇) at S_PM (2n) after the
    ``nstate`` other states (the law sees the predicted one, the blocks' real-time hooks this one); without it NSTATE is
    unchanged."""
    return {"NSTATE": nstate + (2 * st.n if st.prediction else 0), "S_PM": nstate}


def _offsets(blocks) -> tuple[dict, int]:
    out, o = {}, 0
    for name, size in blocks:
        out[name] = (o, int(size))
        o += int(size)
    return out, o
