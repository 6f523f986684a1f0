"""The true constrained plant (1)–(2) as loop kernels.

q̈ and λ are solved jointly from the equations of motion and the
differentiated constraint (index-1 form) through the Schur complement
S = J D⁻¹ Jᵀ::

    D q̈ − Jᵀ λ = B τ − C q̇ − G,      J q̈ = −J̇ q̇ − α J q̇,

with the plant's own kernels (``k.pl_*``), never the controller's; α is the
plant's Baumgarte gain (0: the exact index-1 model).
"""

from __future__ import annotations

from .hooks import plant_input_offset, true_plant_parameters
from .linalg import ldl_factor, ldl_solve, ldl_solve_vec
from .markers import entry
from .stack import stack_empty

__all__ = ["plant_prepare", "plant_solve", "plant_accel", "force_sensitivity"]


def plant_prepare(k, q, dq, pp, stab, Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp):
    """Factor D and S = J D⁻¹ Jᵀ at (q, q̇); h = C q̇ + G, the constraint right side rb and B."""
    k.pl_mass_matrix(q, pp, Dl)
    ldl_factor(Dl, Di, k.N)
    k.pl_constraint_matrix(q, pp, J)
    C = stack_empty((k.N, k.N))
    k.pl_coriolis_matrix(q, dq, pp, C)
    G = stack_empty((k.N,))
    k.pl_gravity(q, pp, G)
    for i in range(k.N):
        s = 0.0
        for j in range(k.N):
            s += C[i, j] * dq[j]
        hv[i] = s + G[i]
    dr = stack_empty((k.M,))
    k.pl_constraint_drift(q, dq, pp, dr)
    for a in range(k.M):
        rb[a] = -dr[a]
        if stab != 0.0:
            s = 0.0
            for j in range(k.N):
                s += J[a, j] * dq[j]
            rb[a] -= stab * s
    for i in range(k.N):
        for a in range(k.M):
            DiJt[i, a] = J[a, i]
    ldl_solve(Dl, Di, DiJt, k.N, k.M)
    for a in range(k.M):
        for b in range(k.M):
            s = 0.0
            for i in range(k.N):
                s += J[a, i] * DiJt[i, b]
            Sl[a, b] = s
    ldl_factor(Sl, Si, k.M)
    k.pl_input_matrix(q, pp, Bp)


def plant_solve(k, tau, Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp, ddq, lam):
    """q̈ and λ under τ from the factors of :func:`plant_prepare`."""
    F = stack_empty((k.N,))
    for i in range(k.N):
        s = 0.0
        for j in range(k.R):
            s += Bp[i, j] * tau[j]
        F[i] = s - hv[i]
    ldl_solve_vec(Dl, Di, F, k.N)
    for a in range(k.M):
        s = rb[a]
        for i in range(k.N):
            s -= J[a, i] * F[i]
        lam[a] = s
    ldl_solve_vec(Sl, Si, lam, k.M)
    for i in range(k.N):
        s = F[i]
        for a in range(k.M):
            s += DiJt[i, a] * lam[a]
        ddq[i] = s


def force_sensitivity(k, Dl, Di, J, Sl, Si, Bp, sens):
    """∂λ/∂τ = −S⁻¹ J D⁻¹ B into ``sens`` (M × R), with the factors of :func:`plant_prepare`."""
    X = stack_empty((k.N, k.R))
    for i in range(k.N):
        for j in range(k.R):
            X[i, j] = Bp[i, j]
    ldl_solve(Dl, Di, X, k.N, k.R)
    for a in range(k.M):
        for j in range(k.R):
            s = 0.0
            for i in range(k.N):
                s += J[a, i] * X[i, j]
            sens[a, j] = -s
    ldl_solve(Sl, Si, sens, k.M, k.R)


@entry
def plant_accel(k, t, q, dq, tau, cfg, ddq, lam):
    """q̈ and λ of the true plant at t under the applied τ (parameters, α and conditions read from cfg).

    Under the conditions the plant is driven by τ + d(t) − τ_f(ω) and its
    parameters step at the payload time.
    """
    pp = stack_empty((k.LPP,))
    for i in range(k.LPP):
        pp[i] = cfg[k.O_PP + i]
    true_plant_parameters(k, t, cfg, pp)
    Dl = stack_empty((k.N, k.N))
    Di = stack_empty((k.N,))
    J = stack_empty((k.M, k.N))
    DiJt = stack_empty((k.N, k.M))
    Sl = stack_empty((k.M, k.M))
    Si = stack_empty((k.M,))
    hv = stack_empty((k.N,))
    rb = stack_empty((k.M,))
    Bp = stack_empty((k.N, k.R))
    plant_prepare(k, q, dq, pp, cfg[k.O_STAB], Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp)
    tau_p = stack_empty((k.R,))
    for j in range(k.R):
        tau_p[j] = tau[j]
    if k.H_ACTUATE:
        extra = stack_empty((k.R,))
        plant_input_offset(k, t, q, dq, Bp, cfg, extra)
        for j in range(k.R):
            tau_p[j] += extra[j]
    plant_solve(k, tau_p, Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp, ddq, lam)
