"""Small frozen option objects for :func:`nonholo.simulate`."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..conditions import MAX_CONTROL_RATE
from ..errors import InputError, check_number
from ..sensors import ForceSensor

__all__ = ["SolverOptions", "ZeroOrderHold", "RecordOptions", "ProgressOptions", "ForceSensor", "MAX_CONTROL_RATE", "SOLVER_METHODS"]

#: The integration methods of SolverOptions (scipy's solve_ivp names).
SOLVER_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")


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

    Notes
    -----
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
        if self.method not in SOLVER_METHODS:
            raise InputError(f"unknown solver method {self.method!r}; valid methods are {list(SOLVER_METHODS)}")
        check_number("SolverOptions.rtol", self.rtol, positive=True)
        check_number("SolverOptions.atol", self.atol, positive=True)
        check_number("SolverOptions.max_step", self.max_step, positive=True, finite=False)
        if self.rtol < 1e-14 or self.rtol >= 1.0:
            raise InputError(
                f"SolverOptions.rtol={self.rtol!r} must lie in [1e-14, 1) (scipy's solvers cannot do better "
                "than about 100 machine epsilons)"
            )
        check_number("SolverOptions.max_steps", self.max_steps, positive=True, integer=True)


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
        check_number("ZeroOrderHold.rate", self.rate, positive=True)
        if self.rate > MAX_CONTROL_RATE:
            raise InputError(
                f"ZeroOrderHold.rate={self.rate!r} Hz is above {MAX_CONTROL_RATE:g} Hz; a sampled controller "
                "that fast is continuous control: use sampling=None"
            )
        check_number("ZeroOrderHold.substeps", self.substeps, positive=True, integer=True)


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
        check_number("RecordOptions.interval", self.interval, positive=True)
        check_number("RecordOptions.divergence_bound", self.divergence_bound, positive=True, finite=False)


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
        check_number("ProgressOptions.every", self.every, positive=True)
