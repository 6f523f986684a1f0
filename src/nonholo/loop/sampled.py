"""The sampled-data (zero-order-hold) loop, as loop kernels: the true plant between control instants, the real-time
law at each.

At each control instant the loop measures (the blocks at the ``measure`` hook: the conditions' noise), calls
:func:`~nonholo.loop.realtime.realtime_update` (or its electric face), holds the
command through the conditions' delay (:func:`delayed_input`, a whole number of
periods ``lag`` and a ``phase`` within one) and integrates the plant over the
period by RK4 substeps (:func:`held_segment`), recording every ``rec_every``
instants and the run's metrics as it goes.  :func:`zoh` is one run,
:func:`zoh_many` a batch of runs in parallel.
"""

from __future__ import annotations

import math

from numba import prange

from .electric import electric_segment, motor_torque
from .hooks import sampled_block_states
from .markers import entry
from .metrics import final_errors, observe, position_error, start_metrics, write_metrics
from .plant import plant_accel
from .prediction import predict_ring
from .realtime import realtime_update, realtime_update_electric
from .stack import stack_empty
from .torque_split import force_sensor_offset

__all__ = ["zoh", "zoh_many"]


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
    for j in range(k.R):
        rec_tau[ir, j] = tau[j]
    for a in range(k.M):
        rec_lamc[ir, a] = lamc[a]


def applied_input(k, t, hc, phase, qm, dqm, cfg, state, tau_a, tau_b):
    """Tell the blocks at the applied hook the torque the plant receives over [t, t + hc): its mean (τ_a for ``phase``
    s, then τ_b), not the command just computed (composite adaptation's filter: a delay does not bias the prediction
    error, docs/identification.md)."""
    mean = stack_empty((k.R,))
    for j in range(k.R):
        mean[j] = (phase * tau_a[j] + (hc - phase) * tau_b[j]) / hc
    k.hk_applied(t, qm, dqm, mean, cfg, state)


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
    for j in range(k.NSB):  # the blocks' real-time states start at their initial values (cfg's SINIT)
        state[k.S_BLK + j] = cfg[k.O_SINIT + j]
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
        if k.H_MEASURE:  # the sensors (the conditions' measurement noise is a block there)
            k.hk_measure(step, q, dq, cfg, qm, dqm)
        if k.PR:  # delay prediction: the law at the state predicted over the delay (loop.prediction)
            qp = stack_empty((k.N,))
            dqp = stack_empty((k.N,))
            predict_ring(k, hc, lag, phase, buf, step, qm, dqm, state, cfg, qp, dqp)
            code = realtime_update(k, t + lag * hc + phase, qp, dqp, lam, has_lam, state, cfg, tau, lamc)
        elif k.EL:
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
        if k.H_APPLIED and (lag > 0 or phase > 0.0):
            applied_input(k, t, hc, phase, qm, dqm, cfg, state, tau_a, tau_b)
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
            if k.NZB > 0:
                sampled_block_states(k, z0, state, rec_z[ir])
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
                if k.NZB > 0:
                    sampled_block_states(k, z0, state, rec_z[ir])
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
    if k.NZB > 0:
        sampled_block_states(k, z0, state, zf)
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
