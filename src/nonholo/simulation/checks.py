"""Checks of a closed loop before it runs: sizes, the reference against the model and the transform, Assumption 1.

Every check names itself, the first time it fails, the size of the
violation and the fix, and raises the package's error before any work
starts (:func:`check_case` is called when a :class:`~nonholo.simulation.Case`
is built and again by :func:`nonholo.simulate` for a longer horizon).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import AssumptionError, InputError, ShapeError
from ..reference.base import check_assumption1
from ..reference.consistency import check_reference

__all__ = ["check_sizes_agree", "check_force_controllability", "check_case"]


def check_sizes_agree(plant, controller) -> None:
    """Plant, controller model, transform and reference transform have the same n (and m, r, p)."""
    model, tr = controller.model, controller.transform
    sizes = {
        "plant": (plant.n_coords, plant.n_constraints, plant.n_inputs, plant.n_params),
        "controller model": (model.n_coords, model.n_constraints, model.n_inputs, model.n_params),
    }
    if sizes["plant"] != sizes["controller model"]:
        raise ShapeError(
            f"case check 'sizes': the plant has (n, m, r, p) = {sizes['plant']} but the controller model has "
            f"{sizes['controller model']}; give the controller a model of the plant's structure"
        )
    rtr = getattr(controller.reference, "transform", tr)
    for what, obj in (("chained transform", tr), ("reference's transform", rtr)):
        if obj.n != plant.n_coords:
            raise ShapeError(
                f"case check 'sizes': the {what} is for n = {obj.n} coordinates but the plant has "
                f"n = {plant.n_coords}; build it for this model"
            )


def check_force_controllability(plant, controller, t_final: float, samples: int = 51) -> None:
    """With the force loop active, λ must be assignable (rank B = n) all along the reference."""
    if not controller.force_controllable:
        return
    for t in np.linspace(0.0, float(t_final), int(samples)):
        q = controller.reference.sample(float(t)).q
        if not plant.force_controllable(q):
            raise InputError(
                f"case check 'force controllability along the reference' fails first at t = {t:.4g} s (q_d = "
                f"{np.round(q, 4).tolist()}): rank B(q_d) < n there, so the force loop λ_c cannot act; use a "
                "reference that avoids it or a model with an input along Jᵀ everywhere"
            )


def check_case(case, t_final: float | None = None) -> None:
    """Every check of a case over [0, t_final] (default its horizon); raises before any simulation."""
    horizon = case.t_final if t_final is None else float(t_final)
    if not (math.isfinite(horizon) and horizon > 0):
        raise InputError(f"t_final={horizon!r} must be a positive finite time in s")
    check_sizes_agree(case.plant, case.controller)
    check_reference(case.plant, case.controller.transform, case.reference, horizon)
    try:
        check_assumption1(case.reference, horizon, T=case.assumption.T)
    except AssumptionError as exc:
        raise AssumptionError(f"case check 'Assumption 1 on [0, {horizon:g}] s': {exc}") from None
    check_force_controllability(case.plant, case.controller, horizon)
    cond = case.conditions
    check_saturation_aware(case)
    check_delay_prediction(case)
    if getattr(case, "drive", None) is not None and cond.sampled:  # the RK4 substeps against the motors' L/R
        from ..motors import check_substep

        check_substep(case.drive, case.plant.n_inputs, cond.control_rate, cond.control_substeps)


def check_saturation_aware(case) -> None:
    """Saturation-aware adaptation needs a torque limit to act on, and a torque-driven controller.

    Raises
    ------
    InputError
        Naming the key and the fix.
    """
    sg = getattr(case.controller, "safeguards", None)
    if sg is None or not getattr(sg, "saturation_aware", False):
        return
    if getattr(case.controller, "current_loop", None) is not None:
        raise InputError(
            "[adaptation] saturation_aware = true acts on the torque limit; with an electric drive the voltage limit is "
            "not handled yet; drop saturation_aware (or drive='electric')"
        )
    if not any(math.isfinite(v) for v in case.conditions.torque_limit):
        raise InputError(
            "[adaptation] saturation_aware = true needs a torque limit to be aware of, and the conditions have none; "
            "set [conditions] torque_limit (N·m, Conditions(torque_limit=...)) or drop saturation_aware"
        )


def check_delay_prediction(case) -> None:
    """Delay prediction needs a delay to predict over, in a digital controller (docs/derivation.md §16).

    Raises
    ------
    InputError
        Naming the key and the fix.
    """
    if not getattr(case.controller, "delay_prediction", False):
        return
    cond = case.conditions
    if not (cond.sampled and cond.delay > 0):
        got = f"delay = {cond.delay:g} s" + ("" if cond.sampled else ", no control_rate")
        raise InputError(
            "[controller] delay_prediction = true predicts the state over the input delay of a digital controller, and "
            f"the conditions have {got}; set [conditions] control_rate (Hz) and delay (s) (Conditions(control_rate=..., "
            "delay=...)) or drop delay_prediction"
        )
    if not _prediction_defined_at_start(case):
        raise InputError(
            "[controller] delay_prediction = true integrates the controller's model over the delay, and its reduced inertia "
            f"R2ᵀD̂R2 is singular at the initial estimates {np.round(case.controller.initial_estimates, 6).tolist()} (the "
            "prediction would be NaN at the first sample); start the inertial estimates above zero ([controller] "
            "initial_estimates) or drop delay_prediction"
        )


def _prediction_defined_at_start(case) -> bool:
    """Whether the controller's model gives a finite acceleration at (q(0), q̇(0), β̂(0)) under τ = 0 (docs/derivation.md §16)."""
    from ..controllers.delay_line import parameters
    from ..loop.prediction import model_acceleration

    _, k, cfg = case.controller.loop(case.plant, conditions=case.conditions)
    cp, tp = parameters(k, cfg)
    q, dq = np.asarray(case.initial.q, dtype=float), np.asarray(case.initial.dq, dtype=float)
    ddq = np.empty(k.N)
    with np.errstate(all="ignore"):
        model_acceleration(k, q, dq, np.asarray(case.controller.initial_estimates, dtype=float), np.zeros(k.R), cp, tp, cfg, ddq)
    return bool(np.all(np.isfinite(ddq)))
