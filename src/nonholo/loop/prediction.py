"""Delay compensation by state prediction, as loop kernels (docs/derivation.md §16).

With a known input delay d the command computed at t_k acts from t_k + d on.  A predictor (Smith's, in Artstein's
reduction for a delayed input) evaluates the law not at the measured state but at the state the plant will have
when the command arrives: from the measurement (q, q̇)(t_k) the controller's model, with the current estimates β̂,
is integrated over [t_k, t_k + d] under the commands already sent and not yet applied (the delay line), and the
law runs at (t_k + d, q̂, q̂̇).  The model is the reduced dynamics R2ᵀ(D̂ q̈ + Ĉ q̇ + Ĝ [+ F β̂_f]) = R2ᵀ B̂ τ
with q̈ = R2 u̇ + Ṙ2 u (q̇ = R2 u), from the regressor of the controller's model (λ drops out: R2 spans ker J),
one classical Runge–Kutta step per held segment of the line.

:func:`predict_ring` is the sampled loop's (:func:`nonholo.loop.sampled.zoh`, from the ring buffer of commands it
keeps); :func:`predict_line` the real-time face's (from the commands it sent, with their times).  Both keep the
measured point for the composite filter (``k.S_PM``, :func:`nonholo.loop.identification.measured_point`); the
caller then runs :func:`nonholo.loop.realtime.realtime_update` at (t + d, q̂, q̂̇).
"""

from __future__ import annotations

from .law import friction_columns, unpack_kernel_parameters
from .stack import stack_empty

__all__ = ["model_acceleration", "predict_ring", "predict_line", "line_mean"]


def reduced_model(k, q, dq, beta, cp, R2, base, g):
    """g[c] = R2ᵀ(D̂ q̈_r + Ĉ q̇ + Ĝ) (+ the known terms) at q̈_r = Ṙ2 u (c = 0) and Ṙ2 u + R2 e_{c−1} (c = 1, 2):
    the reduced dynamics of the controller's model, affine in u̇, from its regressor with β̂; ``base`` = Ṙ2 u."""
    ddqr = stack_empty((k.N,))
    Y = stack_empty((k.N, k.PM))
    f = stack_empty((k.N,))
    y0 = stack_empty((k.N,))
    for c in range(3):
        for i in range(k.N):
            ddqr[i] = base[i] + (R2[i, c - 1] if c > 0 else 0.0)
        k.cm_regressor(q, dq, dq, ddqr, cp, Y)
        for i in range(k.N):
            s = 0.0
            for j in range(k.PM):
                s += Y[i, j] * beta[j]
            f[i] = s
        if k.KT:
            k.cm_known_terms(q, dq, dq, ddqr, cp, y0)
            for i in range(k.N):
                f[i] += y0[i]
        for a in range(2):
            s = 0.0
            for i in range(k.N):
                s += R2[i, a] * f[i]
            g[c, a] = s


def reduced_input_side(k, q, dq, beta, tau, cp, cfg, R2, g0, rhs):
    """rhs = R2ᵀ B̂ τ − g0 (− R2ᵀ F β̂_f with friction adaptation, a static term like G)."""
    B = stack_empty((k.N, k.R))
    k.cm_input_matrix(q, cp, B)
    for a in range(2):
        s = -g0[a]
        for i in range(k.N):
            for j in range(k.R):
                s += R2[i, a] * B[i, j] * tau[j]
        rhs[a] = s
    if k.FA:
        F = stack_empty((k.N, k.NFR))
        friction_columns(k, q, dq, cfg, cp, F)
        for a in range(2):
            for c in range(k.NFR):
                for i in range(k.N):
                    rhs[a] -= R2[i, a] * F[i, c] * beta[k.PM + c]


def model_acceleration(k, q, dq, beta, tau, cp, tp, cfg, ddq):
    """q̈ = R2 u̇ + Ṙ2 u of the controller's model at (q, q̇) under τ with the estimates β̂ (reduced dynamics, λ-free)."""
    R2 = stack_empty((k.N, 2))
    dR2 = stack_empty((k.N, 2))
    u = stack_empty((2,))
    k.tr_velocity_matrix(q, tp, R2)
    k.tr_velocity_matrix_rate(q, dq, tp, dR2)
    k.tr_chained_input(q, dq, tp, u)
    base = stack_empty((k.N,))
    for i in range(k.N):
        base[i] = dR2[i, 0] * u[0] + dR2[i, 1] * u[1]
    g = stack_empty((3, 2))
    reduced_model(k, q, dq, beta, cp, R2, base, g)
    g0 = stack_empty((2,))
    g0[0] = g[0, 0]
    g0[1] = g[0, 1]
    rhs = stack_empty((2,))
    reduced_input_side(k, q, dq, beta, tau, cp, cfg, R2, g0, rhs)
    m00 = g[1, 0] - g[0, 0]
    m10 = g[1, 1] - g[0, 1]
    m01 = g[2, 0] - g[0, 0]
    m11 = g[2, 1] - g[0, 1]
    det = m00 * m11 - m01 * m10
    du0 = (m11 * rhs[0] - m01 * rhs[1]) / det
    du1 = (m00 * rhs[1] - m10 * rhs[0]) / det
    for i in range(k.N):
        ddq[i] = R2[i, 0] * du0 + R2[i, 1] * du1 + base[i]


def model_segment(k, q, dq, beta, tau, dt, cp, tp, cfg):
    """One classical Runge–Kutta step of the controller's model over ``dt`` with τ held, in place on (q, q̇)."""
    if dt > 0.0:
        kq = stack_empty((4, k.N))
        kv = stack_empty((4, k.N))
        qt = stack_empty((k.N,))
        vt = stack_empty((k.N,))
        ddq = stack_empty((k.N,))
        for i in range(k.N):
            qt[i] = q[i]
            vt[i] = dq[i]
        for st in range(4):
            model_acceleration(k, qt, vt, beta, tau, cp, tp, cfg, ddq)
            c = dt if st == 2 else 0.5 * dt
            for i in range(k.N):
                kq[st, i] = vt[i]
                kv[st, i] = ddq[i]
                qt[i] = q[i] + c * kq[st, i]
                vt[i] = dq[i] + c * kv[st, i]
        for i in range(k.N):
            q[i] = q[i] + dt / 6.0 * (kq[0, i] + 2 * kq[1, i] + 2 * kq[2, i] + kq[3, i])
            dq[i] = dq[i] + dt / 6.0 * (kv[0, i] + 2 * kv[1, i] + 2 * kv[2, i] + kv[3, i])


def ring_input(k, buf, step, back, tau):
    """τ sent ``back`` samples before ``step`` from the sampled loop's ring ``buf`` (zero before the first)."""
    j = step - back
    for i in range(k.R):
        tau[i] = 0.0 if j < 0 else buf[j % buf.shape[0], i]


def start_prediction(k, q, dq, state, cfg, cp, tp, beta, qp, dqp):
    """Keep the measured point at ``k.S_PM``, unpack the controller's parameters and β̂, start (q̂, q̂̇) = (q, q̇)."""
    pp = stack_empty((k.LPP,))
    rtp = stack_empty((k.LRTP,))
    rp = stack_empty((k.LRP,))
    unpack_kernel_parameters(k, cfg, pp, cp, tp, rtp, rp)
    for i in range(k.N):
        state[k.S_PM + i] = q[i]
        state[k.S_PM + k.N + i] = dq[i]
        qp[i] = q[i]
        dqp[i] = dq[i]
    for j in range(k.P):
        beta[j] = state[2 + k.P + j]


def predict_ring(k, hc, lag, phase, buf, step, q, dq, state, cfg, qp, dqp):
    """The sampled loop's prediction: (q̂, q̂̇) at t + d, d = lag hc + phase, from the measured (q, q̇) at t = step hc
    under the commands of the ring ``buf`` sent at samples step − lag − 1 … step − 1 (the one of step − lag − 1
    for ``phase`` s, then one period each); keeps the measured point at ``k.S_PM``."""
    cp = stack_empty((k.LCP,))
    tp = stack_empty((k.LTP,))
    beta = stack_empty((k.P,))
    start_prediction(k, q, dq, state, cfg, cp, tp, beta, qp, dqp)
    held = stack_empty((k.R,))
    if phase > 0.0:
        ring_input(k, buf, step, lag + 1, held)
        model_segment(k, qp, dqp, beta, held, phase, cp, tp, cfg)
    for j in range(lag):
        ring_input(k, buf, step, lag - j, held)
        model_segment(k, qp, dqp, beta, held, hc, cp, tp, cfg)


def predict_line(k, t, d, line_t, line_tau, n, q, dq, state, cfg, qp, dqp):
    """The real-time face's prediction: (q̂, q̂̇) at t + d from the measured (q, q̇) at t, the commands ``line_tau[i]``
    sent at ``line_t[i]`` (i < n, increasing times) acting from line_t[i] + d (zero before the first); keeps the
    measured point at ``k.S_PM``."""
    cp = stack_empty((k.LCP,))
    tp = stack_empty((k.LTP,))
    beta = stack_empty((k.P,))
    start_prediction(k, q, dq, state, cfg, cp, tp, beta, qp, dqp)
    held = stack_empty((k.R,))
    for j in range(k.R):
        held[j] = 0.0
    s = t
    for i in range(n):
        ta = line_t[i] + d
        if ta >= t + d:
            break
        if ta > s:
            model_segment(k, qp, dqp, beta, held, ta - s, cp, tp, cfg)
            s = ta
        for j in range(k.R):
            held[j] = line_tau[i, j]
    model_segment(k, qp, dqp, beta, held, t + d - s, cp, tp, cfg)


def line_mean(k, t0, t1, d, line_t, line_tau, n, out):
    """The mean over [t0, t1) of the input the plant receives, the commands ``line_tau[i]`` sent at ``line_t[i]``
    (increasing) acting from line_t[i] + d (zero before the first): what the composite filter is fed."""
    for j in range(k.R):
        out[j] = 0.0
    for i in range(n):
        a = max(line_t[i] + d, t0)
        b = t1 if i + 1 == n else min(line_t[i + 1] + d, t1)
        if b > a:
            for j in range(k.R):
                out[j] += (b - a) * line_tau[i, j]
    for j in range(k.R):
        out[j] /= t1 - t0
