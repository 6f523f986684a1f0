"""The real-time law, as loop kernels (the sampled-data loop that calls it is :mod:`nonholo.loop.sampled`).

The real-time face is called at each control instant with the measured
state; it integrates the adaptive law between calls by the trapezoidal rule
(the rate does not depend on β̂, so the rule is explicit) and returns τ to
hold until the next call; under the conditions that τ is rate-limited
(against the previous call's τ) and saturated.  The controller state is
explicit: ``state = (has_last, t_last, rate_last (P), β̂ (P), τ_last (R))``,
continued with an electric drive by the current loop's state (see
:func:`nonholo.loop.structure.electric_sizes`); its face
:func:`realtime_update_electric` takes the measured currents and returns
the voltages.
"""

from __future__ import annotations

import math

from .conditions import project_estimates
from .electric import finite_currents, realtime_voltage
from .identification import implicit_estimate_step
from .law import adaptation_rate, unpack_kernel_parameters
from .laws import law_at_estimates, law_terms
from .linalg import rank2_lost
from .markers import entry
from .stack import stack_empty
from .torque_split import force_input, force_split

__all__ = [
    "RT_OK",
    "RT_BAD_Q",
    "RT_BAD_DQ",
    "RT_TIME",
    "RT_BAD_CURRENT",
    "RT_SINGULAR",
    "RT_MESSAGES",
    "realtime_update",
    "realtime_update_electric",
    "control_law",
]

#: Return codes of :func:`realtime_update`.
RT_OK = 0
RT_BAD_Q = 1
RT_BAD_DQ = 2
RT_TIME = 3
RT_BAD_CURRENT = 4
RT_SINGULAR = 5

#: What each non-zero code of :func:`realtime_update` means.
RT_MESSAGES = {
    RT_BAD_Q: "q is not finite",
    RT_BAD_DQ: "dq is not finite",
    RT_TIME: "t is not finite or does not increase",
    RT_BAD_CURRENT: "the measured current is not finite",
    RT_SINGULAR: "the chained transform is singular at q (R2 loses rank, Assumption 3)",
}


def held_at_limit(k, t, dt, state, cfg):
    """Whether the input held since the last call (the state's τ_last, already limited) has an input at its limit: what
    the ``limit`` hook reports for it (it leaves an input that is within its limits unchanged)."""
    held = stack_empty((k.R,))
    tau = stack_empty((k.R,))
    at = stack_empty((k.R,))
    for j in range(k.R):
        held[j] = state[2 + 2 * k.P + j]
        tau[j] = held[j]
        at[j] = 0.0
    k.hk_limit(t, dt, held, cfg, tau, at)
    for j in range(k.R):
        if at[j] != 0.0:
            return True
    return False


@entry
def realtime_update(k, t, q, dq, lam_meas, has_lam, state, cfg, tau, lam_c):
    """Advance the controller state to t and write τ (and λ_c) for the measured q, q̇ (and λ).

    Returns 0, or 1 / 2 when q / q̇ is not finite, 3 when t is not finite or does not
    increase, 5 when R2 loses rank at q (the state is then untouched).  Without a measured λ the force
    loop uses λ = λ_d.
    """
    for i in range(k.N):
        if not math.isfinite(q[i]):
            return RT_BAD_Q
    for i in range(k.N):
        if not math.isfinite(dq[i]):
            return RT_BAD_DQ
    if not math.isfinite(t) or (state[0] != 0.0 and not (t - state[1] > 0.0)):
        return RT_TIME
    pp = stack_empty((k.LPP,))
    cp = stack_empty((k.LCP,))
    tp = stack_empty((k.LTP,))
    rtp = stack_empty((k.LRTP,))
    rp = stack_empty((k.LRP,))
    unpack_kernel_parameters(k, cfg, pp, cp, tp, rtp, rp)
    x = stack_empty((k.N,))
    xd = stack_empty((k.N,))
    qd = stack_empty((k.N,))
    dqd = stack_empty((k.N,))
    u = stack_empty((2,))
    ud = stack_empty((2,))
    us = stack_empty((2,))
    dus = stack_empty((2,))
    y = stack_empty((k.N,))
    xi = stack_empty((2,))
    Nv = stack_empty((2,))
    R2 = stack_empty((k.N, 2))
    dR2 = stack_empty((k.N, 2))
    Phi = stack_empty((2, k.P))
    Phi0 = stack_empty((2,))
    Kd = stack_empty((2, 2))
    law_terms(k, t, q, dq, cfg, cp, tp, rtp, rp, x, xd, qd, dqd, u, ud, us, dus, y, xi, Nv, R2, dR2, Phi, Phi0, Kd)
    if rank2_lost(R2, k.N):
        return RT_SINGULAR  # Assumption 3 fails at q: the state is untouched
    beta = stack_empty((k.P,))
    for j in range(k.P):
        beta[j] = state[2 + k.P + j]
    rate = stack_empty((k.P,))
    pred = stack_empty((k.P,))
    stiff = stack_empty((k.P, k.P))
    qm = stack_empty((k.N,))
    dqm = stack_empty((k.N,))
    if k.H_REALTIME_ADAPT or k.H_UPDATE:  # the point the blocks' real-time hooks get
        measured_state(k, q, dq, state, qm, dqm)
    if k.H_REALTIME_ADAPT:  # the blocks' terms of the adaptation (composite adaptation), at the measured point
        for i in range(k.P):
            pred[i] = 0.0
            for j in range(k.P):
                stiff[i, j] = 0.0
        since = 0.0  # the first call: no last one
        if state[0] != 0.0:
            since = t - state[1]
        k.hk_realtime_adapt(since, qm, dqm, cfg, state, stiff, pred)
    adaptation_rate(k, cfg, Phi, xi, pred, beta, rate)
    had_last = state[0] != 0.0
    dt = t - state[1]
    frozen = False
    if k.H_LIMIT and k.SG and had_last and cfg[k.O_SGA] != 0.0:
        frozen = held_at_limit(k, t, dt, state, cfg)  # saturation-aware: β̂ holds over an interval whose input was at its limit
    if had_last and not frozen:
        estimate_step(k, dt, state, cfg, stiff, rate, beta)
    state[0] = 1.0
    state[1] = t
    for j in range(k.P):
        state[2 + j] = rate[j]
        state[2 + k.P + j] = beta[j]
    tau_m = stack_empty((k.R,))
    Mm = stack_empty((k.R, k.M))
    lam_hat = stack_empty((k.M,))
    force_split(k, q, beta, cfg, cp, tp, u, dus, Phi, Phi0, Nv, Kd, xi, R2, tau_m, Mm, lam_hat)
    force_input(k, t, cfg, tau_m, Mm, lam_hat, lam_meas, has_lam, tau, lam_c)
    output_stage(k, t, dt if had_last else 0.0, state, cfg, tau)
    if k.H_UPDATE:  # the blocks' real-time states (loop.block_states; the composite filter's input)
        k.hk_update(t, qm, dqm, tau, cfg, state)
    return RT_OK


def estimate_step(k, dt, state, cfg, stiff, rate, beta):
    """β̂ over the interval dt since the last call, in place: the trapezoidal rule on the held and the new rate (implicit
    in the blocks' terms at the ``realtime_adapt`` hook, whose stiffness is ``stiff``), then the projection (``k.SG``)."""
    if k.H_REALTIME_ADAPT:
        last = stack_empty((k.P,))
        delta = stack_empty((k.P,))
        for j in range(k.P):
            last[j] = state[2 + j]
        implicit_estimate_step(k, dt, stiff, last, rate, delta)
        for j in range(k.P):
            beta[j] = beta[j] + delta[j]
    else:
        for j in range(k.P):
            beta[j] = beta[j] + 0.5 * dt * (state[2 + j] + rate[j])
    if k.SG:
        project_estimates(k, cfg, beta)


def output_stage(k, t, dt, state, cfg, tau):
    """The actuators' output stage at the ``limit`` hook (rate limit, torque limit; ``dt`` = 0 at the first call: the
    actuator starts at rest), then τ kept in the state as the input held until the next call."""
    if k.H_LIMIT:
        prev = stack_empty((k.R,))
        at = stack_empty((k.R,))
        for j in range(k.R):
            prev[j] = state[2 + 2 * k.P + j]  # zero before the first command
            at[j] = 0.0
        k.hk_limit(t, dt, prev, cfg, tau, at)
    for j in range(k.R):
        state[2 + 2 * k.P + j] = tau[j]


def measured_state(k, q, dq, state, qm, dqm):
    """The measured point the blocks' real-time hooks get: with delay prediction (``k.PR``) the one kept at ``k.S_PM``
    (:mod:`nonholo.loop.prediction`; the law sees the predicted state), else (q, q̇)."""
    for i in range(k.N):
        if k.PR:
            qm[i] = state[k.S_PM + i]
            dqm[i] = state[k.S_PM + k.N + i]
        else:
            qm[i] = q[i]
            dqm[i] = dq[i]


@entry
def realtime_update_electric(k, t, q, dq, cur, lam_meas, has_lam, state, cfg, volt, lam_c):
    """:func:`realtime_update` with the electric drive: the measured currents in, the voltages ``volt`` out.

    The torque law gives τ*, the current loop (:func:`nonholo.loop.electric.realtime_voltage`) the voltages
    to hold until the next call, clipped to the voltage limit.  Returns the codes of :func:`realtime_update`,
    or 4 when a current is not finite (the state is then untouched).
    """
    if not finite_currents(k, cur):
        return RT_BAD_CURRENT
    had_last = state[0] != 0.0
    dt = t - state[1]
    tau = stack_empty((k.R,))
    code = realtime_update(k, t, q, dq, lam_meas, has_lam, state, cfg, tau, lam_c)
    if code != RT_OK:
        return code
    realtime_voltage(k, q, dq, cur, state, cfg, tau, had_last, dt, volt)
    return RT_OK


@entry
def control_law(k, t, q, dq, beta, lam_meas, has_lam, cfg, tau, rate, y, xi, u, us, dus, lam_c):
    """The law at one instant for given β̂ (the continuous face): τ, dβ̂/dt, y, ξ, u, u*, u̇*, λ_c."""
    pp = stack_empty((k.LPP,))
    cp = stack_empty((k.LCP,))
    tp = stack_empty((k.LTP,))
    rtp = stack_empty((k.LRTP,))
    rp = stack_empty((k.LRP,))
    unpack_kernel_parameters(k, cfg, pp, cp, tp, rtp, rp)
    xd = stack_empty((k.N,))
    qd = stack_empty((k.N,))
    tau_m = stack_empty((k.R,))
    Mm = stack_empty((k.R, k.M))
    lam_hat = stack_empty((k.M,))
    pred = stack_empty((k.P,))
    for j in range(k.P):
        pred[j] = 0.0  # the continuous face has no filter state: the paper's rate (27)
    law_at_estimates(k, t, q, dq, beta, pred, cfg, cp, tp, rtp, rp, xd, qd, u, us, dus, y, xi, rate, tau_m, Mm, lam_hat)
    force_input(k, t, cfg, tau_m, Mm, lam_hat, lam_meas, has_lam, tau, lam_c)
