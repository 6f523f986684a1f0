"""The electric drive and the controller's current loop as loop kernels (docs/electric.md).

Run only in structures with the flag ``k.EL`` (the compiled core drops them otherwise).  Per input j, a DC
motor with its gearbox (the true values, block ``EM``: L, R, k_t, k_b, N):

    L di/dt = v − R i − k_b N ω,     τ = N k_t i,     ω = Bᵀ(q) q̇                          (E1)

and the current loop (nominal N k_t, N in ``EN``; K_i in ``EK``; Γ_e⁻¹ in ``EGI``; T_f in ``ETF``):

    i* = τ*/(N k_t),   T_f di_f/dt = i* − i_f,   e = i − i_f                                 (E4), (E5)
    v = L̂ i̇_f + R̂ i + k̂_b N ω − K_i e,   clipped to ±V_lim                                (E6)
    dβ̂_e/dt = −Γ_e⁻¹ φ_eᵀ e,   φ_e = (i̇_f, i, N ω),   β̂_e = (L̂, R̂, k̂_b)                   (E7)

τ* is the torque of the law (27) (with the force loop, from the measured λ).  The state z = (q, q̇, β̂)
gains (i, i_f, β̂_e) at ``k.Z_I``, ``k.Z_IF``, ``k.Z_BE``.
"""

from __future__ import annotations

import math

from .hooks import plant_input_offset, true_plant_parameters
from .laws import law_at_estimates
from .markers import entry
from .plant import plant_accel, plant_prepare, plant_solve
from .stack import stack_empty
from .torque_split import force_input, force_sensor_offset

__all__ = [
    "motor_torque",
    "input_speeds",
    "current_reference",
    "electric_rate",
    "voltage_command",
    "current_rate",
    "electric_energy",
    "electric_loop",
    "electric_accel",
    "electric_segment",
    "realtime_voltage",
]


def motor_torque(k, cfg, cur, tau):
    """τ = N k_t i of the true motors (N·m) for the currents ``cur`` (A)."""
    for j in range(k.R):
        o = k.O_EM + 5 * j
        tau[j] = cfg[o + 4] * cfg[o + 2] * cur[j]


def input_speeds(k, B, dq, w):
    """ω = Bᵀ q̇, the input speeds (rad/s for wheels), power-conjugate to τ."""
    for j in range(k.R):
        s = 0.0
        for i in range(k.N):
            s += B[i, j] * dq[i]
        w[j] = s


def current_reference(k, cfg, tau_star, iref):
    """i* = τ*/(N k_t) with the controller's nominal N k_t (E4), A."""
    for j in range(k.R):
        iref[j] = tau_star[j] / cfg[k.O_EN + 2 * j]


def electric_rate(k, cfg, cur, cfilt, iref, w, dfilt, rate_e):
    """i̇_f = (i* − i_f)/T_f (E5) and dβ̂_e/dt = −Γ_e⁻¹ φ_eᵀ e with φ_e = (i̇_f, i, N ω), e = i − i_f (E7)."""
    tf = cfg[k.O_ETF]
    for j in range(k.R):
        df = (iref[j] - cfilt[j]) / tf
        dfilt[j] = df
        e = cur[j] - cfilt[j]
        o = 3 * j
        rate_e[o] = -cfg[k.O_EGI + o] * df * e
        rate_e[o + 1] = -cfg[k.O_EGI + o + 1] * cur[j] * e
        rate_e[o + 2] = -cfg[k.O_EGI + o + 2] * cfg[k.O_EN + 2 * j + 1] * w[j] * e


def voltage_command(k, cfg, cur, cfilt, dfilt, beta_e, w, volt):
    """v = L̂ i̇_f + R̂ i + k̂_b N ω − K_i (i − i_f) (E6), clipped to ±V_lim (block EVL)."""
    for j in range(k.R):
        o = 3 * j
        e = cur[j] - cfilt[j]
        v = beta_e[o] * dfilt[j] + beta_e[o + 1] * cur[j] + beta_e[o + 2] * cfg[k.O_EN + 2 * j + 1] * w[j]
        v = v - cfg[k.O_EK + j] * e
        lim = cfg[k.O_EVL + j]
        if v > lim:
            v = lim
        elif v < -lim:
            v = -lim
        volt[j] = v


def current_rate(k, cfg, cur, volt, w, dcur):
    """di/dt = (v − R i − k_b N ω)/L of the true motors (E1), A/s, at the input speeds ω of the plant."""
    for j in range(k.R):
        o = k.O_EM + 5 * j
        dcur[j] = (volt[j] - cfg[o + 1] * cur[j] - cfg[o + 3] * cfg[o + 4] * w[j]) / cfg[o]


def electric_energy(k, cfg, z):
    """½ eᵀ L e + ½ β̃_eᵀ Γ_e β̃_e at z (J): what V_e (E9) adds to V of (23); e = i − i_f, β̃_e = β_e − β̂_e."""
    s = 0.0
    for j in range(k.R):
        o = k.O_EM + 5 * j
        e = z[k.Z_I + j] - z[k.Z_IF + j]
        s += 0.5 * cfg[o] * e * e
        for a in range(3):
            tb = cfg[o + (3 if a == 2 else a)] - z[k.Z_BE + 3 * j + a]  # true (L, R, k_b) = EM entries 0, 1, 3
            s += 0.5 * cfg[k.O_EG + 3 * j + a] * tb * tb
    return s


def electric_loop(
    k,
    t,
    q,
    dq,
    beta,
    cur,
    cfilt,
    beta_e,
    cfg,
    pp,
    cp,
    tp,
    rtp,
    rp,
    tau,
    ddq,
    lam,
    lam_c,
    rate,
    y,
    xi,
    qd,
    xd,
    volt,
    iref,
    dcur,
    dfilt,
    rate_e,
):
    """The continuous loop with the electric drive at (t, q, q̇, β̂, i, i_f, β̂_e).

    The plant is driven by the motor torques τ = N k_t i (plus d(t) − τ_f under the conditions); the law
    (27) gives τ* (with the force loop, λ_c from the measured λ = λ + sensor offset: no algebraic loop,
    τ is a state), the current loop the voltages and the rates of i, i_f and β̂_e.  Writes τ (the motor
    torques), q̈, λ, λ_c, dβ̂/dt, y, ξ, q_d, x_d, v, i*, di/dt, di_f/dt, dβ̂_e/dt.
    """
    u = stack_empty((2,))
    us = stack_empty((2,))
    dus = stack_empty((2,))
    tau_m = stack_empty((k.R,))
    Mm = stack_empty((k.R, k.M))
    lam_hat = stack_empty((k.M,))
    pred = stack_empty((k.P,))  # no block adapts β̂ at the adapt hook with an electric drive (loop_structure refuses it)
    for j in range(k.P):
        pred[j] = 0.0
    law_at_estimates(k, t, q, dq, beta, pred, cfg, cp, tp, rtp, rp, xd, qd, u, us, dus, y, xi, rate, tau_m, Mm, lam_hat)
    Dl = stack_empty((k.N, k.N))
    Di = stack_empty((k.N,))
    J = stack_empty((k.M, k.N))
    DiJt = stack_empty((k.N, k.M))
    Sl = stack_empty((k.M, k.M))
    Si = stack_empty((k.M,))
    hv = stack_empty((k.N,))
    rb = stack_empty((k.M,))
    Bp = stack_empty((k.N, k.R))
    true_plant_parameters(k, t, cfg, pp)
    plant_prepare(k, q, dq, pp, cfg[k.O_STAB], Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp)
    motor_torque(k, cfg, cur, tau)
    tau_p = stack_empty((k.R,))
    for j in range(k.R):
        tau_p[j] = tau[j]
    if k.H_ACTUATE:
        extra = stack_empty((k.R,))
        plant_input_offset(k, t, q, dq, Bp, cfg, extra)
        for j in range(k.R):
            tau_p[j] += extra[j]
    plant_solve(k, tau_p, Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp, ddq, lam)
    lam_meas = stack_empty((k.M,))
    if k.FC:
        force_sensor_offset(k, t, cfg, lam_meas)
        for a in range(k.M):
            lam_meas[a] += lam[a]
    tau_s = stack_empty((k.R,))
    force_input(k, t, cfg, tau_m, Mm, lam_hat, lam_meas, True, tau_s, lam_c)
    current_reference(k, cfg, tau_s, iref)
    B = stack_empty((k.N, k.R))
    k.cm_input_matrix(q, cp, B)
    w = stack_empty((k.R,))
    input_speeds(k, B, dq, w)
    electric_rate(k, cfg, cur, cfilt, iref, w, dfilt, rate_e)
    voltage_command(k, cfg, cur, cfilt, dfilt, beta_e, w, volt)
    wp = stack_empty((k.R,))
    input_speeds(k, Bp, dq, wp)
    current_rate(k, cfg, cur, volt, wp, dcur)


@entry
def electric_accel(k, t, q, dq, cur, volt, cfg, ddq, dcur, lam):
    """q̈, λ and di/dt of the true plant at t with the currents ``cur`` and the voltages ``volt`` held (the sampled loop)."""
    tau = stack_empty((k.R,))
    motor_torque(k, cfg, cur, tau)
    plant_accel(k, t, q, dq, tau, cfg, ddq, lam)
    pp = stack_empty((k.LPP,))
    for i in range(k.LPP):
        pp[i] = cfg[k.O_PP + i]
    true_plant_parameters(k, t, cfg, pp)
    Bp = stack_empty((k.N, k.R))
    k.pl_input_matrix(q, pp, Bp)
    w = stack_empty((k.R,))
    input_speeds(k, Bp, dq, w)
    current_rate(k, cfg, cur, volt, w, dcur)


def rk4_electric(k, t, q, dq, cur, volt, cfg, dt, kq, kv, ki, qt, vt, ct, lam_s):
    """One classical Runge–Kutta step of (q, q̇, i) from t with the voltages held, in place; kq, kv (4, N), ki (4, R) scratch."""
    for i in range(k.N):
        qt[i] = q[i]
        vt[i] = dq[i]
    for j in range(k.R):
        ct[j] = cur[j]
    for st in range(4):
        ddq = stack_empty((k.N,))
        dcur = stack_empty((k.R,))
        ts = t if st == 0 else (t + dt if st == 3 else t + 0.5 * dt)
        electric_accel(k, ts, qt, vt, ct, volt, cfg, ddq, dcur, lam_s)
        for i in range(k.N):
            kq[st, i] = vt[i]
            kv[st, i] = ddq[i]
        for j in range(k.R):
            ki[st, j] = dcur[j]
        c = dt if st == 2 else 0.5 * dt
        for i in range(k.N):
            qt[i] = q[i] + c * kq[st, i]
            vt[i] = dq[i] + c * kv[st, i]
        for j in range(k.R):
            ct[j] = cur[j] + c * ki[st, j]
    for i in range(k.N):
        q[i] = q[i] + dt / 6.0 * (kq[0, i] + 2 * kq[1, i] + 2 * kq[2, i] + kq[3, i])
        dq[i] = dq[i] + dt / 6.0 * (kv[0, i] + 2 * kv[1, i] + 2 * kv[2, i] + kv[3, i])
    for j in range(k.R):
        cur[j] = cur[j] + dt / 6.0 * (ki[0, j] + 2 * ki[1, j] + 2 * ki[2, j] + ki[3, j])


def electric_segment(k, t, length, sub, q, dq, cur, volt, cfg, kq, kv, ki, qt, vt, ct, lam_s):
    """``sub`` Runge–Kutta steps of (q, q̇, i) over [t, t + length] with the voltages held."""
    dt = length / sub
    for s in range(sub):
        rk4_electric(k, t + s * dt, q, dq, cur, volt, cfg, dt, kq, kv, ki, qt, vt, ct, lam_s)


def realtime_voltage(k, q, dq, cur, state, cfg, tau_star, had_last, dt, volt):
    """The sampled current loop: the filter by the trapezoidal rule, β̂_e by the trapezoidal rule, v (E6).

    ``state`` is the real-time state (layout :func:`nonholo.loop.structure.electric_sizes`); the
    mechanical update has just computed τ*.  On the first call the filter starts at i* (no filter
    error) and β̂_e is not integrated.
    """
    iref = stack_empty((k.R,))
    current_reference(k, cfg, tau_star, iref)
    cfilt = stack_empty((k.R,))
    if had_last:
        a = 0.5 * dt / cfg[k.O_ETF]
        for j in range(k.R):
            cfilt[j] = ((1.0 - a) * state[k.S_IF + j] + a * (state[k.S_IREF + j] + iref[j])) / (1.0 + a)
    else:
        for j in range(k.R):
            cfilt[j] = iref[j]
    cp = stack_empty((k.LCP,))
    for i in range(k.LCP):
        cp[i] = cfg[k.O_CP + i]
    B = stack_empty((k.N, k.R))
    k.cm_input_matrix(q, cp, B)
    w = stack_empty((k.R,))
    input_speeds(k, B, dq, w)
    dfilt = stack_empty((k.R,))
    rate_e = stack_empty((k.PE,))
    electric_rate(k, cfg, cur, cfilt, iref, w, dfilt, rate_e)
    beta_e = stack_empty((k.PE,))
    for a in range(k.PE):
        beta_e[a] = state[k.S_BE + a]
        if had_last:
            beta_e[a] = beta_e[a] + 0.5 * dt * (state[k.S_RE + a] + rate_e[a])
    voltage_command(k, cfg, cur, cfilt, dfilt, beta_e, w, volt)
    for j in range(k.R):
        state[k.S_IREF + j] = iref[j]
        state[k.S_IF + j] = cfilt[j]
    for a in range(k.PE):
        state[k.S_RE + a] = rate_e[a]
        state[k.S_BE + a] = beta_e[a]


def finite_currents(k, cur):
    """Whether every current is finite (returns a bool)."""
    for j in range(k.R):
        if not math.isfinite(cur[j]):
            return False
    return True
