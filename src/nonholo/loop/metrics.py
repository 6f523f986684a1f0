"""Run metrics computed inside the integrators (peak input, settling time, final errors)."""

from __future__ import annotations

import math

from .law import reference_position
from .markers import shared
from .stack import stack_empty

__all__ = ["NACC", "observe", "start_metrics", "write_metrics", "final_errors", "position_error"]


#: Length of the running-metrics vector ``acc``: (peak, above, settle, t_prev, e_prev, tt_prev, iae, energy, started, ise).
NACC = 10


def start_metrics(k, acc):
    """Reset the running metrics ``acc`` (length NACC)."""
    for i in range(10):
        acc[i] = 0.0


@shared
def observe(k, acc, tm, peak_now, pe, tt, thr):
    """Add the instant tm (peak |τ|, position error pe in m, τᵀτ) to the running metrics.

    The peak is the largest |τ| seen; the settling time the last instant the
    error came back below ``thr``; the IAE ∫ pe dt (m·s), the ISE ∫ pe² dt
    (m²·s) and the control energy ∫ τᵀτ dt (N²·m²·s) are trapezoidal sums over
    the observed instants.
    """
    if acc[8] != 0.0:
        dt = tm - acc[3]
        acc[6] += 0.5 * dt * (acc[4] + pe)
        acc[9] += 0.5 * dt * (acc[4] * acc[4] + pe * pe)
        acc[7] += 0.5 * dt * (acc[5] + tt)
    acc[8] = 1.0
    acc[3] = tm
    acc[4] = pe
    acc[5] = tt
    if peak_now > acc[0]:
        acc[0] = peak_now
    if pe > thr:
        acc[1] = 1.0
    elif acc[1] != 0.0:
        acc[2] = tm
        acc[1] = 0.0


def write_metrics(k, acc, res):
    """The running metrics into res: peak, settling time (inf while still above the threshold), IAE, energy, ISE."""
    res[k.RES_PEAK] = acc[0]
    res[k.RES_SETTLING] = math.inf if acc[1] != 0.0 else acc[2]
    res[k.RES_IAE] = acc[6]
    res[k.RES_ENERGY] = acc[7]
    res[k.RES_ISE] = acc[9]


def final_errors(k, t, z, cfg, res):
    """Final position, heading (wrapped) and chained errors at (t, z) into res at ``k.RES_FINAL_*``."""
    tp = stack_empty((k.LTP,))
    rtp = stack_empty((k.LRTP,))
    rp = stack_empty((k.LRP,))
    for i in range(k.LTP):
        tp[i] = cfg[k.O_TP + i]
    for i in range(k.LRTP):
        rtp[i] = cfg[k.O_RTP + i]
    for i in range(k.LRP):
        rp[i] = cfg[k.O_RP + i]
    q = stack_empty((k.N,))
    for i in range(k.N):
        q[i] = z[i]
    qd = stack_empty((k.N,))
    x = stack_empty((k.N,))
    xd = stack_empty((k.N,))
    reference_position(k, t, rtp, rp, qd, xd)
    k.tr_to_chained(q, tp, x)
    ce = 0.0
    for i in range(k.N):
        ce += (x[i] - xd[i]) * (x[i] - xd[i])
    res[k.RES_FINAL_POSITION] = math.hypot(q[0] - qd[0], q[1] - qd[1])
    res[k.RES_FINAL_HEADING] = abs((q[2] - qd[2] + math.pi) % (2 * math.pi) - math.pi)
    res[k.RES_FINAL_CHAINED] = math.sqrt(ce)


def position_error(k, t, cfg, q):
    """|(x, y) − (x_d, y_d)(t)|, m (the planar position error the settling time watches)."""
    rtp = stack_empty((k.LRTP,))
    rp = stack_empty((k.LRP,))
    for i in range(k.LRTP):
        rtp[i] = cfg[k.O_RTP + i]
    for i in range(k.LRP):
        rp[i] = cfg[k.O_RP + i]
    qd = stack_empty((k.N,))
    xd = stack_empty((k.N,))
    reference_position(k, t, rtp, rp, qd, xd)
    return math.hypot(q[0] - qd[0], q[1] - qd[1])
