"""The paper's robot and its digital loop written again for the tests, independently of nonholo's kernels.

The plant is integrated in the reduced coordinates (x, y, θ, v, ω) — v the forward speed along (−sin θ, cos θ),
ω = θ̇ — from Newton's laws of a body driven by two wheels, not from nonholo's constrained Lagrangian form:

    m v̇ = (τ1 + τ2 − f1 − f2) / r,    I0 ω̇ = L (τ1 − τ2 − f1 + f2) / r,    ẋ = −v sin θ,  ẏ = v cos θ,  θ̇ = ω,

with the wheel speeds ω1,2 = (v ± L ω)/r and the wheel friction f_j = f_v,j ω_j + f_c,j tanh(ω_j / ω_s).  The motor
model (a DC motor per wheel, L_a di/dt = u − R i − k_b N ω, τ = N k_t i) is written out in :func:`motor_current_rate`.

The loop follows docs/conditions.md in plain Python: at t_k = k h the controller (the law's real-time face, the part
under test elsewhere) sees (q_k, q̇_k) plus the noise of sample k; its command u_k reaches the plant ``delay`` later,
so over [t_k, t_k + φ) the plant gets u_{k−ℓ−1} and over [t_k + φ, t_{k+1}) u_{k−ℓ} (delay = ℓ h + φ; zero before
the first command).  Each segment is integrated by ``substeps`` classical Runge–Kutta steps.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


def wheel_speeds(params, v: float, w: float) -> np.ndarray:
    """(ω1, ω2) of the wheels, rad/s."""
    return np.array([(v + params.L * w) / params.r, (v - params.L * w) / params.r])


def friction_torques(omega, viscous=(0.0, 0.0), coulomb=(0.0, 0.0), velocity: float = 0.01) -> np.ndarray:
    """f_j = f_v,j ω_j + f_c,j tanh(ω_j / ω_s), N·m."""
    return np.asarray(viscous, float) * omega + np.asarray(coulomb, float) * np.tanh(omega / velocity)


def reduced_rate(params, s, tau, friction=None) -> np.ndarray:
    """d/dt (x, y, θ, v, ω) under the wheel torques ``tau`` and the friction ``friction`` (kwargs of friction_torques)."""
    _, _, th, v, w = s
    f = friction_torques(wheel_speeds(params, v, w), **friction) if friction else np.zeros(2)
    return np.array(
        [
            -v * math.sin(th),
            v * math.cos(th),
            w,
            (tau[0] + tau[1] - f[0] - f[1]) / (params.m * params.r),
            params.L * (tau[0] - tau[1] - f[0] + f[1]) / (params.I0 * params.r),
        ]
    )


def generalised(s) -> tuple[np.ndarray, np.ndarray]:
    """(q, q̇) of a reduced state."""
    x, y, th, v, w = s
    return np.array([x, y, th]), np.array([-v * math.sin(th), v * math.cos(th), w])


def reduced(q, dq) -> np.ndarray:
    """The reduced state of (q, q̇) (q̇ assumed admissible)."""
    th = q[2]
    return np.array([q[0], q[1], th, -dq[0] * math.sin(th) + dq[1] * math.cos(th), dq[2]])


def rk4(f, s, u, dt: float, n: int, t0: float = 0.0) -> np.ndarray:
    """``n`` classical Runge–Kutta steps of ds/dt = f(t, s, u) over [t0, t0 + dt], u held."""
    h = dt / n
    for i in range(n):
        t = t0 + i * h
        k1 = f(t, s, u)
        k2 = f(t + 0.5 * h, s + 0.5 * h * k1, u)
        k3 = f(t + 0.5 * h, s + 0.5 * h * k2, u)
        k4 = f(t + h, s + h * k3, u)
        s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


def output_stage(raw, prev, torque_limit: float, rate_step: float) -> np.ndarray:
    """The actuator's limits on a command: its change from ``prev`` clipped to ±rate_step, then the value to ±torque_limit."""
    return np.clip(prev + np.clip(raw - prev, -rate_step, rate_step), -torque_limit, torque_limit)


def sampled_loop(
    case,
    t_final: float,
    rate: float,
    *,
    delay: float = 0.0,
    friction=None,
    noise=None,
    substeps: int = 10,
    torque_limit: float = math.inf,
    torque_rate_limit: float = math.inf,
    disturbance=None,
    payload=None,
):
    """The digital loop of ``case`` (its controller's real-time face, the plant above) over [0, t_final].

    ``noise(k) -> (n_q, n_dq)`` is added to the measurement of sample k; each command goes through
    :func:`output_stage` (``torque_rate_limit`` in N·m/s, from rest); ``disturbance(t) -> (2,)`` is added to the
    wheel torques; ``payload = (time, {"m": Δm, "I0": ΔI0})`` steps the true parameters from that time on.  Returns
    (t, q, dq, applied) at the samples, ``applied[k]`` the input the plant gets at t_k: the command of sample k − ℓ − 1
    if φ > 0, of k − ℓ if φ = 0 (NaN at t_final, where no command is computed).
    """
    before = case.plant.params
    after = before if payload is None else dataclasses.replace(before, **{n: getattr(before, n) + v for n, v in payload[1].items()})
    h = 1.0 / rate
    n_steps = int(round(t_final * rate))
    lag = math.floor(delay / h + 1e-9)
    phase = delay - lag * h
    if phase < 1e-9 * h:
        phase = 0.0
    rt = case.controller.real_time()
    s = reduced(case.initial.q, case.initial.dq)
    commands: list[np.ndarray] = []
    ts, qs, dqs, applied = [], [], [], []

    def command(j: int) -> np.ndarray:
        return commands[j] if j >= 0 else np.zeros(2)

    def f(t, state, u):
        p = after if payload is not None and t >= payload[0] else before
        return reduced_rate(p, state, u if disturbance is None else u + disturbance(t), friction)

    prev = np.zeros(2)
    for k in range(n_steps + 1):
        q, dq = generalised(s)
        ts.append(k * h)
        qs.append(q)
        dqs.append(dq)
        if k == n_steps:  # no command is computed at t_final
            applied.append(np.full(2, np.nan))
            break
        nq, ndq = noise(k) if noise is not None else (0.0, 0.0)
        prev = output_stage(np.asarray(rt.update(k * h, q + nq, dq + ndq), dtype=float), prev, torque_limit, torque_rate_limit * h)
        commands.append(prev)
        applied.append(command(k - lag - 1) if phase > 0 else command(k - lag))
        if phase > 0:
            s = rk4(f, s, command(k - lag - 1), phase, substeps, k * h)
            s = rk4(f, s, command(k - lag), h - phase, substeps, k * h + phase)
        else:
            s = rk4(f, s, command(k - lag), h, substeps, k * h)
    return np.array(ts), np.array(qs), np.array(dqs), np.array(applied)


def motor_current_rate(motor, u, i, omega) -> np.ndarray:
    """di/dt of DC motors: (u − R i − k_b N ω) / L_a, A/s (one entry per motor)."""
    return (u - motor.resistance * i - motor.back_emf_constant * motor.gear_ratio * omega) / motor.inductance


def motor_torque(motor, i) -> np.ndarray:
    """τ = N k_t i at the wheel, N·m."""
    return motor.gear_ratio * motor.torque_constant * np.asarray(i, float)
