"""Composite adaptation (after Slotine & Li, 1989): the tracking error plus a prediction error of the filtered dynamics.

The adaptive law of (27) becomes (docs/identification.md, docs/derivation.md §12)

    dβ̂/dt = −Γ⁻¹ (Φᵀ ξ + Wᵀ R (W β̂ − τ_f)),

with W and τ_f the regressor and the input of the reduced dynamics R2ᵀ(D q̈ + C q̇ + G) = R2ᵀ B τ passed
through the first-order filter a/(s + a), written without the acceleration (the momentum R2ᵀ D q̇ is
differentiated by the filter, Ḋ = C + Cᵀ by Property 1).  W β = τ_f along the true plant started at rest,
so the extra term is −Γ⁻¹ Wᵀ R W β̃: it drives β̃ to zero where the filtered regressor is persistently
exciting, and adds −β̃ᵀ Wᵀ R W β̃ ≤ 0 to V̇ of (23).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, check_finite
from ..synthesis.validation import as_float_array

__all__ = ["CompositeAdaptation", "DEFAULT_FILTER_BANDWIDTH", "DEFAULT_PREDICTION_WEIGHT"]

#: a of the filter a/(s + a), 1/s: faster than the speed variation of the exciting reference (0.5 rad/s).
DEFAULT_FILTER_BANDWIDTH = 5.0
#: R, the weight of the prediction error (in 1/(N²) for the torque rows of the chained dynamics).
DEFAULT_PREDICTION_WEIGHT = 20.0


@dataclass(frozen=True)
class CompositeAdaptation:
    """The prediction-error part of the composite adaptive law.

    Attributes
    ----------
    bandwidth : float
        a of the filter a/(s + a), 1/s, > 0.
    weight : float, 2 numbers or (2, 2) array
        R, symmetric positive definite, weighting the prediction error W β̂ − τ_f of the two chained rows.
    """

    bandwidth: float = DEFAULT_FILTER_BANDWIDTH
    weight: object = DEFAULT_PREDICTION_WEIGHT
    _R: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        a = self.bandwidth
        if isinstance(a, bool) or not isinstance(a, (int, float, np.integer, np.floating)) or not math.isfinite(a) or a <= 0:
            raise InputError(f"CompositeAdaptation.bandwidth={a!r} must be a positive finite number (a of a/(s + a), 1/s), e.g. 5.0")
        object.__setattr__(self, "bandwidth", float(a))
        R = check_finite(
            "CompositeAdaptation.weight",
            as_float_array("CompositeAdaptation.weight", self.weight, "a number, 2 numbers or a (2, 2) matrix"),
        )
        if R.ndim == 0:
            R = float(R) * np.eye(2)
        elif R.shape == (2,):
            R = np.diag(R)
        if R.shape != (2, 2):
            raise InputError(f"CompositeAdaptation.weight has shape {R.shape}; expected a number, 2 numbers or a (2, 2) matrix")
        if not np.allclose(R, R.T, rtol=1e-12, atol=0.0) or np.linalg.eigvalsh(R).min() <= 0:
            raise InputError(f"CompositeAdaptation.weight R = {R.tolist()} must be symmetric positive definite (e.g. 20.0)")
        R.setflags(write=False)
        object.__setattr__(self, "_R", R)

    @property
    def weight_matrix(self) -> np.ndarray:
        """R as a (2, 2) array."""
        return self._R

    def packed(self) -> dict:
        """Its values in ``cfg``, the composite block's parameters (:mod:`nonholo.loop.composite`): ``composite.bandwidth``
        = a (1/s), ``composite.weight`` = R (2 × 2, row-major)."""
        return {"composite.bandwidth": self.bandwidth, "composite.weight": self._R}

    def describe(self) -> dict:
        """A JSON-friendly record (provenance)."""
        return {"bandwidth": self.bandwidth, "weight": self._R.tolist()}
