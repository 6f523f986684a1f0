"""The adaptation safeguards as loop kernels (every condition is a block: :mod:`nonholo.loop.wheel_friction`,
:mod:`nonholo.loop.disturbance`, :mod:`nonholo.loop.torque_limits`, :mod:`nonholo.loop.measurement_noise`,
:mod:`nonholo.loop.payload`).

They read the block :meth:`nonholo.AdaptationSafeguards.packed` writes into ``cfg``, and run only where the
structure flag ``k.SG`` is set (the compiled core drops them otherwise); the saturation-aware freeze reads what
the ``limit`` hook reported.
"""

from __future__ import annotations

__all__ = [
    "safeguard_rate",
    "project_estimates",
    "saturation_freeze",
]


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
