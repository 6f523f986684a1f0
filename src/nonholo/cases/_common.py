"""Pieces shared by the ready-made cases: options, plant check, gains."""

from __future__ import annotations

import numpy as np

from ..errors import InputError, SynthesisError
from ..models.base import MechanicalModel
from ..reference.base import constraint_residual
from ..synthesis import synthesize_gain, verify_gain

__all__ = ["merge_options", "check_plant", "check_reference_constraint", "resolve_gain"]


def merge_options(case: str, defaults: dict, overrides: dict) -> dict:
    """Defaults updated by overrides; unknown keys are refused with the valid ones listed."""
    unknown = sorted(set(overrides) - set(defaults))
    if unknown:
        raise InputError(f"unknown {case} option(s) {unknown}; valid options are {sorted(defaults)}")
    return {**defaults, **overrides}


def check_plant(model, n: int, coordinates: str) -> MechanicalModel:
    """A user-given plant must be a MechanicalModel with the case's n coordinates."""
    if not isinstance(model, MechanicalModel):
        raise InputError(f"model must be a nonholo MechanicalModel, got {type(model).__name__}")
    if model.n_coords != n:
        raise InputError(f"model has n={model.n_coords} coordinates; this case needs q = {coordinates}")
    return model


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
            return synthesize_gain(n, assumption.D, assumption.T, objective=objective), f"LMI (19), objective {objective}"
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
