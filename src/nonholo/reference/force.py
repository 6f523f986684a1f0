"""Desired constraint-force profiles λ_d(t) (N), as loop stages.

Each is a frozen, callable object ``λ_d(t) -> ndarray (m,)`` that can be
passed as ``force_reference`` to the controller or ``lambda_desired`` to
:func:`nonholo.paper_case`, and a stage of the closed loop: ``kernels``
(:class:`ForceReferenceKernels`) and ``kernel_parameters()``, so it runs in
every backend.  A plain callable is wrapped in :class:`CallableForce`, which
runs in the Python path only.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..errors import InputError, ShapeError
from ..synthesis.validation import as_float_array, check_real

__all__ = [
    "ForceReferenceKernels",
    "ConstantForce",
    "StepForce",
    "SinusoidForce",
    "CallableForce",
    "as_force_reference",
]


class ForceReferenceKernels(NamedTuple):
    """``value(t, p, out (m,))``: λ_d(t) into out."""

    value: Callable


def _finite(name, *values):
    for v in values:
        check_real(name, v)  # a real number (not a string such as "1.0"), finite


def constant_force_value(t, p, out):
    """p = (λ_1, …, λ_m) or (λ,) for every component."""
    last = p.shape[0] - 1
    for i in range(out.shape[0]):
        out[i] = p[min(i, last)]


def step_force_value(t, p, out):
    """p = (before, after, t_step)."""
    v = p[0] if t < p[2] else p[1]
    for i in range(out.shape[0]):
        out[i] = v


def sinusoid_force_value(t, p, out):
    """p = (mean, amplitude, frequency in Hz)."""
    v = p[0] + p[1] * math.sin(2 * math.pi * p[2] * t)
    for i in range(out.shape[0]):
        out[i] = v


class _ForceStage:
    """λ_d(t) evaluated through the stage's own kernel (one text for every path)."""

    def __call__(self, t: float) -> np.ndarray:
        out = np.empty(self.size)
        self.kernels.value(float(t), self.kernel_parameters(), out)
        return out

    @property
    def size(self) -> int:
        return 1


@dataclass(frozen=True)
class ConstantForce(_ForceStage):
    """λ_d(t) = value (a number for every constraint, or one number per constraint)."""

    value: float | tuple = 10.0

    kernels = ForceReferenceKernels(constant_force_value)

    def __post_init__(self):
        v = np.atleast_1d(as_float_array("ConstantForce.value", self.value, "a number or one number per constraint"))
        if v.ndim != 1 or v.size == 0:
            raise ShapeError(f"ConstantForce.value must be a number or a 1-D sequence, got {self.value!r}")
        _finite("ConstantForce.value", *v.tolist())
        object.__setattr__(self, "value", float(v[0]) if v.size == 1 else tuple(v.tolist()))

    @property
    def size(self) -> int:
        return 1 if isinstance(self.value, float) else len(self.value)

    def kernel_parameters(self) -> np.ndarray:
        return np.atleast_1d(np.asarray(self.value, dtype=float))


@dataclass(frozen=True)
class StepForce(_ForceStage):
    """λ_d(t) = before for t < t_step, after from t_step on."""

    before: float = 0.0
    after: float = 10.0
    t_step: float = 5.0

    kernels = ForceReferenceKernels(step_force_value)

    def __post_init__(self):
        _finite("StepForce", self.before, self.after, self.t_step)

    def kernel_parameters(self) -> np.ndarray:
        return np.array([self.before, self.after, self.t_step], dtype=float)


@dataclass(frozen=True)
class SinusoidForce(_ForceStage):
    """λ_d(t) = mean + amplitude sin(2π frequency t)."""

    mean: float = 10.0
    amplitude: float = 2.0
    frequency: float = 0.2

    kernels = ForceReferenceKernels(sinusoid_force_value)

    def __post_init__(self):
        _finite("SinusoidForce", self.mean, self.amplitude, self.frequency)
        if self.frequency < 0:
            raise InputError(f"SinusoidForce.frequency={self.frequency!r} must be >= 0 (Hz)")

    def kernel_parameters(self) -> np.ndarray:
        return np.array([self.mean, self.amplitude, self.frequency], dtype=float)


class CallableForce:
    """λ_d(t) given as a Python function of t: runs in the Python path; the compiled backend refuses it."""

    def __init__(self, function: Callable[[float], object], size: int):
        self.function = function
        self.size = int(size)

        def value(t, p, out):
            out[...] = np.asarray(function(t), dtype=float).reshape(out.shape)

        value.__loop_python_only__ = f"λ_d is a Python function ({function!r}); use ConstantForce, StepForce or SinusoidForce to compile it"
        self.kernels = ForceReferenceKernels(value)

    def __call__(self, t: float) -> np.ndarray:
        return np.asarray(self.function(t), dtype=float).reshape(self.size)

    def kernel_parameters(self) -> np.ndarray:
        return np.zeros(1)

    def __repr__(self) -> str:
        return f"CallableForce({self.function!r})"


def as_force_reference(value, m: int):
    """A force-reference stage for λ_d given as a number, an array (m,), a stage or a function of t."""
    if hasattr(getattr(value, "kernels", None), "value") and callable(getattr(value, "kernel_parameters", None)):
        size = getattr(value, "size", None)
        if isinstance(value, ConstantForce) and size not in (1, m):
            raise ShapeError(f"ConstantForce has {size} values; give one number or one per constraint (m = {m})")
        return value  # a force-reference stage (its own kernel and packed values)
    if callable(value):
        return CallableForce(value, m)
    arr = np.atleast_1d(
        as_float_array(
            "force_reference (λ_d, lambda_desired of a case)",
            value,
            f"a number, one per constraint (m = {m}), a force stage such as ConstantForce or a function of t",
        )
    )
    if arr.size not in (1, m):
        raise ShapeError(f"force_reference has {arr.size} values; give one number or one per constraint (m = {m})")
    return ConstantForce(float(arr[0]) if m == 1 else tuple(np.broadcast_to(arr, (m,)).tolist()))
