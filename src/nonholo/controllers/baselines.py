"""Baseline tracking controllers on the same plant, loop and metrics as the paper's (docs/baselines.md).

* ``kanayama-ct`` — Kanayama, Kimura, Miyazaki and Noguchi (1990), "A stable
  tracking control method for an autonomous mobile robot", Proc. IEEE ICRA,
  eq. (6), made torque-level by computed torque with the exact parameters.
* ``fierro-lewis`` — Fierro and Lewis (1997), "Control of a nonholonomic
  mobile robot: backstepping kinematics into dynamics", J. Robotic Systems
  14(3), eqs. (22)–(25): the same kinematic command with the backstepping
  term that cancels the cross terms of the composite Lyapunov function;
  known parameters.
* ``fukao`` — Fukao, Nakagawa and Adachi (2000), "Adaptive tracking control
  of a nonholonomic mobile robot", IEEE Trans. Robotics and Automation
  16(5), the adaptive backstepping with the dynamic parameters unknown
  (their Section III; the kinematic parameters are known here, as in the
  paper's case): dβ̂/dt = −Γ⁻¹ Φ_sᵀ ξ.
* ``paper-nonadaptive`` — the paper's law with Γ⁻¹ = 0 (the nominal
  estimates β̂(0) kept), to isolate what adaptation buys.

The Kanayama-based laws are written for any model of the class with
unicycle kinematics q = (x, y, θ) (the paper's robot, the off-axle robot, a
``from_lagrangian`` model of the same kinematics): their kernels are
:mod:`nonholo.loop.kanayama`, run by every backend and the batch engine.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import ForceNotControllableWarning, InputError, check_number
from ..loop.kanayama import KanayamaLawBlock
from .cascaded import CascadedAdaptiveController

__all__ = ["BASELINES", "KanayamaGains", "BaselineController", "baseline_controller", "baseline_case", "check_unicycle"]

#: Every controller :func:`baseline_controller` builds, with what it assumes.
BASELINES = {
    "paper": "the paper's adaptive law (15), (16), (27)",
    "paper-nonadaptive": "the paper's law with Γ⁻¹ = 0 (nominal estimates)",
    "kanayama-ct": "Kanayama et al. (1990) + computed torque, exact parameters",
    "fierro-lewis": "Fierro & Lewis (1997) backstepping, exact parameters",
    "fukao": "Fukao, Nakagawa & Adachi (2000) adaptive backstepping",
}

#: (backstepping cross term c, adapts, starts from the exact parameters) of each Kanayama-based law.
_KANAYAMA_LAWS = {"kanayama-ct": (0.0, False, True), "fierro-lewis": (1.0, False, True), "fukao": (1.0, True, False)}


@dataclass(frozen=True)
class KanayamaGains:
    """Gains of the Kanayama-based laws.

    Attributes
    ----------
    kx : float
        K_x > 0, 1/s (along-track error).
    ky : float
        K_y > 0, 1/m² (cross-track error).
    ktheta : float
        K_θ > 0, 1/m (heading error).
    velocity : float or (2, 2) array
        K_4, the velocity-loop damping on ξ = w − w_c (N·s for v, N·m·s for ω), positive definite.
    """

    kx: float = 1.0
    ky: float = 1.0
    ktheta: float = 2.0
    velocity: float | tuple = 5.0

    def __post_init__(self) -> None:
        for name in ("kx", "ky", "ktheta"):
            check_number(f"KanayamaGains.{name}", getattr(self, name), positive=True)
        K4 = np.asarray(self.velocity, dtype=float)
        K4 = np.diag(np.broadcast_to(K4, (2,))) if K4.ndim < 2 else K4
        if K4.shape != (2, 2) or not np.all(np.isfinite(K4)):
            raise InputError(f"KanayamaGains.velocity={self.velocity!r} must be a positive number or a 2×2 positive definite matrix")
        if np.linalg.eigvalsh(0.5 * (K4 + K4.T)).min() <= 0:
            raise InputError(f"KanayamaGains.velocity={K4.tolist()} must be positive definite (the velocity loop)")
        object.__setattr__(self, "velocity", tuple(map(tuple, K4.tolist())))

    def scaled(self, factor: float) -> KanayamaGains:
        """Every gain times ``factor`` (one knob for the tuning rule of ``nonholo compare``)."""
        check_number("factor", factor, positive=True)
        K4 = np.asarray(self.velocity) * factor
        return KanayamaGains(kx=self.kx * factor, ky=self.ky * factor, ktheta=self.ktheta * factor, velocity=K4)


class BaselineController(CascadedAdaptiveController):
    """A Kanayama-based baseline (``kanayama-ct``, ``fierro-lewis`` or ``fukao``) on a unicycle-kinematics model.

    It keeps the paper controller's stages (model, transform, reference, Γ)
    and brings its law to the loop as a controller block at the ``control`` hook
    (:class:`~nonholo.loop.kanayama.KanayamaLawBlock`, :meth:`law_block`); there is no force loop.
    """

    def __init__(self, base: CascadedAdaptiveController, kind: str, gains: KanayamaGains, initial_estimates, *, adapt: bool):
        if kind not in _KANAYAMA_LAWS:
            raise InputError(f"kind={kind!r}; expected one of {list(_KANAYAMA_LAWS)}")
        if not isinstance(gains, KanayamaGains):
            raise InputError(f"gains must be a KanayamaGains, got {type(gains).__name__}")
        self.heading_offset = check_unicycle(base.model, base.reference)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ForceNotControllableWarning)  # no force loop, by design
            super().__init__(
                base.model, base.transform, base.reference, base.gains, initial_estimates, safeguards=base.safeguards, adapt=adapt
            )
        self.force_controllable = False  # a motion-only law: λ is what the motion imposes
        self.kind, self.kanayama = kind, gains

    def law_block(self) -> KanayamaLawBlock:
        """The law as a block: the gains, the cross term c of the kind and the heading offset φ0."""
        g = self.kanayama
        cross = float(_KANAYAMA_LAWS[self.kind][0])
        return KanayamaLawBlock(g.kx, g.ky, g.ktheta, cross, g.velocity, self.heading_offset)

    def loop_blocks(self) -> tuple:
        """The blocks this controller brings to the loop: the paper controller's, then its law."""
        return (*super().loop_blocks(), self.law_block())


def check_unicycle(model, reference=None) -> float:
    """φ0 of a model with unicycle kinematics: J(q) S(q) = 0 with S = [[cos(θ+φ0), 0], [sin(θ+φ0), 0], [0, 1]].

    Of the two directions of travel, the one in which ``reference`` moves
    forward at t = 0 (v_r > 0) is taken.  Refuses any other kinematics.
    """
    if model.n_coords != 3:
        raise InputError(
            f"the Kanayama-based baselines need unicycle kinematics q = (x, y, θ); the model {model.name!r} has "
            f"n = {model.n_coords} coordinates (use the paper's controller, or the non-adaptive paper law, for it)"
        )
    j = np.asarray(model.constraint_matrix(np.array([0.0, 0.0, 0.0])), dtype=float).ravel()
    phi0 = math.atan2(j[0], -j[1])  # travel ⊥ (j0, j1)
    if reference is not None:
        s = reference.sample(0.0)
        if np.cos(s.q[2] + phi0) * s.dq[0] + np.sin(s.q[2] + phi0) * s.dq[1] < 0:
            phi0 += math.pi
    for th in np.linspace(-3.0, 3.0, 7):
        q = np.array([0.3, -0.2, th])
        S = np.array([[math.cos(th + phi0), 0.0], [math.sin(th + phi0), 0.0], [0.0, 1.0]])
        if np.abs(np.asarray(model.constraint_matrix(q)) @ S).max() > 1e-9:
            raise InputError(
                f"the model {model.name!r} does not have unicycle kinematics (J(q) S(q) ≠ 0 for every heading offset); "
                "the Kanayama-based baselines need them"
            )
    return float(phi0)


def baseline_controller(case, name: str, *, gains: KanayamaGains | None = None) -> CascadedAdaptiveController:
    """The controller ``name`` (see :data:`BASELINES`) for the plant, reference and Γ of ``case``.

    ``paper`` is the case's own controller; ``paper-nonadaptive`` keeps its
    nominal estimates β̂(0); ``kanayama-ct`` and ``fierro-lewis`` start from
    the exact parameters (their sources assume them known) and do not adapt;
    ``fukao`` adapts from the case's β̂(0) with the case's Γ.
    """
    base = case.controller
    if name not in BASELINES:
        raise InputError(f"unknown controller {name!r}; valid names: {', '.join(BASELINES)}")
    runs = case.info.get("baseline")  # a scenario's [baseline] table: the case already runs that law
    if runs is not None:
        if name != runs:
            raise InputError(
                f"the scenario runs {runs} (its [baseline] table), not the paper's law that {name} is built from; "
                f"remove [baseline] to compare or tune {name}"
            )
        return base
    if name == "paper":
        return base
    if name == "paper-nonadaptive":
        return rebuilt(base, adapt=False)
    _, adapts, exact = _KANAYAMA_LAWS[name]
    beta0 = case.plant.parameter_vector() if exact else base.initial_estimates
    return BaselineController(base, name, KanayamaGains() if gains is None else gains, beta0, adapt=adapts)


def rebuilt(base: CascadedAdaptiveController, **changes) -> CascadedAdaptiveController:
    """The paper controller rebuilt from its stages with some constructor options changed."""
    options = {
        "force_reference": base.force_reference,
        "force_feedforward": base.force_feedforward,
        "safeguards": base.safeguards,
        "adapt": base.adapt,
        **changes,
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)  # the base controller already warned
        return CascadedAdaptiveController(base.model, base.transform, base.reference, base.gains, base.initial_estimates, **options)


def baseline_case(case, name: str, *, gains: KanayamaGains | None = None):
    """``case`` with its controller replaced by :func:`baseline_controller` (same plant, reference, state, conditions)."""
    return dataclasses.replace(case, controller=baseline_controller(case, name, gains=gains))
