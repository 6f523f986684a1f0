"""Desired constraint-force profiles λ_d(t) (N).

Each is a frozen, callable object ``λ_d(t) -> ndarray (m,)`` that can be passed
as ``force_reference`` to the controller or ``lambda_desired`` to
:func:`nonholo.paper_case`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["ConstantForce", "StepForce", "SinusoidForce"]


def _finite(name, *values):
    for v in values:
        if not math.isfinite(v):
            raise InputError(f"{name} must be finite, got {v!r}")


@dataclass(frozen=True)
class ConstantForce:
    """λ_d(t) = value."""

    value: float = 10.0

    def __post_init__(self):
        _finite("ConstantForce.value", self.value)

    def __call__(self, t: float) -> np.ndarray:
        return np.array([self.value])


@dataclass(frozen=True)
class StepForce:
    """λ_d(t) = before for t < t_step, after from t_step on."""

    before: float = 0.0
    after: float = 10.0
    t_step: float = 5.0

    def __post_init__(self):
        _finite("StepForce", self.before, self.after, self.t_step)

    def __call__(self, t: float) -> np.ndarray:
        return np.array([self.before if t < self.t_step else self.after])


@dataclass(frozen=True)
class SinusoidForce:
    """λ_d(t) = mean + amplitude sin(2π frequency t)."""

    mean: float = 10.0
    amplitude: float = 2.0
    frequency: float = 0.2

    def __post_init__(self):
        _finite("SinusoidForce", self.mean, self.amplitude, self.frequency)
        if self.frequency < 0:
            raise InputError(f"SinusoidForce.frequency={self.frequency!r} must be >= 0 (Hz)")

    def __call__(self, t: float) -> np.ndarray:
        return np.array([self.mean + self.amplitude * math.sin(2 * math.pi * self.frequency * t)])
