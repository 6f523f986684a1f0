"""Consistency of a reference with a model and a chained transform (checked before a run)."""

from __future__ import annotations

import contextlib
import contextvars

import numpy as np

from ..errors import InputError

__all__ = ["REFERENCE_RTOL", "check_reference", "checked_reference"]

#: Relative tolerance of the reference checks (violations are relative to the size of q̇_d, x_d, u_d).
REFERENCE_RTOL = 1e-6


#: (model, transform, reference) triples a block declared checked already (by identity; see :func:`checked_reference`).
_CHECKED: contextvars.ContextVar[tuple] = contextvars.ContextVar("nonholo_checked_reference", default=())


@contextlib.contextmanager
def checked_reference(model, transform, reference):
    """Within the block, :func:`check_reference` of these very objects returns at once: for code that builds many
    controllers from one that passed it (``nonholo tune``: a trial's controller is the case's with other gains, and
    its 21-sample check cost 4 ms a trial)."""
    token = _CHECKED.set((*_CHECKED.get(), (model, transform, reference)))
    try:
        yield
    finally:
        _CHECKED.reset(token)


def _times(t_final: float, samples: int) -> np.ndarray:
    return np.linspace(0.0, float(t_final), int(samples))


def _first_violation(ts, values, scales, what: str, unit: str, fix: str) -> None:
    bad = np.nonzero(values > REFERENCE_RTOL * np.maximum(scales, 1.0))[0]
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"case check '{what}' fails first at t = {ts[i]:.4g} s with a violation of {values[i]:.3g} {unit} "
            f"(largest {values.max():.3g} {unit} on [0, {ts[-1]:.4g}] s, tolerance {REFERENCE_RTOL:g} relative): {fix}"
        )


def check_reference(model, transform, reference, t_final: float, samples: int = 201) -> None:
    """The reference satisfies J(q_d) q̇_d = 0 and agrees with the controller's transform, on [0, t_final].

    x_d must equal Ψ(q_d) and u_d the chained input of (q_d, q̇_d) for the
    controller's Ψ; a reference built for another robot (another heading
    convention, another constraint) fails here instead of running to a wrong
    answer.
    """
    if any(m is model and t is transform and r is reference for m, t, r in _CHECKED.get()):
        return
    ref, tr, plant = reference, transform, model
    ts = _times(t_final, samples)
    cons, cscale, xerr, xscale, uerr, uscale = (np.zeros(len(ts)) for _ in range(6))
    for i, t in enumerate(ts):
        s = ref.sample(float(t))
        if not (np.all(np.isfinite(s.q)) and np.all(np.isfinite(s.dq))):
            raise InputError(f"case check 'reference finite' fails at t = {t:.4g} s: q_d or q̇_d is not finite")
        cons[i] = float(np.abs(plant.constraint_matrix(s.q) @ s.dq).max())
        cscale[i] = float(np.abs(s.dq).max())
        xerr[i] = float(np.abs(tr.to_chained(s.q) - s.x).max())
        xscale[i] = float(np.abs(s.x).max())
        uerr[i] = float(np.abs(tr.chained_input(s.q, s.dq) - s.u).max())
        uscale[i] = float(np.abs(s.u).max())
    _first_violation(
        ts,
        cons,
        cscale,
        "reference satisfies the constraint J(q_d) q̇_d = 0",
        "m/s",
        "the reference moves in a direction the robot cannot (another heading convention or another constraint?). "
        "CircleReference and ExcitingCircleReference follow the paper's convention (the robot moves along (−sin θ, cos θ): "
        "ẋ cos θ + ẏ sin θ = 0) and cannot fit a robot with another one; build a TrajectoryReference(transform, position, "
        "velocity, acceleration) whose heading θ_d(t) is the one this robot's constraint gives for the desired (ẋ_d, ẏ_d) "
        "(for a robot that drives along its x axis, θ_d = atan2(ẏ_d, ẋ_d))",
    )
    _first_violation(
        ts,
        xerr,
        xscale,
        "x_d = Ψ(q_d) for the controller's transform",
        "(chained units)",
        "the reference was built with another chained transform; use the controller's transform",
    )
    _first_violation(
        ts,
        uerr,
        uscale,
        "u_d from q̇_d for the controller's transform",
        "(chained units)",
        "the reference was built with another chained transform; use the controller's transform",
    )
