"""Realistic conditions as loop kernels: payload, sensor noise, safeguards (the wheel friction, the input disturbance and
the torque limits are blocks: :mod:`nonholo.loop.wheel_friction`, :mod:`nonholo.loop.disturbance`,
:mod:`nonholo.loop.torque_limits`).

They read the blocks :meth:`nonholo.Conditions.packed` and
:meth:`nonholo.AdaptationSafeguards.packed` write into ``cfg``, and run only
where the structure flags ``k.CD`` / ``k.SG`` are set (the compiled core
drops them otherwise).  The sensor noise is a counter-based generator: a
32-bit integer hash of (seed, sample, channel) turned into a Gaussian by
Box–Muller, so that a sample's noise depends on nothing but its indices (the
same in every backend, every batch chunk and every thread).
"""

from __future__ import annotations

import math

__all__ = [
    "true_parameters",
    "true_beta_offset",
    "measurement_noise",
    "safeguard_rate",
    "project_estimates",
    "saturation_freeze",
]

_MASK32 = 0xFFFFFFFF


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


def mix32(k, x):
    """A 32-bit integer hash (two xor-shift-multiply rounds; every product stays below 2⁶³)."""
    x = ((x >> 16) ^ x) & _MASK32
    x = (x * 0x45D9F3B) & _MASK32
    x = ((x >> 16) ^ x) & _MASK32
    x = (x * 0x45D9F3B) & _MASK32
    return ((x >> 16) ^ x) & _MASK32


def unit_uniform(k, seed, sample, channel):
    """A number in (0, 1) that depends only on (seed, sample, channel)."""
    s = int(seed)
    h = mix32(k, (s & _MASK32) ^ 0x9E3779B9)
    h = mix32(k, h ^ ((s >> 32) & _MASK32))
    h = mix32(k, h ^ (sample & _MASK32))
    h = mix32(k, h ^ ((sample >> 32) & _MASK32))
    h = mix32(k, h ^ (channel & _MASK32))
    return (h + 0.5) / 4294967296.0


def measurement_noise(k, cfg, sample, q, dq, qm, dqm):
    """The measured (q, q̇) at control sample ``sample``: q + n_q, q̇ + n_q̇ with Gaussian n of std NQS, NDS."""
    seed = cfg[k.O_SEED]
    for i in range(k.N):
        for which in range(2):
            ch = 2 * (2 * i + which)
            u1 = unit_uniform(k, seed, sample, ch)
            u2 = unit_uniform(k, seed, sample, ch + 1)
            g = math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
            if which == 0:
                qm[i] = q[i] + cfg[k.O_NQS + i] * g
            else:
                dqm[i] = dq[i] + cfg[k.O_NDS + i] * g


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
