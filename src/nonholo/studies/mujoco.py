"""The paper's case on a MuJoCo robot, beside the ideal-constraint simulation, and where the ideal model breaks.

:func:`run_mujoco_paper` is ``nonholo paper --plant mujoco``; :func:`limits_study` lowers the wheel friction
and changes the robot's mass until the wheels slip and tracking is lost (docs/mujoco.md,
``examples/mujoco_limits.py``).  Both need the optional extra ``nonholo[mujoco]``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..backends import simulate
from ..files import atomic_write_json, atomic_write_text
from ..report import write_case_report
from ..results import schema_path
from ..simulation.options import RecordOptions, ZeroOrderHold
from ..status import RunStatus
from .mujoco_case import mujoco_case, mujoco_plant, optional_number
from .mujoco_limits import MASS_SWEEPS, PAPER_FRICTIONS, REFERENCE_FRICTIONS, LimitsStudy, lateral_friction_limit, limits_study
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
    plant = mujoco_plant(mjcf, wheel_friction=wheel_friction)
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


def _summary(m: dict) -> str:
    mu, eff, ideal = m["mujoco"], m["mujoco"]["effective_parameters"], m["ideal"]
    lines = [
        f"nonholo paper --plant mujoco: Section IV on a MuJoCo robot (mujoco {mu['mujoco_version']}), t_final = {optional_number(m['t_final'], 'g')} s "
        f"— status {status_text(m)}, {tracking_text(m)} ({m['message']})",
        f"  robot: {mu['mjcf']}; effective parameters from MuJoCo's mass matrix m = {eff['m']:.4f} kg (its bodies weigh "
        f"{eff['total_mass']:.4f} kg), I0 = {eff['I0']:.4f} kg m^2, r = {eff['r']:.5f} m, L = {eff['L']:.4f} m; wheel friction "
        f"{', '.join(f'{x:g}' for x in mu['wheel_friction'])}",
        f"  control {mu['control_rate_hz']:g} Hz (zero-order hold) in both runs; MuJoCo step {mu['timestep'] * 1e3:g} ms",
        f"  final position error: MuJoCo {optional_number(m['final_position_error'], '.3e')} m, ideal {optional_number(ideal['final_position_error'], '.3e')} m; "
        f"heading {optional_number(m['final_heading_error'], '.3e')} / {optional_number(ideal['final_heading_error'], '.3e')} rad; settling time (0.02 m) "
        f"{quantity_text(m['settling_time'], 's')} / {quantity_text(ideal['settling_time'], 's')}",
        f"  estimates (m, I0): MuJoCo {', '.join(f'{v:.4f}' for v in m['estimates'])}; ideal {', '.join(f'{v:.4f}' for v in ideal['estimates'])}; "
        f"peak |tau| {optional_number(m['peak_torque'], '.4g')} / {optional_number(ideal['peak_torque'], '.4g')} N m",
    ]
    if "max_wheel_slip" in m:
        lines.append(
            f"  slip: max wheel slip {optional_number(m['max_wheel_slip'])} m/s, max lateral slip {optional_number(m['max_lateral_slip'])} m/s (final "
            f"{optional_number(m['final_lateral_slip'])} m/s), above {m['slip_threshold']:g} m/s for {optional_number(m['slip_time'])} s; peak traction/load "
            f"ratio of a wheel {optional_number(m['max_traction_ratio'])}"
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
