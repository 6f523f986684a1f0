"""Small frozen option objects for :func:`nonholo.simulate`."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InputError
from ..sensors import ForceSensor

__all__ = ["SolverOptions", "ZeroOrderHold", "RecordOptions", "ProgressOptions", "ForceSensor"]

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
    max_steps : int
        Largest number of accepted steps (both backends); the run stops
        with status ``too_many_steps`` beyond it.

    The plant's Baumgarte stabilisation is a property of the plant
    (``Case.plant_stabilization``), progress reporting is
    :class:`ProgressOptions`.
    """

    method: str = "RK45"
    rtol: float = 1e-8
    atol: float = 1e-10
    max_step: float = math.inf
    max_steps: int = 10_000_000

    def __post_init__(self) -> None:
        if self.method not in _SCIPY_METHODS:
            raise InputError(f"unknown solver method {self.method!r}; valid methods are {list(_SCIPY_METHODS)}")
        for name in ("rtol", "atol", "max_step"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0):
                raise InputError(f"SolverOptions.{name}={v!r} must be a positive number")
        if isinstance(self.max_steps, bool) or int(self.max_steps) != self.max_steps or self.max_steps < 1:
            raise InputError(f"SolverOptions.max_steps={self.max_steps!r} must be a positive integer")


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
class ProgressOptions:
    """Progress reports of a simulation.

    Attributes
    ----------
    callback : callable (t, t_final) -> None, optional
        Called as the run advances (and once at the end).
    every : float
        Simulated time between reports, s (the compiled integrators report
        only at the end: they are not interrupted).
    """

    callback: object = None
    every: float = 1.0

    def __post_init__(self) -> None:
        if self.callback is not None and not callable(self.callback):
            raise InputError(f"ProgressOptions.callback must be callable (t, t_final) -> None, got {self.callback!r}")
        if not (isinstance(self.every, (int, float)) and math.isfinite(self.every) and self.every > 0):
            raise InputError(f"ProgressOptions.every={self.every!r} must be a positive time in s")
