"""The car-like robot study: simulate :func:`nonholo.car_case`, write figures, CSV and metrics."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..backends import simulate
from ..cases.car import car_case
from ..errors import SimulationInterrupted
from ..files import atomic_write_text
from ..report import write_case_report
from ..simulation.options import RecordOptions, SolverOptions
from .paper import (
    CaseInterrupted,
    CaseReport,
    case_title,
    conditions_lines,
    estimates_text,
    failure_message,
    interrupted_outputs,
    quantity_text,
    status_text,
    tracking_text,
    unit_text,
    write_case_outputs,
)

__all__ = ["CarReport", "run_car", "car_outputs", "car_figures"]


def car_figures() -> tuple:
    """(file stem, plot function) of every figure ``nonholo car`` writes (imports matplotlib).

    The same figures under the same names as ``nonholo paper`` (:data:`nonholo.plotting.PAPER_FIGURES`:
    ``fig02_tracking_errors`` … ``fig10_force``, ``lyapunov``, ``torques``).
    """
    from ..plotting.figures import PAPER_FIGURES

    return PAPER_FIGURES


#: The report of :func:`run_car`.
CarReport = CaseReport


def run_car(
    out_dir, *, t_final: float = 20.0, path: str = "sine", solver: SolverOptions = SolverOptions(), progress=None, **overrides
) -> CarReport:
    """Simulate the car case and write its figures, time series, metrics and summary into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Output folder (created).
    t_final : float
        Horizon, s.
    path : {"sine", "lane-change"}
        Reference path.
    solver : SolverOptions
        Integrator options.
    progress : callable (t, t_final), optional
        Progress callback.
    **overrides
        Passed to :func:`nonholo.car_case`.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    case = car_case(t_final=t_final, path=path, **overrides)
    return car_outputs(out, case, solver=solver, progress=progress)


def car_outputs(
    out: Path,
    case,
    *,
    solver: SolverOptions = SolverOptions(),
    record: RecordOptions = RecordOptions(),
    progress=None,
    backend: str = "scipy",
    extra: dict | None = None,
) -> CarReport:
    """Simulate a car case on its horizon and write what ``nonholo car`` writes into ``out``.

    Parameters
    ----------
    out : Path
        Existing output folder.
    case : Case
        A case of :func:`nonholo.car_case` (its plant may have other true parameters).
    solver, record : SolverOptions, RecordOptions
        Options of :func:`nonholo.simulate`.
    progress : callable (t, t_final), optional
        Progress callback.
    backend : {"scipy", "compiled"}
        Simulation backend.
    extra : dict, optional
        Entries added to metrics.json.
    """
    try:
        result = simulate(case, case.t_final, solver=solver, record=record, progress=progress, backend=backend)
    except SimulationInterrupted as exc:
        raise CaseInterrupted(interrupted_outputs(out, case, exc.result, case_title(extra or {}, "nonholo car"), extra)) from None
    metrics = result.metrics()
    metrics["synthesis"] = case.synthesis.to_dict()
    metrics["gain_source"] = case.info["gain_source"]
    metrics["path"] = case.info["options"]["path"]
    metrics["initial_estimates"] = case.info["initial_estimates"]
    metrics.update(extra or {})
    files = write_case_outputs(out, case, result, metrics, figures=car_figures())
    summary = _summary(metrics, result)
    files.append(atomic_write_text(out / "summary.txt", summary + "\n"))
    title = case_title(metrics, "nonholo car: the car-like robot")
    files.append(write_case_report(out, metrics, title=title, summary=summary, files=files))
    return CarReport(
        out_dir=out, metrics=metrics, files=tuple(files), summary=summary, status=result.status, error=failure_message(case, result)
    )


def _fmt(v, spec=".4g"):
    return "n/a" if v is None else format(v, spec)


def _summary(m: dict, result) -> str:
    K = np.asarray(m["K"]).ravel()
    title = case_title(m, "nonholo car")
    return "\n".join(
        [
            f"{title}: car-like robot (n = 4, chained form), {m['path']} path, t_final = {_fmt(m['t_final'])} s — "
            f"status {status_text(m)}, {tracking_text(m)} ({m['message']})",
            f"  gain K = [{', '.join(f'{k:.4f}' for k in K)}] ({m['gain_source']}), D = {m['D']:g}, T = {m['T']:g}, "
            f"||F(sI-A-BK)^-1 E||_inf = {m['hinf_norm']:.4f}, k1 = {m['k1']:g}",
            f"  final position error {_fmt(m['final_position_error'], '.3e')} m, heading error {_fmt(m['final_heading_error'], '.3e')} rad, "
            f"||y|| {_fmt(m['final_chained_error'], '.3e')}, settling time (0.02 m) {quantity_text(m['settling_time'], 's')}",
            f"  estimates {estimates_text(m)}; peak |input| {_fmt(m['peak_torque'])} {unit_text(m, 'peak_torque')}",
            f"  V: {_fmt(m['V_initial'])} -> {_fmt(m['V_final'])} (largest increase {_fmt(m['V_max_increase'], '.2e')}); "
            f"max |J q'| {_fmt(m['max_constraint_residual'], '.2e')}",
            *conditions_lines(result),
        ]
    )
