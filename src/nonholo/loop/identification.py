"""Composite adaptation and the regressor record, as loop kernels (docs/identification.md, docs/derivation.md §12).

The reduced dynamics premultiplied by R2ᵀ (λ drops out), with Ḋ = C + Cᵀ (Property 1), need no acceleration
once the momentum is differentiated by a filter:

    R2ᵀ B τ = d/dt(Ψp β + p0) + Ψc β + c0,
    Ψp = R2ᵀ Y_D(q; q̇),    Ψc = −Ṙ2ᵀ Y_D(q; q̇) − R2ᵀ H(q, q̇) + R2ᵀ Y_G(q),                    (C1)

Y_D(q; v) β = D v, Y_G β = G and H β = Cᵀ q̇ (row j: q̇ᵀ C e_j), all from the model's regressor kernel
(Y(q, q̇, q̇_r, q̈_r) is affine in q̇_r, q̈_r); p0, c0 are the same terms of the known part Y0 (``k.KT``).
Through a/(s + a), with the filter states z_W (2 × P) and z_τ (2) of the composite block
(:mod:`nonholo.loop.composite`, which owns them and calls these kernels):

    ż_W = a (Ψc − a Ψp − z_W),   W = a Ψp + z_W,
    ż_τ = a (R2ᵀ B τ − c0 + a p0 − z_τ),   τ_f = z_τ − a p0,                                      (C2)

so that e = W β − τ_f obeys ė = −a e, and e ≡ 0 when z_W(0) = −a Ψp(0), z_τ(0) = a p0(0)
(:func:`composite_initial_state`).  The composite rate adds Wᵀ R (W β̂ − τ_f) to Φᵀ ξ (C3).
"""

from __future__ import annotations

from .law import friction_product
from .laws import law_terms
from .linalg import lu_solve_vec
from .stack import stack_empty

__all__ = [
    "filtered_dynamics_terms",
    "prediction_term",
    "reduced_input",
    "composite_filter_rate",
    "composite_initial_state",
    "realtime_filter_rate",
    "prediction_stiffness",
    "implicit_estimate_step",
    "regressor_row",
]


def dynamics_split(k, q, dq, cp, YD, YG, H):
    """Y_D(q; q̇) (D q̇ = Y_D β), Y_G (G = Y_G β) and H (Cᵀ q̇ = H β), each (N, PM), from the regressor kernel."""
    zero = stack_empty((k.N,))
    e = stack_empty((k.N,))
    for i in range(k.N):
        zero[i] = 0.0
        e[i] = 0.0
    k.cm_regressor(q, dq, zero, zero, cp, YG)
    k.cm_regressor(q, dq, zero, dq, cp, YD)
    for i in range(k.N):
        for j in range(k.PM):
            YD[i, j] -= YG[i, j]
    Yc = stack_empty((k.N, k.PM))
    for c in range(k.N):
        e[c] = 1.0
        k.cm_regressor(q, dq, e, zero, cp, Yc)
        e[c] = 0.0
        for j in range(k.PM):
            s = 0.0
            for i in range(k.N):
                s += dq[i] * (Yc[i, j] - YG[i, j])
            H[c, j] = s


def known_dynamics_split(k, q, dq, cp, yd, yg, h):
    """The known-term counterparts of :func:`dynamics_split`: D0 q̇, G0 and C0ᵀ q̇ (N,) from the known-terms kernel."""
    zero = stack_empty((k.N,))
    e = stack_empty((k.N,))
    for i in range(k.N):
        zero[i] = 0.0
        e[i] = 0.0
    k.cm_known_terms(q, dq, zero, zero, cp, yg)
    k.cm_known_terms(q, dq, zero, dq, cp, yd)
    for i in range(k.N):
        yd[i] -= yg[i]
    yc = stack_empty((k.N,))
    for c in range(k.N):
        e[c] = 1.0
        k.cm_known_terms(q, dq, e, zero, cp, yc)
        e[c] = 0.0
        s = 0.0
        for i in range(k.N):
            s += dq[i] * (yc[i] - yg[i])
        h[c] = s


def filtered_dynamics_terms(k, q, dq, cfg, cp, tp, Pm, Cm, p0, c0):
    """Ψp, Ψc (2 × P) and p0, c0 (2,) of (C1) at (q, q̇): the reduced momentum and the rest of the reduced dynamics.

    With friction adaptation (``k.FA``) the friction is a static term like G: its columns of Ψp are zero and
    those of Ψc are R2ᵀ F (:func:`nonholo.loop.law.friction_columns`; docs/derivation.md §13).
    """
    R2 = stack_empty((k.N, 2))
    dR2 = stack_empty((k.N, 2))
    k.tr_velocity_matrix(q, tp, R2)
    k.tr_velocity_matrix_rate(q, dq, tp, dR2)
    YD = stack_empty((k.N, k.PM))
    YG = stack_empty((k.N, k.PM))
    H = stack_empty((k.N, k.PM))
    dynamics_split(k, q, dq, cp, YD, YG, H)
    if k.FA:
        Pf = stack_empty((2, k.P))
        friction_product(k, q, dq, cfg, cp, R2, Pf)
        for a in range(2):
            for j in range(k.PM, k.P):
                Pm[a, j] = 0.0
                Cm[a, j] = Pf[a, j]
    for a in range(2):
        for j in range(k.PM):
            sp = 0.0
            sc = 0.0
            for i in range(k.N):
                sp += R2[i, a] * YD[i, j]
                sc += -dR2[i, a] * YD[i, j] - R2[i, a] * H[i, j] + R2[i, a] * YG[i, j]
            Pm[a, j] = sp
            Cm[a, j] = sc
    p0[0] = 0.0
    p0[1] = 0.0
    c0[0] = 0.0
    c0[1] = 0.0
    if k.KT:
        yd = stack_empty((k.N,))
        yg = stack_empty((k.N,))
        h = stack_empty((k.N,))
        known_dynamics_split(k, q, dq, cp, yd, yg, h)
        for a in range(2):
            sp = 0.0
            sc = 0.0
            for i in range(k.N):
                sp += R2[i, a] * yd[i]
                sc += -dR2[i, a] * yd[i] - R2[i, a] * h[i] + R2[i, a] * yg[i]
            p0[a] = sp
            c0[a] = sc


def prediction_term(k, a, ro, cfg, Pm, p0, zw, zt, beta, pred):
    """pred = Wᵀ R (W β̂ − τ_f) (P,) with W = a Ψp + z_W and τ_f = z_τ − a p0 (C2, C3); R (2 × 2) at ``cfg[ro:]``."""
    W = stack_empty((2, k.P))
    err = stack_empty((2,))
    for r in range(2):
        s = 0.0
        for j in range(k.P):
            W[r, j] = a * Pm[r, j] + zw[r * k.P + j]
            s += W[r, j] * beta[j]
        err[r] = s - (zt[r] - a * p0[r])
    for j in range(k.P):
        s = 0.0
        for r in range(2):
            for c in range(2):
                s += W[r, j] * cfg[ro + 2 * r + c] * err[c]
        pred[j] = s


def reduced_input(k, q, cp, tp, tau, tu):
    """R2ᵀ B τ (2,) with the controller model's B: the input of the reduced dynamics."""
    R2 = stack_empty((k.N, 2))
    k.tr_velocity_matrix(q, tp, R2)
    B = stack_empty((k.N, k.R))
    k.cm_input_matrix(q, cp, B)
    for a in range(2):
        s = 0.0
        for i in range(k.N):
            for j in range(k.R):
                s += R2[i, a] * B[i, j] * tau[j]
        tu[a] = s


def composite_filter_rate(k, a, Pm, Cm, p0, c0, zw, zt, tu, dzw, dzt):
    """ż_W and ż_τ of (C2) for the filter a/(s + a), given Ψp, Ψc, p0, c0 and the reduced input R2ᵀ B τ."""
    for r in range(2):
        for j in range(k.P):
            dzw[r * k.P + j] = a * (Cm[r, j] - a * Pm[r, j] - zw[r * k.P + j])
        dzt[r] = a * (tu[r] - c0[r] + a * p0[r] - zt[r])


def composite_initial_state(k, a, q, dq, cfg, zc):
    """The filter states at t = 0 that make W β − τ_f ≡ 0 from the start: z_W = −a Ψp(0), z_τ = a p0(0) (2P + 2)."""
    cp = stack_empty((k.LCP,))
    tp = stack_empty((k.LTP,))
    for i in range(k.LCP):
        cp[i] = cfg[k.O_CP + i]
    for i in range(k.LTP):
        tp[i] = cfg[k.O_TP + i]
    Pm = stack_empty((2, k.P))
    Cm = stack_empty((2, k.P))
    p0 = stack_empty((2,))
    c0 = stack_empty((2,))
    filtered_dynamics_terms(k, q, dq, cfg, cp, tp, Pm, Cm, p0, c0)
    for r in range(2):
        for j in range(k.P):
            zc[r * k.P + j] = -a * Pm[r, j]
        zc[2 * k.P + r] = a * p0[r]


def regressor_row(k, t, q, dq, cfg, cp, tp, rtp, rp, phi):
    """Φ of the law at (t, q, q̇), row-major (2 P,): what the excitation diagnostic integrates (Φᵀ Φ)."""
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
    for a in range(2):
        for j in range(k.P):
            phi[a * k.P + j] = Phi[a, j]


def realtime_filter_rate(k, a, q, dq, cfg, cp, tp, tau, Pm, p0, dzc):
    """The z-free filter rates (ż_W, ż_τ) of (C2) at (q, q̇) with the input ``tau`` held (2P + 2); also returns Ψp and p0
    in Pm, p0."""
    Cm = stack_empty((2, k.P))
    c0 = stack_empty((2,))
    filtered_dynamics_terms(k, q, dq, cfg, cp, tp, Pm, Cm, p0, c0)
    tu = stack_empty((2,))
    reduced_input(k, q, cp, tp, tau, tu)
    zw = stack_empty((k.NPHI,))
    zt = stack_empty((2,))
    dzw = stack_empty((k.NPHI,))
    dzt = stack_empty((2,))
    for j in range(2 * k.P):
        zw[j] = 0.0
    zt[0] = 0.0
    zt[1] = 0.0
    composite_filter_rate(k, a, Pm, Cm, p0, c0, zw, zt, tu, dzw, dzt)
    for j in range(2 * k.P):
        dzc[j] = dzw[j]
    dzc[2 * k.P] = dzt[0]
    dzc[2 * k.P + 1] = dzt[1]


def prediction_stiffness(k, a, ro, cfg, Pm, zw, stiff):
    """Γ⁻¹ Wᵀ R W (P × P) with W = a Ψp + z_W and R at ``cfg[ro:]``: how fast the composite term pulls β̂ (1/s)."""
    W = stack_empty((2, k.P))
    for r in range(2):
        for j in range(k.P):
            W[r, j] = a * Pm[r, j] + zw[r * k.P + j]
    H = stack_empty((k.P, k.P))
    for i in range(k.P):
        for j in range(k.P):
            s = 0.0
            for r in range(2):
                for c in range(2):
                    s += W[r, i] * cfg[ro + 2 * r + c] * W[c, j]
            H[i, j] = s
    for i in range(k.P):
        for j in range(k.P):
            s = 0.0
            for l in range(k.P):
                s += cfg[k.O_GI + i * k.P + l] * H[l, j]
            stiff[i, j] = s


def implicit_estimate_step(k, dt, stiff, last_rate, rate, delta):
    """δ = β̂⁺ − β̂ of the trapezoidal step, implicit in the composite term (stable for any step):
    (I + ½ dt S) δ = ½ dt (ṙ_last + ṙ(β̂)), S = Γ⁻¹ Wᵀ R W; the rate at β̂⁺ is then ṙ(β̂) − S δ (written to ``rate``)."""
    A = stack_empty((k.P, k.P))
    for i in range(k.P):
        delta[i] = 0.5 * dt * (last_rate[i] + rate[i])
        for j in range(k.P):
            A[i, j] = 0.5 * dt * stiff[i, j] + (1.0 if i == j else 0.0)
    lu_solve_vec(A, delta, k.P)
    for i in range(k.P):
        s = 0.0
        for j in range(k.P):
            s += stiff[i, j] * delta[j]
        rate[i] -= s
