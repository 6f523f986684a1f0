"""The recorder of the continuous and the sampled loop, as loop kernels: every derived signal of a run at one instant.

:func:`output_row` evaluates the closed loop (:func:`~nonholo.loop.closed_loop.closed_loop`) at a recorded
(t, z) and writes one row of the outputs (τ, λ, λ_d, λ_c, y, ξ, V, the constraint residual, the desired
trajectory, the natural constraint force, the electric signals, the regressor); :func:`held_input_row`
does the same for a sampled run, whose τ is the held command, not the law's at t.  :func:`lyapunov` is V of
(23), ½ y1² + ½ YᵀPY + ½ ξᵀ D3 ξ + ½ β̃ᵀ Γ β̃ (docs/derivation.md).  :func:`outputs_many` and
:func:`held_outputs_many` fill a run's rows.
"""

from __future__ import annotations

import math

from .closed_loop import rhs
from .electric import electric_energy
from .hooks import block_records, true_beta, true_plant_parameters
from .identification import regressor_row
from .law import unpack_kernel_parameters
from .markers import entry
from .plant import plant_accel
from .stack import stack_empty
from .torque_split import force_desired

__all__ = ["lyapunov", "output_row", "natural_force", "held_input_row", "outputs_many", "held_outputs_many"]


def lyapunov(k, t, cfg, q, pp, tp, y, xi, beta):
    """V of (23): ½ y1² + ½ YᵀPY + ½ ξᵀ D3 ξ + ½ β̃ᵀ Γ β̃ with the true D3 = R2ᵀ D R2 (plant parameters pp) and
    β̃ = β − β̂, β the true plant's at t (:func:`~nonholo.loop.hooks.true_beta`: the plant_parameters hook's)."""
    R2 = stack_empty((k.N, 2))
    k.tr_velocity_matrix(q, tp, R2)
    D = stack_empty((k.N, k.N))
    k.pl_mass_matrix(q, pp, D)
    V = 0.5 * y[0] * y[0]
    for i in range(k.NY):
        s = 0.0
        for j in range(k.NY):
            s += cfg[k.O_P + i * k.NY + j] * y[1 + j]
        V += 0.5 * y[1 + i] * s
    for a in range(2):
        for b in range(2):
            s = 0.0
            for i in range(k.N):
                s2 = 0.0
                for j in range(k.N):
                    s2 += D[i, j] * R2[j, b]
                s += R2[i, a] * s2
            V += 0.5 * xi[a] * s * xi[b]
    if k.H_CONTROL:
        return math.nan  # (23) is the paper's Lyapunov function; a baseline's or a controller block's differs
    if k.H_PLANT_PARAMETERS:
        bt = stack_empty((k.P,))
        true_beta(k, t, cfg, bt)
    else:
        bt = cfg[k.O_BT : k.O_BT + k.P]  # the case's plant's: read in place
    for a in range(k.P):
        s = 0.0
        for b in range(k.P):
            s += cfg[k.O_G + a * k.P + b] * (bt[b] - beta[b])
        V += 0.5 * (bt[a] - beta[a]) * s
    return V


@entry
def output_row(k, t, z, cfg, row):
    """Everything a SimulationResult records at one instant of the continuous loop, at the offsets ``k.W_*``."""
    dz = stack_empty((k.NZ,))
    aux = stack_empty((k.NAUX,))
    rhs(k, t, z, cfg, dz, aux)
    q = stack_empty((k.N,))
    dq = stack_empty((k.N,))
    beta = stack_empty((k.P,))
    for i in range(k.N):
        q[i] = z[i]
        dq[i] = z[k.N + i]
    for j in range(k.P):
        beta[j] = z[2 * k.N + j]
    ddq = stack_empty((k.N,))
    lam = stack_empty((k.M,))
    tau = stack_empty((k.R,))
    for i in range(k.N):
        ddq[i] = dz[k.N + i]
    for a in range(k.M):
        lam[a] = aux[k.A_LAM + a]
    for j in range(k.R):
        tau[j] = aux[k.A_TAU + j]
    ld = stack_empty((k.M,))
    force_desired(k, t, cfg, ld)
    for j in range(k.R):
        row[k.W_TAU + j] = tau[j]
    for a in range(k.M):
        row[k.W_LAM + a] = lam[a]
        row[k.W_LAMD + a] = ld[a]
        row[k.W_LAMC + a] = aux[k.A_LAMC + a]
    y = stack_empty((k.N,))
    xi = stack_empty((2,))
    for i in range(k.N):
        y[i] = aux[k.A_Y + i]
        row[k.W_Y + i] = y[i]
        row[k.W_QD + i] = aux[k.A_QD + i]
        row[k.W_XD + i] = aux[k.A_XD + i]
        row[k.W_DDQ + i] = ddq[i]
    xi[0] = aux[k.A_XI]
    xi[1] = aux[k.A_XI + 1]
    row[k.W_XI] = xi[0]
    row[k.W_XI + 1] = xi[1]
    for j in range(k.P):
        row[k.W_RATE + j] = dz[2 * k.N + j]
    pp = stack_empty((k.LPP,))
    cp = stack_empty((k.LCP,))
    tp = stack_empty((k.LTP,))
    rtp = stack_empty((k.LRTP,))
    rp = stack_empty((k.LRP,))
    unpack_kernel_parameters(k, cfg, pp, cp, tp, rtp, rp)
    true_plant_parameters(k, t, cfg, pp)
    row[k.W_V] = lyapunov(k, t, cfg, q, pp, tp, y, xi, beta)
    phi = stack_empty((k.NPHI,))
    regressor_row(k, t, q, dq, cfg, cp, tp, rtp, rp, phi)
    for j in range(2 * k.P):
        row[k.W_PHI + j] = phi[j]
    natural_force(k, t, q, dq, cfg, row)
    if k.EL:
        for j in range(k.R):
            row[k.W_VOLT + j] = aux[k.A_VOLT + j]
            row[k.W_IREF + j] = aux[k.A_IREF + j]
        row[k.W_VE] = row[k.W_V] + electric_energy(k, cfg, z)
    J = stack_empty((k.M, k.N))
    k.pl_constraint_matrix(q, pp, J)
    for a in range(k.M):
        s = 0.0
        for j in range(k.N):
            s += J[a, j] * dq[j]
        row[k.W_RES + a] = s
    if k.NOUT > k.W_LNAT + k.M:  # the blocks' record columns (loop.block_states)
        block_records(k, t, z, cfg, row)


def natural_force(k, t, q, dq, cfg, row):
    """λ_nat into row[W_LNAT:]: the constraint force of the true plant at (q, q̇) with no commanded input.

    What the motion alone imposes (the conditions' friction and disturbance still act); the force loop can
    only move λ away from it along the directions the inputs reach (−m v ω for the paper's robot, whose
    inputs cannot act along Jᵀ at all).
    """
    zero = stack_empty((k.R,))
    for j in range(k.R):
        zero[j] = 0.0
    ddq = stack_empty((k.N,))
    lam = stack_empty((k.M,))
    plant_accel(k, t, q, dq, zero, cfg, ddq, lam)
    for a in range(k.M):
        row[k.W_LNAT + a] = lam[a]


@entry
def held_input_row(k, t, z, tau_applied, cfg, row):
    """:func:`output_row` of a sampled loop: the plant driven by the held input ``tau_applied`` (τ, q̈, λ replaced).

    With an electric drive the held input is the voltage (recorded as v); τ, q̈ and λ are those of the
    state's currents, as :func:`output_row` computes them.
    """
    output_row(k, t, z, cfg, row)
    if k.EL:
        for j in range(k.R):
            row[k.W_VOLT + j] = tau_applied[j]
    else:
        q = stack_empty((k.N,))
        dq = stack_empty((k.N,))
        for i in range(k.N):
            q[i] = z[i]
            dq[i] = z[k.N + i]
        tau = stack_empty((k.R,))
        for j in range(k.R):
            tau[j] = tau_applied[j]
        ddq = stack_empty((k.N,))
        lam = stack_empty((k.M,))
        plant_accel(k, t, q, dq, tau, cfg, ddq, lam)
        for j in range(k.R):
            row[k.W_TAU + j] = tau[j]
        for a in range(k.M):
            row[k.W_LAM + a] = lam[a]
        for i in range(k.N):
            row[k.W_DDQ + i] = ddq[i]


@entry
def outputs_many(k, ts, Z, cfg, OUT):
    """output_row at every (ts[i], Z[i]) (continuous control)."""
    for i in range(ts.shape[0]):
        output_row(k, ts[i], Z[i], cfg, OUT[i])


@entry
def held_outputs_many(k, ts, Z, cfg, TAU, OUT):
    """held_input_row at every (ts[i], Z[i]) with the held input TAU[i] (sampled control)."""
    for i in range(ts.shape[0]):
        held_input_row(k, ts[i], Z[i], TAU[i], cfg, OUT[i])
