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
* the force term −Jᵀ λ_c, λ_c = λ_d − K_λ (λ − λ_d) (− λ̂ with feed-forward): the split of the
  generalised force into inputs is :mod:`nonholo.loop.torque_split`.
"""

from __future__ import annotations

import math

from .conditions import safeguard_rate
from .linalg import solve2
from .stack import stack_empty

__all__ = [
    "unpack_kernel_parameters",
    "reference_chained",
    "reference_position",
    "control_terms",
    "adaptation_rate",
    "friction_columns",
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

    With a block at the adapt or the realtime_adapt hook (composite adaptation: its prediction term
    ``pred`` = Wᵀ R (W β̂ − τ_f), C3) ``pred`` joins Φᵀ ξ; it is not read otherwise.
    """
    for a in range(k.P):
        s = 0.0
        for b in range(k.P):
            g = Phi[0, b] * xi[0] + Phi[1, b] * xi[1]
            if k.H_ADAPT or k.H_REALTIME_ADAPT:
                g += pred[b]
            s += cfg[k.O_GI + a * k.P + b] * g
        rate[a] = -s
    if k.SG:
        safeguard_rate(k, cfg, beta, rate)
