"""Small frozen option objects for :func:`nonholo.simulate`."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InputError

import numpy as np

__all__ = ["SolverOptions", "ZeroOrderHold", "RecordOptions", "ForceSensor"]

_SCIPY_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")


@dataclass(frozen=True)
class SolverOptions:
    """Adaptive integration of the continuous closed loop (scipy ``solve_ivp``).

    Attributes
    ----------
    method : str
        One of RK45, RK23, DOP853, Radau, BDF, LSODA.
    rtol, atol : float
        Relative and absolute tolerances.
    max_step : float
        Largest step, s.
    stabilization : float
        Baumgarte gain α (1/s) on J q̇ = 0; 0 keeps the exact index-1 plant.
    chunk : float
        Length of the integration windows, s: progress is reported and
        partial results are kept window by window.
    """

    method: str = "RK45"
    rtol: float = 1e-8
    atol: float = 1e-10
    max_step: float = math.inf
    stabilization: float = 0.0
    chunk: float = 1.0

    def __post_init__(self) -> None:
        if self.method not in _SCIPY_METHODS:
            raise InputError(f"unknown solver method {self.method!r}; valid methods are {list(_SCIPY_METHODS)}")
        for name in ("rtol", "atol", "max_step", "chunk"):
            v = getattr(self, name)
            if not (v > 0):
                raise InputError(f"SolverOptions.{name}={v!r} must be positive")
        if not (self.stabilization >= 0 and math.isfinite(self.stabilization)):
            raise InputError(f"SolverOptions.stabilization={self.stabilization!r} must be a finite number >= 0")


@dataclass(frozen=True)
class ZeroOrderHold:
    """Sampled-data control: τ is computed at ``rate`` Hz and held in between.

    The controller is driven through its real-time face
    (:class:`~nonholo.controllers.RealTimeController`), the plant is integrated
    with ``substeps`` classical Runge–Kutta steps per control period, and the
    measured λ is the one of the previous sample (a causal sensor).
    """

    rate: float = 1000.0
    substeps: int = 1

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate) and self.rate > 0):
            raise InputError(f"ZeroOrderHold.rate={self.rate!r} must be a positive frequency in Hz")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise InputError(f"ZeroOrderHold.substeps={self.substeps!r} must be a positive integer")


@dataclass(frozen=True)
class RecordOptions:
    """What a simulation keeps.

    Attributes
    ----------
    interval : float
        Sampling interval of the recorded time series, s.
    divergence_bound : float
        A run whose state exceeds this magnitude is stopped and reported failed.
    """

    interval: float = 0.01
    divergence_bound: float = 1e6

    def __post_init__(self) -> None:
        if not (math.isfinite(self.interval) and self.interval > 0):
            raise InputError(f"RecordOptions.interval={self.interval!r} must be a positive time in s")
        if not (self.divergence_bound > 0):
            raise InputError("RecordOptions.divergence_bound must be positive")


@dataclass(frozen=True)
class ForceSensor:
    """Measurement model of the constraint force: λ_meas = λ + bias + noise(t).

    The noise is a reproducible band-limited signal (a sum of ``components``
    sinusoids with random frequencies up to ``bandwidth`` Hz and random
    phases, drawn from ``seed``) whose standard deviation is ``noise_std``.
    Being smooth, it can be used with adaptive integrators; a sampled-data run
    reads it at the sampling instants.

    Attributes
    ----------
    bias : float
        Constant offset, N.
    noise_std : float
        Standard deviation of the noise, N.
    bandwidth : float
        Highest noise frequency, Hz.
    seed : int
        Seed of the noise realisation.
    components : int
        Number of sinusoids.
    """

    bias: float = 0.0
    noise_std: float = 0.0
    bandwidth: float = 20.0
    seed: int = 0
    components: int = 64

    def __post_init__(self) -> None:
        for name in ("bias", "noise_std", "bandwidth"):
            if not math.isfinite(getattr(self, name)):
                raise InputError(f"ForceSensor.{name} must be finite")
        if self.noise_std < 0 or self.bandwidth <= 0 or self.components < 1:
            raise InputError("ForceSensor needs noise_std >= 0, bandwidth > 0 (Hz) and components >= 1")
        rng = np.random.default_rng(self.seed)
        omega = 2 * np.pi * rng.uniform(0.0, self.bandwidth, self.components)
        phase = rng.uniform(0.0, 2 * np.pi, self.components)
        object.__setattr__(self, "_omega", omega)
        object.__setattr__(self, "_phase", phase)
        object.__setattr__(self, "_amp", self.noise_std * math.sqrt(2.0 / self.components))

    def offset(self, t: float) -> float:
        """bias + noise(t), N."""
        if self.noise_std == 0.0:
            return self.bias
        return self.bias + self._amp * float(np.sin(self._omega * t + self._phase).sum())  # type: ignore[attr-defined]
