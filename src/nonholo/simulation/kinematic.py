"""The kinematic ideal: a velocity law on the kinematic model q̇ = S(q) w_c (perfect velocity tracking assumed).

Kanayama et al. (1990) designed their law for this model; simulating it
shows what a controller could do if the wheels followed any velocity
command instantly.  The command is the kernel
:func:`nonholo.loop.kanayama.kanayama_command`, the one the torque-level
baselines use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.integrate

from ..controllers.baselines import KanayamaGains, baseline_controller
from ..errors import InputError
from ..loop import kanayama
from ..loop.law import reference_chained
from ..status import TRACKING_THRESHOLD, RunStatus, TrackingVerdict, convergence_window, settling_time_of, tracking_verdict

__all__ = ["KinematicResult", "simulate_kinematic"]


@dataclass(frozen=True)
class KinematicResult:
    """Records of a kinematic-ideal run: t (N,), q, q_desired (N, 3), velocity command w (N, 2); status and metrics."""

    t: np.ndarray
    q: np.ndarray
    q_desired: np.ndarray
    w: np.ndarray
    status: str
    message: str

    @property
    def position_error(self) -> np.ndarray:
        return np.hypot(*(self.q[:, :2] - self.q_desired[:, :2]).T)

    def metrics(self) -> dict:
        """Final and integral position errors (m, m·s); no torque (the kinematic model has none)."""
        pe = self.position_error
        span = float(self.t[-1] - self.t[0])
        return {
            "status": self.status,
            "final_position_error": float(pe[-1]),
            "iae": float(np.trapezoid(pe, self.t)),
            "rms_position_error": float(math.sqrt(np.trapezoid(pe**2, self.t) / span)),
            "converged": self.verdict is TrackingVerdict.CONVERGED,
            "settling_time": settling_time_of(self.t, pe),
            "convergence_window": convergence_window(self.t[-1]),
        }

    @property
    def verdict(self) -> TrackingVerdict:
        """Converged only if the position error stayed under :data:`~nonholo.status.TRACKING_THRESHOLD` over the final window."""
        pe = self.position_error
        settling = settling_time_of(self.t, pe)
        return tracking_verdict(RunStatus(self.status), float(pe[-1]), TRACKING_THRESHOLD, settling_time=settling, t_final=self.t[-1])


def simulate_kinematic(
    case, t_final: float | None = None, *, gains: KanayamaGains | None = None, interval: float = 0.01, rtol=1e-9, atol=1e-11
):
    """Kanayama's law on the kinematic model of ``case``'s robot from its initial pose.

    Parameters
    ----------
    case : Case
        A case whose plant has unicycle kinematics.
    t_final : float, optional
        Horizon, s (default ``case.t_final``).
    gains : KanayamaGains, optional
    interval : float
        Recording interval, s.
    """
    ctrl = baseline_controller(case, "kanayama-ct", gains=gains)
    st, k, cfg = ctrl.loop()
    t_final = float(case.t_final if t_final is None else t_final)
    if not (math.isfinite(t_final) and t_final > 0):
        raise InputError(f"t_final={t_final!r} must be a positive finite time in s")
    lay = st.layout.cfg
    rtp = cfg[lay["RTP"][0] : sum(lay["RTP"])].copy()
    rp = cfg[lay["RP"][0] : sum(lay["RP"])].copy()
    phi0 = ctrl.heading_offset

    def reference(t):
        qd, dqd, xd, ddqd = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
        ud, dud = np.zeros(2), np.zeros(2)
        reference_chained(k, t, rtp, rp, qd, dqd, xd, ud, dud)
        kanayama.reference_accelerations(k, rtp, qd, dqd, ud, dud, ddqd)
        return qd, dqd, ddqd

    def command(t, q):
        qd, dqd, ddqd = reference(t)
        wc, dwc, e = np.zeros(2), np.zeros(2), np.zeros(3)
        w_now = np.zeros(2)  # ẇ_c is not needed on the kinematic model
        kanayama.kanayama_command(k, cfg, q, qd, dqd, ddqd, w_now, wc, dwc, e)
        return wc, qd

    def rhs(t, q):
        wc, _ = command(t, q)
        psi = q[2] + phi0
        return np.array([math.cos(psi) * wc[0], math.sin(psi) * wc[0], wc[1]])

    grid = np.linspace(0.0, t_final, int(round(t_final / interval)) + 1)
    sol = scipy.integrate.solve_ivp(rhs, (0.0, t_final), np.asarray(case.initial.q, float), t_eval=grid, rtol=rtol, atol=atol)
    q = sol.y.T
    cmd = [command(t, qi) for t, qi in zip(sol.t, q, strict=True)]
    status = "success" if sol.status == 0 else "solver_failed"
    return KinematicResult(
        t=sol.t, q=q, q_desired=np.array([c[1] for c in cmd]), w=np.array([c[0] for c in cmd]), status=status, message=sol.message
    )
