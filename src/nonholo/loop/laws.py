"""Which law the loop runs: a controller block's (``k.H_CONTROL``: a user's, or a baseline's
:class:`~nonholo.loop.kanayama.KanayamaLawBlock`) or the paper's.

Both fill the same terms (velocity, virtual control and its rate, the error
ξ, the coupling N, the velocity matrix, Φ and the damping), so the paper's
adaptation rate and torque split finish either law.
"""

from __future__ import annotations

from .law import adaptation_rate, control_terms
from .stack import stack_empty
from .torque_split import force_split

__all__ = ["law_terms", "law_at_estimates"]


def law_terms(k, t, q, dq, cfg, cp, tp, rtp, rp, x, xd, qd, dqd, u, ud, us, dus, y, xi, Nv, R2, dR2, Phi, Phi0, Kd):
    """The state-dependent terms of the structure's law (see :func:`nonholo.loop.law.control_terms`).

    For a baseline (:func:`nonholo.loop.kanayama.kanayama_control`), u, u*, u̇*, ξ are (v, ω), its command, the
    command's rate and w − w_c, R2 is S(q); y is still the chained error x − x_d (recorded for comparison).
    """
    if k.H_CONTROL:  # a controller block's law (nonholo.blocks)
        k.hk_control(t, q, dq, cfg, cp, tp, rtp, rp, x, xd, qd, dqd, u, ud, us, dus, y, xi, Nv, R2, dR2, Phi, Phi0, Kd)
    else:
        control_terms(k, t, q, dq, cfg, cp, tp, rtp, rp, x, xd, qd, dqd, u, ud, us, dus, y, xi, Nv, R2, dR2, Phi, Phi0, Kd)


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
