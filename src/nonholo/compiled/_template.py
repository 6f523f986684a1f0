"""Source templates of the generated simulation core (see :mod:`nonholo.compiled.codegen`).

The generator writes one module per model structure: a header that imports
the kernel functions of the case by module and name and fixes the sizes as
module constants, followed by :data:`CORE` (the closed loop: reference,
control law, adaptive law, constrained plant) and one copy of
:data:`ERK_SKELETON` per integrator.  Every function of the hot loop works on
fixed-size stack arrays (:func:`~nonholo.compiled._intrinsics.stack_empty`)
and allocates nothing.

Names the header must define: N, M, R, P, NY, NZ, FC, LPP, LCP, LTP, LRTP,
LRP, the cfg offsets O_*, NCFG, NOUT, the row offsets W_*, CACHE, FASTMATH,
the kernel dispatchers pl_*, cm_*, tr_*, rt_*, rf_* and the tableau arrays.
"""

# Status codes shared by the generated code and nonholo.compiled.core.
STATUS_SUCCESS = 0
STATUS_NONFINITE = 1
STATUS_STEP_TOO_SMALL = 2
STATUS_TOO_MANY_STEPS = 3
STATUS_DIVERGED = 4
STATUS_CONTROLLER = 5

#: Layout of the per-run result vector written by the integrators.
RES_FIELDS = (
    "status", "t_end", "nfev", "steps", "rejected", "peak_torque", "settling_time",
    "final_position_error", "final_heading_error", "final_chained_error", "records", "detail",
)

CONSTANTS = """
S_SUCCESS = {STATUS_SUCCESS}
S_NONFINITE = {STATUS_NONFINITE}
S_STEP_TOO_SMALL = {STATUS_STEP_TOO_SMALL}
S_TOO_MANY_STEPS = {STATUS_TOO_MANY_STEPS}
S_DIVERGED = {STATUS_DIVERGED}
S_CONTROLLER = {STATUS_CONTROLLER}
NRES = {NRES}
""".format(
    STATUS_SUCCESS=STATUS_SUCCESS, STATUS_NONFINITE=STATUS_NONFINITE, STATUS_STEP_TOO_SMALL=STATUS_STEP_TOO_SMALL,
    STATUS_TOO_MANY_STEPS=STATUS_TOO_MANY_STEPS, STATUS_DIVERGED=STATUS_DIVERGED, STATUS_CONTROLLER=STATUS_CONTROLLER,
    NRES=len(RES_FIELDS),
)

CORE = r'''
_INL = dict(inline="always", fastmath=FASTMATH, error_model="numpy")


# =============================================================== linear algebra
@njit(**_INL)
def _solve2(a00, a01, a10, a11, b0, b1):
    # LU with partial pivoting in the order of LAPACK getrf/getrs
    if abs(a10) > abs(a00):
        a00, a01, a10, a11 = a10, a11, a00, a01
        b0, b1 = b1, b0
    r00 = 1.0 / a00
    l10 = a10 * r00
    u11 = a11 - l10 * a01
    x1 = (b1 - l10 * b0) / u11
    x0 = (b0 - a01 * x1) * r00
    return x0, x1


@njit(**_INL)
def _ldl(A, dinv, k):
    # A = L diag(d) Lᵀ in place (symmetric positive definite A, lower part read);
    # the diagonal keeps d, dinv = 1 / d
    for j in range(k):
        d = A[j, j]
        for l in range(j):
            d -= A[j, l] * A[j, l] * A[l, l]
        A[j, j] = d
        r = 1.0 / d
        dinv[j] = r
        for i in range(j + 1, k):
            s = A[i, j]
            for l in range(j):
                s -= A[i, l] * A[j, l] * A[l, l]
            A[i, j] = s * r


@njit(**_INL)
def _ldl_solve(A, dinv, X, k, c):
    # solve (L D Lᵀ) X = X in place, X of shape (k, c)
    for col in range(c):
        for i in range(k):
            s = X[i, col]
            for l in range(i):
                s -= A[i, l] * X[l, col]
            X[i, col] = s
        for i in range(k):
            X[i, col] = X[i, col] * dinv[i]
        for i in range(k - 1, -1, -1):
            s = X[i, col]
            for l in range(i + 1, k):
                s -= A[l, i] * X[l, col]
            X[i, col] = s


@njit(**_INL)
def _ldl_solve_vec(A, dinv, x, k):
    for i in range(k):
        s = x[i]
        for l in range(i):
            s -= A[i, l] * x[l]
        x[i] = s
    for i in range(k):
        x[i] = x[i] * dinv[i]
    for i in range(k - 1, -1, -1):
        s = x[i]
        for l in range(i + 1, k):
            s -= A[l, i] * x[l]
        x[i] = s


@njit(**_INL)
def _lu_solve_vec(A, b, k):
    # Gaussian elimination with partial pivoting; A and b are overwritten, b holds x
    for j in range(k):
        p = j
        amax = abs(A[j, j])
        for i in range(j + 1, k):
            if abs(A[i, j]) > amax:
                amax = abs(A[i, j])
                p = i
        if p != j:
            for l in range(k):
                tmp = A[j, l]
                A[j, l] = A[p, l]
                A[p, l] = tmp
            tmp = b[j]
            b[j] = b[p]
            b[p] = tmp
        for i in range(j + 1, k):
            f = A[i, j] / A[j, j]
            for l in range(j + 1, k):
                A[i, l] -= f * A[j, l]
            b[i] -= f * b[j]
    for i in range(k - 1, -1, -1):
        s = b[i]
        for l in range(i + 1, k):
            s -= A[i, l] * b[l]
        b[i] = s / A[i, i]


# ==================================================================== reference
@macro
def _reference(t, rtp, rp, qd, dqd, xd, ud, dud):
    """q_d, x_d = Ψ(q_d), u_d and u̇_d at t (q̇_d too for a trajectory reference).

    A trajectory reference gives q_d, q̇_d, q̈_d: u_d solves q̇_d = R2 u_d and
    u̇_d = (R2ᵀR2)⁻¹R2ᵀ(q̈_d − Ṙ2 u_d).  A chained reference gives x_d, u_d,
    u̇_d and q_d = Ψ⁻¹(x_d).
    """
    if REF_CHAINED:
        rc_chained_state(t, rp, xd)
        rc_chained_input(t, rp, ud)
        rc_chained_input_rate(t, rp, dud)
        rt_from_chained(xd, rtp, qd)
    else:
        ddqd = stack_empty((N,))
        R2 = stack_empty((N, 2))
        dR2 = stack_empty((N, 2))
        rf_position(t, rp, qd)
        rf_velocity(t, rp, dqd)
        rf_acceleration(t, rp, ddqd)
        rt_to_chained(qd, rtp, xd)
        rt_chained_input(qd, dqd, rtp, ud)
        rt_velocity_matrix(qd, rtp, R2)
        rt_velocity_matrix_rate(qd, dqd, rtp, dR2)
        g00 = 0.0
        g01 = 0.0
        g11 = 0.0
        b0 = 0.0
        b1 = 0.0
        for i in range(N):
            ri = ddqd[i] - (dR2[i, 0] * ud[0] + dR2[i, 1] * ud[1])
            g00 += R2[i, 0] * R2[i, 0]
            g01 += R2[i, 0] * R2[i, 1]
            g11 += R2[i, 1] * R2[i, 1]
            b0 += R2[i, 0] * ri
            b1 += R2[i, 1] * ri
        dud[0], dud[1] = _solve2(g00, g01, g01, g11, b0, b1)


@macro
def _ref_position(t, rtp, rp, qd, xd):
    """q_d and x_d at t only."""
    if REF_CHAINED:
        rc_chained_state(t, rp, xd)
        rt_from_chained(xd, rtp, qd)
    else:
        rf_position(t, rp, qd)
        rt_to_chained(qd, rtp, xd)


@macro
def _lambda_d(t, cfg, lam_d):
    """λ_d(t): constant (kind 0), step (1: before, after, t_step) or sinusoid (2: mean, amplitude, Hz)."""
    kind = cfg[O_LDK]
    if kind == 1.0:
        lam_d[0] = cfg[O_LDP] if t < cfg[O_LDP + 2] else cfg[O_LDP + 1]
    elif kind == 2.0:
        lam_d[0] = cfg[O_LDP] + cfg[O_LDP + 1] * math.sin(2 * math.pi * cfg[O_LDP + 2] * t)
    else:
        for k in range(M):
            lam_d[k] = cfg[O_LD + k]


# ============================================================ control law terms
@macro
def _terms(t, q, dq, cfg, cp, tp, rtp, rp, x, xd, qd, dqd, u, ud, us, dus, y, xi, Nv, R2, dR2, Phi, Kd):
    """CascadedAdaptiveController._terms: errors, virtual control (15)-(16), N, Φ, Kd."""
    dud = stack_empty((2,))
    _reference(t, rtp, rp, qd, dqd, xd, ud, dud)
    tr_to_chained(q, tp, x)
    tr_chained_input(q, dq, tp, u)
    tr_velocity_matrix(q, tp, R2)
    tr_velocity_matrix_rate(q, dq, tp, dR2)
    for i in range(N):
        y[i] = x[i] - xd[i]
    k1 = cfg[O_K1]
    KY = 0.0
    for j in range(NY):
        KY += cfg[O_K + j] * y[j + 1]
    us[0] = ud[0] - k1 * y[0]
    us[1] = ud[1] + KY
    KdY = cfg[O_K] * (u[1] - ud[1])
    for j in range(1, NY):
        KdY += cfg[O_K + j] * (u[0] * x[j] - ud[0] * xd[j])
    dus[0] = dud[0] - k1 * (u[0] - ud[0])
    dus[1] = dud[1] + KdY
    xi[0] = u[0] - us[0]
    xi[1] = u[1] - us[1]
    # N = (y1 + Yᵀ P g(x), Yᵀ P B), g = (0, x2, …, x_{n−1}), B = e1
    n1 = y[0]
    py0 = 0.0
    for j in range(NY):
        py0 += cfg[O_P + j] * y[j + 1]
    if cfg[O_IC] != 0.0:
        for i in range(1, NY):
            pyi = 0.0
            for j in range(NY):
                pyi += cfg[O_P + i * NY + j] * y[j + 1]
            n1 += pyi * x[i]
    Nv[0] = n1
    Nv[1] = py0
    # Φ = R2ᵀ Y(q, q̇, R2 u*, R2 u̇* + Ṙ2 u*)
    dqr = stack_empty((N,))
    ddqr = stack_empty((N,))
    for i in range(N):
        dqr[i] = R2[i, 0] * us[0] + R2[i, 1] * us[1]
        ddqr[i] = (R2[i, 0] * dus[0] + R2[i, 1] * dus[1]) + (dR2[i, 0] * us[0] + dR2[i, 1] * us[1])
    Yr = stack_empty((N, P))
    cm_regressor(q, dq, dqr, ddqr, cp, Yr)
    for a in range(2):
        for k in range(P):
            s = 0.0
            for i in range(N):
                s += R2[i, a] * Yr[i, k]
            Phi[a, k] = s
    # Kd = R2ᵀ K_e R2
    KeR = stack_empty((N, 2))
    for i in range(N):
        for b in range(2):
            s = 0.0
            for j in range(N):
                s += cfg[O_KE + i * N + j] * R2[j, b]
            KeR[i, b] = s
    for a in range(2):
        for b in range(2):
            s = 0.0
            for i in range(N):
                s += R2[i, a] * KeR[i, b]
            Kd[a, b] = s


@macro
def _adaptation_rate(cfg, Phi, xi, rate):
    """dβ̂/dt = −Γ⁻¹ Φᵀ ξ."""
    for k in range(P):
        s = 0.0
        for l in range(P):
            s += cfg[O_GI + k * P + l] * (Phi[0, l] * xi[0] + Phi[1, l] * xi[1])
        rate[k] = -s


@macro
def _split(q, beta, cfg, cp, tp, u, dus, Phi, Nv, Kd, xi, R2, tau_m, Mm, lam_hat):
    """_generalised_force_split (τ = τ_m + M λ_c) and, with feed-forward, λ̂."""
    w0 = -Nv[0] - (Kd[0, 0] * xi[0] + Kd[0, 1] * xi[1])
    w1 = -Nv[1] - (Kd[1, 0] * xi[0] + Kd[1, 1] * xi[1])
    pb0 = 0.0
    pb1 = 0.0
    for k in range(P):
        pb0 += Phi[0, k] * beta[k]
        pb1 += Phi[1, k] * beta[k]
    w0 += pb0
    w1 += pb1
    B = stack_empty((N, R))
    cm_input_matrix(q, cp, B)
    if not FC:
        # R2ᵀ B τ = w (solve, or least squares when R ≠ 2)
        A = stack_empty((2, R))
        for a in range(2):
            for j in range(R):
                s = 0.0
                for i in range(N):
                    s += R2[i, a] * B[i, j]
                A[a, j] = s
        if R == 2:
            tau_m[0], tau_m[1] = _solve2(A[0, 0], A[0, 1], A[1, 0], A[1, 1], w0, w1)
        elif R > 2:
            g00 = 0.0
            g01 = 0.0
            g11 = 0.0
            for j in range(R):
                g00 += A[0, j] * A[0, j]
                g01 += A[0, j] * A[1, j]
                g11 += A[1, j] * A[1, j]
            v0, v1 = _solve2(g00, g01, g01, g11, w0, w1)
            for j in range(R):
                tau_m[j] = A[0, j] * v0 + A[1, j] * v1
        else:
            den = 0.0
            num = 0.0
            for a in range(2):
                for j in range(R):
                    den += A[a, j] * A[a, j]
            num = A[0, 0] * w0 + A[1, 0] * w1
            tau_m[0] = num / den
        for k in range(M):
            lam_hat[k] = 0.0
    else:
        # orthogonal split f = R2 a − Jᵀ λ_c with R2ᵀ f = w, τ = B⁺ f
        g00 = 0.0
        g01 = 0.0
        g11 = 0.0
        for i in range(N):
            g00 += R2[i, 0] * R2[i, 0]
            g01 += R2[i, 0] * R2[i, 1]
            g11 += R2[i, 1] * R2[i, 1]
        a0, a1 = _solve2(g00, g01, g01, g11, w0, w1)
        fm = stack_empty((N,))
        for i in range(N):
            fm[i] = R2[i, 0] * a0 + R2[i, 1] * a1
        J = stack_empty((M, N))
        cm_constraint_matrix(q, cp, J)
        if R <= N:
            # B⁺ = (BᵀB)⁻¹ Bᵀ
            G = stack_empty((R, R))
            for i in range(R):
                for j in range(R):
                    s = 0.0
                    for l in range(N):
                        s += B[l, i] * B[l, j]
                    G[i, j] = s
            Gi = stack_empty((R,))
            _ldl(G, Gi, R)
            X = stack_empty((R, M1))
            for j in range(R):
                s = 0.0
                for l in range(N):
                    s += B[l, j] * fm[l]
                X[j, 0] = s
                for k in range(M):
                    s = 0.0
                    for l in range(N):
                        s += B[l, j] * J[k, l]
                    X[j, 1 + k] = s
            _ldl_solve(G, Gi, X, R, 1 + M)
            for j in range(R):
                tau_m[j] = X[j, 0]
                for k in range(M):
                    Mm[j, k] = -X[j, 1 + k]
        else:
            # B⁺ = Bᵀ (BBᵀ)⁻¹
            G = stack_empty((N, N))
            for i in range(N):
                for j in range(N):
                    s = 0.0
                    for l in range(R):
                        s += B[i, l] * B[j, l]
                    G[i, j] = s
            Gi = stack_empty((N,))
            _ldl(G, Gi, N)
            X = stack_empty((N, M1))
            for i in range(N):
                X[i, 0] = fm[i]
                for k in range(M):
                    X[i, 1 + k] = J[k, i]
            _ldl_solve(G, Gi, X, N, 1 + M)
            for j in range(R):
                s = 0.0
                for i in range(N):
                    s += B[i, j] * X[i, 0]
                tau_m[j] = s
                for k in range(M):
                    s = 0.0
                    for i in range(N):
                        s += B[i, j] * X[i, 1 + k]
                    Mm[j, k] = -s
        if cfg[O_FF] != 0.0:
            # λ̂ = −(J Jᵀ)⁻¹ J (B τ_m − Y(q, R2u, R2u, R2 u̇* + Ṙ2(q, R2u) u) β̂)
            v = stack_empty((N,))
            for i in range(N):
                v[i] = R2[i, 0] * u[0] + R2[i, 1] * u[1]
            dR2v = stack_empty((N, 2))
            tr_velocity_matrix_rate(q, v, tp, dR2v)
            acc = stack_empty((N,))
            for i in range(N):
                acc[i] = (R2[i, 0] * dus[0] + R2[i, 1] * dus[1]) + (dR2v[i, 0] * u[0] + dR2v[i, 1] * u[1])
            Yf = stack_empty((N, P))
            cm_regressor(q, v, v, acc, cp, Yf)
            bt = stack_empty((N,))
            for i in range(N):
                s = 0.0
                for j in range(R):
                    s += B[i, j] * tau_m[j]
                s2 = 0.0
                for k in range(P):
                    s2 += Yf[i, k] * beta[k]
                bt[i] = s - s2
            JJ = stack_empty((M, M))
            for k in range(M):
                for l in range(M):
                    s = 0.0
                    for i in range(N):
                        s += J[k, i] * J[l, i]
                    JJ[k, l] = s
                s = 0.0
                for i in range(N):
                    s += J[k, i] * bt[i]
                lam_hat[k] = s
            _lu_solve_vec(JJ, lam_hat, M)
            for k in range(M):
                lam_hat[k] = -lam_hat[k]
        else:
            for k in range(M):
                lam_hat[k] = 0.0


# ======================================================================== plant
@macro
def _unpack(cfg, pp, cp, tp, rtp, rp):
    """Copy the kernel parameter vectors out of cfg into stack arrays."""
    for i in range(LPP):
        pp[i] = cfg[O_PP + i]
    for i in range(LCP):
        cp[i] = cfg[O_CP + i]
    for i in range(LTP):
        tp[i] = cfg[O_TP + i]
    for i in range(LRTP):
        rtp[i] = cfg[O_RTP + i]
    for i in range(LRP):
        rp[i] = cfg[O_RP + i]


@macro
def _plant_prepare(q, dq, pp, stab, Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp):
    """Factor the KKT system of (1)-(2) through its Schur complement S = J D⁻¹ Jᵀ."""
    pl_mass_matrix(q, pp, Dl)
    _ldl(Dl, Di, N)
    pl_constraint_matrix(q, pp, J)
    C = stack_empty((N, N))
    pl_coriolis_matrix(q, dq, pp, C)
    G = stack_empty((N,))
    pl_gravity(q, pp, G)
    for i in range(N):
        s = 0.0
        for j in range(N):
            s += C[i, j] * dq[j]
        hv[i] = s + G[i]
    dr = stack_empty((M,))
    pl_constraint_drift(q, dq, pp, dr)
    for k in range(M):
        rb[k] = -dr[k]
        if stab != 0.0:
            s = 0.0
            for j in range(N):
                s += J[k, j] * dq[j]
            rb[k] -= stab * s
    for i in range(N):
        for k in range(M):
            DiJt[i, k] = J[k, i]
    _ldl_solve(Dl, Di, DiJt, N, M)
    for k in range(M):
        for l in range(M):
            s = 0.0
            for i in range(N):
                s += J[k, i] * DiJt[i, l]
            Sl[k, l] = s
    _ldl(Sl, Si, M)
    pl_input_matrix(q, pp, Bp)


@macro
def _plant_solve(tau, Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp, ddq, lam):
    """q̈, λ from D q̈ − Jᵀλ = Bτ − C q̇ − G, J q̈ = −J̇ q̇ (− α J q̇)."""
    F = stack_empty((N,))
    for i in range(N):
        s = 0.0
        for j in range(R):
            s += Bp[i, j] * tau[j]
        F[i] = s - hv[i]
    _ldl_solve_vec(Dl, Di, F, N)
    for k in range(M):
        s = rb[k]
        for i in range(N):
            s -= J[k, i] * F[i]
        lam[k] = s
    _ldl_solve_vec(Sl, Si, lam, M)
    for i in range(N):
        s = F[i]
        for k in range(M):
            s += DiJt[i, k] * lam[k]
        ddq[i] = s


@macro
def _closed_loop(t, q, dq, beta, cfg, pp, cp, tp, rtp, rp, tau, ddq, lam, lam_c, rate, y, xi, qd, xd):
    """closed_loop_step: control law, adaptive law, exact force loop, plant."""
    x = stack_empty((N,))
    dqd = stack_empty((N,))
    u = stack_empty((2,))
    ud = stack_empty((2,))
    us = stack_empty((2,))
    dus = stack_empty((2,))
    Nv = stack_empty((2,))
    R2 = stack_empty((N, 2))
    dR2 = stack_empty((N, 2))
    Phi = stack_empty((2, P))
    Kd = stack_empty((2, 2))
    _terms(t, q, dq, cfg, cp, tp, rtp, rp, x, xd, qd, dqd, u, ud, us, dus, y, xi, Nv, R2, dR2, Phi, Kd)
    _adaptation_rate(cfg, Phi, xi, rate)
    tau_m = stack_empty((R,))
    Mm = stack_empty((R, M))
    lam_hat = stack_empty((M,))
    _split(q, beta, cfg, cp, tp, u, dus, Phi, Nv, Kd, xi, R2, tau_m, Mm, lam_hat)
    Dl = stack_empty((N, N))
    Di = stack_empty((N,))
    J = stack_empty((M, N))
    DiJt = stack_empty((N, M))
    Sl = stack_empty((M, M))
    Si = stack_empty((M,))
    hv = stack_empty((N,))
    rb = stack_empty((M,))
    Bp = stack_empty((N, R))
    _plant_prepare(q, dq, pp, cfg[O_STAB], Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp)
    if not FC:
        for j in range(R):
            tau[j] = tau_m[j]
        for k in range(M):
            lam_c[k] = 0.0
        _plant_solve(tau, Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp, ddq, lam)
    else:
        # λ_c = c0 − K_λ λ with c0 = λ_d − K_λ (0 − λ_d) (− λ̂); λ is affine in λ_c
        c0 = stack_empty((M,))
        ld = stack_empty((M,))
        _lambda_d(t, cfg, ld)
        for k in range(M):
            s = 0.0
            for l in range(M):
                s += cfg[O_KL + k * M + l] * (0.0 - ld[l])
            c0[k] = ld[k] - s - lam_hat[k]
        lam_m = stack_empty((M,))
        _plant_solve(tau_m, Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp, ddq, lam_m)
        # ∂λ/∂τ = −S⁻¹ J D⁻¹ B
        X = stack_empty((N, R))
        for i in range(N):
            for j in range(R):
                X[i, j] = Bp[i, j]
        _ldl_solve(Dl, Di, X, N, R)
        sens = stack_empty((M, R))
        for k in range(M):
            for j in range(R):
                s = 0.0
                for i in range(N):
                    s += J[k, i] * X[i, j]
                sens[k, j] = s
        _ldl_solve(Sl, Si, sens, M, R)
        Sm = stack_empty((M, M))
        for k in range(M):
            for l in range(M):
                s = 0.0
                for j in range(R):
                    s += sens[k, j] * Mm[j, l]
                Sm[k, l] = -s
        A = stack_empty((M, M))
        b = stack_empty((M,))
        for k in range(M):
            s = 0.0
            for l in range(M):
                s2 = 0.0
                for j in range(M):
                    s2 += Sm[k, j] * cfg[O_KL + j * M + l]
                A[k, l] = s2 + (1.0 if k == l else 0.0)
                s += Sm[k, l] * c0[l]
            b[k] = lam_m[k] + s
        _lu_solve_vec(A, b, M)
        for k in range(M):
            s = 0.0
            for l in range(M):
                s += cfg[O_KL + k * M + l] * b[l]
            lam_c[k] = c0[k] - s
        for j in range(R):
            s = 0.0
            for k in range(M):
                s += Mm[j, k] * lam_c[k]
            tau[j] = tau_m[j] + s
        _plant_solve(tau, Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp, ddq, lam)


# ============================================================== compiled faces
@njit(error_model="numpy", cache=CACHE, fastmath=FASTMATH)
def rhs(t, z, cfg, dz, aux):
    """ż = (q̇, q̈, dβ̂/dt) of the continuous closed loop at (t, z).

    aux receives (max|τ|, position error, τ, λ, λ_c, y, ξ, q_d, x_d) (layout
    A_*).  Returns False when ż is not finite.
    """
    pp = stack_empty((LPP,))
    cp = stack_empty((LCP,))
    tp = stack_empty((LTP,))
    rtp = stack_empty((LRTP,))
    rp = stack_empty((LRP,))
    _unpack(cfg, pp, cp, tp, rtp, rp)
    q = stack_empty((N,))
    dq = stack_empty((N,))
    beta = stack_empty((P,))
    for i in range(N):
        q[i] = z[i]
        dq[i] = z[N + i]
    for k in range(P):
        beta[k] = z[2 * N + k]
    tau = stack_empty((R,))
    ddq = stack_empty((N,))
    lam = stack_empty((M,))
    lam_c = stack_empty((M,))
    rate = stack_empty((P,))
    y = stack_empty((N,))
    xi = stack_empty((2,))
    qd = stack_empty((N,))
    xd = stack_empty((N,))
    _closed_loop(t, q, dq, beta, cfg, pp, cp, tp, rtp, rp, tau, ddq, lam, lam_c, rate, y, xi, qd, xd)
    peak = 0.0
    for j in range(R):
        a = abs(tau[j])
        if a > peak:
            peak = a
        aux[A_TAU + j] = tau[j]
    ex = q[0] - qd[0]
    ey = q[1] - qd[1]
    aux[0] = peak
    aux[1] = math.sqrt(ex * ex + ey * ey)
    for k in range(M):
        aux[A_LAM + k] = lam[k]
        aux[A_LAMC + k] = lam_c[k]
    for i in range(N):
        aux[A_Y + i] = y[i]
        aux[A_QD + i] = qd[i]
        aux[A_XD + i] = xd[i]
    aux[A_XI] = xi[0]
    aux[A_XI + 1] = xi[1]
    ok = True
    for i in range(N):
        dz[i] = dq[i]
        dz[N + i] = ddq[i]
        if not (math.isfinite(dq[i]) and math.isfinite(ddq[i])):
            ok = False
    for k in range(P):
        dz[2 * N + k] = rate[k]
        if not math.isfinite(rate[k]):
            ok = False
    return ok


@njit(error_model="numpy", cache=CACHE, fastmath=FASTMATH)
def plant_accel(q, dq, tau, cfg, ddq, lam):
    """q̈ and λ of the true plant under τ."""
    pp = stack_empty((LPP,))
    for i in range(LPP):
        pp[i] = cfg[O_PP + i]
    Dl = stack_empty((N, N))
    Di = stack_empty((N,))
    J = stack_empty((M, N))
    DiJt = stack_empty((N, M))
    Sl = stack_empty((M, M))
    Si = stack_empty((M,))
    hv = stack_empty((N,))
    rb = stack_empty((M,))
    Bp = stack_empty((N, R))
    _plant_prepare(q, dq, pp, cfg[O_STAB], Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp)
    _plant_solve(tau, Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp, ddq, lam)


@njit(error_model="numpy", cache=CACHE, fastmath=FASTMATH)
def output_row(t, z, tau_applied, use_tau, cfg, row):
    """Everything SimulationResult records at one instant (layout W_*)."""
    dz = stack_empty((NZ,))
    aux = stack_empty((NAUX,))
    rhs(t, z, cfg, dz, aux)
    q = stack_empty((N,))
    dq = stack_empty((N,))
    for i in range(N):
        q[i] = z[i]
        dq[i] = z[N + i]
    ddq = stack_empty((N,))
    lam = stack_empty((M,))
    tau = stack_empty((R,))
    for i in range(N):
        ddq[i] = dz[N + i]
    for k in range(M):
        lam[k] = aux[A_LAM + k]
    for j in range(R):
        tau[j] = aux[A_TAU + j]
    if use_tau:
        for j in range(R):
            tau[j] = tau_applied[j]
        plant_accel(q, dq, tau, cfg, ddq, lam)
    for j in range(R):
        row[W_TAU + j] = tau[j]
    ld = stack_empty((M,))
    _lambda_d(t, cfg, ld)
    for k in range(M):
        row[W_LAM + k] = lam[k]
        row[W_LAMD + k] = ld[k]
        row[W_LAMC + k] = aux[A_LAMC + k]
    for i in range(N):
        row[W_Y + i] = aux[A_Y + i]
        row[W_QD + i] = aux[A_QD + i]
        row[W_XD + i] = aux[A_XD + i]
        row[W_DDQ + i] = ddq[i]
    row[W_XI] = aux[A_XI]
    row[W_XI + 1] = aux[A_XI + 1]
    for k in range(P):
        row[W_RATE + k] = dz[2 * N + k]
    # V (23) with the true D3 = R2ᵀ D R2 and β̃ = β − β̂
    pp = stack_empty((LPP,))
    cp = stack_empty((LCP,))
    tp = stack_empty((LTP,))
    rtp = stack_empty((LRTP,))
    rp = stack_empty((LRP,))
    _unpack(cfg, pp, cp, tp, rtp, rp)
    R2 = stack_empty((N, 2))
    tr_velocity_matrix(q, tp, R2)
    D = stack_empty((N, N))
    pl_mass_matrix(q, pp, D)
    y0 = aux[A_Y]
    V = 0.5 * y0 * y0
    for i in range(NY):
        s = 0.0
        for j in range(NY):
            s += cfg[O_P + i * NY + j] * aux[A_Y + 1 + j]
        V += 0.5 * aux[A_Y + 1 + i] * s
    for a in range(2):
        for b in range(2):
            s = 0.0
            for i in range(N):
                s2 = 0.0
                for j in range(N):
                    s2 += D[i, j] * R2[j, b]
                s += R2[i, a] * s2
            V += 0.5 * aux[A_XI + a] * s * aux[A_XI + b]
    for k in range(P):
        s = 0.0
        for l in range(P):
            s += cfg[O_G + k * P + l] * (cfg[O_BT + l] - z[2 * N + l])
        V += 0.5 * (cfg[O_BT + k] - z[2 * N + k]) * s
    row[W_V] = V
    J = stack_empty((M, N))
    pl_constraint_matrix(q, pp, J)
    for k in range(M):
        s = 0.0
        for j in range(N):
            s += J[k, j] * dq[j]
        row[W_RES + k] = s


@njit(error_model="numpy", cache=CACHE)
def outputs_many(ts, Z, cfg_row, TAU, use_tau, OUT):
    """output_row at every (ts[i], Z[i]); TAU[i] is the applied input when use_tau."""
    cfg = stack_empty((NCFG,))
    for i in range(NCFG):
        cfg[i] = cfg_row[i]
    for i in range(ts.shape[0]):
        output_row(ts[i], Z[i], TAU[i], use_tau, cfg, OUT[i])


@njit(error_model="numpy", cache=CACHE)
def rhs_many(ts, Z, cfg_row, DZ, AUX):
    """rhs at every (ts[i], Z[i]) (testing face); False if any ż is not finite."""
    cfg = stack_empty((NCFG,))
    for i in range(NCFG):
        cfg[i] = cfg_row[i]
    ok = True
    for i in range(ts.shape[0]):
        if not rhs(ts[i], Z[i], cfg, DZ[i], AUX[i]):
            ok = False
    return ok


@njit(error_model="numpy", cache=CACHE)
def rhs_repeat(n, t, z, cfg_row, dz):
    """n evaluations of rhs at (t, z + small drift) (benchmarking face)."""
    cfg = stack_empty((NCFG,))
    for i in range(NCFG):
        cfg[i] = cfg_row[i]
    aux = stack_empty((NAUX,))
    zz = stack_empty((NZ,))
    for i in range(NZ):
        zz[i] = z[i]
    acc = 0.0
    for it in range(n):
        zz[0] = z[0] + 1e-12 * it
        rhs(t, zz, cfg, dz, aux)
        acc += dz[N]
    return acc


# ==================================================================== real time
@njit(error_model="numpy", cache=CACHE, fastmath=FASTMATH)
def _rt_law(t, q, dq, lam_meas, has_lam, state, cfg, tau, lam_c):
    """RealTimeController.update: trapezoidal β̂ update, τ with the measured λ.

    state = (has_last, t_last, rate_last (P), β̂ (P)).  Returns 0, or 1 / 2
    when q / q̇ is not finite, 3 when t does not increase (state untouched).
    """
    for i in range(N):
        if not math.isfinite(q[i]):
            return 1
    for i in range(N):
        if not math.isfinite(dq[i]):
            return 2
    if state[0] != 0.0 and not (t - state[1] > 0.0):
        return 3
    pp = stack_empty((LPP,))
    cp = stack_empty((LCP,))
    tp = stack_empty((LTP,))
    rtp = stack_empty((LRTP,))
    rp = stack_empty((LRP,))
    _unpack(cfg, pp, cp, tp, rtp, rp)
    x = stack_empty((N,))
    xd = stack_empty((N,))
    qd = stack_empty((N,))
    dqd = stack_empty((N,))
    u = stack_empty((2,))
    ud = stack_empty((2,))
    us = stack_empty((2,))
    dus = stack_empty((2,))
    y = stack_empty((N,))
    xi = stack_empty((2,))
    Nv = stack_empty((2,))
    R2 = stack_empty((N, 2))
    dR2 = stack_empty((N, 2))
    Phi = stack_empty((2, P))
    Kd = stack_empty((2, 2))
    _terms(t, q, dq, cfg, cp, tp, rtp, rp, x, xd, qd, dqd, u, ud, us, dus, y, xi, Nv, R2, dR2, Phi, Kd)
    rate = stack_empty((P,))
    _adaptation_rate(cfg, Phi, xi, rate)
    if state[0] != 0.0:
        dt = t - state[1]
        for k in range(P):
            state[2 + P + k] = state[2 + P + k] + 0.5 * dt * (state[2 + k] + rate[k])
    state[0] = 1.0
    state[1] = t
    for k in range(P):
        state[2 + k] = rate[k]
    beta = stack_empty((P,))
    for k in range(P):
        beta[k] = state[2 + P + k]
    tau_m = stack_empty((R,))
    Mm = stack_empty((R, M))
    lam_hat = stack_empty((M,))
    _split(q, beta, cfg, cp, tp, u, dus, Phi, Nv, Kd, xi, R2, tau_m, Mm, lam_hat)
    if not FC:
        for j in range(R):
            tau[j] = tau_m[j]
        for k in range(M):
            lam_c[k] = 0.0
        return 0
    # λ_c = λ_d − K_λ (λ − λ_d) (− λ̂), λ = λ_d when not measured
    ld = stack_empty((M,))
    _lambda_d(t, cfg, ld)
    for k in range(M):
        s = 0.0
        for l in range(M):
            lm = lam_meas[l] if has_lam else ld[l]
            s += cfg[O_KL + k * M + l] * (lm - ld[l])
        lam_c[k] = ld[k] - s - lam_hat[k]
    for j in range(R):
        s = 0.0
        for k in range(M):
            s += Mm[j, k] * lam_c[k]
        tau[j] = tau_m[j] + s
    return 0


@njit(error_model="numpy", cache=CACHE)
def rt_update(t, q, dq, lam, has_lam, state, cfg, tau, lam_c):
    """The compiled RealTimeController.update (see _rt_law for the codes); λ_c into lam_c."""
    return _rt_law(t, q, dq, lam, has_lam, state, cfg, tau, lam_c)


# =========================================================== sampled-data (ZOH)
@njit(error_model="numpy", cache=CACHE)
def zoh(n_steps, hc, sub, rec_every, bound, z0, cfg_row, rec_t, rec_z, rec_tau, rec_lamc, res):
    """_simulate_zoh: the real-time law at 1/hc Hz, τ held, RK4 substeps, λ of the previous sample."""
    cfg = stack_empty((NCFG,))
    for i in range(NCFG):
        cfg[i] = cfg_row[i]
    q = stack_empty((N,))
    dq = stack_empty((N,))
    for i in range(N):
        q[i] = z0[i]
        dq[i] = z0[N + i]
    state = stack_empty((NSTATE,))
    state[0] = 0.0
    state[1] = 0.0
    for k in range(P):
        state[2 + k] = 0.0
        state[2 + P + k] = z0[2 * N + k]
    lam = stack_empty((M,))
    for k in range(M):
        lam[k] = 0.0
    has_lam = False
    tau = stack_empty((R,))
    lamc = stack_empty((M,))
    dt = hc / sub
    k1q = stack_empty((N,))
    k1v = stack_empty((N,))
    k2q = stack_empty((N,))
    k2v = stack_empty((N,))
    k3q = stack_empty((N,))
    k3v = stack_empty((N,))
    k4q = stack_empty((N,))
    k4v = stack_empty((N,))
    qt = stack_empty((N,))
    vt = stack_empty((N,))
    lam_s = stack_empty((M,))
    status = S_SUCCESS
    detail = 0
    ir = 0
    t = 0.0
    t_end = 0.0
    for k in range(n_steps + 1):
        t = k * hc
        code = _rt_law(t, q, dq, lam, has_lam, state, cfg, tau, lamc)
        if code != 0:
            status = S_CONTROLLER
            detail = code
            t_end = t
            break
        t_end = t
        if k % rec_every == 0 or k == n_steps:
            rec_t[ir] = t
            for i in range(N):
                rec_z[ir, i] = q[i]
                rec_z[ir, N + i] = dq[i]
            for kk in range(P):
                rec_z[ir, 2 * N + kk] = state[2 + P + kk]
            for j in range(R):
                rec_tau[ir, j] = tau[j]
            for kk in range(M):
                rec_lamc[ir, kk] = lamc[kk]
            ir += 1
        if k == n_steps:
            break
        for _s in range(sub):
            for i in range(N):
                k1q[i] = dq[i]
            plant_accel(q, dq, tau, cfg, k1v, lam_s)
            for i in range(N):
                qt[i] = q[i] + 0.5 * dt * k1q[i]
                vt[i] = dq[i] + 0.5 * dt * k1v[i]
            for i in range(N):
                k2q[i] = vt[i]
            plant_accel(qt, vt, tau, cfg, k2v, lam_s)
            for i in range(N):
                qt[i] = q[i] + 0.5 * dt * k2q[i]
                vt[i] = dq[i] + 0.5 * dt * k2v[i]
            for i in range(N):
                k3q[i] = vt[i]
            plant_accel(qt, vt, tau, cfg, k3v, lam_s)
            for i in range(N):
                qt[i] = q[i] + dt * k3q[i]
                vt[i] = dq[i] + dt * k3v[i]
            for i in range(N):
                k4q[i] = vt[i]
            plant_accel(qt, vt, tau, cfg, k4v, lam_s)
            for i in range(N):
                q[i] = q[i] + dt / 6.0 * (k1q[i] + 2 * k2q[i] + 2 * k3q[i] + k4q[i])
                dq[i] = dq[i] + dt / 6.0 * (k1v[i] + 2 * k2v[i] + 2 * k3v[i] + k4v[i])
        plant_accel(q, dq, tau, cfg, k1v, lam)
        has_lam = True
        big = 0.0
        finite = True
        for i in range(N):
            if not (math.isfinite(q[i]) and math.isfinite(dq[i])):
                finite = False
            big = max(big, abs(q[i]), abs(dq[i]))
        if not finite or big > bound:
            status = S_DIVERGED
            t_end = t + hc
            break
    res[0] = status
    res[1] = t_end
    res[2] = 0.0
    res[3] = n_steps
    res[10] = ir
    res[11] = detail
    return status


# ================================================================= metrics
@njit(inline="always", error_model="numpy")
def _track(peak, above, settle, tm, a0, a1, thr):
    if a0 > peak:
        peak = a0
    if a1 > thr:
        above = True
    elif above:
        settle = tm
        above = False
    return peak, above, settle


@macro
def _final_errors(t, z, cfg, res):
    """Final position, heading and chained errors at (t, z) into res[7:10]."""
    tp = stack_empty((LTP,))
    rtp = stack_empty((LRTP,))
    rp = stack_empty((LRP,))
    for i in range(LTP):
        tp[i] = cfg[O_TP + i]
    for i in range(LRTP):
        rtp[i] = cfg[O_RTP + i]
    for i in range(LRP):
        rp[i] = cfg[O_RP + i]
    q = stack_empty((N,))
    for i in range(N):
        q[i] = z[i]
    qd = stack_empty((N,))
    x = stack_empty((N,))
    xd = stack_empty((N,))
    _ref_position(t, rtp, rp, qd, xd)
    tr_to_chained(q, tp, x)
    ce = 0.0
    for i in range(N):
        ce += (x[i] - xd[i]) * (x[i] - xd[i])
    res[7] = math.hypot(q[0] - qd[0], q[1] - qd[1])
    res[8] = abs((q[2] - qd[2] + np.pi) % (2 * np.pi) - np.pi)
    res[9] = math.sqrt(ce)
'''

#: One adaptive explicit Runge–Kutta integrator; __M__ is the method tag and
#: the __BLOCK__ markers are replaced by method-specific code.
ERK_SKELETON = r'''
@njit(error_model="numpy", cache=CACHE)
def integrate___M__(t_final, z0, cfg_row, rtol, atol, max_step, first_step, max_steps, bound, thr, rec_t, rec_z, met_t, res, zf):
    """Adaptive __M__ as scipy's solve_ivp on [0, t_final]; records, metrics, status in res."""
    cfg = stack_empty((NCFG,))
    for i in range(NCFG):
        cfg[i] = cfg_row[i]
    K = stack_empty((NK___M__, NZ))
    y = stack_empty((NZ,))
    yold = stack_empty((NZ,))
    ynew = stack_empty((NZ,))
    ytmp = stack_empty((NZ,))
    f = stack_empty((NZ,))
    fs = stack_empty((NZ,))
    zg = stack_empty((NZ,))
    aux = stack_empty((NAUX,))
    aux2 = stack_empty((NAUX,))
    __DENSE_DECL__
    nrec = rec_t.shape[0]
    nmet = met_t.shape[0]
    use_grid = nmet > 0
    t = 0.0
    for i in range(NZ):
        y[i] = z0[i]
    nfev = 0
    nstep = 0
    nrej = 0
    status = S_SUCCESS
    peak = 0.0
    above = False
    settle = 0.0
    h_prev = 0.0
    t_old = 0.0
    ok = rhs(t, y, cfg, f, aux)
    nfev += 1
    ir = 0
    while ir < nrec and rec_t[ir] <= t:
        for i in range(NZ):
            rec_z[ir, i] = y[i]
        ir += 1
    im = 0
    if use_grid:
        while im < nmet and met_t[im] <= t:
            peak, above, settle = _track(peak, above, settle, met_t[im], aux[0], aux[1], thr)
            im += 1
    else:
        peak, above, settle = _track(peak, above, settle, t, aux[0], aux[1], thr)
    if not ok:
        status = S_NONFINITE
    h_abs = first_step
    if status == S_SUCCESS and not (first_step > 0.0):
        # scipy.integrate._ivp.common.select_initial_step
        d0 = 0.0
        d1 = 0.0
        for i in range(NZ):
            sc = atol + abs(y[i]) * rtol
            d0 += (y[i] / sc) ** 2
            d1 += (f[i] / sc) ** 2
        d0 = math.sqrt(d0) / SQRT_NZ
        d1 = math.sqrt(d1) / SQRT_NZ
        if d0 < 1e-5 or d1 < 1e-5:
            h0 = 1e-6
        else:
            h0 = 0.01 * d0 / d1
        h0 = min(h0, t_final)
        for i in range(NZ):
            ytmp[i] = y[i] + h0 * f[i]
        ok = rhs(t + h0, ytmp, cfg, fs, aux2)
        nfev += 1
        if not ok:
            status = S_NONFINITE
        d2 = 0.0
        for i in range(NZ):
            sc = atol + abs(y[i]) * rtol
            d2 += ((fs[i] - f[i]) / sc) ** 2
        d2 = math.sqrt(d2) / SQRT_NZ / h0
        if d1 <= 1e-15 and d2 <= 1e-15:
            h1 = max(1e-6, h0 * 1e-3)
        else:
            h1 = (0.01 / max(d1, d2)) ** (1.0 / (ERR_ORDER___M__ + 1))
        h_abs = min(100 * h0, h1, t_final, max_step)
    while status == S_SUCCESS and t < t_final:
        if nstep >= max_steps:
            status = S_TOO_MANY_STEPS
            break
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        if h_abs > max_step:
            h_abs = max_step
        elif h_abs < min_step:
            h_abs = min_step
        accepted = False
        rejected = False
        h = h_abs
        t_new = t
        while not accepted:
            if h_abs < min_step:
                status = S_STEP_TOO_SMALL
                break
            h = h_abs
            t_new = t + h
            if t_new - t_final > 0:
                t_new = t_final
            h = t_new - t
            h_abs = abs(h)
            for i in range(NZ):
                K[0, i] = f[i]
            __STAGES__
            if not ok:
                status = S_NONFINITE
                break
            __YNEW__
            ok = rhs(t + h, ynew, cfg, K[NS___M__], aux)
            nfev += 1
            if not ok:
                status = S_NONFINITE
                break
            __ERROR_NORM__
            if err < 1:
                if err == 0:
                    factor = MAX_FACTOR
                else:
                    factor = min(MAX_FACTOR, SAFETY * err ** ERR_EXP___M__)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                accepted = True
            else:
                h_abs *= max(MIN_FACTOR, SAFETY * err ** ERR_EXP___M__)
                rejected = True
                nrej += 1
        if status != S_SUCCESS:
            break
        h_prev = h
        t_old = t
        t = t_new
        for i in range(NZ):
            yold[i] = y[i]
            y[i] = ynew[i]
            f[i] = K[NS___M__, i]
        nstep += 1
        if not use_grid:
            peak, above, settle = _track(peak, above, settle, t, aux[0], aux[1], thr)
        if (ir < nrec and rec_t[ir] <= t) or (im < nmet and met_t[im] <= t):
            __DENSE_PREPARE__
            while ir < nrec and rec_t[ir] <= t:
                if rec_t[ir] == t:
                    for i in range(NZ):
                        rec_z[ir, i] = y[i]
                else:
                    xx = (rec_t[ir] - t_old) / h_prev
                    __DENSE_EVAL_REC__
                ir += 1
            while im < nmet and met_t[im] <= t:
                if met_t[im] == t:
                    for i in range(NZ):
                        zg[i] = y[i]
                else:
                    xx = (met_t[im] - t_old) / h_prev
                    __DENSE_EVAL_GRID__
                rhs(met_t[im], zg, cfg, fs, aux2)
                peak, above, settle = _track(peak, above, settle, met_t[im], aux2[0], aux2[1], thr)
                im += 1
        big = 0.0
        for i in range(NZ):
            big = max(big, abs(y[i]))
        if not (big <= bound):
            status = S_DIVERGED
            break
    res[0] = status
    res[1] = t
    res[2] = nfev
    res[3] = nstep
    res[4] = nrej
    res[5] = peak
    res[6] = np.inf if above else settle
    res[10] = ir
    res[11] = 0
    for i in range(NZ):
        zf[i] = y[i]
    _final_errors(t, y, cfg, res)
    return status


@njit(error_model="numpy", cache=CACHE, parallel=True)
def batch___M__(t_final, Z0, CFG, rtol, atol, max_step, first_step, max_steps, bound, thr, rec_t, REC, met_t, RES, ZF):
    """integrate___M__ for every row of Z0 / CFG, in parallel over the numba threads."""
    for i in prange(Z0.shape[0]):
        integrate___M__(t_final, Z0[i], CFG[i], rtol, atol, max_step, first_step, max_steps, bound, thr,
                        rec_t, REC[i], met_t, RES[i], ZF[i])
'''

ERR_NORM_RK = r'''
            ss = 0.0
            for i in range(NZ):
                e = (__ESUM__) * h
                sc = atol + max(abs(y[i]), abs(ynew[i])) * rtol
                rr = e / sc
                ss += rr * rr
            err = math.sqrt(ss) / SQRT_NZ
'''

ERR_NORM_DOP853 = r'''
            s5 = 0.0
            s3 = 0.0
            for i in range(NZ):
                sc = atol + max(abs(y[i]), abs(ynew[i])) * rtol
                e5 = (__E5SUM__) / sc
                e3 = (__E3SUM__) / sc
                s5 += e5 * e5
                s3 += e3 * e3
            if s5 == 0.0 and s3 == 0.0:
                err = 0.0
            else:
                err = abs(h) * s5 / math.sqrt((s5 + 0.01 * s3) * NZ)
'''

DENSE_RK = {
    "decl": "Q = stack_empty((NZ, NP___M__))",
    "prepare": r'''
            for i in range(NZ):
                for kk in range(NP___M__):
                    acc = 0.0
                    for j in range(NS___M__ + 1):
                        acc += K[j, i] * P___M__[j, kk]
                    Q[i, kk] = acc
''',
    "eval": r'''
                    for i in range(NZ):
                        pw = xx
                        acc = 0.0
                        for kk in range(NP___M__):
                            acc += Q[i, kk] * pw
                            pw *= xx
                        __OUT__ = h_prev * acc + yold[i]
''',
}

DENSE_DOP853 = {
    "decl": "F = stack_empty((7, NZ))",
    "prepare": r'''
            for s in range(NS___M__ + 1, NK___M__):
                for i in range(NZ):
                    acc = 0.0
                    for j in range(s):
                        acc += K[j, i] * A___M__[s, j]
                    ytmp[i] = yold[i] + acc * h_prev
                ok2 = rhs(t_old + C___M__[s] * h_prev, ytmp, cfg, K[s], aux2)
                nfev += 1
                if not ok2:
                    status = S_NONFINITE
            for i in range(NZ):
                dy = y[i] - yold[i]
                F[0, i] = dy
                F[1, i] = h_prev * K[0, i] - dy
                F[2, i] = 2 * dy - h_prev * (f[i] + K[0, i])
                for kk in range(4):
                    acc = 0.0
                    for j in range(NK___M__):
                        acc += D___M__[kk, j] * K[j, i]
                    F[3 + kk, i] = h_prev * acc
            if status != S_SUCCESS:
                break
''',
    "eval": r'''
                    for i in range(NZ):
                        acc = 0.0
                        for kk in range(7):
                            acc += F[6 - kk, i]
                            if kk % 2 == 0:
                                acc *= xx
                            else:
                                acc *= 1 - xx
                        __OUT__ = acc + yold[i]
''',
}
