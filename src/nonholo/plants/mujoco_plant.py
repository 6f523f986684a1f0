"""nonholo's real-time controllers against a MuJoCo robot: :class:`MujocoPlant` and :class:`MujocoMapping`.

The adapter reads q = (x, y, θ) and q̇ of the axle centre from MuJoCo's free joint, calls the controller's
real-time face (``update(t, q, dq) -> τ``) at the control instants, holds τ on the wheel actuators while
MuJoCo steps in between (zero-order hold), and returns the :class:`~nonholo.results.SimulationResult` the
ideal simulator returns (a :class:`~nonholo.plants.MujocoResult`), with the measured lateral contact force
in place of λ, the measured lateral slip in place of J q̇, and the wheels' slip and loads.  mujoco is
imported when a plant is built, never by ``import nonholo``; without it :class:`MissingMujocoError` names
the extra.  Conventions and the physics: docs/mujoco.md.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from ..errors import InputError, NonholoError, check_number
from ..simulation.case import Case
from ..status import RunStatus
from .mujoco_contacts import contact_forces, wheel_slip
from .mujoco_load import (
    DEFAULT_MODEL,
    EXTRA,
    MissingMujocoError,
    MujocoMapping,
    bad_qacc_count,
    import_mujoco,
    load_model,
    set_wheel_friction,
)
from .mujoco_model import (
    chassis_pose,
    planar_velocity_map,
    robot_index,
)
from .mujoco_parameters import effective_parameters
from .mujoco_records import RunRecords, mujoco_result, progress_callback
from .mujoco_result import MujocoResult

__all__ = ["MujocoPlant", "MujocoMapping", "MissingMujocoError", "import_mujoco", "EXTRA", "DEFAULT_MODEL"]


class MujocoPlant:
    """A MuJoCo model of a two-wheel robot that nonholo's real-time controllers can drive.

    Parameters
    ----------
    model : path, str or mujoco.MjModel, optional
        The MJCF (a file, an MJCF string or a compiled model; copied); default :data:`DEFAULT_MODEL`.
    mapping : MujocoMapping
        Which joints and actuators are the chassis, the wheels and their motors.
    timestep : float, optional
        MuJoCo's step, s (default: the MJCF's).  The control period must be a whole number of steps.
    wheel_friction : float, optional
        Sliding friction coefficient of the wheels' geoms (default: the MJCF's).
    chassis_mass : float, optional
        Mass of the chassis body, kg (its inertia is kept; default: the MJCF's).
    settle_time : float
        Simulated time the robot rests with zero torque before the rest pose is recorded, s.
    lift_limit : float
        A run stops as diverged when the axle centre rises this far above its rest height, m.

    Attributes
    ----------
    model : mujoco.MjModel
        The (edited) model.
    effective : EffectiveParameters
        m, I0, r, L of the robot from MuJoCo's mass matrix at the rest pose: pass
        ``effective.case_overrides()`` to :func:`nonholo.paper_case`.
    rest_wheel_load : ndarray, shape (2,)
        Vertical force of the floor on each wheel (right, left) at rest, N.

    Raises
    ------
    MissingMujocoError
        mujoco is not installed (``pip install "nonholo[mujoco]"``).
    InputError
        An MJCF that does not load, a mapping that does not fit it (the message lists the valid names), a
        robot that does not touch the floor or cannot roll along the heading the mapping gives.
    """

    def __init__(
        self,
        model=None,
        mapping: MujocoMapping | None = None,
        *,
        timestep: float | None = None,
        wheel_friction: float | None = None,
        chassis_mass: float | None = None,
        settle_time: float = 0.5,
        lift_limit: float = 0.05,
    ) -> None:
        mj = import_mujoco()
        self._mj = mj
        self.mapping = MujocoMapping() if mapping is None else mapping
        if not isinstance(self.mapping, MujocoMapping):
            raise InputError(f"mapping must be a MujocoMapping, got {type(self.mapping).__name__}")
        self.source = str(DEFAULT_MODEL if model is None else ("<MjModel>" if isinstance(model, mj.MjModel) else model))
        self.model = load_model(mj, DEFAULT_MODEL if model is None else model)
        self.index = robot_index(mj, self.model, self.mapping)
        self._edit(timestep, wheel_friction, chassis_mass)
        self.settle_time = check_number("settle_time", settle_time, nonnegative=True)
        self.lift_limit = check_number("lift_limit", lift_limit, positive=True)
        self._rest_qpos = self._settle()
        data = self._rest_data()
        self.effective, _ = effective_parameters(mj, self.model, data, self.index, self.mapping)
        self.rest_height = float(chassis_pose(data, self.index, 0.0)[1][2])
        self.rest_wheel_load = contact_forces(mj, self.model, data, self.index, 0.0)[1]

    # ------------------------------------------------------------ set-up
    def _edit(self, timestep, wheel_friction, chassis_mass) -> None:
        m = self.model
        if timestep is not None:
            m.opt.timestep = check_number("timestep", timestep, positive=True)
        if wheel_friction is not None:
            set_wheel_friction(m, self.index, check_number("wheel_friction", wheel_friction, positive=True))
        if chassis_mass is not None:
            m.body_mass[self.index.chassis_body] = check_number("chassis_mass", chassis_mass, positive=True)
            self._mj.mj_setConst(m, self._mj.MjData(m))

    def _settle(self) -> np.ndarray:
        """The rest pose: the MJCF's initial pose after ``settle_time`` s with zero torque."""
        mj, m = self._mj, self.model
        d = mj.MjData(m)
        for _ in range(int(round(self.settle_time / m.opt.timestep))):
            mj.mj_step(m, d)
        if bad_qacc_count(mj, d) or not np.all(np.isfinite(d.qpos)):
            raise InputError("MujocoPlant: the robot is not stable at rest (MuJoCo reported an unstable simulation while it settled)")
        return d.qpos.copy()

    def _rest_data(self):
        d = self._mj.MjData(self.model)
        d.qpos[:] = self._rest_qpos
        self._mj.mj_forward(self.model, d)
        return d

    @property
    def mujoco_version(self) -> str:
        """The version of the mujoco package in use."""
        return str(self._mj.__version__)

    @property
    def timestep(self) -> float:
        """MuJoCo's step, s."""
        return float(self.model.opt.timestep)

    def wheel_friction(self) -> tuple[float, float]:
        """The sliding friction of the wheels' first colliding geoms (right, left)."""
        out = []
        for wb in self.index.wheel_bodies:
            gs = [
                g
                for g in range(self.model.ngeom)
                if self.model.geom_bodyid[g] == wb and (self.model.geom_contype[g] or self.model.geom_conaffinity[g])
            ]
            out.append(float(self.model.geom_friction[gs[0], 0]) if gs else math.nan)
        return tuple(out)

    # ------------------------------------------------------------ the state, both ways
    def place(self, q, dq=(0.0, 0.0, 0.0)):
        """A fresh ``MjData`` with the robot's axle centre at q = (x, y, θ) rolling with q̇ (no lateral velocity).

        The rest pose is rotated about the vertical through the axle centre and moved there; the wheels and
        casters get the velocities of rolling without slip (the planar velocity map).

        Raises
        ------
        InputError
            If q̇ has a lateral component (J q̇ ≠ 0): the plant starts on the constraint.
        """
        mj, idx = self._mj, self.index
        q, dq = np.asarray(q, float).reshape(3), np.asarray(dq, float).reshape(3)
        d = self._rest_data()
        _, point, _, _, theta = chassis_pose(d, idx, self.mapping.heading_offset)
        turn = float(q[2] - theta)
        rot = np.zeros(4)
        mj.mju_axisAngle2Quat(rot, np.array([0.0, 0.0, 1.0]), turn)
        a = idx.free_qpos
        quat = np.zeros(4)
        mj.mju_mulQuat(quat, rot, d.qpos[a + 3 : a + 7].copy())
        c, s = math.cos(turn), math.sin(turn)
        rel = d.qpos[a : a + 3] - point
        d.qpos[a : a + 3] = [q[0] + c * rel[0] - s * rel[1], q[1] + s * rel[0] + c * rel[1], d.qpos[a + 2]]
        d.qpos[a + 3 : a + 7] = quat
        mj.mj_forward(self.model, d)
        self._set_rolling_velocity(d, q[2], dq)
        return d

    def _set_rolling_velocity(self, d, theta: float, dq) -> None:
        lateral = dq[0] * math.cos(theta) + dq[1] * math.sin(theta)
        if abs(lateral) > 1e-9 * (1.0 + float(np.abs(dq).max())):
            raise InputError(
                f"the initial velocity has a lateral component J q̇ = {lateral:.3g} m/s; a MuJoCo run starts rolling without slip"
            )
        if not np.any(dq):
            return
        S, _ = planar_velocity_map(self._mj, self.model, d, self.index, self.mapping.heading_offset)
        d.qvel[:] = (-dq[0] * math.sin(theta) + dq[1] * math.cos(theta)) * S[:, 0] + dq[2] * S[:, 1]
        self._mj.mj_forward(self.model, d)

    def measure(self, data, theta_previous: float):
        """(q, q̇) of the axle centre from the free joint's qpos and qvel; θ continued from ``theta_previous`` (no 2π jumps)."""
        _, point, velocity, omega, theta = chassis_pose(data, self.index, self.mapping.heading_offset)
        theta = theta_previous + (theta - theta_previous + math.pi) % (2.0 * math.pi) - math.pi
        return np.array([point[0], point[1], theta]), np.array([velocity[0], velocity[1], omega[2]])

    def apply(self, data, tau) -> None:
        """Put nonholo's inputs τ = (tau_right, tau_left), N·m (positive: forward), on the wheel actuators."""
        idx = self.index
        for k in range(2):
            data.ctrl[idx.actuators[k]] = self.effective.wheel_signs[k] * float(tau[k]) / idx.actuator_gain[k]

    # ------------------------------------------------------------ running
    def run(
        self,
        case: Case,
        t_final: float | None = None,
        *,
        controller=None,
        control_rate: float = 1000.0,
        record_interval: float = 0.01,
        progress=None,
    ) -> MujocoResult:
        """Drive the MuJoCo robot with the case's controller from its initial state.

        Parameters
        ----------
        case : Case
            A paper-family case (q = (x, y, θ), inputs (tau_right, tau_left)); its plant's parameters are the
            "true" ones of the records (V, metrics): build it with ``paper_case(**plant.effective.case_overrides())``.
        t_final : float, optional
            Horizon, s; default ``case.t_final``.
        controller : real-time controller, optional
            Anything with ``update(t, q, dq) -> τ`` and ``estimates`` (``RealTimeController``,
            ``CompiledRealTimeController``); default a fresh ``case.controller.real_time()``.
        control_rate : float
            Control instants per second, Hz; 1 / control_rate must be a whole number of MuJoCo steps.
        record_interval : float
            Time between records, s (a whole number of control periods).
        progress : callable (t, t_final) or ProgressOptions, optional
            Progress reports.

        Returns
        -------
        MujocoResult
            ``status`` is ``success``, or ``diverged`` (the robot left the floor or the state exceeded 1e6),
            ``nonfinite`` (MuJoCo reported an unstable step) or ``controller_failed``, with the partial records.
        """
        t_final = check_number("t_final", case.t_final if t_final is None else t_final, positive=True)
        substeps, rec_every, n_steps = self._schedule(control_rate, record_interval, t_final)
        rt = case.controller.real_time() if controller is None else controller
        self._check(case, rt)
        report, every = progress_callback(progress, t_final)
        started = time.perf_counter()
        rec, status, message = self._loop(case, rt, n_steps, substeps, rec_every, report, every, t_final)
        stats = {
            "backend": "mujoco",
            "execution": "python",
            "method": self._mj.mjtIntegrator(self.model.opt.integrator).name,
            "steps": rec.steps,
            "control_rate_hz": float(control_rate),
            "substeps": substeps,
            "wall_time_s": time.perf_counter() - started,
        }
        return self._result(case, rec, status, message, stats, t_final, control_rate)

    def _schedule(self, control_rate, record_interval, t_final):
        rate = check_number("control_rate", control_rate, positive=True)
        interval = check_number("record_interval", record_interval, positive=True)
        period = 1.0 / rate
        substeps = int(round(period / self.timestep))
        if substeps < 1 or abs(substeps * self.timestep - period) > 1e-9 * period:
            raise InputError(
                f"control_rate={rate:g} Hz: its period {period:.6g} s is not a whole number of MuJoCo steps of "
                f"{self.timestep:g} s; choose a rate that divides {1 / self.timestep:g} Hz, or MujocoPlant(timestep=...)"
            )
        rec_every = int(round(interval * rate))
        if rec_every < 1 or abs(rec_every * period - interval) > 1e-9 * interval:
            raise InputError(f"record_interval={interval:g} s is not a whole number of control periods of {period:g} s")
        return substeps, rec_every, int(math.floor(t_final * rate + 1e-9))

    def _check(self, case, rt) -> None:
        if not isinstance(case, Case):
            raise InputError(
                f"case must be a nonholo Case (e.g. paper_case(**plant.effective.case_overrides())), got {type(case).__name__}"
            )
        plant = case.plant
        if plant.n_coords != 3 or tuple(plant.input_names) != ("tau_right", "tau_left"):
            raise InputError(
                f"MujocoPlant drives a two-wheel robot with q = (x, y, θ) and inputs (tau_right, tau_left); the case's model "
                f"{plant.name!r} has q = {tuple(plant.coordinate_names)} and inputs {tuple(plant.input_names)}"
            )
        if not (callable(getattr(rt, "update", None)) and hasattr(rt, "estimates")):
            raise InputError(f"controller must be a real-time controller (update(t, q, dq) and estimates), got {type(rt).__name__}")

    def _loop(self, case, rt, n_steps, substeps, rec_every, report, every, t_final):
        mj, m = self._mj, self.model
        data = self.place(case.initial.q, case.initial.dq)
        rec = RunRecords(n_steps // rec_every + 2, case.plant.n_params)
        theta, h, warned = float(case.initial.q[2]), substeps * m.opt.timestep, bad_qacc_count(mj, data)
        next_report = 0.0
        for k in range(n_steps + 1):
            t = k * h
            q, dq = self.measure(data, theta)
            theta = float(q[2])
            status, message, tau = self._control(rt, t, q, dq)
            if status is not None:
                return rec, status, message
            self.apply(data, tau)
            if k % rec_every == 0 or k == n_steps:
                self._record(rec, data, t, q, dq, rt, tau)
            if report is not None and (t >= next_report or k == n_steps):
                report(t, t_final)
                next_report += every
            if k == n_steps:
                break
            for _ in range(substeps):
                mj.mj_step(m, data)
            rec.steps += substeps
            status, message = self._health(data, warned, t + h)
            if status is not None:
                return rec, status, message
        return rec, RunStatus.SUCCESS, RunStatus.SUCCESS.describe()

    def _control(self, rt, t, q, dq):
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
            return RunStatus.NONFINITE, RunStatus.NONFINITE.describe(t, "the MuJoCo state is not finite"), None
        if max(np.abs(q).max(), np.abs(dq).max()) > 1e6:
            return RunStatus.DIVERGED, RunStatus.DIVERGED.describe(t, "|q| or |q̇| exceeded 1e6"), None
        try:
            tau = np.asarray(rt.update(t, q, dq), dtype=float)
        except NonholoError as exc:
            return RunStatus.CONTROLLER_FAILED, RunStatus.CONTROLLER_FAILED.describe(t, str(exc)), None
        if not np.all(np.isfinite(tau)):
            return RunStatus.NONFINITE, RunStatus.NONFINITE.describe(t, f"the controller returned τ = {tau.tolist()}"), None
        return None, None, tau

    def _health(self, data, warned: int, t: float):
        if bad_qacc_count(self._mj, data) > warned:
            return RunStatus.NONFINITE, RunStatus.NONFINITE.describe(
                t, "MuJoCo reported an unstable step (mjWARN_BADQACC) and reset its state"
            )
        lift = float(data.qpos[self.index.free_qpos + 2]) - float(self._rest_qpos[self.index.free_qpos + 2])
        if lift > self.lift_limit:
            return RunStatus.DIVERGED, (
                f"the robot left the floor at t = {t:.6g} s: its chassis is {lift:.3g} m above its rest height, more than "
                f"lift_limit = {self.lift_limit:g} m, so the run was stopped (MuJoCo pushes a wheel that slides fast off the "
                "floor: the wheels slipped under the torques asked of them; more wheel friction or a lighter start, docs/mujoco.md)"
            )
        return None, None

    def _record(self, rec, data, t, q, dq, rt, tau) -> None:
        mj, m, idx = self._mj, self.model, self.index
        mj.mj_forward(m, data)  # contacts and forces at this state with the new ctrl
        lateral, normal, traction = contact_forces(mj, m, data, idx, q[2])
        slip = wheel_slip(mj, m, data, idx, self.effective, q[2])
        lift = float(chassis_pose(data, idx, 0.0)[1][2]) - self.rest_height
        rec.add(t, q, dq, rt.estimates, tau, lateral, slip, normal, traction, lift)

    def _result(self, case, rec, status, message, stats, t_final, control_rate) -> MujocoResult:
        result = mujoco_result(case, rec, status, message, stats, t_final, control_rate)
        self._provenance(result.provenance, case)
        return result

    def _provenance(self, prov: dict, case) -> None:
        m = self.model
        prov["model"] = prov.get("plant")
        prov["plant"] = "mujoco"
        prov["backend"] = "mujoco"
        prov.setdefault("versions", {})["mujoco"] = self.mujoco_version
        prov["mujoco"] = {
            "mjcf": self.source,
            "mapping": dataclasses.asdict(self.mapping),
            "timestep": self.timestep,
            "integrator": self._mj.mjtIntegrator(m.opt.integrator).name,
            "cone": self._mj.mjtCone(m.opt.cone).name,
            "impratio": float(m.opt.impratio),
            "wheel_friction": list(self.wheel_friction()),
            "effective_parameters": self.effective.to_dict(),
            "ctrl_limited": [bool(m.actuator_ctrllimited[a]) for a in self.index.actuators],
        }
