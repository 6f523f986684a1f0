"""Pieces shared by the ready-made cases: options, built-in model names, plant check, gains."""

from __future__ import annotations

import numbers

import numpy as np

from ..errors import InputError, SynthesisError, check_number
from ..models.base import MechanicalModel
from ..reference.base import constraint_residual
from ..synthesis import cached_synthesize_gain, verify_gain

__all__ = [
    "BUILTIN_MODELS",
    "merge_options",
    "check_option",
    "check_plant",
    "check_model_choice",
    "check_reference_constraint",
    "check_horizon",
    "resolve_gain",
]

#: The built-in models by name (what ``nonholo models`` lists): ``model=`` of a case accepts these names.
BUILTIN_MODELS = {
    "wheeled": "two-wheel robot of Section IV, q = (x, y, theta), tau = wheel torques (r = 2, lambda not assignable)",
    "wheeled-full": "the same robot with a third input along J^T (r = 3, lambda assignable)",
    "wheeled-lagrangian": "the paper's robot derived by from_lagrangian (matches 'wheeled' to 1e-12), beta = (m, I0)",
    "wheeled-offset": "two-wheel robot with its centre of mass d ahead of the axle (from_lagrangian), beta = (m, m d, I_c + m d^2)",
    "car": "car-like robot, q = (x, y, theta, phi), rear drive force + steering torque, 2 constraints, 4-D chained form (from_lagrangian)",
}

#: What each kind of option accepts (see :func:`check_option`).
OPTION_KINDS = {
    "number": "a real number",
    "numbers": "a number or an array of numbers",
    "array": "an array (list, tuple or ndarray) of numbers",
    "optional number": "None or a real number",
    "optional array": "None or an array of numbers",
    "bool": "True or False",
    "str": "a string",
    "gain": "a name (string) or an array of numbers",
    "model": f"a nonholo MechanicalModel or one of the names {list(BUILTIN_MODELS)}",
}


def _kind_of_default(value) -> str | None:
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, numbers.Real):
        return "number"
    if isinstance(value, str):
        return "str"
    if isinstance(value, (tuple, list)):
        return "array"
    return None


def _is_number(v) -> bool:
    if isinstance(v, (bool, np.bool_)):
        return False
    if isinstance(v, np.ndarray):
        return v.ndim == 0 and v.dtype.kind in "iuf"
    return isinstance(v, numbers.Real)


def _is_array(v) -> bool:
    if isinstance(v, (str, bytes, dict, set)) or isinstance(v, (bool, np.bool_)):
        return False
    try:
        a = np.asarray(v)
    except (TypeError, ValueError):
        return False
    return a.dtype.kind in "iuf" and a.size > 0


def check_option(case: str, key: str, value, kind: str | None) -> None:
    """Refuse an option value of the wrong type: InputError naming the option, the value and what it accepts.

    Only the type is checked here (finiteness, shapes and ranges are checked where the value is used).
    """
    if kind is None:
        return
    ok = {
        "number": lambda v: _is_number(v),
        "numbers": lambda v: _is_number(v) or _is_array(v),
        "array": lambda v: _is_array(v) and np.ndim(v) >= 1,
        "optional number": lambda v: v is None or _is_number(v),
        "optional array": lambda v: v is None or (_is_array(v) and np.ndim(v) >= 1),
        "bool": lambda v: isinstance(v, (bool, np.bool_)),
        "str": lambda v: isinstance(v, str),
        "gain": lambda v: isinstance(v, str) or (_is_array(v) and np.ndim(v) >= 1),
        "model": lambda v: v is None or isinstance(v, (str, MechanicalModel)),
    }[kind](value)
    if not ok:
        shown = repr(value)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        raise InputError(f"{case}: {key}={shown} ({type(value).__name__}) is not allowed; {key} must be {OPTION_KINDS[kind]}")


def merge_options(case: str, defaults: dict, overrides: dict, kinds: dict | None = None) -> dict:
    """Defaults updated by overrides; unknown keys are refused with the valid ones listed, wrong types named.

    ``kinds`` gives the kind of an option (a key of :data:`OPTION_KINDS`) where
    its default does not tell (None defaults, arrays that also accept a
    scalar); otherwise the default's type decides (a float default needs a
    number, a tuple an array, a bool a bool, a str a str).
    """
    unknown = sorted(set(overrides) - set(defaults))
    if unknown:
        raise InputError(f"unknown {case} option(s) {unknown}; valid options are {sorted(defaults)}")
    kinds = kinds or {}
    for key, value in overrides.items():
        check_option(case, key, value, kinds.get(key, _kind_of_default(defaults[key])))
    return {**defaults, **overrides}


def check_model_choice(value, builders: dict, case: str) -> MechanicalModel | None:
    """A case's ``model=``: None, a MechanicalModel, or a built-in name built by ``builders[name]()``.

    Names of :data:`BUILTIN_MODELS` that do not fit the case are refused with the reason.
    """
    if value is None or isinstance(value, MechanicalModel):
        return value
    if isinstance(value, str):
        if value in builders:
            return builders[value]()
        if value in BUILTIN_MODELS:
            raise InputError(f"model={value!r} ({BUILTIN_MODELS[value]}) does not fit {case}; it accepts {sorted(builders)}")
        raise InputError(f"model={value!r} is not a built-in model; the names are {list(BUILTIN_MODELS)} (nonholo models)")
    raise InputError(f"model must be {OPTION_KINDS['model']}, got {type(value).__name__}")


def check_plant(model, n: int, coordinates: str) -> MechanicalModel:
    """A user-given plant must be a MechanicalModel with the case's n coordinates."""
    if not isinstance(model, MechanicalModel):
        raise InputError(f"model must be a nonholo MechanicalModel, got {type(model).__name__}")
    if model.n_coords != n:
        raise InputError(f"model has n={model.n_coords} coordinates; this case needs q = {coordinates}")
    return model


def check_horizon(case: str, t_final) -> float:
    """The horizon ``t_final`` (s) of a case as a finite float > 0, checked before the reference is sampled."""
    try:
        return check_number("t_final", t_final, positive=True)
    except InputError as exc:
        raise InputError(f"{case}: {exc}; t_final is the horizon in s, a finite number > 0 (e.g. t_final=20.0)") from None


def check_reference_constraint(reference, plant, t_final: float, *, samples: int = 501, hint: str = "") -> None:
    """Refuse a reference that violates the plant's constraint (2)."""
    residual = constraint_residual(reference, plant, t_final, samples=samples)
    if residual > 1e-9:
        raise InputError(f"the reference violates the model's constraint (2): max |J q̇_d| = {residual:.3g}{hint}")


def resolve_gain(gain, n: int, assumption, objective: str, named: dict | None = None):
    """The gain of a case: "lmi" solves (19); a named or explicit K is verified.

    Returns
    -------
    synthesis : SynthesisResult or GainCertificate
        Has ``K`` and ``P``.
    source : str
        How K was obtained.
    """
    named = named or {}
    if isinstance(gain, str):
        if gain == "lmi":
            return cached_synthesize_gain(n, assumption.D, assumption.T, objective=objective), f"LMI (19), objective {objective}"
        if gain not in named:
            raise InputError(
                f"gain={gain!r}; expected 'lmi', {', '.join(repr(k) for k in named)}{' or ' if named else ''}an array K of shape ({n - 1},)"
            )
        gain, source = named[gain]
    else:
        source = "user"
    cert = verify_gain(gain, n, assumption.D, assumption.T)
    if not cert.admissible:
        raise SynthesisError(
            f"K={np.asarray(gain).tolist()} is not admissible at D={assumption.D:g}, T={assumption.T:g}: "
            f"{cert.message}; it is admissible for T < {cert.max_uncertainty:.4g}"
        )
    return cert, source
