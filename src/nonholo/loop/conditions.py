"""Realistic conditions as loop kernels: the payload and the adaptation safeguards (the wheel friction, the input
disturbance, the torque limits and the measurement noise are blocks: :mod:`nonholo.loop.wheel_friction`,
:mod:`nonholo.loop.disturbance`, :mod:`nonholo.loop.torque_limits`, :mod:`nonholo.loop.measurement_noise`).

They read the blocks :meth:`nonholo.Conditions.packed` and
:meth:`nonholo.AdaptationSafeguards.packed` write into ``cfg``, and run only
where the structure flags ``k.CD`` / ``k.SG`` are set (the compiled core
drops them otherwise).  The sensor noise is a counter-based generator: a
32-bit integer hash of (seed, sample, channel) turned into a Gaussian by
Box–Muller, so that a sample's noise depends on nothing but its indices (the
same in every backend, every batch chunk and every thread).
"""

from __future__ import annotations

__all__ = [
    "true_parameters",
    "true_beta_offset",
    "safeguard_rate",
    "project_estimates",
    "saturation_freeze",
]


def true_parameters(k, t, cfg, pp):
    """The true plant's kernel parameters at t into pp: PP, or PP2 from the payload time on."""
    o = k.O_PP
    if t >= cfg[k.O_TPAY]:
        o = k.O_PP2
    for i in range(k.LPP):
        pp[i] = cfg[o + i]


def true_beta_offset(k, t, cfg):
    """Offset in cfg of the true β at t (BT, or BT2 after the payload)."""
    if k.CD and t >= cfg[k.O_TPAY]:
        return k.O_BT2
    return k.O_BT


def safeguard_rate(k, cfg, beta, rate):
    """σ-leakage and box projection of dβ̂/dt in place: rate − σ (β̂ − β̂₀), zeroed where it leaves the box."""
    for a in range(k.P):
        r = rate[a] - cfg[k.O_SGS] * (beta[a] - cfg[k.O_SGB + a])
        if (beta[a] >= cfg[k.O_SGU + a] and r > 0.0) or (beta[a] <= cfg[k.O_SGL + a] and r < 0.0):
            r = 0.0
        rate[a] = r


def project_estimates(k, cfg, beta):
    """Clip β̂ into the projection box in place (the sampled update's projection)."""
    for a in range(k.P):
        if beta[a] > cfg[k.O_SGU + a]:
            beta[a] = cfg[k.O_SGU + a]
        elif beta[a] < cfg[k.O_SGL + a]:
            beta[a] = cfg[k.O_SGL + a]


def saturation_freeze(k, cfg, at, rate):
    """Saturation-aware adaptation (``SGA``): dβ̂/dt = 0 while an input of the applied τ is at its limit (§15): ``at``
    (R,) is what the ``limit`` hook reported (non-zero at a limit)."""
    if cfg[k.O_SGA] != 0.0:
        for j in range(k.R):
            if at[j] != 0.0:
                for a in range(k.P):
                    rate[a] = 0.0
                return
