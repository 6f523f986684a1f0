"""The real-time law and the sampled-data (zero-order-hold) loop, as loop kernels.

The real-time face is called at each control instant with the measured
state; it integrates the adaptive law between calls by the trapezoidal rule
(the rate does not depend on β̂, so the rule is explicit) and returns τ to
hold until the next call; under the conditions that τ is rate-limited
(against the previous call's τ) and saturated.  The controller state is
explicit: ``state = (has_last, t_last, rate_last (P), β̂ (P), τ_last (R))``,
continued with an electric drive by the current loop's state (see
:func:`nonholo.loop.structure.electric_sizes`); its face
:func:`realtime_update_electric` takes the measured currents and returns
the voltages.
"""

from __future__ import annotations

import math

from numba import prange

from .conditions import at_limit, measurement_noise, project_estimates, saturate, slew
from .electric import electric_segment, finite_currents, motor_torque, realtime_voltage
from .identification import composite_prediction_state, composite_store_rate, implicit_estimate_step
from .law import adaptation_rate, unpack_kernel_parameters
from .laws import law_at_estimates, law_terms
from .linalg import rank2_lost
from .markers import entry
from .metrics import final_errors, observe, position_error, start_metrics, write_metrics
from .plant import plant_accel
from .stack import stack_empty
from .torque_split import force_input, force_sensor_offset, force_split

__all__ = [
    "RT_OK",
    "RT_BAD_Q",
    "RT_BAD_DQ",
    "RT_TIME",
    "RT_BAD_CURRENT",
    "RT_SINGULAR",
    "RT_MESSAGES",
    "realtime_update",
    "realtime_update_electric",
    "control_law",
    "zoh",
    "zoh_many",
]

#: Return codes of :func:`realtime_update`.
RT_OK = 0
RT_BAD_Q = 1
RT_BAD_DQ = 2
RT_TIME = 3
RT_BAD_CURRENT = 4
RT_SINGULAR = 5

#: What each non-zero code of :func:`realtime_update` means.
RT_MESSAGES = {
    RT_BAD_Q: "q is not finite",
    RT_BAD_DQ: "dq is not finite",
    RT_TIME: "t is not finite or does not increase",
    RT_BAD_CURRENT: "the measured current is not finite",
    RT_SINGULAR: "the chained transform is singular at q (R2 loses rank, Assumption 3)",
}


@entry
def realtime_update(k, t, q, dq, lam_meas, has_lam, state, cfg, tau, lam_c):
    """Advance the controller state to t and write τ (and λ_c) for the measured q, q̇ (and λ).

    Returns 0, or 1 / 2 when q / q̇ is not finite, 3 when t is not finite or does not
    increase, 5 when R2 loses rank at q (the state is then untouched).  Without a measured λ the force
    loop uses λ = λ_d.
    """
    for i in range(k.N):
        if not math.isfinite(q[i]):
            return RT_BAD_Q
    for i in range(k.N):
        if not math.isfinite(dq[i]):
            return RT_BAD_DQ
    if not math.isfinite(t) or (state[0] != 0.0 and not (t - state[1] > 0.0)):
        return RT_TIME
    pp = stack_empty((k.LPP,))
    cp = stack_empty((k.LCP,))
    tp = stack_empty((k.LTP,))
    rtp = stack_empty((k.LRTP,))
    rp = stack_empty((k.LRP,))
    unpack_kernel_parameters(k, cfg, pp, cp, tp, rtp, rp)
    x = stack_empty((k.N,))
    xd = stack_empty((k.N,))
    qd = stack_empty((k.N,))
    dqd = stack_empty((k.N,))
    u = stack_empty((2,))
    ud = stack_empty((2,))
    us = stack_empty((2,))
    dus = stack_empty((2,))
    y = stack_empty((k.N,))
    xi = stack_empty((2,))
    Nv = stack_empty((2,))
    R2 = stack_empty((k.N, 2))
    dR2 = stack_empty((k.N, 2))
    Phi = stack_empty((2, k.P))
    Phi0 = stack_empty((2,))
    Kd = stack_empty((2, 2))
    law_terms(k, t, q, dq, cfg, cp, tp, rtp, rp, x, xd, qd, dqd, u, ud, us, dus, y, xi, Nv, R2, dR2, Phi, Phi0, Kd)
    if rank2_lost(R2, k.N):
        return RT_SINGULAR  # Assumption 3 fails at q: the state is untouched
    beta = stack_empty((k.P,))
    for j in range(k.P):
        beta[j] = state[2 + k.P + j]
    rate = stack_empty((k.P,))
    pred = stack_empty((k.P,))
    stiff = stack_empty((k.P, k.P))
    if k.CA:
        composite_prediction_state(k, t, q, dq, cfg, cp, tp, state, beta, stiff, pred)
    adaptation_rate(k, cfg, Phi, xi, pred, beta, rate)
    had_last = state[0] != 0.0
    dt = t - state[1]
    frozen = False
    if k.CD and k.SG and had_last and cfg[k.O_SGA] != 0.0:
        held = stack_empty((k.R,))
        for j in range(k.R):
            held[j] = state[2 + 2 * k.P + j]
        frozen = at_limit(k, cfg, held)  # saturation-aware: β̂ holds over an interval whose input was at its limit
    step = had_last and not frozen
    if step and k.CA:
        last = stack_empty((k.P,))
        delta = stack_empty((k.P,))
        for j in range(k.P):
            last[j] = state[2 + j]
        implicit_estimate_step(k, dt, stiff, last, rate, delta)
        for j in range(k.P):
            beta[j] = beta[j] + delta[j]
        if k.SG:
            project_estimates(k, cfg, beta)
    elif step:
        for j in range(k.P):
            beta[j] = beta[j] + 0.5 * dt * (state[2 + j] + rate[j])
        if k.SG:
            project_estimates(k, cfg, beta)
    state[0] = 1.0
    state[1] = t
    for j in range(k.P):
        state[2 + j] = rate[j]
        state[2 + k.P + j] = beta[j]
    tau_m = stack_empty((k.R,))
    Mm = stack_empty((k.R, k.M))
    lam_hat = stack_empty((k.M,))
    force_split(k, q, beta, cfg, cp, tp, u, dus, Phi, Phi0, Nv, Kd, xi, R2, tau_m, Mm, lam_hat)
    force_input(k, t, cfg, tau_m, Mm, lam_hat, lam_meas, has_lam, tau, lam_c)
    if k.CD:
        prev = stack_empty((k.R,))
        for j in range(k.R):
            prev[j] = state[2 + 2 * k.P + j]  # zero before the first command: the actuator starts at rest
        slew(k, cfg, dt if had_last else cfg[k.O_DT0], prev, tau)
        saturate(k, cfg, tau)
    for j in range(k.R):
        state[2 + 2 * k.P + j] = tau[j]
    if k.CA:
        composite_store_rate(k, q, dq, cfg, cp, tp, tau, state)
    return RT_OK


@entry
def realtime_update_electric(k, t, q, dq, cur, lam_meas, has_lam, state, cfg, volt, lam_c):
    """:func:`realtime_update` with the electric drive: the measured currents in, the voltages ``volt`` out.

    The torque law gives τ*, the current loop (:func:`nonholo.loop.electric.realtime_voltage`) the voltages
    to hold until the next call, clipped to the voltage limit.  Returns the codes of :func:`realtime_update`,
    or 4 when a current is not finite (the state is then untouched).
    """
    if not finite_currents(k, cur):
        return RT_BAD_CURRENT
    had_last = state[0] != 0.0
    dt = t - state[1]
    tau = stack_empty((k.R,))
    code = realtime_update(k, t, q, dq, lam_meas, has_lam, state, cfg, tau, lam_c)
    if code != RT_OK:
        return code
    realtime_voltage(k, q, dq, cur, state, cfg, tau, had_last, dt, volt)
    return RT_OK


@entry
def control_law(k, t, q, dq, beta, lam_meas, has_lam, cfg, tau, rate, y, xi, u, us, dus, lam_c):
    """The law at one instant for given β̂ (the continuous face): τ, dβ̂/dt, y, ξ, u, u*, u̇*, λ_c."""
    pp = stack_empty((k.LPP,))
    cp = stack_empty((k.LCP,))
    tp = stack_empty((k.LTP,))
    rtp = stack_empty((k.LRTP,))
    rp = stack_empty((k.LRP,))
    unpack_kernel_parameters(k, cfg, pp, cp, tp, rtp, rp)
    xd = stack_empty((k.N,))
    qd = stack_empty((k.N,))
    tau_m = stack_empty((k.R,))
    Mm = stack_empty((k.R, k.M))
    lam_hat = stack_empty((k.M,))
    pred = stack_empty((k.P,))
    for j in range(k.P):
        pred[j] = 0.0  # the continuous face has no filter state: the paper's rate (27)
    law_at_estimates(k, t, q, dq, beta, pred, cfg, cp, tp, rtp, rp, xd, qd, u, us, dus, y, xi, rate, tau_m, Mm, lam_hat)
    force_input(k, t, cfg, tau_m, Mm, lam_hat, lam_meas, has_lam, tau, lam_c)


def rk4_held(k, t, q, dq, tau, cfg, dt, kq, kv, qt, vt, lam_s):
    """One classical Runge–Kutta step of the plant from t with τ held, in place on (q, q̇); kq, kv are (4, N) scratch."""
    for i in range(k.N):
        qt[i] = q[i]
        vt[i] = dq[i]
    for st in range(4):
        ddq = stack_empty((k.N,))
        ts = t if st == 0 else (t + dt if st == 3 else t + 0.5 * dt)
        plant_accel(k, ts, qt, vt, tau, cfg, ddq, lam_s)
        for i in range(k.N):
            kq[st, i] = vt[i]
            kv[st, i] = ddq[i]
        c = dt if st == 2 else 0.5 * dt
        for i in range(k.N):
            qt[i] = q[i] + c * kq[st, i]
            vt[i] = dq[i] + c * kv[st, i]
    for i in range(k.N):
        q[i] = q[i] + dt / 6.0 * (kq[0, i] + 2 * kq[1, i] + 2 * kq[2, i] + kq[3, i])
        dq[i] = dq[i] + dt / 6.0 * (kv[0, i] + 2 * kv[1, i] + 2 * kv[2, i] + kv[3, i])


def held_segment(k, t, length, sub, q, dq, tau, cfg, kq, kv, qt, vt, lam_s):
    """``sub`` Runge–Kutta steps over [t, t + length] with τ held."""
    dt = length / sub
    for s in range(sub):
        rk4_held(k, t + s * dt, q, dq, tau, cfg, dt, kq, kv, qt, vt, lam_s)


def delayed_input(k, buf, step, back, tau):
    """τ computed ``back`` samples before ``step`` (zero before the first), from the ring buffer ``buf``."""
    j = step - back
    if j < 0:
        for i in range(k.R):
            tau[i] = 0.0
    else:
        row = j % buf.shape[0]
        for i in range(k.R):
            tau[i] = buf[row, i]


def record_sample(k, ir, t, q, dq, cur, state, tau, lamc, rec_t, rec_z, rec_tau, rec_lamc):
    """Row ``ir`` of the sampled loop's record: t, z = (q, q̇, β̂[, electric states]), the applied τ and λ_c."""
    rec_t[ir] = t
    for i in range(k.N):
        rec_z[ir, i] = q[i]
        rec_z[ir, k.N + i] = dq[i]
    for j in range(k.P):
        rec_z[ir, 2 * k.N + j] = state[2 + k.P + j]
    if k.EL:
        for j in range(k.R):
            rec_z[ir, k.Z_I + j] = cur[j]
            rec_z[ir, k.Z_IF + j] = state[k.S_IF + j]
        for a in range(k.PE):
            rec_z[ir, k.Z_BE + a] = state[k.S_BE + a]
    if k.CA:
        for j in range(2 * k.P + 2):
            rec_z[ir, k.Z_CW + j] = state[k.S_CZ + j]
    for j in range(k.R):
        rec_tau[ir, j] = tau[j]
    for a in range(k.M):
        rec_lamc[ir, a] = lamc[a]


def applied_to_filter(k, hc, phase, qm, dqm, cfg, state, tau_a, tau_b):
    """Feed the composite filter the torque the plant receives over [t, t + hc): its mean (τ_a for ``phase`` s, then
    τ_b), not the command just computed, so that a delay does not bias the prediction error (docs/identification.md)."""
    cp = stack_empty((k.LCP,))
    tp = stack_empty((k.LTP,))
    for i in range(k.LCP):
        cp[i] = cfg[k.O_CP + i]
    for i in range(k.LTP):
        tp[i] = cfg[k.O_TP + i]
    mean = stack_empty((k.R,))
    for j in range(k.R):
        mean[j] = (phase * tau_a[j] + (hc - phase) * tau_b[j]) / hc
    composite_store_rate(k, qm, dqm, cfg, cp, tp, mean, state)


@entry
def zoh(k, n_steps, hc, sub, rec_every, bound, thr, lag, phase, z0, cfg, buf, rec_t, rec_z, rec_tau, rec_lamc, res, zf):
    """Sampled-data run: the real-time law every hc s, τ held, ``sub`` RK4 substeps, λ of the previous sample.

    The law sees (q, q̇) with the measurement noise of the conditions and λ
    of the plant plus the force sensor's offset.  Its τ is applied
    ``lag`` samples plus ``phase`` s later (the delay; ``buf`` is a
    (lag + 2, R) scratch ring buffer), zero before the first.  Records every
    ``rec_every`` samples (rec_tau: the τ applied from that instant);
    res receives (status, t_end, nfev, steps, peak, settling, final errors, …)
    at the offsets ``k.RES_*`` and zf the final state (q, q̇, β̂).

    With an electric drive (``k.EL``) the law takes the plant's currents and its voltages are held (and
    delayed, and recorded in rec_tau); the substeps integrate (q, q̇, i); the peak and the energy are
    those of the motor torques N k_t i at the samples; z and zf carry (i, i_f, β̂_e).
    """
    q = stack_empty((k.N,))
    dq = stack_empty((k.N,))
    for i in range(k.N):
        q[i] = z0[i]
        dq[i] = z0[k.N + i]
    state = stack_empty((k.NSTATE,))
    for j in range(k.NSTATE):
        state[j] = 0.0
    for j in range(k.P):
        state[2 + k.P + j] = z0[2 * k.N + j]
    cur = stack_empty((k.R,))  # the motor currents (read by the record only with an electric drive)
    if k.EL:
        for j in range(k.R):
            cur[j] = z0[k.Z_I + j]
            state[k.S_IF + j] = z0[k.Z_IF + j]
        for a in range(k.PE):
            state[k.S_BE + a] = z0[k.Z_BE + a]
        ki = stack_empty((4, k.R))
        ct = stack_empty((k.R,))
        tq = stack_empty((k.R,))
    lam = stack_empty((k.M,))
    for a in range(k.M):
        lam[a] = 0.0
    has_lam = False
    qm = stack_empty((k.N,))
    dqm = stack_empty((k.N,))
    tau = stack_empty((k.R,))
    tau_a = stack_empty((k.R,))
    tau_b = stack_empty((k.R,))
    lamc = stack_empty((k.M,))
    kq = stack_empty((4, k.N))
    kv = stack_empty((4, k.N))
    qt = stack_empty((k.N,))
    vt = stack_empty((k.N,))
    lam_s = stack_empty((k.M,))
    off = stack_empty((k.M,))
    ddq = stack_empty((k.N,))
    status = k.S_SUCCESS
    detail = 0
    ir = 0
    steps = 0
    t_end = 0.0
    acc = stack_empty((10,))  # metrics.NACC
    start_metrics(k, acc)
    energy = 0.0
    for step in range(n_steps + 1):
        t = step * hc
        t_end = t
        for i in range(k.N):
            qm[i] = q[i]
            dqm[i] = dq[i]
        if k.CD:
            measurement_noise(k, cfg, step, q, dq, qm, dqm)
        if k.EL:
            code = realtime_update_electric(k, t, qm, dqm, cur, lam, has_lam, state, cfg, tau, lamc)
        else:
            code = realtime_update(k, t, qm, dqm, lam, has_lam, state, cfg, tau, lamc)
        if code != 0:
            status = k.S_CONTROLLER
            detail = code
            break
        for j in range(k.R):
            buf[step % buf.shape[0], j] = tau[j]
        delayed_input(k, buf, step, lag + 1, tau_a)  # applied on [t, t + phase)
        delayed_input(k, buf, step, lag, tau_b)  # applied on [t + phase, t + hc)
        if k.CA and (lag > 0 or phase > 0.0):
            applied_to_filter(k, hc, phase, qm, dqm, cfg, state, tau_a, tau_b)
        now = stack_empty((k.R,))
        for j in range(k.R):
            now[j] = tau_a[j] if phase > 0.0 else tau_b[j]
        peak_now = 0.0
        tt_a = 0.0
        tt_b = 0.0
        if k.EL:  # the motor torques at the sample (left sums of τᵀτ)
            motor_torque(k, cfg, cur, tq)
            for j in range(k.R):
                peak_now = max(peak_now, abs(tq[j]))
                tt_b += tq[j] * tq[j]
            tt_a = tt_b
        else:
            for j in range(k.R):
                peak_now = max(peak_now, abs(tau_b[j]))
                tt_a += tau_a[j] * tau_a[j]
                tt_b += tau_b[j] * tau_b[j]
                if phase > 0.0:
                    peak_now = max(peak_now, abs(tau_a[j]))
        observe(k, acc, t, peak_now, position_error(k, t, cfg, q), 0.0, thr)
        if step < n_steps:  # ∫ τᵀτ dt of the held input over the coming period, exactly
            energy += tt_a * phase + tt_b * (hc - phase)
        if (step % rec_every == 0 or step == n_steps) and ir < rec_t.shape[0]:
            record_sample(k, ir, t, q, dq, cur, state, now, lamc, rec_t, rec_z, rec_tau, rec_lamc)
            ir += 1
        if step == n_steps:
            break
        if k.EL:
            if phase > 0.0:
                electric_segment(k, t, phase, sub, q, dq, cur, tau_a, cfg, kq, kv, ki, qt, vt, ct, lam_s)
                electric_segment(k, t + phase, hc - phase, sub, q, dq, cur, tau_b, cfg, kq, kv, ki, qt, vt, ct, lam_s)
            else:
                electric_segment(k, t, hc, sub, q, dq, cur, tau_b, cfg, kq, kv, ki, qt, vt, ct, lam_s)
            motor_torque(k, cfg, cur, tq)
            plant_accel(k, t + hc, q, dq, tq, cfg, ddq, lam)
        else:
            if phase > 0.0:
                held_segment(k, t, phase, sub, q, dq, tau_a, cfg, kq, kv, qt, vt, lam_s)
                held_segment(k, t + phase, hc - phase, sub, q, dq, tau_b, cfg, kq, kv, qt, vt, lam_s)
            else:
                held_segment(k, t, hc, sub, q, dq, tau_b, cfg, kq, kv, qt, vt, lam_s)
            plant_accel(k, t + hc, q, dq, tau_b, cfg, ddq, lam)
        force_sensor_offset(k, t + hc, cfg, off)
        for a in range(k.M):
            lam[a] += off[a]
        has_lam = True
        steps += 1
        big = 0.0
        finite = True
        for i in range(k.N):
            if not (math.isfinite(q[i]) and math.isfinite(dq[i])):
                finite = False
            big = max(big, abs(q[i]), abs(dq[i]))
        for j in range(k.P):
            if not math.isfinite(state[2 + k.P + j]):
                finite = False
            big = max(big, abs(state[2 + k.P + j]))
        if k.EL:
            for j in range(k.R):
                if not math.isfinite(cur[j]):
                    finite = False
                big = max(big, abs(cur[j]))
            for a in range(k.PE):
                if not math.isfinite(state[k.S_BE + a]):
                    finite = False
                big = max(big, abs(state[k.S_BE + a]))
        if not finite or big > bound:
            status = k.S_DIVERGED
            t_end = t + hc
            if ir < rec_t.shape[0]:  # the sample that diverged is part of the record (the failure's time)
                record_sample(k, ir, t_end, q, dq, cur, state, tau_b, lamc, rec_t, rec_z, rec_tau, rec_lamc)
                ir += 1
            break
    for i in range(k.N):
        zf[i] = q[i]
        zf[k.N + i] = dq[i]
    for j in range(k.P):
        zf[2 * k.N + j] = state[2 + k.P + j]
    if k.EL:
        for j in range(k.R):
            zf[k.Z_I + j] = cur[j]
            zf[k.Z_IF + j] = state[k.S_IF + j]
        for a in range(k.PE):
            zf[k.Z_BE + a] = state[k.S_BE + a]
    final_errors(k, t_end, zf, cfg, res)
    res[k.RES_STATUS] = status
    res[k.RES_T_END] = t_end
    res[k.RES_NFEV] = 4.0 * sub * steps * (2 if phase > 0.0 else 1)
    res[k.RES_STEPS] = steps
    res[k.RES_REJECTED] = 0
    write_metrics(k, acc, res)
    res[k.RES_ENERGY] = energy
    res[k.RES_RECORDS] = ir
    res[k.RES_DETAIL] = detail
    return status


@entry(parallel=True)
def zoh_many(k, n_steps, hc, sub, rec_every, bound, thr, lag, phase, Z0, CFG, BUF, rec_t, REC, RTAU, RLAMC, RES, ZF):
    """:func:`zoh` for every run (row) of Z0 and CFG, in parallel; records only where REC has room."""
    for i in prange(Z0.shape[0]):
        zoh(
            k,
            n_steps,
            hc,
            sub,
            rec_every,
            bound,
            thr,
            lag,
            phase,
            Z0[i],
            CFG[i],
            BUF[i],
            rec_t[i],
            REC[i],
            RTAU[i],
            RLAMC[i],
            RES[i],
            ZF[i],
        )
