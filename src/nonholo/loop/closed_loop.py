"""The continuous closed loop: control law, adaptive law, exact force loop and plant, as loop kernels (what a run
records at each instant is :mod:`nonholo.loop.recorder`).

z = (q, q̇, β̂) and ż = (q̇, q̈, dβ̂/dt).  With the force loop active the
algebraic loop (λ depends on τ, τ on the measured λ) is resolved exactly:
λ is affine in λ_c (through ∂λ/∂τ) and λ_c in the measured
λ_meas = λ + offset(t) (the force sensor's bias and noise).  With an
electric drive (``k.EL``) z continues with (i, i_f, β̂_e) and the loop is
:func:`nonholo.loop.electric.electric_loop`.
"""

from __future__ import annotations

import math

from .conditions import saturation_freeze
from .electric import electric_loop
from .hooks import block_derivatives, block_prediction, plant_input_offset, true_plant_parameters
from .law import unpack_kernel_parameters
from .laws import law_at_estimates
from .linalg import lu_solve_vec
from .markers import entry
from .plant import force_sensitivity, plant_prepare, plant_solve
from .stack import stack_empty
from .torque_split import force_command_offset, force_sensor_offset

__all__ = ["closed_loop", "rhs", "rhs_many", "rhs_repeat"]


def resolve_force_loop(k, t, cfg, tau_m, Mm, lam_hat, Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp, lam_c):
    """λ_c of the exact algebraic force loop: λ_c = c − K_λ λ with λ = λ_m + S (c − K_λ λ), S = (∂λ/∂τ) Mm."""
    c0 = stack_empty((k.M,))
    force_command_offset(k, t, cfg, lam_hat, c0)
    off = stack_empty((k.M,))
    force_sensor_offset(k, t, cfg, off)
    for a in range(k.M):
        s = 0.0
        for b in range(k.M):
            s += cfg[k.O_KL + a * k.M + b] * off[b]
        c0[a] -= s
    lam_m = stack_empty((k.M,))
    ddq_m = stack_empty((k.N,))
    plant_solve(k, tau_m, Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp, ddq_m, lam_m)
    sens = stack_empty((k.M, k.R))
    force_sensitivity(k, Dl, Di, J, Sl, Si, Bp, sens)
    Sm = stack_empty((k.M, k.M))
    for a in range(k.M):
        for b in range(k.M):
            s = 0.0
            for j in range(k.R):
                s += sens[a, j] * Mm[j, b]
            Sm[a, b] = s
    A = stack_empty((k.M, k.M))
    rhs_v = stack_empty((k.M,))
    for a in range(k.M):
        s = 0.0
        for b in range(k.M):
            s2 = 0.0
            for j in range(k.M):
                s2 += Sm[a, j] * cfg[k.O_KL + j * k.M + b]
            A[a, b] = s2 + (1.0 if a == b else 0.0)
            s += Sm[a, b] * c0[b]
        rhs_v[a] = lam_m[a] + s
    lu_solve_vec(A, rhs_v, k.M)
    for a in range(k.M):
        s = 0.0
        for b in range(k.M):
            s += cfg[k.O_KL + a * k.M + b] * rhs_v[b]
        lam_c[a] = c0[a] - s


def closed_loop(k, t, q, dq, beta, pred, cfg, pp, cp, tp, rtp, rp, tau, ddq, lam, lam_c, rate, y, xi, qd, xd):
    """One evaluation of the closed loop at (t, q, q̇, β̂): τ, q̈, λ, λ_c, dβ̂/dt, y, ξ, q_d, x_d.

    ``pred`` is what the blocks at the adapt hook add to Φᵀ ξ (composite adaptation's Wᵀ R (W β̂ − τ_f); read only
    when one does, ``k.H_ADAPT``).

    τ is the applied input (after the torque limit); the plant is driven by
    τ + d(t) − τ_f(ω) under the conditions.  With the force loop, λ_c is
    resolved for the unsaturated actuator (exact while no input saturates).
    """
    u = stack_empty((2,))
    us = stack_empty((2,))
    dus = stack_empty((2,))
    tau_m = stack_empty((k.R,))
    Mm = stack_empty((k.R, k.M))
    lam_hat = stack_empty((k.M,))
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
    extra = stack_empty((k.R,))  # input disturbance minus friction: the plant sees τ + extra
    tau_me = stack_empty((k.R,))
    plant_input_offset(k, t, q, dq, Bp, cfg, extra)
    for j in range(k.R):
        tau_me[j] = tau_m[j] + extra[j]
    if not k.FC:
        for a in range(k.M):
            lam_c[a] = 0.0
    else:
        resolve_force_loop(k, t, cfg, tau_me, Mm, lam_hat, Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp, lam_c)
    for j in range(k.R):
        s = tau_m[j]
        for a in range(k.M):
            s += Mm[j, a] * lam_c[a]
        tau[j] = s
    tau_p = stack_empty((k.R,))
    if k.H_LIMIT:  # the output stage (the torque limit): no previous command in the continuous loop
        at = stack_empty((k.R,))
        for j in range(k.R):
            at[j] = 0.0
        k.hk_limit(t, 0.0, tau, cfg, tau, at)
        if k.SG:
            saturation_freeze(k, cfg, at, rate)
    for j in range(k.R):
        tau_p[j] = tau[j] + extra[j]
    plant_solve(k, tau_p, Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp, ddq, lam)


@entry
def rhs(k, t, z, cfg, dz, aux):
    """ż = (q̇, q̈, dβ̂/dt) of the continuous closed loop at (t, z); False when ż is not finite.

    aux receives (max|τ|, position error, τᵀτ, τ, λ, λ_c, y, ξ, q_d, x_d) at the offsets ``k.A_*``.
    """
    pp = stack_empty((k.LPP,))
    cp = stack_empty((k.LCP,))
    tp = stack_empty((k.LTP,))
    rtp = stack_empty((k.LRTP,))
    rp = stack_empty((k.LRP,))
    unpack_kernel_parameters(k, cfg, pp, cp, tp, rtp, rp)
    q = stack_empty((k.N,))
    dq = stack_empty((k.N,))
    beta = stack_empty((k.P,))
    for i in range(k.N):
        q[i] = z[i]
        dq[i] = z[k.N + i]
    for j in range(k.P):
        beta[j] = z[2 * k.N + j]
    tau = stack_empty((k.R,))
    ddq = stack_empty((k.N,))
    lam = stack_empty((k.M,))
    lam_c = stack_empty((k.M,))
    rate = stack_empty((k.P,))
    y = stack_empty((k.N,))
    xi = stack_empty((2,))
    qd = stack_empty((k.N,))
    xd = stack_empty((k.N,))
    ws = stack_empty((k.NWS,))  # the blocks' workspaces (loop.block_states)
    if k.EL:
        electric_rhs(k, t, z, cfg, pp, cp, tp, rtp, rp, q, dq, beta, tau, ddq, lam, lam_c, rate, y, xi, qd, xd, dz, aux)
    else:
        pred = stack_empty((k.P,))  # what the blocks at the adapt hook add to the adaptation (zero without one)
        block_prediction(k, t, z, cfg, ws, pred)
        closed_loop(k, t, q, dq, beta, pred, cfg, pp, cp, tp, rtp, rp, tau, ddq, lam, lam_c, rate, y, xi, qd, xd)
    peak = 0.0
    tt = 0.0
    for j in range(k.R):
        if abs(tau[j]) > peak:
            peak = abs(tau[j])
        tt += tau[j] * tau[j]
        aux[k.A_TAU + j] = tau[j]
    aux[k.A_PEAK] = peak
    aux[k.A_TT] = tt
    aux[k.A_PE] = math.sqrt((q[0] - qd[0]) * (q[0] - qd[0]) + (q[1] - qd[1]) * (q[1] - qd[1]))
    for a in range(k.M):
        aux[k.A_LAM + a] = lam[a]
        aux[k.A_LAMC + a] = lam_c[a]
    for i in range(k.N):
        aux[k.A_Y + i] = y[i]
        aux[k.A_QD + i] = qd[i]
        aux[k.A_XD + i] = xd[i]
    aux[k.A_XI] = xi[0]
    aux[k.A_XI + 1] = xi[1]
    ok = True
    for i in range(k.N):
        dz[i] = dq[i]
        dz[k.N + i] = ddq[i]
        if not (math.isfinite(dq[i]) and math.isfinite(ddq[i])):
            ok = False
    for j in range(k.P):
        dz[2 * k.N + j] = rate[j]
        if not math.isfinite(rate[j]):
            ok = False
    if k.EL:  # the currents, the command filter and β̂_e (electric_rhs)
        for i in range(k.Z_I, k.Z_BE + k.PE):
            if not math.isfinite(dz[i]):
                ok = False
    if k.NZB > 0:  # the blocks' states (loop.block_states)
        if not block_derivatives(k, t, z, tau, cfg, ws, dz):
            ok = False
    return ok


def electric_rhs(k, t, z, cfg, pp, cp, tp, rtp, rp, q, dq, beta, tau, ddq, lam, lam_c, rate, y, xi, qd, xd, dz, aux):
    """The electric drive's part of :func:`rhs` (``k.EL``): the loop with the motors' currents, command filter and β̂_e of
    z, their derivatives into dz and the voltages and reference currents into aux."""
    cur = stack_empty((k.R,))
    cfilt = stack_empty((k.R,))
    beta_e = stack_empty((k.PE,))
    for j in range(k.R):
        cur[j] = z[k.Z_I + j]
        cfilt[j] = z[k.Z_IF + j]
    for a in range(k.PE):
        beta_e[a] = z[k.Z_BE + a]
    volt = stack_empty((k.R,))
    iref = stack_empty((k.R,))
    dcur = stack_empty((k.R,))
    dfilt = stack_empty((k.R,))
    rate_e = stack_empty((k.PE,))
    electric_loop(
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
    )
    for j in range(k.R):
        dz[k.Z_I + j] = dcur[j]
        dz[k.Z_IF + j] = dfilt[j]
        aux[k.A_VOLT + j] = volt[j]
        aux[k.A_IREF + j] = iref[j]
    for a in range(k.PE):
        dz[k.Z_BE + a] = rate_e[a]


@entry
def rhs_many(k, ts, Z, cfg, DZ, AUX):
    """rhs at every (ts[i], Z[i]); False if any ż is not finite."""
    ok = True
    for i in range(ts.shape[0]):
        if not rhs(k, ts[i], Z[i], cfg, DZ[i], AUX[i]):
            ok = False
    return ok


@entry
def rhs_repeat(k, count, t, z, cfg, dz):
    """``count`` evaluations of rhs at (t, z + a small drift) (benchmarking face)."""
    aux = stack_empty((k.NAUX,))
    zz = stack_empty((k.NZ,))
    for i in range(k.NZ):
        zz[i] = z[i]
    acc = 0.0
    for it in range(count):
        zz[0] = z[0] + 1e-12 * it
        rhs(k, t, zz, cfg, dz, aux)
        acc += dz[k.N]
    return acc
