"""Adaptation safeguards: parameter projection and σ-leakage (docs/derivation.md, "Adaptation safeguards").

The plain law dβ̂/dt = −Γ⁻¹ Φᵀ ξ (27) has no restoring term: under sensor
noise or a persistent disturbance β̂ can drift without bound.  Two standard
modifications keep it bounded, both off by default:

* σ-leakage: dβ̂/dt = −Γ⁻¹ Φᵀ ξ − σ (β̂ − β̂₀), pulling β̂ towards the
  initial estimate β̂₀ (uniform ultimate boundedness, at the price of a
  bias of order σ);
* projection onto the box [lower, upper]: a component of the rate that
  pushes a bound outward is set to zero (Γ must be diagonal, so that the
  projection does not increase V);
* saturation-aware adaptation (``saturation_aware``): the adaptation is frozen while an input is at its
  torque limit, so that β̂ does not integrate the tracking error the clipping causes (conditional
  integration, the anti-windup of adaptive laws; docs/derivation.md §15). It needs a torque limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, ShapeError, check_number

__all__ = ["AdaptationSafeguards"]


def _bounds(name: str, value, default: float) -> tuple | None:
    if value is None:
        return None
    items = value if isinstance(value, (list, tuple, np.ndarray)) else [value]
    if len(items) == 0:
        raise InputError(f"AdaptationSafeguards.{name}=[] is empty; give one bound for all parameters or one per parameter")
    out = []
    for i, v in enumerate(items):
        x = check_number(f"AdaptationSafeguards.{name}[{i}]", v, finite=False)
        if math.isnan(x):
            raise InputError(f"AdaptationSafeguards.{name}[{i}]=nan must be a number (use ±inf for no bound)")
        out.append(x)
    return tuple(out)


@dataclass(frozen=True)
class AdaptationSafeguards:
    """Projection bounds and leakage of the adaptive law.

    Attributes
    ----------
    projection_lower, projection_upper : float, sequence of float or None
        Bounds of β̂ (units of each β: kg, kg·m², …), one for all or one per
        parameter; None: no bound on that side.
    leakage : float
        σ ≥ 0, 1/s.
    saturation_aware : bool
        Freeze dβ̂/dt while an input is at its torque limit (docs/derivation.md §15); needs
        ``Conditions(torque_limit=...)``.
    """

    projection_lower: float | tuple | None = None
    projection_upper: float | tuple | None = None
    leakage: float = 0.0
    saturation_aware: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "projection_lower", _bounds("projection_lower", self.projection_lower, -math.inf))
        object.__setattr__(self, "projection_upper", _bounds("projection_upper", self.projection_upper, math.inf))
        check_number("AdaptationSafeguards.leakage", self.leakage, nonnegative=True)
        if not isinstance(self.saturation_aware, (bool, np.bool_)):
            raise InputError(f"AdaptationSafeguards.saturation_aware={self.saturation_aware!r} must be True or False")
        object.__setattr__(self, "saturation_aware", bool(self.saturation_aware))

    @property
    def active(self) -> bool:
        """Whether any safeguard is on (the loop's ``SG`` structure flag)."""
        return self.projection_lower is not None or self.projection_upper is not None or self.leakage > 0 or self.saturation_aware

    def bounds(self, p: int) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper), each shape (p,), with ±inf where there is no bound."""
        out = []
        for name, value, default in (
            ("projection_lower", self.projection_lower, -math.inf),
            ("projection_upper", self.projection_upper, math.inf),
        ):
            if value is None:
                out.append(np.full(p, default))
            elif len(value) == 1:
                out.append(np.full(p, value[0]))
            elif len(value) == p:
                out.append(np.asarray(value, dtype=float))
            else:
                raise ShapeError(
                    f"AdaptationSafeguards.{name} has {len(value)} values but the model has p = {p} parameters; give one or {p}"
                )
        lo, hi = out
        if np.any(lo > hi):
            i = int(np.argmax(lo > hi))
            raise InputError(
                f"AdaptationSafeguards: projection_lower[{i}] = {lo[i]:g} > projection_upper[{i}] = {hi[i]:g}; the box is empty"
            )
        return lo, hi

    def check(self, adaptation: np.ndarray, initial_estimates: np.ndarray) -> None:
        """Refuse a projection with a non-diagonal Γ or initial estimates outside the box."""
        p = len(initial_estimates)
        lo, hi = self.bounds(p)
        if (self.projection_lower is not None or self.projection_upper is not None) and np.any(
            np.abs(adaptation - np.diag(np.diag(adaptation))) > 0
        ):
            raise InputError(
                "AdaptationSafeguards: projection needs a diagonal adaptation gain Γ (a box is not Γ-invariant otherwise); give a diagonal Γ"
            )
        outside = np.flatnonzero((initial_estimates < lo) | (initial_estimates > hi))
        if outside.size:
            i = int(outside[0])
            raise InputError(
                f"AdaptationSafeguards: the initial estimate β̂(0)[{i}] = {initial_estimates[i]:g} lies outside the projection box "
                f"[{lo[i]:g}, {hi[i]:g}]; widen the bounds or start inside them"
            )

    def packed(self, initial_estimates: np.ndarray) -> dict:
        """The loop's blocks: SGL, SGU (bounds), SGS (σ), SGB (β̂₀, the leakage centre) and SGA (1: saturation-aware)."""
        lo, hi = self.bounds(len(initial_estimates))
        return {
            "SGL": lo,
            "SGU": hi,
            "SGS": float(self.leakage),
            "SGB": np.asarray(initial_estimates, dtype=float),
            "SGA": 1.0 if self.saturation_aware else 0.0,
        }

    def to_dict(self) -> dict:
        """A JSON-friendly description."""
        return {
            "projection_lower": self.projection_lower,
            "projection_upper": self.projection_upper,
            "leakage": self.leakage,
            "saturation_aware": self.saturation_aware,
        }


#: No safeguard (the paper's law).
NO_SAFEGUARDS = AdaptationSafeguards()
