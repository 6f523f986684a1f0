"""Reference trajectories q_d(t) and their chained-form images x_d, u_d, u̇_d."""

from __future__ import annotations

import abc
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..errors import AssumptionError, InputError
from ..transforms.base import ChainedTransform

__all__ = [
    "ReferenceKernels",
    "CIRCLE_KERNELS",
    "ReferenceSample",
    "Reference",
    "TrajectoryReference",
    "CircleReference",
    "Assumption1",
    "check_assumption1",
    "constraint_residual",
    "MAGNITUDE_LIMIT",
    "check_reference_number",
]

#: Largest magnitude a reference parameter may have (m, rad, s, their rates): beyond it the kernels' powers
#: (ρ ω², V² f⁽ⁿ⁾, the normal matrix R2ᵀ R2) overflow.
MAGNITUDE_LIMIT = 1e12


def check_reference_number(label: str, value) -> float:
    """A reference parameter as a finite float with ``|value| <= MAGNITUDE_LIMIT`` (strings and bools refused)."""
    import numbers

    if isinstance(value, (bool, np.bool_)) or not (
        isinstance(value, numbers.Real) or (isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf")
    ):
        raise InputError(f"{label}={value!r} must be a real number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{label}={value!r} must be finite")
    if abs(v) > MAGNITUDE_LIMIT:
        raise InputError(
            f"{label}={value!r} is out of range: |{label}| must be <= {MAGNITUDE_LIMIT:g} (SI units), "
            "beyond which the reference's derivatives overflow"
        )
    return v


@dataclass(frozen=True)
class ReferenceSample:
    """The reference at one instant.

    Attributes
    ----------
    t : float
        Time, s.
    q, dq : ndarray, shape (n,)
        Desired configuration and velocity.
    x : ndarray, shape (n,)
        Desired chained state x_d = Ψ(q_d).
    u, du : ndarray, shape (2,)
        Desired chained input u_d and its derivative u̇_d.
    """

    t: float
    q: np.ndarray
    dq: np.ndarray
    x: np.ndarray
    u: np.ndarray
    du: np.ndarray


class Reference(abc.ABC):
    """A trajectory of the constrained system, sampled at any time."""

    transform: ChainedTransform

    @abc.abstractmethod
    def sample(self, t: float) -> ReferenceSample:
        """The reference at time t (s)."""

    def chained(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x_d, u_d, u̇_d) at time t; the controller's hot path."""
        s = self.sample(t)
        return s.x, s.u, s.du

    def position(self, t: float) -> np.ndarray:
        """q_d(t), shape (n,) (recording)."""
        return self.sample(t).q


class TrajectoryReference(Reference):
    """A reference given by q_d(t), q̇_d(t), q̈_d(t) and a chained transform.

    x_d = Ψ(q_d), u_d solves q̇_d = R2 u_d and u̇_d solves q̈_d = R2 u̇_d + Ṙ2 u_d.
    """

    def __init__(self, transform: ChainedTransform, position, velocity, acceleration, name: str = "trajectory"):
        self.transform = transform
        self._q = position
        self._dq = velocity
        self._ddq = acceleration
        self.name = name

    def velocity(self, t) -> np.ndarray:
        """q̇_d(t), shape (n,)."""
        return np.asarray(self._dq(t), dtype=float)

    def acceleration(self, t) -> np.ndarray:
        """q̈_d(t), shape (n,)."""
        return np.asarray(self._ddq(t), dtype=float)

    def sample(self, t):
        q = np.asarray(self._q(t), dtype=float)
        dq = np.asarray(self._dq(t), dtype=float)
        ddq = np.asarray(self._ddq(t), dtype=float)
        tr = self.transform
        u, du = tr.input_and_rate(q, dq, ddq)
        return ReferenceSample(t=float(t), q=q, dq=dq, x=tr.to_chained(q), u=u, du=du)

    def position(self, t):
        return np.asarray(self._q(t), dtype=float)

    def chained(self, t):
        q = self._q(t)
        u, du = self.transform.input_and_rate(q, self._dq(t), self._ddq(t))
        return self.transform.to_chained(q), u, du


class ReferenceKernels(NamedTuple):
    """Pure, allocation-free, numba-compilable q_d, q̇_d, q̈_d of a reference.

    ``position(t, p, out (n,))``, ``velocity(t, p, out (n,))``,
    ``acceleration(t, p, out (n,))``; each overwrites ``out``.
    """

    position: Callable
    velocity: Callable
    acceleration: Callable


# p = (c_x, c_y, ρ, ω, φ)
def circle_position(t, p, out):
    a = p[3] * t + p[4]
    out[0] = p[0] + p[2] * math.cos(a)
    out[1] = p[1] + p[2] * math.sin(a)
    out[2] = a


def circle_velocity(t, p, out):
    a = p[3] * t + p[4]
    out[0] = -p[2] * p[3] * math.sin(a)
    out[1] = p[2] * p[3] * math.cos(a)
    out[2] = p[3]


def circle_acceleration(t, p, out):
    a = p[3] * t + p[4]
    w2 = p[3] * p[3]
    out[0] = -p[2] * w2 * math.cos(a)
    out[1] = -p[2] * w2 * math.sin(a)
    out[2] = 0.0


CIRCLE_KERNELS = ReferenceKernels(circle_position, circle_velocity, circle_acceleration)


def kernel_functions(kernels: ReferenceKernels, p: np.ndarray, size: int = 3) -> tuple[Callable, Callable, Callable]:
    """q_d(t), q̇_d(t), q̈_d(t) as functions of t returning (size,) arrays, from a reference's kernels and values ``p``."""

    def call(kernel):
        def f(t):
            out = np.empty(size)
            kernel(t, p, out)
            return out

        return f

    return call(kernels.position), call(kernels.velocity), call(kernels.acceleration)


class CircleReference(TrajectoryReference):
    """The circle q_d = (c_x + ρ cos(ωt + φ), c_y + ρ sin(ωt + φ), ωt + φ).

    The paper's reference (Section IV-B) is ρ = 2 m, ω = 1 rad/s, φ = 0.
    It satisfies ẋ cos θ + ẏ sin θ = 0 for the robot's heading convention.
    ``kernels`` and ``kernel_parameters`` expose it to compiled backends.
    """

    kernels = CIRCLE_KERNELS

    def __init__(self, transform: ChainedTransform, radius: float = 2.0, angular_rate: float = 1.0, center=(0.0, 0.0), phase: float = 0.0):
        for label, val in (
            ("radius", radius),
            ("angular_rate", angular_rate),
            ("phase", phase),
            ("center x", center[0]),
            ("center y", center[1]),
        ):
            check_reference_number(f"circle {label}", val)
        if radius <= 0:
            raise InputError(f"circle radius={radius!r} must be positive (m)")
        self.radius, self.angular_rate, self.phase = float(radius), float(angular_rate), float(phase)
        self.center = (float(center[0]), float(center[1]))
        position, velocity, acceleration = kernel_functions(self.kernels, self.kernel_parameters())
        super().__init__(transform, position, velocity, acceleration, name="circle")

    def kernel_parameters(self) -> np.ndarray:
        """p = (c_x, c_y, ρ, ω, φ)."""
        return np.array([self.center[0], self.center[1], self.radius, self.angular_rate, self.phase])


@dataclass(frozen=True)
class Assumption1:
    """Bounds of Assumption 1 computed from u1d(t) = d(t) over a horizon.

    ``|D| > T > 0`` and ``|d(t) − D| < T``.  D is the midpoint of the range
    of d and T lies halfway between the half-range and |D| unless given.
    """

    D: float
    T: float
    u1d_min: float
    u1d_max: float
    horizon: tuple[float, float]

    def to_dict(self) -> dict:
        return {"D": self.D, "T": self.T, "u1d_min": self.u1d_min, "u1d_max": self.u1d_max, "horizon": list(self.horizon)}


def _first_chained_input(reference: Reference, t_start: float, t_final: float, samples: int) -> np.ndarray:
    """``u1d`` at ``samples`` equally spaced instants of ``[t_start, t_final]``, shape (samples,), read-only.

    Memoised for hashable (frozen) references: a case checks Assumption 1 when it is built and again
    when it is run, over the same instants.
    """
    try:
        return _first_chained_input_cached(reference, t_start, t_final, samples)
    except TypeError:  # an unhashable reference: sample it every time
        return _sample_first_chained_input(reference, t_start, t_final, samples)


def _sample_first_chained_input(reference: Reference, t_start: float, t_final: float, samples: int) -> np.ndarray:
    ts = np.linspace(t_start, t_final, samples)
    if type(reference).chained is TrajectoryReference.chained:  # u_d alone, the same as chained()'s, without x_d and u̇_d
        tr, q, dq = reference.transform, reference._q, reference._dq
        d = np.array([tr.chained_input(q(t), dq(t))[0] for t in ts])
    else:
        d = np.array([reference.chained(t)[1][0] for t in ts])
    d.setflags(write=False)
    return d


_first_chained_input_cached = functools.lru_cache(maxsize=16)(_sample_first_chained_input)


def check_assumption1(
    reference: Reference, t_final: float, *, t_start: float = 0.0, samples: int = 2001, T: float | None = None
) -> Assumption1:
    """Compute D and T of Assumption 1 from u1d sampled on [t_start, t_final].

    Raises
    ------
    AssumptionError
        If u1d changes sign or comes within reach of zero (|d − D| ≥ |D|),
        or if a given T does not satisfy ``half-range < T < |D|``.
    """
    if not (math.isfinite(t_final) and t_final > t_start):
        raise InputError(f"horizon [{t_start}, {t_final}] is empty or not finite; give t_final > t_start")
    d = _first_chained_input(reference, float(t_start), float(t_final), int(samples))
    if not np.all(np.isfinite(d)):
        raise InputError("u1d(t) is not finite on the horizon")
    lo, hi = float(d.min()), float(d.max())
    D = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    if lo <= 0.0 <= hi or abs(D) <= half * (1 + 1e-9):
        raise AssumptionError(
            f"Assumption 1 is violated: u1d(t) ranges over [{lo:.6g}, {hi:.6g}] on [{t_start}, {t_final}] s "
            "and reaches or crosses zero, so no D, T with |D| > T > |d − D| exist; "
            "choose a reference whose first chained input (e.g. the turning rate θ̇_d of the robot) keeps one sign"
        )
    if T is None:
        T = 0.5 * (half + abs(D))
    elif not (half < T < abs(D)):
        raise AssumptionError(f"T={T!r} violates Assumption 1 for u1d in [{lo:.6g}, {hi:.6g}]: need {half:.6g} < T < |D| = {abs(D):.6g}")
    return Assumption1(D=D, T=float(T), u1d_min=lo, u1d_max=hi, horizon=(float(t_start), float(t_final)))


def constraint_residual(reference: Reference, model, t_final: float, *, samples: int = 501) -> float:
    """max |J(q_d) q̇_d| over [0, t_final]: the reference must satisfy constraint (2)."""
    if not (isinstance(t_final, (int, float, np.floating, np.integer)) and math.isfinite(t_final) and t_final > 0):
        raise InputError(f"t_final={t_final!r} must be a finite horizon > 0 (s) to check the reference's constraint on [0, t_final]")
    if type(reference).sample is TrajectoryReference.sample:  # q_d and q̇_d alone, the same as sample()'s
        q_d, dq_d = reference._q, reference._dq
        states = ((np.asarray(q_d(t), dtype=float), np.asarray(dq_d(t), dtype=float)) for t in np.linspace(0.0, t_final, samples))
    else:
        states = ((s.q, s.dq) for s in map(reference.sample, np.linspace(0.0, t_final, samples)))
    worst = 0.0
    for q, dq in states:
        worst = max(worst, float(np.abs(model.constraint_matrix(q) @ dq).max()))
    return worst
