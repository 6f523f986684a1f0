"""Small frozen option objects for :func:`nonholo.simulate`."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InputError

__all__ = ["SolverOptions", "ZeroOrderHold", "RecordOptions"]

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
