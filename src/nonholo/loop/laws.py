"""Which law the loop runs: a controller block's (``k.H_CONTROL``), the paper's (``k.CTRL == 0``) or a baseline's kinematic part (:mod:`.kanayama`).

Both fill the same terms (velocity, virtual control and its rate, the error
ξ, the coupling N, the velocity matrix, Φ and the damping), so the paper's
adaptation rate and torque split finish either law.
"""

from __future__ import annotations

from .kanayama import kanayama_terms, reference_accelerations
from .law import adaptation_rate, control_terms, reference_chained
from .stack import stack_empty
from .torque_split import force_split

__all__ = ["CTRL_PAPER", "CTRL_KANAYAMA", "law_terms", "law_at_estimates"]

#: ``k.CTRL`` of the paper's law (15), (16), (27).
CTRL_PAPER = 0
#: ``k.CTRL`` of the Kanayama-based baselines (computed torque, Fierro–Lewis, Fukao et al.).
CTRL_KANAYAMA = 1


def law_terms(k, t, q, dq, cfg, cp, tp, rtp, rp, x, xd, qd, dqd, u, ud, us, dus, y, xi, Nv, R2, dR2, Phi, Phi0, Kd):
    """The state-dependent terms of the structure's law (see :func:`nonholo.loop.law.control_terms`).

    For a baseline, u, u*, u̇*, ξ are (v, ω), its command, the command's rate
    and w − w_c, R2 is S(q); y is still the chained error x − x_d (recorded
    for comparison).
    """
    if k.H_CONTROL:  # a controller block's law (nonholo.blocks)
        k.hk_control(t, q, dq, cfg, cp, tp, rtp, rp, x, xd, qd, dqd, u, ud, us, dus, y, xi, Nv, R2, dR2, Phi, Phi0, Kd)
    elif k.CTRL == 0:
        control_terms(k, t, q, dq, cfg, cp, tp, rtp, rp, x, xd, qd, dqd, u, ud, us, dus, y, xi, Nv, R2, dR2, Phi, Phi0, Kd)
    else:
        dud = stack_empty((2,))
        reference_chained(k, t, rtp, rp, qd, dqd, xd, ud, dud)
        ddqd = stack_empty((k.N,))
        reference_accelerations(k, rtp, qd, dqd, ud, dud, ddqd)
        k.tr_to_chained(q, tp, x)
        for i in range(k.N):
            y[i] = x[i] - xd[i]
        kanayama_terms(k, q, dq, cfg, cp, qd, dqd, ddqd, u, us, dus, xi, Nv, R2, dR2, Phi, Phi0, Kd)


def law_at_estimates(k, t, q, dq, beta, pred, cfg, cp, tp, rtp, rp, xd, qd, u, us, dus, y, xi, rate, tau_m, Mm, lam_hat):
    """The law for given β̂: :func:`law_terms`, the adaptation rate and :func:`force_split` (τ = τ_m + Mm λ_c).

    ``pred`` is what the blocks at the adapt hooks add to Φᵀ ξ (composite adaptation's prediction term; read only with one).

    Writes x_d, q_d, u, u*, u̇*, y, ξ, dβ̂/dt, τ_m, Mm and λ̂; the other terms stay in its own scratch.
    """
    x = stack_empty((k.N,))
    dqd = stack_empty((k.N,))
    ud = stack_empty((2,))
    Nv = stack_empty((2,))
    R2 = stack_empty((k.N, 2))
    dR2 = stack_empty((k.N, 2))
    Phi = stack_empty((2, k.P))
    Phi0 = stack_empty((2,))
    Kd = stack_empty((2, 2))
    law_terms(k, t, q, dq, cfg, cp, tp, rtp, rp, x, xd, qd, dqd, u, ud, us, dus, y, xi, Nv, R2, dR2, Phi, Phi0, Kd)
    adaptation_rate(k, cfg, Phi, xi, pred, beta, rate)
    force_split(k, q, beta, cfg, cp, tp, u, dus, Phi, Phi0, Nv, Kd, xi, R2, tau_m, Mm, lam_hat)
