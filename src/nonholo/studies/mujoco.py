"""The paper's case on a MuJoCo robot, beside the ideal-constraint simulation, and where the ideal model breaks.

:func:`run_mujoco_paper` is ``nonholo paper --plant mujoco``; :func:`limits_study` lowers the wheel friction
and changes the robot's mass until the wheels slip and tracking is lost (docs/mujoco.md,
``examples/mujoco_limits.py``).  Both need the optional extra ``nonholo[mujoco]``.
"""

from __future__ import annotations

import csv
import io
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..backends import simulate
from ..cases import PAPER_DEFAULTS, paper_case
from ..errors import ForceNotControllableWarning, InputError
from ..files import atomic_write_json, atomic_write_text
from ..report import write_case_report
from ..results import schema_path
from ..simulation.options import RecordOptions, ZeroOrderHold
from ..status import RunStatus
from .paper import FORCE_NOTE, CaseReport, failure_message, quantity_text, status_text, tracking_text, write_case_outputs

__all__ = [
    "run_mujoco_paper",
    "mujoco_case",
    "limits_study",
    "LimitsStudy",
    "lateral_friction_limit",
    "PAPER_FRICTIONS",
    "REFERENCE_FRICTIONS",
    "MASS_SWEEPS",
]

#: Options of :func:`nonholo.paper_case` that the MuJoCo robot fixes (its parameters, its two wheel torques).
FIXED_BY_THE_ROBOT = ("m", "I0", "r", "L", "model", "actuation", "force_gain", "force_feedforward", "drive", "voltage_limit")
#: Wheel friction coefficients of the friction sweep from the paper's initial state.
PAPER_FRICTIONS = (20.0, 10.0, 5.0, 4.0, 3.0, 2.5, 2.0, 1.75, 1.5, 1.25, 1.0, 0.75, 0.5)
#: Wheel friction coefficients of the friction sweep started on the circle (no start-up burst).
REFERENCE_FRICTIONS = (5.0, 1.0, 0.5, 0.3, 0.25, 0.22, 0.2, 0.18, 0.15, 0.1)
#: (wheel friction, effective masses m in kg) of the mass sweeps (the chassis' mass changes, I0 is kept).
MASS_SWEEPS = ((1.0, (0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0, 4.0)), (5.0, (0.2, 0.25, 0.3, 0.4, 0.5, 1.0, 2.0, 4.0)))


def _plant(mjcf=None, **options):
    from ..plants import MujocoPlant

    return MujocoPlant(mjcf, **options)


def mujoco_case(plant, *, t_final: float = 20.0, **overrides):
    """:func:`nonholo.paper_case` with the effective m, I0, r, L of ``plant`` (InputError for options the robot fixes)."""
    fixed = sorted(set(overrides) & set(FIXED_BY_THE_ROBOT))
    if fixed:
        raise InputError(
            f"{', '.join(fixed)}: not with the MuJoCo plant, whose m, I0, r, L come from its MJCF (MuJoCo's mass matrix) "
            "and whose inputs are the two wheel torques (motor models, if any, belong in the MJCF); change the MJCF or "
            "MujocoPlant(chassis_mass=...) instead"
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)  # stated in the summary instead
        return paper_case(t_final=t_final, **plant.effective.case_overrides(), **overrides)


def _speed_rate(res):
    th = res.q[:, 2]
    return -res.dq[:, 0] * np.sin(th) + res.dq[:, 1] * np.cos(th), res.dq[:, 2]


def _rms(x) -> float | None:
    x = np.asarray(x, float)
    return float(np.sqrt(np.mean(x**2))) if x.size else None


def _comparison(mj, ideal, eff) -> dict:
    """Numbers that compare the MuJoCo run with the ideal one and with the force predictions."""
    n = min(mj.t.size, ideal.t.size)
    late = mj.t >= 0.5 * mj.t[-1]
    v, w = _speed_rate(mj)
    lam = mj.lam[:, 0]
    M = eff.total_mass
    return {
        "max_position_difference": float(np.max(np.hypot(*(mj.q[:n, :2] - ideal.q[:n, :2]).T))) if n else None,
        "final_position_error_ratio": (mj.metrics()["final_position_error"] or math.nan)
        / max(ideal.metrics()["final_position_error"] or math.nan, 1e-300),
        "lambda_measured_final": float(lam[-1]),
        "lambda_model_final": float(mj.lam_model[-1, 0]),
        "lambda_translational_final": float(-M * v[-1] * w[-1]),
        "lambda_ideal_final": float(ideal.lam[-1, 0]),
        "translational_mass": M,
        "lambda_vs_model_rms_second_half": _rms((lam - mj.lam_model[:, 0])[late]),
        "lambda_vs_translational_rms_second_half": _rms((lam + M * v * w)[late]),
    }


def _mujoco_info(plant, control_rate: float) -> dict:
    return {
        "mjcf": plant.source,
        "mujoco_version": plant.mujoco_version,
        "timestep": plant.timestep,
        "control_rate_hz": float(control_rate),
        "wheel_friction": list(plant.wheel_friction()),
        "effective_parameters": plant.effective.to_dict(),
    }


_IDEAL_KEYS = (
    "status",
    "tracking_status",
    "final_position_error",
    "final_heading_error",
    "settling_time",
    "estimates",
    "peak_torque",
    "lambda_final",
    "iae",
    "rms_position_error",
    "max_constraint_residual",
)


def run_mujoco_paper(
    out_dir,
    *,
    t_final: float = 20.0,
    control_rate: float = 1000.0,
    mjcf=None,
    wheel_friction: float | None = None,
    progress=None,
    backend: str = "scipy",
    **overrides,
) -> CaseReport:
    """``nonholo paper --plant mujoco``: the paper's case on the MuJoCo robot and in the ideal simulator, into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Output folder (created).
    t_final : float
        Horizon, s.
    control_rate : float
        Rate of the digital controller in both runs (zero-order hold), Hz.
    mjcf : path, optional
        An MJCF (default: the shipped robot); its parts must carry the default :class:`~nonholo.plants.MujocoMapping` names.
    wheel_friction : float, optional
        Wheel friction coefficient (default: the MJCF's, 5 for the shipped robot).
    progress : callable (t, t_final) or ProgressOptions, optional
        Progress of the MuJoCo run.
    backend : {"scipy", "compiled"}
        Backend of the ideal run (:func:`nonholo.simulate`).
    **overrides
        Passed to :func:`nonholo.paper_case` (not m, I0, r, L, model, actuation, force_gain: the robot fixes them).

    Returns
    -------
    CaseReport
        The MuJoCo run's metrics (``metrics["ideal"]`` the ideal run's, ``metrics["comparison"]``); a failed MuJoCo
        run still writes its partial series and a metrics.json with status "failed".
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plant = _plant(mjcf, wheel_friction=wheel_friction)
    case = mujoco_case(plant, t_final=t_final, **overrides)
    mj = plant.run(case, control_rate=control_rate, progress=progress)
    ideal = simulate(case, sampling=ZeroOrderHold(rate=float(control_rate)), record=RecordOptions(), backend=backend)
    metrics = mj.metrics()
    metrics["synthesis"] = case.synthesis.to_dict()
    metrics["gain_source"] = case.info["gain_source"]
    metrics["mujoco"] = _mujoco_info(plant, control_rate)
    ideal_metrics = ideal.metrics()
    metrics["ideal"] = {k: ideal_metrics.get(k) for k in _IDEAL_KEYS}
    if RunStatus(mj.status).ok:
        metrics["comparison"] = _comparison(mj, ideal, plant.effective)
    files = write_case_outputs(out, case, mj, metrics)
    files += [ideal.to_csv(out / "ideal_timeseries.csv"), schema_path(out / "ideal_timeseries.csv")]
    files += _write_figures(out, mj, ideal, plant.effective, metrics)
    summary = _summary(metrics)
    files.append(atomic_write_text(out / "summary.txt", summary + "\n"))
    title = "nonholo paper --plant mujoco: Section IV on a MuJoCo robot"
    files.append(write_case_report(out, metrics, title=title, summary=summary, files=files))
    return CaseReport(out_dir=out, metrics=metrics, files=tuple(files), summary=summary, status=mj.status, error=failure_message(case, mj))


def _write_figures(out: Path, mj, ideal, eff, metrics: dict) -> list[Path]:
    from ..plotting.mujoco import MUJOCO_FIGURES
    from ..plotting.output import save_figure

    files, skipped = [], {}
    for stem, fn in MUJOCO_FIGURES:
        try:
            fig = fn(mj, ideal, eff)
        except Exception as exc:  # a failed run's partial series may not plot; its data are written all the same
            if RunStatus(mj.status).ok:
                raise
            skipped[stem] = f"{type(exc).__name__}: {exc}"
            continue
        files.extend(save_figure(fig, out / stem))
    if skipped:
        metrics.setdefault("figures_not_written", {}).update(skipped)
        atomic_write_json(out / "metrics.json", metrics)
    return files


def _g(v, spec=".3g") -> str:
    return "n/a" if v is None else format(v, spec)


def _summary(m: dict) -> str:
    mu, eff, ideal = m["mujoco"], m["mujoco"]["effective_parameters"], m["ideal"]
    lines = [
        f"nonholo paper --plant mujoco: Section IV on a MuJoCo robot (mujoco {mu['mujoco_version']}), t_final = {_g(m['t_final'], 'g')} s "
        f"— status {status_text(m)}, {tracking_text(m)} ({m['message']})",
        f"  robot: {mu['mjcf']}; effective parameters from MuJoCo's mass matrix m = {eff['m']:.4f} kg (its bodies weigh "
        f"{eff['total_mass']:.4f} kg), I0 = {eff['I0']:.4f} kg m^2, r = {eff['r']:.5f} m, L = {eff['L']:.4f} m; wheel friction "
        f"{', '.join(f'{x:g}' for x in mu['wheel_friction'])}",
        f"  control {mu['control_rate_hz']:g} Hz (zero-order hold) in both runs; MuJoCo step {mu['timestep'] * 1e3:g} ms",
        f"  final position error: MuJoCo {_g(m['final_position_error'], '.3e')} m, ideal {_g(ideal['final_position_error'], '.3e')} m; "
        f"heading {_g(m['final_heading_error'], '.3e')} / {_g(ideal['final_heading_error'], '.3e')} rad; settling time (0.02 m) "
        f"{quantity_text(m['settling_time'], 's')} / {quantity_text(ideal['settling_time'], 's')}",
        f"  estimates (m, I0): MuJoCo {', '.join(f'{v:.4f}' for v in m['estimates'])}; ideal {', '.join(f'{v:.4f}' for v in ideal['estimates'])}; "
        f"peak |tau| {_g(m['peak_torque'], '.4g')} / {_g(ideal['peak_torque'], '.4g')} N m",
    ]
    if "max_wheel_slip" in m:
        lines.append(
            f"  slip: max wheel slip {_g(m['max_wheel_slip'])} m/s, max lateral slip {_g(m['max_lateral_slip'])} m/s (final "
            f"{_g(m['final_lateral_slip'])} m/s), above {m['slip_threshold']:g} m/s for {_g(m['slip_time'])} s; peak traction/load "
            f"ratio of a wheel {_g(m['max_traction_ratio'])}"
        )
    c = m.get("comparison")
    if c:
        lines.append(
            f"  lateral contact force at t_final: measured {c['lambda_measured_final']:.4f} N; -m v w = {c['lambda_model_final']:.4f} N "
            f"(nonholo's m); -M v w = {c['lambda_translational_final']:.4f} N (the bodies' mass M = {c['translational_mass']:.4g} kg); "
            f"ideal simulation {c['lambda_ideal_final']:.4f} N"
        )
    lines.append("  NOTE: " + FORCE_NOTE.replace(" Use --actuation full for a variant with an input along J^T.", ""))
    return "\n".join(lines)


# ------------------------------------------------------------------ where the ideal model breaks
@dataclass(frozen=True)
class LimitsStudy:
    """Rows of the friction and mass sweeps (:func:`limits_study`) with the thresholds the physics predicts.

    Attributes
    ----------
    friction_rows, mass_rows : list of dict
        One per run: ``series``, ``start``, ``wheel_friction``, ``m``, ``I0``, ``status``, ``tracking_status``,
        ``t_reached``, ``final_position_error``, ``max_wheel_slip``, ``max_lateral_slip``, ``slip_time``,
        ``max_traction_ratio``, ``estimates``, ``message``.
    nominal_mass, nominal_inertia : float
        m (kg) and I0 (kg·m²) of the robot in the friction sweeps.
    lateral_limit : float
        :func:`lateral_friction_limit`: the friction below which the wheels cannot hold the circle.
    startup_ratio : float
        Peak traction/load ratio a wheel needed at μ = 20 from the paper's initial state (no slip).
    """

    friction_rows: list = field(default_factory=list)
    mass_rows: list = field(default_factory=list)
    nominal_mass: float = 0.5
    nominal_inertia: float = 0.5
    lateral_limit: float = 0.0
    startup_ratio: float = 0.0

    def friction_lines(self):
        return [(self.lateral_limit, "circle: M v ω / wheel load"), (self.startup_ratio, "start-up: peak traction / load")]

    def mass_lines(self):
        return []

    COLUMNS = (
        "series",
        "start",
        "wheel_friction",
        "m",
        "status",
        "tracking_status",
        "t_reached",
        "final_position_error",
        "max_wheel_slip",
        "max_lateral_slip",
        "slip_time",
        "max_traction_ratio",
    )

    def to_csv(self, path) -> Path:
        """Every row (the columns of :attr:`COLUMNS` and the estimates), atomically."""
        buf = io.StringIO()
        writer = csv.writer(buf)
        writer.writerow([*self.COLUMNS, "m_hat", "I0_hat", "message"])
        for r in self.friction_rows + self.mass_rows:
            est = r["estimates"] or [None, None]
            writer.writerow([_cell(r[k]) for k in self.COLUMNS] + [_cell(est[0]), _cell(est[1]), r["message"]])
        return atomic_write_text(path, buf.getvalue())

    def table(self) -> str:
        """A Markdown table of the rows (what docs/mujoco.md shows)."""
        head = "| sweep | start | μ | m [kg] | outcome | final error [m] | max wheel slip [m/s] | max lateral slip [m/s] | slipping [s] | peak traction/load |"
        lines = [head, "|" + "---|" * 10]
        for r in self.friction_rows + self.mass_rows:
            outcome = r["tracking_status"] if r["status"] == "success" else f"lost at {r['t_reached']:.2f} s ({r['status']})"
            lines.append(
                f"| {r['series']} | {r['start']} | {r['wheel_friction']:g} | {r['m']:.3g} | {outcome} | {_g(r['final_position_error'], '.2e')} | "
                f"{_g(r['max_wheel_slip'], '.2g')} | {_g(r['max_lateral_slip'], '.2g')} | {_g(r['slip_time'], '.3g')} | {_g(r['max_traction_ratio'], '.3g')} |"
            )
        return "\n".join(lines)


def _cell(v):
    if v is None:
        return ""
    return f"{v:.6g}" if isinstance(v, float) else v


#: q(0), q̇(0) on the paper's circle q_d = (2 cos t, 2 sin t, t) at t = 0.
ON_REFERENCE = {"q0": (2.0, 0.0, 0.0), "dq0": (0.0, 2.0, 1.0)}


def lateral_friction_limit(plant) -> float:
    """The friction below which the wheels cannot hold the paper's circle: M v ω / (the wheels' rest load).

    M is the robot's mass (what the centripetal force acts on), v ω = radius × rate² of the reference, the load the
    vertical force on the wheels at rest (the casters carry the rest of the weight); v ω / g when the wheels carry it all.
    """
    vw = float(PAPER_DEFAULTS["radius"]) * float(PAPER_DEFAULTS["angular_rate"]) ** 2
    return plant.effective.total_mass * vw / float(np.sum(plant.rest_wheel_load))


def _limit_row(series: str, start: str, plant, res) -> dict:
    m = res.metrics()
    return {
        "series": series,
        "start": start,
        "wheel_friction": float(plant.wheel_friction()[0]),
        "m": float(plant.effective.m),
        "I0": float(plant.effective.I0),
        "status": str(res.status),
        "tracking_status": m["tracking_status"],
        "t_reached": float(res.t[-1]) if res.t.size else 0.0,
        "final_position_error": m["final_position_error"],
        "max_wheel_slip": m.get("max_wheel_slip"),
        "max_lateral_slip": m.get("max_lateral_slip"),
        "slip_time": m.get("slip_time"),
        "max_traction_ratio": m.get("max_traction_ratio"),
        "estimates": m["estimates"],
        "message": res.message,
    }


def _one(series, start, plant, t_final, control_rate, record_interval, progress) -> dict:
    case = mujoco_case(plant, t_final=t_final, **(ON_REFERENCE if start == "on_reference" else {}))
    res = plant.run(case, control_rate=control_rate, record_interval=record_interval)
    row = _limit_row(series, start, plant, res)
    if progress is not None:
        progress(row)
    return row


def limits_study(
    *,
    paper_frictions=PAPER_FRICTIONS,
    reference_frictions=REFERENCE_FRICTIONS,
    mass_sweeps=MASS_SWEEPS,
    t_final: float = 20.0,
    control_rate: float = 1000.0,
    record_interval: float = 0.02,
    mjcf=None,
    progress=None,
) -> LimitsStudy:
    """Lower the wheel friction and change the robot's mass until the wheels slip and tracking is lost.

    Parameters
    ----------
    paper_frictions, reference_frictions : sequence of float
        Wheel friction coefficients of the runs from the paper's q(0) (the start-up torque burst) and of the runs
        started on the circle (only the steady lateral force v ω m is asked of the wheels).
    mass_sweeps : sequence of (friction, masses)
        For each friction, effective masses m (kg) reached by changing the chassis' mass (I0 kept), from the paper's q(0).
    t_final, control_rate, record_interval : float
        Horizon (s), controller rate (Hz) and record interval (s) of every run.
    mjcf : path, optional
        The MJCF (default: the shipped robot).
    progress : callable (row dict), optional
        Called after each run.

    Returns
    -------
    LimitsStudy
    """
    base = _plant(mjcf)
    fixed = base.effective.m - float(base.model.body_mass[base.index.chassis_body])  # what the chassis does not carry
    friction_rows = [
        _one("friction", "paper", _plant(mjcf, wheel_friction=mu), t_final, control_rate, record_interval, progress)
        for mu in paper_frictions
    ]
    friction_rows += [
        _one("friction", "on_reference", _plant(mjcf, wheel_friction=mu), t_final, control_rate, record_interval, progress)
        for mu in reference_frictions
    ]
    mass_rows = []
    for mu, masses in mass_sweeps:
        for target in masses:
            plant = _plant(mjcf, wheel_friction=mu, chassis_mass=target - fixed)
            mass_rows.append(_one(f"mass, μ = {mu:g}", "paper", plant, t_final, control_rate, record_interval, progress))
    ratios = [r["max_traction_ratio"] for r in friction_rows if r["start"] == "paper" and r["wheel_friction"] == max(paper_frictions)]
    return LimitsStudy(
        friction_rows=friction_rows,
        mass_rows=mass_rows,
        nominal_mass=float(base.effective.m),
        nominal_inertia=float(base.effective.I0),
        lateral_limit=lateral_friction_limit(base),
        startup_ratio=float(ratios[0]) if ratios and ratios[0] is not None else 0.0,
    )
