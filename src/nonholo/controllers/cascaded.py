"""Cascaded adaptive backstepping controller (Sections III-B and III-C, corrected).

Kinematic (virtual) controllers, eqs. (15)–(16):

    u1* = u1d − k1 y1,        u2* = u2d + K Y,        Y = (y2, …, yn).

Reduced dynamics (eq. 10 premultiplied by R2ᵀ, so λ drops out since R2ᵀJᵀ = 0):

    D3 u̇ + C3 u + G3 = R2ᵀ B τ,   D3 = R2ᵀ D R2,  C3 = R2ᵀ (D Ṙ2 + C R2),  G3 = R2ᵀ G.

With ξ = u − u* (eq. 21) and the regressor built from the virtual control,
``Φ β = D3 u̇* + C3 u* + G3`` (no acceleration is measured), the control and
adaptive law (eq. 27 corrected, see docs/derivation.md) are

    R2ᵀ B τ = Φ β̂ − N − Kd ξ,      dβ̂/dt = −Γ⁻¹ Φᵀ ξ,      Kd = R2ᵀ K_e R2,

with N = (y1 + Yᵀ P g(x), Yᵀ P B) and g(x) = (0, x2, …, x_{n−1}) the
interconnection of (12).  For an input that acts along Jᵀ the generalised
force additionally carries −Jᵀ λ_c, λ_c = λ_d − K_λ (λ − λ_d) (eq. 27).

Nothing here is specific to a robot: the model, the chained transform and the
reference supply every quantity.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import ForceFeedforwardWarning, ForceNotControllableWarning, InputError, ShapeError, check_finite, check_shape
from ..loop import realtime as loop_realtime
from ..loop import recorder as loop_recorder
from ..loop.assemble import loop_structure, pack_parameters
from ..loop.binding import PythonBinding
from ..loop.composite import CompositeBlock
from ..models.base import MechanicalModel
from ..motors import CurrentLoop
from ..reference.base import Reference
from ..reference.consistency import check_reference
from ..reference.force import as_force_reference
from ..sensors import ForceSensor
from ..transforms.base import ChainedTransform
from .composite import CompositeAdaptation
from .current import resolve_current_loop
from .gains import ControllerGains
from .safeguards import AdaptationSafeguards

__all__ = [
    "ControllerGains",
    "ControlEvaluation",
    "CascadedAdaptiveController",
]

#: The reference is checked against the controller's model and transform on [0, this] s when a controller
#: is built (a Case checks it again over its whole horizon).
REFERENCE_CHECK_HORIZON = 1.0


@dataclass(frozen=True)
class ControlEvaluation:
    """Everything the control law computes at one instant.

    Attributes
    ----------
    tau : ndarray, shape (r,)
        Input τ (N·m, or N for a force input).
    beta_hat_rate : ndarray, shape (p,)
        dβ̂/dt = −Γ⁻¹ Φᵀ ξ.
    y : ndarray, shape (n,)
        Chained tracking error x − x_d.
    xi : ndarray, shape (2,)
        ξ = u − u* (eq. 21).
    u, u_star, du_star : ndarray, shape (2,)
        Chained input, virtual control and its derivative.
    lambda_desired, lambda_command : ndarray, shape (m,)
        λ_d and λ_c (λ_c = 0 when the force loop is inactive).
    """

    tau: np.ndarray
    beta_hat_rate: np.ndarray
    y: np.ndarray
    xi: np.ndarray
    u: np.ndarray
    u_star: np.ndarray
    du_star: np.ndarray
    lambda_desired: np.ndarray
    lambda_command: np.ndarray


class CascadedAdaptiveController:
    """The paper's controller (15), (16), (27) for any model of the class.

    The law itself is written once, as the loop kernels of
    :mod:`nonholo.loop.law` and :mod:`nonholo.loop.realtime`; this class holds
    the controller's stages and gains and evaluates those kernels as Python
    (the compiled backend runs the same text, compiled).

    Parameters
    ----------
    model : MechanicalModel
        The controller's model: its structure (B, J, regressor) is used, its
        unknown parameter values are never read.
    transform : ChainedTransform
        Chained form of the kinematics.
    reference : Reference
        Desired trajectory (supplies x_d, u_d, u̇_d).
    gains : ControllerGains
        Gains (see :class:`ControllerGains`).
    initial_estimates : array_like, shape (p,)
        β̂(0).
    force_reference : float, array_like (m,), a force stage or callable t -> (m,), optional
        λ_d(t); 0 by default.  :class:`~nonholo.reference.ConstantForce`,
        :class:`~nonholo.reference.StepForce` and
        :class:`~nonholo.reference.SinusoidForce` run in every backend; a
        plain function only in the Python path.
    force_feedforward : bool
        Subtract the estimated natural constraint force in λ_c (full actuation only).
    safeguards : AdaptationSafeguards, optional
        Projection and σ-leakage of the adaptive law (off by default: the paper's (27)).
    adapt : bool or sequence of str
        Which parameters are adapted: True all, False none (Γ⁻¹ = 0: the non-adaptive baseline, "nominal
        parameters"), or the names of the adapted ones (a subset of ``model.parameter_names``); the others stay at
        their nominal values β̂(0), i.e. they join the known terms Y0 (docs/derivation.md §11): Γ⁻¹ is
        (Γ_aa)⁻¹ on the adapted block and zero elsewhere, and V of (23) weighs β̃ by Γ with the cross blocks
        between adapted and fixed parameters removed.
    composite : CompositeAdaptation, optional
        Add the prediction error of the filtered reduced dynamics to the adaptation (docs/identification.md):
        dβ̂/dt = −Γ⁻¹ (Φᵀ ξ + Wᵀ R (W β̂ − τ_f)).  None: the paper's (27).
    delay_prediction : bool
        Compensate the conditions' input delay d: at each control sample the law runs at the state predicted at
        t + d by the controller's model under the commands already sent (:mod:`nonholo.loop.prediction`,
        docs/derivation.md §16).  Needs a delay (a digital controller's ``Conditions(delay=...)``, or
        ``real_time(delay=...)`` on a robot); off by default.
    current_loop : CurrentLoop, optional
        The voltage law of an electrically driven robot (:class:`nonholo.motors.CurrentLoop`, docs/electric.md):
        the torque law (27) becomes the reference current i* = τ*/(N k_t), and the real-time face takes
        the measured currents and returns voltages.  Without a current gain it gets
        :data:`~nonholo.controllers.current.CURRENT_GAIN_MARGIN` times the bound of
        :func:`~nonholo.controllers.current.current_gain_bound` along the reference.  None: the inputs are the torques τ.
    """

    def __init__(
        self,
        model: MechanicalModel,
        transform: ChainedTransform,
        reference: Reference,
        gains: ControllerGains,
        initial_estimates,
        *,
        force_reference=0.0,
        force_feedforward: bool = False,
        safeguards: AdaptationSafeguards | None = None,
        adapt=True,
        current_loop: CurrentLoop | None = None,
        composite: CompositeAdaptation | None = None,
        delay_prediction: bool = False,
    ) -> None:
        if not isinstance(gains, ControllerGains):
            raise InputError(f"gains must be a ControllerGains (see ControllerGains.build), got {type(gains).__name__}")
        if transform.n != model.n_coords:
            raise ShapeError(f"transform is for n={transform.n} coordinates but the model has n={model.n_coords}")
        if (
            gains.K.shape != (1, model.n_coords - 1)
            or gains.adaptation.shape != (model.n_params, model.n_params)
            or gains.force_gain.shape != (model.n_constraints, model.n_constraints)
        ):
            raise ShapeError(
                f"gains are for n={gains.K.shape[1] + 1}, p={gains.adaptation.shape[0]}, m={gains.force_gain.shape[0]} "
                f"but the model has n={model.n_coords}, p={model.n_params}, m={model.n_constraints}; build them with ControllerGains.build(n=…, p=…, m=…)"
            )
        self.model, self.transform, self.reference, self.gains = model, transform, reference, gains
        beta0 = check_finite("initial_estimates", check_shape("initial_estimates", initial_estimates, (model.n_params,)))
        beta0 = beta0.copy()
        beta0.setflags(write=False)
        self.initial_estimates = beta0
        if safeguards is None:
            safeguards = AdaptationSafeguards()
        if not isinstance(safeguards, AdaptationSafeguards):
            raise InputError(f"safeguards must be an AdaptationSafeguards, got {type(safeguards).__name__}")
        safeguards.check(gains.adaptation, beta0)
        self.safeguards = safeguards
        self.adapt = adapted_parameters(adapt, model.parameter_names)
        if composite is not None and not isinstance(composite, CompositeAdaptation):
            raise InputError(f"composite must be a nonholo CompositeAdaptation or None, got {type(composite).__name__}")
        if composite is not None and current_loop is not None:
            raise InputError("composite adaptation is not available with an electric drive (current_loop); drop one of them")
        self.composite = composite
        if not isinstance(delay_prediction, (bool, np.bool_)):
            raise InputError(f"delay_prediction={delay_prediction!r} must be True or False")
        if delay_prediction and current_loop is not None:
            raise InputError("delay_prediction is not available with an electric drive (current_loop); drop one of them")
        self.delay_prediction = bool(delay_prediction)
        if current_loop is not None and not isinstance(current_loop, CurrentLoop):
            raise InputError(f"current_loop must be a nonholo CurrentLoop or None, got {type(current_loop).__name__}")
        if current_loop is not None:
            current_loop.motors_for(model.n_inputs)  # one motor for all inputs or one per input
            current_loop = resolve_current_loop(model, transform, reference, gains.damping, current_loop)
        self.current_loop = current_loop
        self.force_reference = as_force_reference(force_reference, model.n_constraints)
        self.force_feedforward = bool(force_feedforward)
        check_reference(model, transform, reference, REFERENCE_CHECK_HORIZON, samples=21)
        self.force_controllable = model.force_controllable(transform.from_chained(reference.sample(0.0).x))
        if not self.force_controllable:
            warnings.warn(
                f"{model.name}: with r = {model.n_inputs} inputs for n = {model.n_coords} coordinates (rank B < n) the inputs cannot "
                "act along Jᵀ independently of the motion, so the constraint force λ is set by the motion and λ_d "
                "cannot be tracked; the force loop is inactive and λ is reported as the motion imposes it",
                ForceNotControllableWarning,
                stacklevel=2,
            )
        self._law = None
        if self.force_feedforward and self.force_controllable:
            warnings.warn(
                "force_feedforward subtracts the natural constraint force estimated with β̂, which need not converge "
                "to β: with unconverged estimates it can make the force error worse (paper case, k1 = 1, K_λ = 1: "
                "−0.50 N without, +0.91 N with); prefer a larger K_λ, or feed forward only once the estimates are "
                "trusted (docs/derivation.md)",
                ForceFeedforwardWarning,
                stacklevel=2,
            )

    @property
    def adaptation_mask(self) -> np.ndarray:
        """Which β̂ are adapted, shape (p,) of bool (from ``adapt``)."""
        names = self.model.parameter_names
        if self.adapt is True or self.adapt is False:
            return np.full(len(names), bool(self.adapt))
        return np.array([name in self.adapt for name in names])

    def adaptation_packed(self) -> dict:
        """The packed blocks GI (the adaptation rate) and G (the weight of β̃ in V) for the adapted parameters.

        GI = (Γ_aa)⁻¹ on the adapted block a and 0 elsewhere; G = Γ with the blocks between adapted and fixed
        parameters zeroed, so that V = ½ β̃_aᵀ Γ_aa β̃_a + ½ β̃_fᵀ Γ_ff β̃_f (the second part constant: the fixed
        estimates do not move).  All adapted: Γ⁻¹ and Γ; none: 0 and Γ (as before).
        """
        return masked_adaptation(self.gains.adaptation, self.adaptation_mask)

    # ------------------------------------------------------------ loop binding
    @property
    def electric(self) -> bool:
        """Whether the controller drives motors through a current loop (its real-time face returns voltages)."""
        return self.current_loop is not None

    def loop(self, plant: MechanicalModel | None = None, force_sensor: ForceSensor | None = None, conditions=None, drive=None, blocks=()):
        """(structure, Python binding, packed cfg) of the loop with ``plant`` (default: the controller's model), conditions,
        the plant's motors ``drive`` (default: the current loop's nominal ones) and a case's ``blocks``."""
        plant = self.model if plant is None else plant
        sensor = ForceSensor() if force_sensor is None else force_sensor
        st = loop_structure(plant, self, sensor, conditions, tuple(blocks))
        return st, PythonBinding.of(st), pack_parameters(st, plant, self, sensor, 0.0, conditions, drive, tuple(blocks))

    def law_binding(self):
        """The loop of the law alone (the controller's model as plant), built once: (structure, binding, cfg)."""
        if self._law is None:
            self._law = self.loop()
        return self._law

    def lambda_desired(self, t: float) -> np.ndarray:
        """λ_d(t), shape (m,)."""
        out = np.empty(self.model.n_constraints)
        self.force_reference.kernels.value(float(t), np.asarray(self.force_reference.kernel_parameters(), float), out)
        return out

    def evaluate(self, t: float, q, dq, beta_hat, lam=None) -> ControlEvaluation:
        """Evaluate the control law at one instant.

        With composite adaptation the returned rate is the paper's −Γ⁻¹ Φᵀ ξ (this face has no filter state);
        the closed loop, the sampled loop and :meth:`real_time` add the prediction term.

        Parameters
        ----------
        t : float
            Time, s.
        q, dq : array_like, shape (n,)
            Measured configuration and velocity.
        beta_hat : array_like, shape (p,)
            Current estimates β̂.
        lam : array_like, shape (m,), optional
            Measured constraint force (N); only used by the force loop.
        """
        n, m, r, p = self.model.n_coords, self.model.n_constraints, self.model.n_inputs, self.model.n_params
        q = check_shape("q", q, (n,))
        dq = check_shape("dq", dq, (n,))
        beta_hat = check_shape("beta_hat", beta_hat, (p,))
        lam_meas = np.zeros(m) if lam is None else check_shape("lam", lam, (m,))
        _, k, cfg = self.law_binding()
        tau, rate, y, xi = np.empty(r), np.empty(p), np.empty(n), np.empty(2)
        u, us, dus, lam_c = np.empty(2), np.empty(2), np.empty(2), np.empty(m)
        loop_realtime.control_law(k, float(t), q, dq, beta_hat, lam_meas, lam is not None, cfg, tau, rate, y, xi, u, us, dus, lam_c)
        return ControlEvaluation(
            tau=tau,
            beta_hat_rate=rate,
            y=y,
            xi=xi,
            u=u,
            u_star=us,
            du_star=dus,
            lambda_desired=self.lambda_desired(t),
            lambda_command=lam_c,
        )

    def lyapunov(self, y: np.ndarray, xi: np.ndarray, q: np.ndarray, beta_hat: np.ndarray, plant: MechanicalModel) -> float:
        """V of eq. (23) with the true D3 = R2ᵀ D R2 of ``plant`` and β̃ = β − β̂ (the recorder's kernel)."""
        st, k, cfg = self.loop(plant)
        lay = st.layout.cfg
        pp = cfg[lay["PP"][0] : lay["PP"][0] + lay["PP"][1]].copy()
        tp = cfg[lay["TP"][0] : lay["TP"][0] + lay["TP"][1]].copy()
        return float(
            loop_recorder.lyapunov(
                k, 0.0, cfg, np.asarray(q, float), pp, tp, np.asarray(y, float), np.asarray(xi, float), np.asarray(beta_hat, float)
            )
        )

    def composite_initial_state(self, q, dq) -> np.ndarray:
        """The composite filter states at t = 0, (z_W, z_τ) of shape (2p + 2,), that make W β − τ_f ≡ 0 from the start."""
        if self.composite is None:
            raise InputError("composite_initial_state: this controller has no composite adaptation (composite=None)")
        _, k, cfg = self.law_binding()
        z = np.zeros(k.NZ)
        k.hk_initial(np.asarray(q, float), np.asarray(dq, float), cfg, z)  # the composite block's initial hook
        return z[k.composite__Z_filter : k.composite__Z_filter + k.composite__L_filter].copy()

    def loop_blocks(self) -> tuple:
        """The blocks this controller brings to the loop: its composite adaptation (:mod:`nonholo.loop.composite`)."""
        return () if self.composite is None else (CompositeBlock.of(self.composite),)

    def real_time(self, conditions=None, delay=None):
        """A :class:`RealTimeController` face of this controller (with the torque and rate limits of ``conditions``;
        a delay or sensor noise there is refused: the face would not apply them).  ``delay``: the robot's input
        delay in s, for the composite filter and ``delay_prediction`` (:mod:`nonholo.controllers.delay_line`)."""
        from .realtime_face import RealTimeController  # the face wraps this class: it imports this module

        return RealTimeController(self, conditions=conditions, delay=delay)

    def export_c(self, out, *, precision: str = "double", prefix: str = "nh", conditions=None, certificate=None, name=None):
        """Write this controller's real-time update as dependency-free C99 into the folder ``out`` (docs/export_c.md).

        ``out/nonholo_controller.h``, ``out/nonholo_controller.c`` and ``out/README.md``; the C is translated from the
        generated real-time update (:func:`nonholo.export.export_c`, which documents the parameters and the errors).
        This is the controller alone: a case's blocks (a user law at the control hook among them: the controller
        cannot know them) and its conditions are not in it unless given; the files say so.  ``case.export_c(DIR)``
        exports what a case runs, as ``nonholo export-c SCENARIO`` does.
        """
        from ..export.api import export_c

        return export_c(self, out, precision=precision, prefix=prefix, conditions=conditions, certificate=certificate, name=name)


def adapted_parameters(adapt, names) -> bool | tuple:
    """``adapt`` normalised: True (all adapted), False (none) or the tuple of the adapted names, in model order.

    Raises
    ------
    InputError
        ``adapt`` is neither a bool nor a sequence of names of ``names`` (the valid names are listed).
    """
    if isinstance(adapt, (bool, np.bool_)):
        return bool(adapt)
    if isinstance(adapt, str) or not isinstance(adapt, (list, tuple)):
        raise InputError(f"adapt={adapt!r} must be True, False or a tuple of parameter names from {list(names)}, e.g. adapt=('m',)")
    bad = [a for a in adapt if a not in names]
    if bad:
        raise InputError(f"adapt names {bad}, which are not parameters of the model; valid names: {list(names)}")
    chosen = tuple(n for n in names if n in adapt)
    if len(chosen) == len(names):
        return True
    return chosen if chosen else False


def masked_adaptation(gamma: np.ndarray, mask: np.ndarray) -> dict:
    """GI = (Γ_aa)⁻¹ embedded (zero outside the adapted block a = ``mask``) and G = Γ without the a–f cross blocks."""
    p = gamma.shape[0]
    gi = np.zeros((p, p))
    a = np.flatnonzero(mask)
    if a.size:
        gi[np.ix_(a, a)] = np.linalg.inv(gamma[np.ix_(a, a)])
    g = np.array(gamma, dtype=float)
    f = np.flatnonzero(~np.asarray(mask, bool))
    if a.size and f.size:
        g[np.ix_(a, f)] = 0.0
        g[np.ix_(f, a)] = 0.0
    return {"GI": gi, "G": g}
