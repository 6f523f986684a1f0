"""The kinematic ideal: a velocity law on the kinematic model q̇ = S(q) w_c (perfect velocity tracking assumed).

Kanayama et al. (1990) designed their law for this model; simulating it
shows what a controller could do if the wheels followed any velocity
command instantly.  The command is the kernel
:func:`nonholo.loop.kanayama.kanayama_command`, the one the torque-level
baselines use.

Under a case's conditions the kinematic model runs the ones that act on a
velocity-commanded robot (:func:`kinematic_condition_use`, docs/baselines.md):
the command is computed at the control rate from q measured with the
conditions' noise (the same samples the torque-level loops draw,
:func:`nonholo.loop.measurement_noise.noise_measure` at the loop's ``measure`` hook), held, and applied after
the delay (the delay line of the sampled loop,
:func:`nonholo.loop.sampled.delayed_input`); a torque limit with wheel
friction bounds the wheel speeds (:func:`wheel_speed_limit`).  The
conditions that act on forces and inertia cannot act on it and are named.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
import scipy.integrate
import scipy.optimize

from ..conditions import Conditions, ConditionUse
from ..controllers.baselines import KanayamaGains, baseline_controller
from ..errors import InputError, expand_numbers
from ..loop import kanayama
from ..loop.law import reference_chained
from ..loop.sampled import delayed_input
from ..status import TRACKING_THRESHOLD, RunStatus, TrackingVerdict, convergence_window, settling_time_of, tracking_verdict
from .options import RecordOptions, ZeroOrderHold
from .scipy_backend import check_delay, sampled_steps

__all__ = ["KinematicResult", "simulate_kinematic", "kinematic_condition_use", "wheel_speed_limit"]

#: How each condition acts on the kinematic model.
KINEMATIC_APPLIES = {
    "control_rate": "the command is computed at the control rate and held",
    "delay": "the command reaches the wheels after the delay",
    "noise_q_std": "the law sees q with the noise samples the torque-level runs draw",
    "noise_dq_std": "drawn as for the others; Kanayama's velocity command does not read q̇",
}

#: Why a condition cannot act on the kinematic model (it has velocities as inputs: no torque, mass or acceleration).
KINEMATIC_CANNOT = {
    "torque_limit": "its bound on the wheels' acceleration: the kinematic model's velocity follows the command at once "
    "(with the bound it would be a dynamic model, kanayama-ct's in the limit K_4 → ∞)",
    "torque_rate_limit": "it bounds dτ/dt and the kinematic model has no torque",
    "friction": "its drag is a torque, which the perfect velocity tracking of the kinematic model absorbs",
    "disturbance": "an input torque, and the kinematic model has no torque",
    "payload": "it changes masses and inertias, and the kinematic model has none",
}


@dataclass(frozen=True)
class KinematicResult:
    """Records of a kinematic-ideal run: t (N,), q, q_desired (N, 3), velocity command w (N, 2); status and metrics.

    ``q_measured`` (N, 3) is the q the law saw (with the conditions' noise; None for a continuous run), ``conditions``
    which of the case's conditions it ran under and ``stats`` the loop's (method, rate, delay).
    """

    t: np.ndarray
    q: np.ndarray
    q_desired: np.ndarray
    w: np.ndarray
    status: str
    message: str
    q_measured: np.ndarray | None = None
    conditions: ConditionUse = field(default_factory=ConditionUse)
    stats: dict = field(default_factory=dict)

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


def wheel_speed_limit(conditions: Conditions, plant) -> np.ndarray:
    """The input speeds ω = Bᵀ(q) q̇ (rad/s, one per input) the torque limit allows with the conditions' friction.

    At a constant speed on level ground the input torque of a robot with its
    centre of mass on the axle (the paper's) only balances the wheel
    friction, so the fastest steady speed solves
    f_v ω + f_c tanh(ω/ω_s) = τ_max (docs/baselines.md, (B7)); for a robot
    that needs torque to hold its path it is an upper bound.  Without
    friction a torque limit bounds no speed (inf).  Shape (r,).
    """
    r, c = plant.n_inputs, "Conditions"
    tl = expand_numbers(c, "torque_limit", conditions.torque_limit, r, "inputs")
    fv = expand_numbers(c, "friction_viscous", conditions.friction_viscous, r, "inputs")
    fc = expand_numbers(c, "friction_coulomb", conditions.friction_coulomb, r, "inputs")
    ws = conditions.friction_velocity
    out = np.full(r, math.inf)
    for j in range(r):
        if not math.isfinite(tl[j]) or (fv[j] == 0.0 and fc[j] <= tl[j]):
            continue
        if fv[j] == 0.0:  # Coulomb friction alone above the limit: the speed where tanh reaches τ_max/f_c
            out[j] = ws * math.atanh(tl[j] / fc[j])
            continue
        out[j] = scipy.optimize.brentq(lambda w, j=j: fv[j] * w + fc[j] * math.tanh(w / ws) - tl[j], 0.0, tl[j] / fv[j], xtol=1e-12)
    return out


def kinematic_condition_use(conditions: Conditions, plant) -> ConditionUse:
    """Which of ``conditions`` the kinematic model runs under (see :data:`KINEMATIC_APPLIES`) and why the others cannot act."""
    active = conditions.active()
    applied = [name for name in active if name in KINEMATIC_APPLIES]
    if "torque_limit" in active and np.isfinite(wheel_speed_limit(conditions, plant)).any():
        applied.append("torque_limit (as the wheel-speed limit it sets with the friction)")
    return ConditionUse(applied=tuple(applied), not_applied=tuple((n, KINEMATIC_CANNOT[n]) for n in active if n in KINEMATIC_CANNOT))


class _Law:
    """Kanayama's command on the kinematic model of a case's robot, and the condition functions' binding."""

    def __init__(self, case, gains, conditions):
        ctrl = baseline_controller(case, "kanayama-ct", gains=gains)
        st, self.k, self.cfg = ctrl.loop(plant=case.plant, conditions=conditions)
        lay = st.layout.cfg
        self.rtp = self.cfg[lay["RTP"][0] : sum(lay["RTP"])].copy()
        self.rp = self.cfg[lay["RP"][0] : sum(lay["RP"])].copy()
        self.phi0 = ctrl.heading_offset
        self.g0 = lay["kanayama.gains"][0]  # the law block's gains (loop/kanayama.py)
        self.plant = case.plant
        limit = wheel_speed_limit(conditions, case.plant)
        self.limit = limit if np.isfinite(limit).any() else None

    def command(self, t, q):
        """(w_c (2,), q_d (3,)) at t for the measured q."""
        k = self.k
        qd, dqd, xd, ddqd = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
        ud, dud = np.zeros(2), np.zeros(2)
        reference_chained(k, t, self.rtp, self.rp, qd, dqd, xd, ud, dud)
        kanayama.reference_accelerations(k, self.rtp, qd, dqd, ud, dud, ddqd)
        wc, dwc, e = np.zeros(2), np.zeros(2), np.zeros(3)
        w_now = np.zeros(2)  # ẇ_c is not needed on the kinematic model
        kanayama.kanayama_command(k, self.cfg, self.g0, q, qd, dqd, ddqd, w_now, wc, dwc, e)
        return wc, qd

    def S(self, q):
        psi = q[2] + self.phi0
        return np.array([[math.cos(psi), 0.0], [math.sin(psi), 0.0], [0.0, 1.0]])

    def applied(self, q, w):
        """The velocity the wheels reach for the command w at q: w, or w with each input speed Bᵀ S w clipped to the limit."""
        if self.limit is None:
            return w
        A = np.asarray(self.plant.input_matrix(q), dtype=float).T @ self.S(q)  # input speeds per (v, ω)
        speeds = A @ w
        if np.all(np.abs(speeds) <= self.limit):
            return w
        speeds = np.clip(speeds, -self.limit, self.limit)
        return np.linalg.lstsq(A, speeds, rcond=None)[0]


def simulate_kinematic(
    case,
    t_final: float | None = None,
    *,
    gains: KanayamaGains | None = None,
    interval: float = 0.01,
    rtol=1e-9,
    atol=1e-11,
    conditions: Conditions | None = None,
):
    """Kanayama's law on the kinematic model of ``case``'s robot from its initial pose, under the conditions that apply.

    Parameters
    ----------
    case : Case
        A case whose plant has unicycle kinematics.
    t_final : float, optional
        Horizon, s (default ``case.t_final``).
    gains : KanayamaGains, optional
    interval : float
        Recording interval, s (a digital controller records at its samples, every ``round(interval · rate)``-th).
    conditions : Conditions, optional
        Default ``case.conditions``; :func:`kinematic_condition_use` says which act.  With ``control_rate`` the law
        is sampled, with noise, hold and delay; otherwise it runs in continuous time (scipy, ``rtol``, ``atol``).
    """
    conditions = case.conditions if conditions is None else conditions
    t_final = float(case.t_final if t_final is None else t_final)
    if not (math.isfinite(t_final) and t_final > 0):
        raise InputError(f"t_final={t_final!r} must be a positive finite time in s")
    law = _Law(case, gains, conditions)
    use = kinematic_condition_use(conditions, case.plant)
    q0 = np.asarray(case.initial.q, float)
    if conditions.sampled:
        return _sampled(law, conditions, use, q0, t_final, interval)

    def rhs(t, q):
        wc, _ = law.command(t, q)
        return law.S(q) @ law.applied(q, wc)

    grid = np.linspace(0.0, t_final, int(round(t_final / interval)) + 1)
    sol = scipy.integrate.solve_ivp(rhs, (0.0, t_final), q0, t_eval=grid, rtol=rtol, atol=atol)
    q = sol.y.T
    cmd = [law.command(t, qi) for t, qi in zip(sol.t, q, strict=True)]
    status = "success" if sol.status == 0 else "solver_failed"
    return KinematicResult(
        t=sol.t,
        q=q,
        q_desired=np.array([c[1] for c in cmd]),
        w=np.array([law.applied(qi, c[0]) for qi, c in zip(q, cmd, strict=True)]),
        status=status,
        message=sol.message,
        conditions=use,
        stats={"method": "scipy RK45"},
    )


def _segment(law, q, w, length, sub):
    """``sub`` classical Runge–Kutta steps of q̇ = S(q) w over ``length`` s with w held (in place on q)."""
    dt = length / sub
    v, om, phi0 = float(w[0]), float(w[1]), law.phi0
    for _ in range(sub):  # S(q) w depends on θ only, and θ moves at the held ω: the stages need only its heading
        th = q[2] + phi0
        c1, s1 = math.cos(th), math.sin(th)
        c2, s2 = math.cos(th + 0.5 * dt * om), math.sin(th + 0.5 * dt * om)
        c4, s4 = math.cos(th + dt * om), math.sin(th + dt * om)
        q[0] += dt / 6.0 * v * (c1 + 4.0 * c2 + c4)
        q[1] += dt / 6.0 * v * (s1 + 4.0 * s2 + s4)
        q[2] += dt * om


def _sampled(law, conditions, use, q0, t_final, interval):
    """The digital controller on the kinematic model: sample, measure (noise), command, delay line, hold, RK4 substeps."""
    sampling = ZeroOrderHold(rate=conditions.control_rate, substeps=conditions.control_substeps)
    n_steps, h, rec_every = sampled_steps(t_final, sampling, RecordOptions(interval=interval))
    lag, phase = conditions.delay_steps(h)
    check_delay(lag, phase, h, n_steps)
    buf = np.zeros((lag + 2, 2))
    line = SimpleNamespace(R=2)  # the delay line of the sampled loop reads only the input count
    q, w_last = q0.copy(), np.zeros(2)  # the wheels are at rest until the first command arrives
    wa, wb = np.zeros(2), np.zeros(2)
    rec = {"t": [], "q": [], "qd": [], "w": [], "qm": []}
    status, message = "success", "the kinematic model tracked to the end of the horizon"
    for step in range(n_steps + 1):
        t = step * h
        dq = law.S(q) @ w_last
        qm, dqm = q.copy(), dq.copy()
        if conditions.has_noise and law.k.H_MEASURE:  # the loop's measure hook: the conditions' noise block
            law.k.hk_measure(step, q, dq, law.cfg, qm, dqm)
        wc, qd = law.command(t, qm)
        buf[step % buf.shape[0]] = wc
        delayed_input(line, buf, step, lag + 1, wa)  # applied on [t, t + phase)
        delayed_input(line, buf, step, lag, wb)  # applied on [t + phase, t + h)
        va, vb = law.applied(q, wa), law.applied(q, wb)
        if step % rec_every == 0 or step == n_steps:
            for key, value in zip(rec, (t, q.copy(), qd, va if phase > 0.0 else vb, qm), strict=True):
                rec[key].append(value)
        if step == n_steps:
            break
        if phase > 0.0:
            _segment(law, q, va, phase, sampling.substeps)
            vb = law.applied(q, wb)
            _segment(law, q, vb, h - phase, sampling.substeps)
        else:
            _segment(law, q, vb, h, sampling.substeps)
        w_last = vb
        if not np.all(np.isfinite(q)):
            status, message = "diverged", f"the kinematic model's state is not finite at t = {t + h:g} s"
            break
    stats = {"method": "RK4-ZOH", "control_rate_hz": sampling.rate, "substeps": int(sampling.substeps), "delay_s": lag * h + phase}
    return KinematicResult(
        t=np.array(rec["t"]),
        q=np.array(rec["q"]),
        q_desired=np.array(rec["qd"]),
        w=np.array(rec["w"]),
        status=status,
        message=message,
        q_measured=np.array(rec["qm"]),
        conditions=use,
        stats=stats,
    )
