"""The real-time face's delay line: the commands it sent, with their times, for a known input delay.

With ``real_time(delay=d)`` the face keeps the commands it returned; the plant receives each one d seconds later.
From that line it feeds the composite filter the torque the plant received since the previous call
(:func:`nonholo.loop.prediction.line_mean`), and with ``delay_prediction`` it predicts the state at t + d
(:func:`nonholo.loop.prediction.predict_line`) and runs the law there.  The kernels are the loop's, run as Python.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError, check_finite, check_shape
from ..loop import law as loop_law
from ..loop import prediction as loop_prediction

__all__ = ["DelayLine", "checked_delay", "checked_applied"]


def checked_delay(controller, delay) -> float:
    """The face's delay in s (0.0: none), checked against the controller's ``delay_prediction``.

    Raises
    ------
    InputError
        A delay that is not a finite number ≥ 0, ``delay_prediction`` without a positive delay, or a positive delay
        for a controller with neither composite adaptation nor ``delay_prediction`` (nothing would use it).
    """
    d = 0.0 if delay is None else delay
    if isinstance(d, bool) or not isinstance(d, (int, float, np.floating, np.integer)) or not (math.isfinite(d) and d >= 0):
        raise InputError(f"real_time(delay={delay!r}): the input delay must be a finite number of seconds ≥ 0 (or None)")
    if getattr(controller, "delay_prediction", False) and not d > 0:
        raise InputError(
            "this controller has delay_prediction = true: the real-time face predicts over the robot's input delay and "
            "needs its value; pass real_time(delay=d) with d the measured delay in s (docs/real_robot.md §1)"
        )
    if d > 0 and getattr(controller, "composite", None) is None and not getattr(controller, "delay_prediction", False):
        raise InputError(
            f"real_time(delay={delay!r}) feeds the composite filter and delay_prediction, and this controller has neither "
            "(composite=None, delay_prediction=False): the delay would be ignored; drop delay= or build the controller with "
            "composite adaptation or delay_prediction=True"
        )
    return float(d)


def checked_applied(controller, applied) -> np.ndarray | None:
    """``update(applied=...)``: the torque the plant received since the previous call, shape (r,), for the filter.

    Raises
    ------
    InputError
        ``applied`` given to a controller without composite adaptation (it feeds nothing else), or not finite.
    ShapeError
        ``applied`` not of shape (r,).
    """
    if applied is None:
        return None
    if getattr(controller, "composite", None) is None:
        raise InputError(
            "update(applied=...) feeds the composite filter the torque the plant received; this controller has no "
            "composite adaptation (composite=None): drop applied="
        )
    r = controller.model.n_inputs
    return np.array(check_finite("applied", check_shape("applied", applied, (r,))), dtype=float)


class DelayLine:
    """The commands a real-time face sent (times and τ) and the last measured point, for a known delay ``d``."""

    def __init__(self, k, delay: float) -> None:
        self.k, self.delay = k, float(delay)
        self.times: list[float] = []
        self.taus: list[np.ndarray] = []
        self.last: tuple | None = None  # (t, q, q̇) of the previous call

    def arrays(self) -> tuple[np.ndarray, np.ndarray, int]:
        """(times (n,), τ (n, r), n) of the line."""
        k = self.k
        n = len(self.times)
        taus = np.array(self.taus, dtype=float).reshape(n, k.R) if n else np.zeros((1, k.R))
        return np.array(self.times if n else [0.0], dtype=float), taus, n

    def feed_filter(self, t: float, state: np.ndarray, cfg: np.ndarray, applied) -> None:
        """Store the composite filter's input over [t_prev, t) at the previous point: ``applied``, or with a delay the
        mean of the line's commands the plant received then (:func:`nonholo.loop.prediction.line_mean`)."""
        k = self.k
        if not k.H_APPLIED or self.last is None or (applied is None and self.delay == 0.0):
            return
        t0, q0, dq0 = self.last
        if applied is None:
            applied = np.empty(k.R)
            lt, ltau, n = self.arrays()
            loop_prediction.line_mean(k, t0, t, self.delay, lt, ltau, n, applied)
        k.hk_applied(t0, q0, dq0, applied, cfg, state)  # the blocks at the applied hook (the composite filter)

    def predicted(self, t: float, q, dq, state: np.ndarray, cfg: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """(t + d, q̂, q̂̇): the state the controller's model predicts when the command now computed arrives."""
        k = self.k
        qp, dqp = np.empty(k.N), np.empty(k.N)
        lt, ltau, n = self.arrays()
        loop_prediction.predict_line(k, t, self.delay, lt, ltau, n, q, dq, state, cfg, qp, dqp)
        return t + self.delay, qp, dqp

    def sent(self, t: float, q, dq, tau: np.ndarray) -> None:
        """Record the command returned at t (and the measured point); forget the commands no longer needed."""
        self.last = (t, np.array(q, dtype=float), np.array(dq, dtype=float))
        if self.delay == 0.0:
            return
        self.times.append(t)
        self.taus.append(np.array(tau, dtype=float))
        keep = 0  # the newest command already acting at t stays (it acts over the next interval too)
        for i, ti in enumerate(self.times):
            if ti + self.delay <= t:
                keep = i
        del self.times[:keep], self.taus[:keep]


def parameters(k, cfg) -> tuple[np.ndarray, np.ndarray]:
    """The controller model's and the transform's kernel parameters (cp, tp) unpacked from ``cfg``."""
    pp, cp, tp = np.empty(k.LPP), np.empty(k.LCP), np.empty(k.LTP)
    rtp, rp = np.empty(k.LRTP), np.empty(k.LRP)
    loop_law.unpack_kernel_parameters(k, cfg, pp, cp, tp, rtp, rp)
    return cp, tp
