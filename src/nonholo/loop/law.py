"""The cascaded adaptive law (Sections III-B, III-C, corrected), written once as loop kernels.

Every function takes the binding ``k`` first: the sizes (``k.N`` coordinates,
``k.M`` constraints, ``k.R`` inputs, ``k.P`` parameters, ``k.NY = N − 1``),
the offsets ``k.O_*`` of the packed parameter vector ``cfg`` (see
:class:`nonholo.loop.structure.Layout`) and the kernels of the model, the
transforms and the reference bound by role (``k.cm_regressor``,
``k.tr_velocity_matrix``, …).  Outputs are written into the arrays passed
in; nothing is allocated but :func:`~nonholo.loop.stack.stack_empty`
scratch.  The Python path runs these functions as they are (with a
:class:`~nonholo.loop.binding.PythonBinding`); the compiled core inlines
the same source (see :mod:`nonholo.compiled.codegen`).

Equations (docs/derivation.md):

* virtual controls (15)–(16): u1* = u1d − k1 y1, u2* = u2d + K Y;
* ξ = u − u* (21), N = (y1 + Yᵀ P g(x), Yᵀ P B), Kd = R2ᵀ K_e R2;
* (27) corrected: R2ᵀ B τ = Φ β̂ + Φ0 − N − Kd ξ, dβ̂/dt = −Γ⁻¹ Φᵀ ξ, with
  Φ β + Φ0 = D3 u̇* + C3 u* + G3 from the regressor Y and the known terms Y0
  at (R2 u*, R2 u̇* + Ṙ2 u*) (Φ0 = R2ᵀ Y0 only under ``k.KT``, §11);
* the force term −Jᵀ λ_c, λ_c = λ_d − K_λ (λ − λ_d) (− λ̂ with feed-forward).
"""

from __future__ import annotations

import math

from .conditions import safeguard_rate
from .linalg import ldl_factor, ldl_solve, lu_solve_vec, solve2
from .stack import stack_empty

__all__ = [
    "unpack_kernel_parameters",
    "reference_chained",
    "reference_position",
    "control_terms",
    "adaptation_rate",
    "force_split",
    "force_input",
]


def unpack_kernel_parameters(k, cfg, pp, cp, tp, rtp, rp):
    """Copy the kernel parameter vectors of plant, controller model, transforms and reference out of cfg."""
    for i in range(k.LPP):
        pp[i] = cfg[k.O_PP + i]
    for i in range(k.LCP):
        cp[i] = cfg[k.O_CP + i]
    for i in range(k.LTP):
        tp[i] = cfg[k.O_TP + i]
    for i in range(k.LRTP):
        rtp[i] = cfg[k.O_RTP + i]
    for i in range(k.LRP):
        rp[i] = cfg[k.O_RP + i]


def reference_chained(k, t, rtp, rp, qd, dqd, xd, ud, dud):
    """q_d, x_d = Ψ(q_d), u_d and u̇_d at t (q̇_d too for a trajectory reference).

    A trajectory reference gives q_d, q̇_d, q̈_d: u_d solves q̇_d = R2 u_d and
    u̇_d = (R2ᵀR2)⁻¹R2ᵀ(q̈_d − Ṙ2 u_d).  A chained reference gives x_d, u_d,
    u̇_d and q_d = Ψ⁻¹(x_d).
    """
    if k.REF_CHAINED:
        k.rc_chained_state(t, rp, xd)
        k.rc_chained_input(t, rp, ud)
        k.rc_chained_input_rate(t, rp, dud)
        k.rt_from_chained(xd, rtp, qd)
    else:
        ddqd = stack_empty((k.N,))
        R2 = stack_empty((k.N, 2))
        dR2 = stack_empty((k.N, 2))
        k.rf_position(t, rp, qd)
        k.rf_velocity(t, rp, dqd)
        k.rf_acceleration(t, rp, ddqd)
        k.rt_to_chained(qd, rtp, xd)
        k.rt_chained_input(qd, dqd, rtp, ud)
        k.rt_velocity_matrix(qd, rtp, R2)
        k.rt_velocity_matrix_rate(qd, dqd, rtp, dR2)
        g00 = 0.0
        g01 = 0.0
        g11 = 0.0
        b0 = 0.0
        b1 = 0.0
        for i in range(k.N):
            ri = ddqd[i] - (dR2[i, 0] * ud[0] + dR2[i, 1] * ud[1])
            g00 += R2[i, 0] * R2[i, 0]
            g01 += R2[i, 0] * R2[i, 1]
            g11 += R2[i, 1] * R2[i, 1]
            b0 += R2[i, 0] * ri
            b1 += R2[i, 1] * ri
        dud[0], dud[1] = solve2(g00, g01, g01, g11, b0, b1)


def reference_position(k, t, rtp, rp, qd, xd):
    """q_d and x_d at t only."""
    if k.REF_CHAINED:
        k.rc_chained_state(t, rp, xd)
        k.rt_from_chained(xd, rtp, qd)
    else:
        k.rf_position(t, rp, qd)
        k.rt_to_chained(qd, rtp, xd)


def virtual_control(k, cfg, x, xd, u, ud, dud, y, us, dus):
    """Chained error y = x − x_d, virtual control u* (15)–(16) and its rate u̇* from measured velocities (11)."""
    for i in range(k.N):
        y[i] = x[i] - xd[i]
    k1 = cfg[k.O_K1]
    KY = 0.0
    for j in range(k.NY):
        KY += cfg[k.O_K + j] * y[j + 1]
    us[0] = ud[0] - k1 * y[0]
    us[1] = ud[1] + KY
    KdY = cfg[k.O_K] * (u[1] - ud[1])
    for j in range(1, k.NY):
        KdY += cfg[k.O_K + j] * (u[0] * x[j] - ud[0] * xd[j])
    dus[0] = dud[0] - k1 * (u[0] - ud[0])
    dus[1] = dud[1] + KdY


def coupling_term(k, cfg, x, y, Nv):
    """N = (y1 + Yᵀ P g(x), Yᵀ P B) with g = (0, x2, …, x_{n−1}) and B = e1 (the interconnection of (12))."""
    n1 = y[0]
    py0 = 0.0
    for j in range(k.NY):
        py0 += cfg[k.O_P + j] * y[j + 1]
    if cfg[k.O_IC] != 0.0:
        for i in range(1, k.NY):
            pyi = 0.0
            for j in range(k.NY):
                pyi += cfg[k.O_P + i * k.NY + j] * y[j + 1]
            n1 += pyi * x[i]
    Nv[0] = n1
    Nv[1] = py0


def regressor_product(k, q, dq, cp, us, dus, R2, dR2, Phi, Phi0):
    """Φ = R2ᵀ Y and Φ0 = R2ᵀ Y0 at (q, q̇, R2 u*, R2 u̇* + Ṙ2 u*): Φ β + Φ0 = D3 u̇* + C3 u* + G3 (no acceleration measured).

    Φ0, the known terms (docs/derivation.md §11), is zero unless the controller's model has some (``k.KT``).
    With friction adaptation (``k.FA``) the model's kernel gives the first ``k.PM`` columns; the friction
    columns are left zero here (:func:`friction_columns` adds them, :func:`control_terms` calls it).
    """
    dqr = stack_empty((k.N,))
    ddqr = stack_empty((k.N,))
    for i in range(k.N):
        dqr[i] = R2[i, 0] * us[0] + R2[i, 1] * us[1]
        ddqr[i] = (R2[i, 0] * dus[0] + R2[i, 1] * dus[1]) + (dR2[i, 0] * us[0] + dR2[i, 1] * us[1])
    Yr = stack_empty((k.N, k.PM))
    k.cm_regressor(q, dq, dqr, ddqr, cp, Yr)
    for a in range(2):
        for j in range(k.PM):
            s = 0.0
            for i in range(k.N):
                s += R2[i, a] * Yr[i, j]
            Phi[a, j] = s
        for j in range(k.PM, k.P):
            Phi[a, j] = 0.0  # the friction columns (k.FA): friction_columns writes them
    Phi0[0] = 0.0
    Phi0[1] = 0.0
    if k.KT:
        Y0 = stack_empty((k.N,))
        k.cm_known_terms(q, dq, dqr, ddqr, cp, Y0)
        for a in range(2):
            s = 0.0
            for i in range(k.N):
                s += R2[i, a] * Y0[i]
            Phi0[a] = s


def friction_columns(k, q, dq, cfg, cp, F):
    """F = (B diag(ω), B diag(tanh(ω/ω_s))) (N × 2R) at ω = Bᵀ q̇, the controller model's B: the regressor of B τ_f.

    τ_f,j = F_v,j ω_j + F_c,j tanh(ω_j/ω_s) (docs/derivation.md §13), so B τ_f = F (F_v, F_c); ω_s is ``FAW``.
    """
    B = stack_empty((k.N, k.R))
    k.cm_input_matrix(q, cp, B)
    ws = cfg[k.O_FAW]
    for j in range(k.R):
        w = 0.0
        for i in range(k.N):
            w += B[i, j] * dq[i]
        c = math.tanh(w / ws)
        for i in range(k.N):
            F[i, j] = B[i, j] * w
            F[i, k.R + j] = B[i, j] * c


def friction_product(k, q, dq, cfg, cp, R2, Phi):
    """The friction columns of Φ (``k.FA``): Φ[:, PM:] = R2ᵀ F, the reduced-dynamics image of B τ_f."""
    F = stack_empty((k.N, k.NFR))
    friction_columns(k, q, dq, cfg, cp, F)
    for a in range(2):
        for c in range(k.NFR):
            s = 0.0
            for i in range(k.N):
                s += R2[i, a] * F[i, c]
            Phi[a, k.PM + c] = s


def reduced_damping(k, cfg, R2, Kd):
    """Kd = R2ᵀ K_e R2 (2 × 2)."""
    KeR = stack_empty((k.N, 2))
    for i in range(k.N):
        for b in range(2):
            s = 0.0
            for j in range(k.N):
                s += cfg[k.O_KE + i * k.N + j] * R2[j, b]
            KeR[i, b] = s
    for a in range(2):
        for b in range(2):
            s = 0.0
            for i in range(k.N):
                s += R2[i, a] * KeR[i, b]
            Kd[a, b] = s


def control_terms(k, t, q, dq, cfg, cp, tp, rtp, rp, x, xd, qd, dqd, u, ud, us, dus, y, xi, Nv, R2, dR2, Phi, Phi0, Kd):
    """Every term of the law that depends on the measured state only (not on β̂ or λ).

    With friction adaptation (``k.FA``) Φ carries the friction columns R2ᵀ F (:func:`friction_product`).
    Writes x = Ψ(q), x_d, q_d, q̇_d, u, u_d, u*, u̇*, y, ξ = u − u*, N, R2, Ṙ2, Φ, Φ0 and Kd.
    """
    dud = stack_empty((2,))
    reference_chained(k, t, rtp, rp, qd, dqd, xd, ud, dud)
    k.tr_to_chained(q, tp, x)
    k.tr_chained_input(q, dq, tp, u)
    k.tr_velocity_matrix(q, tp, R2)
    k.tr_velocity_matrix_rate(q, dq, tp, dR2)
    virtual_control(k, cfg, x, xd, u, ud, dud, y, us, dus)
    xi[0] = u[0] - us[0]
    xi[1] = u[1] - us[1]
    coupling_term(k, cfg, x, y, Nv)
    regressor_product(k, q, dq, cp, us, dus, R2, dR2, Phi, Phi0)
    if k.FA:
        friction_product(k, q, dq, cfg, cp, R2, Phi)
    reduced_damping(k, cfg, R2, Kd)


def adaptation_rate(k, cfg, Phi, xi, pred, beta, rate):
    """dβ̂/dt = −Γ⁻¹ Φᵀ ξ (27, corrected sign), with the safeguards (leakage, projection) when the structure has them.

    With composite adaptation (``k.CA``) the prediction term ``pred`` = Wᵀ R (W β̂ − τ_f) joins Φᵀ ξ (C3);
    ``pred`` is not read otherwise.
    """
    for a in range(k.P):
        s = 0.0
        for b in range(k.P):
            g = Phi[0, b] * xi[0] + Phi[1, b] * xi[1]
            if k.CA:
                g += pred[b]
            s += cfg[k.O_GI + a * k.P + b] * g
        rate[a] = -s
    if k.SG:
        safeguard_rate(k, cfg, beta, rate)


def chained_force(k, beta, Phi, Phi0, Nv, Kd, xi, w):
    """w = Φ β̂ + Φ0 − N − Kd ξ, the generalised force along R2 that (27) asks for (Φ0: the known terms, ``k.KT``)."""
    for a in range(2):
        s = 0.0
        for j in range(k.P):
            s += Phi[a, j] * beta[j]
        if k.KT:
            s += Phi0[a]
        w[a] = s - Nv[a] - (Kd[a, 0] * xi[0] + Kd[a, 1] * xi[1])


def motion_input(k, q, cp, R2, w, tau_m):
    """τ with R2ᵀ B τ = w: a solve for r = 2, the least-norm solution for r > 2, least squares for r = 1."""
    B = stack_empty((k.N, k.R))
    k.cm_input_matrix(q, cp, B)
    A = stack_empty((2, k.R))
    for a in range(2):
        for j in range(k.R):
            s = 0.0
            for i in range(k.N):
                s += R2[i, a] * B[i, j]
            A[a, j] = s
    if k.R == 2:
        tau_m[0], tau_m[1] = solve2(A[0, 0], A[0, 1], A[1, 0], A[1, 1], w[0], w[1])
    elif k.R > 2:
        g00 = 0.0
        g01 = 0.0
        g11 = 0.0
        for j in range(k.R):
            g00 += A[0, j] * A[0, j]
            g01 += A[0, j] * A[1, j]
            g11 += A[1, j] * A[1, j]
        v0, v1 = solve2(g00, g01, g01, g11, w[0], w[1])
        for j in range(k.R):
            tau_m[j] = A[0, j] * v0 + A[1, j] * v1
    else:
        den = 0.0
        for a in range(2):
            den += A[a, 0] * A[a, 0]
        tau_m[0] = (A[0, 0] * w[0] + A[1, 0] * w[1]) / den


def input_pseudoinverse_split(k, B, fm, J, tau_m, Mm):
    """τ_m = B⁺ f_m and Mm = −B⁺ Jᵀ (B⁺ = (BᵀB)⁻¹Bᵀ for r ≤ n, else Bᵀ(BBᵀ)⁻¹)."""
    if k.R <= k.N:
        G = stack_empty((k.R, k.R))
        for i in range(k.R):
            for j in range(k.R):
                s = 0.0
                for l in range(k.N):
                    s += B[l, i] * B[l, j]
                G[i, j] = s
        Gi = stack_empty((k.R,))
        ldl_factor(G, Gi, k.R)
        X = stack_empty((k.R, k.M1))
        for j in range(k.R):
            s = 0.0
            for l in range(k.N):
                s += B[l, j] * fm[l]
            X[j, 0] = s
            for c in range(k.M):
                s = 0.0
                for l in range(k.N):
                    s += B[l, j] * J[c, l]
                X[j, 1 + c] = s
        ldl_solve(G, Gi, X, k.R, k.M1)
        for j in range(k.R):
            tau_m[j] = X[j, 0]
            for c in range(k.M):
                Mm[j, c] = -X[j, 1 + c]
    else:
        G = stack_empty((k.N, k.N))
        for i in range(k.N):
            for j in range(k.N):
                s = 0.0
                for l in range(k.R):
                    s += B[i, l] * B[j, l]
                G[i, j] = s
        Gi = stack_empty((k.N,))
        ldl_factor(G, Gi, k.N)
        X = stack_empty((k.N, k.M1))
        for i in range(k.N):
            X[i, 0] = fm[i]
            for c in range(k.M):
                X[i, 1 + c] = J[c, i]
        ldl_solve(G, Gi, X, k.N, k.M1)
        for j in range(k.R):
            s = 0.0
            for i in range(k.N):
                s += B[i, j] * X[i, 0]
            tau_m[j] = s
            for c in range(k.M):
                s = 0.0
                for i in range(k.N):
                    s += B[i, j] * X[i, 1 + c]
                Mm[j, c] = -s


def estimated_natural_force(k, q, beta, cfg, cp, tp, u, dus, R2, B, J, tau_m, lam_hat):
    """λ̂ = −(J Jᵀ)⁻¹ J (B τ_m − Y(q, R2u, R2u, R2 u̇* + Ṙ2(q, R2u) u) β̂ − Y0(…)): the force the motion alone would cause."""
    v = stack_empty((k.N,))
    for i in range(k.N):
        v[i] = R2[i, 0] * u[0] + R2[i, 1] * u[1]
    dR2v = stack_empty((k.N, 2))
    k.tr_velocity_matrix_rate(q, v, tp, dR2v)
    acc = stack_empty((k.N,))
    for i in range(k.N):
        acc[i] = (R2[i, 0] * dus[0] + R2[i, 1] * dus[1]) + (dR2v[i, 0] * u[0] + dR2v[i, 1] * u[1])
    Yf = stack_empty((k.N, k.PM))
    k.cm_regressor(q, v, v, acc, cp, Yf)
    F = stack_empty((k.N, k.NFR))
    if k.FA:
        friction_columns(k, q, v, cfg, cp, F)
    Y0f = stack_empty((k.N,))
    for i in range(k.N):
        Y0f[i] = 0.0
    if k.KT:
        k.cm_known_terms(q, v, v, acc, cp, Y0f)
    bt = stack_empty((k.N,))
    for i in range(k.N):
        s = 0.0
        for j in range(k.R):
            s += B[i, j] * tau_m[j]
        s2 = 0.0
        for j in range(k.PM):
            s2 += Yf[i, j] * beta[j]
        if k.FA:
            for c in range(k.NFR):
                s2 += F[i, c] * beta[k.PM + c]
        bt[i] = s - s2 - Y0f[i]
    JJ = stack_empty((k.M, k.M))
    for a in range(k.M):
        for b in range(k.M):
            s = 0.0
            for i in range(k.N):
                s += J[a, i] * J[b, i]
            JJ[a, b] = s
        s = 0.0
        for i in range(k.N):
            s += J[a, i] * bt[i]
        lam_hat[a] = s
    lu_solve_vec(JJ, lam_hat, k.M)
    for a in range(k.M):
        lam_hat[a] = -lam_hat[a]


def force_split(k, q, beta, cfg, cp, tp, u, dus, Phi, Phi0, Nv, Kd, xi, R2, tau_m, Mm, lam_hat):
    """τ = τ_m + Mm λ_c: the input for the motion (27) and its part along Jᵀ (the force loop).

    Without the force loop (``k.FC`` false) Mm and λ̂ are zero.  With it, the
    generalised force is split orthogonally, f = R2 a − Jᵀ λ_c with R2ᵀ f = w
    (R2ᵀ Jᵀ = 0, so the motion equations are untouched), and λ̂ is the
    estimated natural force when feed-forward is on.
    """
    w = stack_empty((2,))
    chained_force(k, beta, Phi, Phi0, Nv, Kd, xi, w)
    for a in range(k.M):
        lam_hat[a] = 0.0
    if not k.FC:
        motion_input(k, q, cp, R2, w, tau_m)
        for j in range(k.R):
            for a in range(k.M):
                Mm[j, a] = 0.0
    else:
        g00 = 0.0
        g01 = 0.0
        g11 = 0.0
        for i in range(k.N):
            g00 += R2[i, 0] * R2[i, 0]
            g01 += R2[i, 0] * R2[i, 1]
            g11 += R2[i, 1] * R2[i, 1]
        a0, a1 = solve2(g00, g01, g01, g11, w[0], w[1])
        fm = stack_empty((k.N,))
        for i in range(k.N):
            fm[i] = R2[i, 0] * a0 + R2[i, 1] * a1
        B = stack_empty((k.N, k.R))
        k.cm_input_matrix(q, cp, B)
        J = stack_empty((k.M, k.N))
        k.cm_constraint_matrix(q, cp, J)
        input_pseudoinverse_split(k, B, fm, J, tau_m, Mm)
        if cfg[k.O_FF] != 0.0:
            estimated_natural_force(k, q, beta, cfg, cp, tp, u, dus, R2, B, J, tau_m, lam_hat)


def force_command_offset(k, t, cfg, lam_hat, c0):
    """c0 = λ_d + K_λ λ_d − λ̂, so that λ_c = c0 − K_λ λ_meas."""
    frp = stack_empty((k.LFR,))
    for i in range(k.LFR):
        frp[i] = cfg[k.O_FR + i]
    ld = stack_empty((k.M,))
    k.fr_value(t, frp, ld)
    for a in range(k.M):
        s = 0.0
        for b in range(k.M):
            s += cfg[k.O_KL + a * k.M + b] * ld[b]
        c0[a] = ld[a] + s - lam_hat[a]


def force_desired(k, t, cfg, ld):
    """λ_d(t) from the bound force reference kernel."""
    frp = stack_empty((k.LFR,))
    for i in range(k.LFR):
        frp[i] = cfg[k.O_FR + i]
    k.fr_value(t, frp, ld)


def force_sensor_offset(k, t, cfg, off):
    """λ_meas − λ at t from the bound force sensor kernel (bias and noise, N)."""
    fsp = stack_empty((k.LFS,))
    for i in range(k.LFS):
        fsp[i] = cfg[k.O_FS + i]
    k.fs_offset(t, fsp, off)


def force_input(k, t, cfg, tau_m, Mm, lam_hat, lam_meas, has_lam, tau, lam_c):
    """τ = τ_m + Mm λ_c with λ_c = λ_d − K_λ (λ_meas − λ_d) − λ̂ (λ_meas = λ_d when not measured; λ_c = 0 without the force loop)."""
    if not k.FC:
        for a in range(k.M):
            lam_c[a] = 0.0
    elif has_lam:
        c0 = stack_empty((k.M,))
        force_command_offset(k, t, cfg, lam_hat, c0)
        for a in range(k.M):
            s = 0.0
            for b in range(k.M):
                s += cfg[k.O_KL + a * k.M + b] * lam_meas[b]
            lam_c[a] = c0[a] - s
    else:
        force_desired(k, t, cfg, lam_c)
        for a in range(k.M):
            lam_c[a] -= lam_hat[a]
    for j in range(k.R):
        s = tau_m[j]
        for a in range(k.M):
            s += Mm[j, a] * lam_c[a]
        tau[j] = s
