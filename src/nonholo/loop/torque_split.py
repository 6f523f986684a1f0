"""The torque split of the cascaded law (27)–(31), corrected: the generalised force along R2 and the force term
−Jᵀ λ_c turned into the inputs τ, written once as loop kernels.

Every function takes the binding ``k`` first (sizes, offsets, the stages' kernels by role; see
:mod:`nonholo.loop.law`).  (27) asks for w = Φ β̂ + Φ0 − N − Kd ξ along R2 (:func:`chained_force`);
:func:`motion_input` solves R2ᵀ B τ = w; with the force loop (:func:`force_split`) the inputs also carry
−Jᵀ λ_c, λ_c = λ_d − K_λ (λ − λ_d) (− λ̂ with feed-forward, :func:`estimated_natural_force`), through the
input pseudo-inverse when the inputs span Jᵀ, and :func:`force_input` closes the force loop at run time
on the measured λ.  Equations: docs/derivation.md.
"""

from __future__ import annotations

from .law import friction_columns
from .linalg import ldl_factor, ldl_solve, lu_solve_vec, solve2
from .stack import stack_empty

__all__ = [
    "chained_force",
    "motion_input",
    "input_pseudoinverse_split",
    "estimated_natural_force",
    "force_split",
    "force_command_offset",
    "force_desired",
    "force_sensor_offset",
    "force_input",
]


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
