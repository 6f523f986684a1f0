"""``adapt_friction=True`` of the ready-made cases: β̂ extended by the inputs' friction (docs/derivation.md §13).

The plant and the controller get a :class:`~nonholo.models.friction.FrictionAdaptiveModel` of the case's
model; Γ is extended by its own friction block Γ_f, β̂(0) by zeros and the projection by the box F ≥ 0.
"""

from __future__ import annotations

import math

import numpy as np

from ..conditions import Conditions
from ..controllers.safeguards import AdaptationSafeguards
from ..errors import InputError, check_number
from ..models.friction import FrictionAdaptiveModel

__all__ = ["FRICTION_DEFAULTS", "FRICTION_KINDS", "DEFAULT_FRICTION_ADAPTATION", "friction_model", "friction_controller_options"]

#: Γ_f of the friction coefficients (F_v in N·m·s/rad, then F_c in N·m): the weight of F̃ in V, Γ_f⁻¹ their rate.
#: The friction columns of Φ are large (R2ᵀ B ω ~ ω/r ~ 10³ on the paper's circle), so Γ_f is large: with
#: these values F̂_v settles in a few seconds on the circle (docs/real_robot.md).
DEFAULT_FRICTION_ADAPTATION = (1.0e5, 1.0e3)

#: The options every case with friction adaptation accepts, with their defaults.
FRICTION_DEFAULTS = {
    "adapt_friction": False,  # extend β̂ by a viscous and a Coulomb coefficient per input
    "friction_velocity": None,  # ω_s of the regressor tanh(ω/ω_s), rad/s (None: the conditions' friction_velocity)
    "friction_adaptation": None,  # Γ_f: (viscous, Coulomb) or 2r numbers (None: DEFAULT_FRICTION_ADAPTATION)
}

#: Their kinds for :func:`nonholo.cases._common.merge_options`.
FRICTION_KINDS = {"friction_velocity": "optional number", "friction_adaptation": None}


def friction_model(o: dict, overrides: dict, plant, conditions: Conditions | None, q0):
    """The case's plant, or with ``adapt_friction`` its :class:`FrictionAdaptiveModel` (the true friction of the
    conditions; ω_s from ``friction_velocity`` or the conditions').

    Raises
    ------
    InputError
        ``friction_velocity`` or ``friction_adaptation`` without ``adapt_friction=True``; a non-positive
        ``friction_velocity``; an input with no velocity (:meth:`FrictionAdaptiveModel.check_input_speeds`).
    """
    if not o["adapt_friction"]:
        given = [key for key in ("friction_velocity", "friction_adaptation") if overrides.get(key) is not None]
        if given:
            raise InputError(f"{given} shape the friction adaptation; add adapt_friction=True (or drop them)")
        return plant
    cond = Conditions() if conditions is None else conditions
    ws = cond.friction_velocity if o["friction_velocity"] is None else o["friction_velocity"]
    ws = check_number("friction_velocity", ws, finite=True)
    if not ws > 0:
        raise InputError(f"friction_velocity={ws:g} rad/s must be positive (the ω_s of tanh(ω/ω_s)); e.g. the conditions' 0.01")
    r = plant.n_inputs
    fv = _expand(cond.friction_viscous, r)
    fc = _expand(cond.friction_coulomb, r)
    model = FrictionAdaptiveModel(plant, ws, fv, fc)
    model.check_input_speeds(np.asarray(q0, float))
    return model


def friction_controller_options(o: dict, model, adaptation, initial_estimates, adapt, safeguards) -> dict:
    """Γ, β̂(0), ``adapt`` and the safeguards of a friction-adaptive controller (unchanged without one).

    Γ = blockdiag(Γ_β, Γ_f), β̂(0) = (β̂_β(0), 0), ``adapt`` with the friction names added, and the projection
    box of the given safeguards with [0, ∞) on each friction coefficient (they are dissipative).
    """
    if not isinstance(model, FrictionAdaptiveModel):
        return {"adaptation": adaptation, "initial_estimates": initial_estimates, "adapt": adapt, "safeguards": safeguards}
    p, r = model.base_params, model.n_inputs
    gb = _square(adaptation, p)
    gf = friction_gain(o["friction_adaptation"], r)
    gamma = np.zeros((p + 2 * r, p + 2 * r))
    gamma[:p, :p] = gb
    gamma[p:, p:] = np.diag(gf)
    beta0 = np.concatenate([np.asarray(initial_estimates, float).ravel(), np.zeros(2 * r)])
    names = model.parameter_names[p:]
    if adapt is True or adapt is False or not isinstance(adapt, (list, tuple)):
        new_adapt = True if adapt is True else names
    else:
        new_adapt = tuple(adapt) + names
    return {"adaptation": gamma, "initial_estimates": beta0, "adapt": new_adapt, "safeguards": friction_safeguards(safeguards, p, r)}


def friction_gain(value, r: int) -> np.ndarray:
    """Γ_f as 2r numbers from None (the default), a pair (viscous, Coulomb) or 2r positive numbers."""
    v = DEFAULT_FRICTION_ADAPTATION if value is None else value
    items = list(np.atleast_1d(np.asarray(v, dtype=float)))
    if len(items) == 2:
        items = [items[0]] * r + [items[1]] * r
    if len(items) != 2 * r or not all(math.isfinite(x) and x > 0 for x in items):
        raise InputError(
            f"friction_adaptation={value!r} must be two positive numbers (Γ_f of F_v and F_c) or {2 * r} (one per coefficient)"
        )
    return np.array(items)


def friction_safeguards(safeguards, p: int, r: int) -> AdaptationSafeguards:
    """The safeguards with the projection box extended by F ≥ 0 on the 2r friction coefficients."""
    sg = AdaptationSafeguards() if safeguards is None else safeguards
    if not isinstance(sg, AdaptationSafeguards):
        raise InputError(f"safeguards must be an AdaptationSafeguards, got {type(sg).__name__}")
    lo, hi = sg.bounds(p)
    return AdaptationSafeguards(
        projection_lower=tuple(lo) + (0.0,) * (2 * r),
        projection_upper=tuple(hi) + (math.inf,) * (2 * r),
        leakage=sg.leakage,
        saturation_aware=sg.saturation_aware,
    )


def _square(value, p: int) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        return float(a) * np.eye(p)
    if a.ndim == 1 and a.shape == (p,):
        return np.diag(a)
    if a.shape == (p, p):
        return a
    raise InputError(f"adaptation (Γ) has shape {a.shape}; give a number, {p} numbers or a ({p}, {p}) matrix (friction has its own Γ_f)")


def _expand(value, r: int) -> tuple:
    items = tuple(value)
    return items * r if len(items) == 1 else items
