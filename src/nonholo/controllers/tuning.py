"""What a controller lets ``nonholo tune`` search: its tunable parameters, their valid ranges and default bounds.

Each controller declares its own space (:func:`tuning_space`): the paper's
law its k1, the diagonal of K_e, the diagonal of Γ and the kinematic gain
through the LMI's T and objective (a trial's K, P always come from (19), so
every K is certified); the Kanayama-based baselines their K_x, K_y, K_θ and
the diagonal of K_4 (and Γ for ``fukao``); an electric drive's current loop
its current gain K_i and command-filter time constant T_f.  A user's
controller declares its own by a method ``tuning_space(assumption)``
returning :class:`TunableParameter` objects and ``tuned(values, synthesis)``
returning the controller with them.  A block (:mod:`nonholo.blocks`) declares
its own by a method ``tuning_space()`` returning TunableParameter objects,
and optionally ``tuned(values)`` returning the block with them (default:
``dataclasses.replace(block, **values)``): :func:`block_space`, :func:`tuned_blocks`.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import ForceNotControllableWarning, InputError
from ..reference.consistency import checked_reference
from ..synthesis.objectives import OBJECTIVES

__all__ = ["TunableParameter", "tuning_space", "tuned_controller", "block_space", "tuned_blocks", "LMI_OBJECTIVES", "T_GRID_POINTS"]

#: The LMI objectives a trial may choose ("feasibility" gives solver-dependent gains: left out).
LMI_OBJECTIVES = tuple(o for o in OBJECTIVES if o != "feasibility")

#: The paper law's Γ searched up to this factor × the scenario's (0.36 → 1080): a rate Γ⁻¹ ≈ 1e-3 leaves β̂ nearly at
#: β̂(0) over the run, so the space reaches the non-adaptive limit, which meets torque budgets the adaptation
#: transient breaks (docs/tuning.md, "Search spaces").
PAPER_ADAPTATION_HIGH = 3000.0

#: Values of T on its grid: each distinct T is one LMI solve (1–3 s), cached within a study.
T_GRID_POINTS = 9


@dataclass(frozen=True)
class TunableParameter:
    """One searched parameter.

    Attributes
    ----------
    name : str
        Its name in ``--constraint``/``[tune]`` and trials.csv (``k1``, ``damping_2``, ``T``, …).
    low, high : float
        Default search bounds (ignored for a categorical parameter).
    log : bool
        Sample on a log scale.
    step : float or None
        Grid step (T: one LMI solve per grid value).
    choices : tuple of str
        A categorical parameter's values (the LMI objective).
    valid : (float, float)
        The open interval of valid values (bounds the user narrows to must lie in it).
    unit, doc : str
    unsearched : object, optional
        The value used when the parameter is not searched: set, it is searched only when ``[tune] parameters``
        names it (the paper law's LMI objective: ``max_decay``).
    """

    name: str
    low: float = math.nan
    high: float = math.nan
    log: bool = False
    step: float | None = None
    choices: tuple = ()
    valid: tuple = (0.0, math.inf)
    unit: str = ""
    doc: str = ""
    unsearched: object = None

    @property
    def searched_by_default(self) -> bool:
        """False for a parameter held at :attr:`unsearched` unless a ``[tune]`` table lists it in ``parameters``."""
        return self.unsearched is None

    @property
    def categorical(self) -> bool:
        return bool(self.choices)

    def check_bounds(self, low: float, high: float) -> None:
        """Refuse empty bounds or bounds outside the valid range (the fix named)."""
        lo, hi = self.valid
        if not (math.isfinite(low) and math.isfinite(high)) or low > high:
            raise InputError(f"tune bounds of {self.name}: [{low:g}, {high:g}] is empty or not finite; give low <= high")
        if not (lo < low and high < hi):
            raise InputError(
                f"tune bounds of {self.name}: [{low:g}, {high:g}] leave its valid range ({lo:g}, {hi:g}) {self.unit}".rstrip()
                + "; give bounds inside it"
            )


def _positive(name, default, unit, doc, lo_f=0.1, hi_f=10.0) -> TunableParameter:
    return TunableParameter(name, low=default * lo_f, high=default * hi_f, log=True, unit=unit, doc=doc)


def paper_space(controller, assumption) -> tuple[TunableParameter, ...]:
    """k1, diag K_e, diag Γ (when it adapts), T on a grid inside Assumption 1 and the LMI objective."""
    g = controller.gains
    out = [TunableParameter("k1", low=0.02, high=5.0, log=True, unit="1/s", doc="gain of the first chained input (15)")]
    for i, d in enumerate(np.diag(g.damping), start=1):
        out.append(_positive(f"damping_{i}", float(d), "", f"K_e[{i},{i}], ξ damping"))
    if controller.adaptation_mask.any():
        for i, a in enumerate(np.diag(g.adaptation), start=1):
            out.append(_positive(f"adaptation_{i}", float(a), "", f"Γ[{i},{i}] (the rate is Γ⁻¹)", lo_f=0.03, hi_f=PAPER_ADAPTATION_HIGH))
    half = 0.5 * (assumption.u1d_max - assumption.u1d_min)
    top = abs(assumption.D)
    span = top - half
    lo, hi = half + 0.1 * span, top - 0.1 * span
    out.append(
        TunableParameter(
            "T", low=lo, high=hi, step=(hi - lo) / (T_GRID_POINTS - 1), valid=(half, top), doc="uncertainty bound T of the LMI (19)"
        )
    )
    # Held at max_decay unless [tune] names it: min_gain's K keeps a worst-draw peak torque near 1.19 N·m on the paper
    # case whatever Γ and K_e are, and TPE, ranking infeasible trials by their miss, settles there (docs/tuning.md).
    out.append(TunableParameter("objective", choices=LMI_OBJECTIVES, doc="LMI objective of (19)", unsearched="max_decay"))
    return tuple(out)


def kanayama_space(controller) -> tuple[TunableParameter, ...]:
    """K_x, K_y, K_θ and the diagonal of K_4 (and Γ when the law adapts: fukao)."""
    k = controller.kanayama
    out = [
        _positive("kx", k.kx, "1/s", "K_x, along-track"),
        _positive("ky", k.ky, "1/m²", "K_y, cross-track"),
        _positive("ktheta", k.ktheta, "1/m", "K_θ, heading"),
    ]
    out += [_positive(f"velocity_{i}", float(v), "", f"K_4[{i},{i}], velocity loop") for i, v in enumerate(np.diag(k.velocity), start=1)]
    if controller.adaptation_mask.any():
        for i, a in enumerate(np.diag(controller.gains.adaptation), start=1):
            out.append(_positive(f"adaptation_{i}", float(a), "", f"Γ[{i},{i}]", lo_f=0.03, hi_f=30.0))
    return tuple(out)


def current_loop_space(loop) -> tuple[TunableParameter, ...]:
    """K_i (V/A) and the command filter's T_f (s) of an electric drive's current loop, each 0.1–10 × the loop's."""
    ki = float(min(loop.gains(len(loop.motors)))) if loop.current_gain is not None else 1.0
    tf = float(loop.filter_time(len(loop.motors)))
    return (
        _positive("current_gain", ki, "V/A", "K_i of the voltage law (a trial at or under the bound of docs/electric.md §4 fails)"),
        _positive("filter_time_constant", tf, "s", "T_f of the current command filter"),
    )


def _tuned_loop(controller, values: dict, damping: np.ndarray):
    """The controller's current loop with a trial's K_i and T_f; a K_i at or under the least gain with which V_e
    decreases (with the trial's K_e) is refused, so that a tuned drive keeps the argument of docs/electric.md §4."""
    from .current import reference_gain_bound

    loop = getattr(controller, "current_loop", None)
    if loop is None or not ("current_gain" in values or "filter_time_constant" in values):
        return loop
    r = controller.model.n_inputs
    ki = float(values.get("current_gain", min(loop.gains(r))))
    loop = dataclasses.replace(loop, current_gain=ki, filter_time_constant=float(values.get("filter_time_constant", loop.filter_time(r))))
    bound = reference_gain_bound(controller.model, controller.transform, controller.reference, damping, loop)
    if ki <= bound:
        raise InputError(
            f"current_gain {ki:.4g} V/A is not above {bound:.4g} V/A, the least with which V_e decreases at this trial's K_e "
            "(docs/electric.md §4); raise the low bound of current_gain in [tune.bounds]"
        )
    return loop


def tuning_space(controller, assumption) -> tuple[TunableParameter, ...]:
    """The controller's own space (a ``tuning_space`` method), else the built-in one of its kind."""
    from .baselines import BaselineController

    own = getattr(type(controller), "tuning_space", None)
    if own is not None:
        return tuple(own(controller, assumption))
    space = kanayama_space(controller) if isinstance(controller, BaselineController) else paper_space(controller, assumption)
    loop = getattr(controller, "current_loop", None)
    return space + (current_loop_space(loop) if loop is not None else ())


def _diag(values: dict, prefix: str, current: np.ndarray) -> np.ndarray:
    d = np.array(np.diag(current), dtype=float)
    for i in range(d.size):
        d[i] = float(values.get(f"{prefix}_{i + 1}", d[i]))
    return np.diag(d)


def tuned_controller(controller, values: dict, synthesis=None):
    """The controller with ``values`` (names of its space); ``synthesis`` holds K and P of the paper law's trial.

    Parameters
    ----------
    controller : CascadedAdaptiveController or BaselineController
    values : dict
        Parameter values of one trial (names of :func:`tuning_space`; absent ones keep the controller's).
    synthesis : SynthesisResult, optional
        The certified K and P (the paper law; required when T or the objective are searched).
    """
    from .baselines import BaselineController, KanayamaGains
    from .cascaded import CascadedAdaptiveController, ControllerGains

    own = getattr(type(controller), "tuned", None)
    if own is not None:
        return own(controller, values, synthesis)
    g = controller.gains
    K, P = (g.K, g.P) if synthesis is None else (np.asarray(synthesis.K, dtype=float).ravel(), np.asarray(synthesis.P, dtype=float))
    gains = ControllerGains.build(
        k1=float(values.get("k1", g.k1)),
        K=K,
        P=P,
        damping=_diag(values, "damping", g.damping),
        adaptation=_diag(values, "adaptation", g.adaptation),
        force_gain=g.force_gain,
        n=controller.model.n_coords,
        p=len(controller.model.parameter_names),
        m=g.force_gain.shape[0],
        interconnection=g.interconnection,
    )
    loop = _tuned_loop(controller, values, gains.damping)
    same = checked_reference(controller.model, controller.transform, controller.reference)  # the base controller passed it
    with warnings.catch_warnings(), same:
        warnings.simplefilter("ignore", ForceNotControllableWarning)  # the base controller already warned
        base = CascadedAdaptiveController(
            controller.model,
            controller.transform,
            controller.reference,
            gains,
            controller.initial_estimates,
            force_reference=controller.force_reference,
            force_feedforward=controller.force_feedforward,
            safeguards=controller.safeguards,
            adapt=controller.adapt,
            current_loop=loop,
            composite=controller.composite,
            delay_prediction=controller.delay_prediction,
        )
    if not isinstance(controller, BaselineController):
        return base
    k = controller.kanayama
    kg = KanayamaGains(
        kx=float(values.get("kx", k.kx)),
        ky=float(values.get("ky", k.ky)),
        ktheta=float(values.get("ktheta", k.ktheta)),
        velocity=_diag(values, "velocity", np.asarray(k.velocity)),
    )
    beta0 = controller.initial_estimates
    return BaselineController(base, controller.kind, kg, beta0, adapt=controller.adapt)


def block_space(blocks) -> tuple[TunableParameter, ...]:
    """The parameters the blocks declare (a ``tuning_space()`` method), in order; a name two blocks declare is refused."""
    out: list[TunableParameter] = []
    for b in blocks:
        own = getattr(b, "tuning_space", None)
        if not callable(own):
            continue
        for p in own():
            if not isinstance(p, TunableParameter):
                raise InputError(
                    f"block {type(b).__name__}.tuning_space() gave {p!r}; return nonholo.controllers.tuning.TunableParameter objects"
                )
            if any(q.name == p.name for q in out):
                raise InputError(f"tuning parameter {p.name!r} is declared by two blocks; give them different names")
            out.append(p)
    return tuple(out)


def tuned_blocks(blocks, values: dict) -> tuple:
    """The blocks with the values of their declared parameters (``block.tuned(values)`` or ``dataclasses.replace``)."""
    out = []
    for b in blocks:
        own = getattr(b, "tuning_space", None)
        names = {p.name for p in own()} if callable(own) else set()
        mine = {k: v for k, v in values.items() if k in names}
        if not mine:
            out.append(b)
            continue
        tuned = getattr(b, "tuned", None)
        out.append(tuned(mine) if callable(tuned) else dataclasses.replace(b, **mine))
    return tuple(out)
