"""Reproduction of Section IV: simulate, then write figures, CSV and metrics."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..backends import simulate
from ..cases import PAPER_GAIN, paper_case
from ..cases.paper import ELECTRIC_OPTIONS
from ..errors import ForceNotControllableWarning, SimulationError, SimulationInterrupted
from ..files import atomic_write_json, atomic_write_text
from ..report import write_case_report
from ..results import RESULT_FILE, schema_path
from ..simulation.options import RecordOptions, SolverOptions
from ..status import RunStatus
from ..synthesis import verify_gain
from .case_text import (
    FORCE_NOTE,
    case_title,
    conditions_lines,
    electric_lines,
    estimates_text,
    paper_summary,
    quantity_text,
    status_text,
    tracking_text,
    unit_text,
)

__all__ = [
    "CaseReport",
    "PaperReport",
    "reproduce_paper",
    "paper_outputs",
    "write_case_outputs",
    "failure_message",
    "mark_failed",
    "FORCE_NOTE",
    "quantity_text",
    "status_text",
    "tracking_text",
    "conditions_lines",
    "electric_lines",
    "unit_text",
    "estimates_text",
    "case_title",
]


@dataclass(frozen=True)
class CaseReport:
    """What a case run that writes an output folder produced (paper, car, a scenario).

    ``status`` is the run's :class:`~nonholo.RunStatus`; ``error`` is the message of a failed run (the
    :class:`~nonholo.SimulationError` text, naming the time and the cause), None otherwise.
    """

    out_dir: Path
    metrics: dict
    files: tuple[Path, ...]
    summary: str
    status: str
    error: str | None = None


#: The report of :func:`reproduce_paper`.
PaperReport = CaseReport


def reproduce_paper(
    out_dir, *, t_final: float = 20.0, solver: SolverOptions = SolverOptions(), progress=None, backend: str = "scipy", **overrides
) -> PaperReport:
    """Run the paper case and write its figures, time series and metrics into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Output folder (created).
    t_final : float
        Horizon, s.
    solver : SolverOptions
        Integrator options.
    progress : callable (t, t_final), optional
        Progress callback.
    backend : {"scipy", "compiled"}
        Simulation backend (see :func:`nonholo.simulate`).
    **overrides
        Passed to :func:`nonholo.paper_case`.

    Returns
    -------
    PaperReport
        A failed run still writes its partial time series and a metrics.json with status "failed"
        (``report.error`` says when and why).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)  # stated in the summary instead
        case = paper_case(t_final=t_final, **overrides)
    from .force import force_gain_sweep

    sweep_options = {k: v for k, v in overrides.items() if k not in ("force_gain", "force_feedforward")}
    return paper_outputs(
        out,
        case,
        solver=solver,
        progress=progress,
        backend=backend,
        sweep=lambda gains: force_gain_sweep(gains, t_final=t_final, solver=solver, backend=backend, **sweep_options),
        torque_twin=None if case.drive is None else lambda: _torque_twin(t_final, solver, backend, overrides),
    )


def _torque_twin(t_final: float, solver: SolverOptions, backend: str, overrides: dict):
    """The torque-driven run of the same case (the electric options left out), for the comparison figure."""
    options = {k: v for k, v in overrides.items() if k != "drive" and k not in ELECTRIC_OPTIONS}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        case = paper_case(t_final=t_final, **options)
    return simulate(case, t_final, solver=solver, backend=backend)


def paper_outputs(
    out: Path,
    case,
    *,
    solver: SolverOptions = SolverOptions(),
    record: RecordOptions = RecordOptions(),
    progress=None,
    backend: str = "scipy",
    sweep=None,
    extra: dict | None = None,
    torque_twin=None,
) -> CaseReport:
    """Simulate a paper-family case on its horizon and write what ``nonholo paper`` writes into ``out``.

    Parameters
    ----------
    out : Path
        Existing output folder.
    case : Case
        A case of :func:`nonholo.paper_case` (its plant may have other true parameters).
    solver, record : SolverOptions, RecordOptions
        Options of :func:`nonholo.simulate`.
    progress : callable (t, t_final), optional
        Progress callback.
    backend : {"scipy", "compiled"}
        Simulation backend.
    sweep : callable (gains) -> ForceGainSweep, optional
        The force-gain sweep of a force-controllable case (skipped when None or when the run failed).
    extra : dict, optional
        Entries added to metrics.json.
    torque_twin : callable () -> SimulationResult, optional
        For an electric case: the torque-driven run of the same case; adds ``drive_comparison`` to
        metrics.json and ``drive_comparison.png`` (skipped when None or when the run failed).
    """
    try:
        result = simulate(case, case.t_final, solver=solver, record=record, progress=progress, backend=backend)
    except SimulationInterrupted as exc:
        title = case_title(extra or {}, "nonholo paper: Section IV")
        raise CaseInterrupted(interrupted_outputs(out, case, exc.result, title, extra)) from None
    metrics = result.metrics()
    paper_gain = verify_gain(PAPER_GAIN, 3, case.assumption.D, case.assumption.T)
    metrics["synthesis"] = case.synthesis.to_dict()
    metrics["gain_source"] = case.info["gain_source"]
    metrics["paper_gain_check"] = {
        "K": np.asarray(PAPER_GAIN).ravel().tolist(),
        "admissible": bool(paper_gain.admissible),
        "hinf_norm": float(paper_gain.hinf_norm),
        "max_uncertainty": float(paper_gain.max_uncertainty),
    }
    metrics.update(extra or {})
    files = write_case_outputs(out, case, result, metrics)
    table = None
    if case.controller.force_controllable and sweep is not None and RunStatus(result.status).ok:
        table = _force_study(out, case, result, metrics, sweep, files)
    if torque_twin is not None and RunStatus(result.status).ok:
        _drive_comparison(out, result, torque_twin(), metrics, files)
    if _identification_run(case) and result.t.size:
        _identification_figure(out, result, files)
    summary = paper_summary(metrics, result, table)
    files.append(atomic_write_text(out / "summary.txt", summary + "\n"))
    files.append(write_case_report(out, metrics, title=case_title(metrics, "nonholo paper: Section IV"), summary=summary, files=files))
    return CaseReport(
        out_dir=out, metrics=metrics, files=tuple(files), summary=summary, status=result.status, error=failure_message(case, result)
    )


def _force_study(out: Path, case, result, metrics: dict, sweep, files: list):
    """The force-gain sweep of a force-controllable case: CSV, figure, metrics (rewritten)."""
    from ..plotting.figures import plot_force_error_law
    from ..plotting.output import save_figure
    from .force import natural_force

    lam_nat = natural_force(case, result.q[-1], result.dq[-1])
    K_l = np.asarray(case.controller.gains.force_gain)
    metrics["lambda_natural_final"] = float(lam_nat[0]) if lam_nat.size == 1 else lam_nat.tolist()
    metrics["lambda_error_predicted"] = float(np.linalg.norm(np.linalg.solve(np.eye(K_l.shape[0]) + K_l, lam_nat)))
    table = sweep(sorted({0.0, 0.36, 1.0, 3.0, 10.0, 30.0, float(K_l[0, 0])}))
    metrics["force_gain_sweep"] = table.to_dict()
    table.to_csv(out / "force_gain_sweep.csv")
    files.append(out / "force_gain_sweep.csv")
    files.extend(save_figure(plot_force_error_law(table), out / "force_error_vs_gain"))
    files[0] = atomic_write_json(out / "metrics.json", metrics)
    return table


def _drive_comparison(out: Path, electric, torque, metrics: dict, files: list) -> None:
    """Voltage-driven against torque-driven: metrics (rewritten) and drive_comparison.png."""
    from ..plotting.figures import plot_drive_comparison
    from ..plotting.output import save_figure

    me, mt = electric.metrics(), torque.metrics()
    keys = ("final_position_error", "settling_time", "peak_torque", "iae", "control_energy")
    n = min(len(electric.t), len(torque.t))
    metrics["drive_comparison"] = {
        "voltage_driven": {k: me[k] for k in keys},
        "torque_driven": {k: mt[k] for k in keys},
        "max_position_difference": float(np.abs(electric.q[:n, :2] - torque.q[:n, :2]).max()),
    }
    files.extend(save_figure(plot_drive_comparison(electric, torque), out / "drive_comparison"))
    files[0] = atomic_write_json(out / "metrics.json", metrics)


def _identification_run(case) -> bool:
    """A run about identification (composite adaptation or the exciting reference): it gets identification.png."""
    return getattr(case.controller, "composite", None) is not None or getattr(case.controller.reference, "name", "") == "exciting-circle"


def _identification_figure(out: Path, result, files: list) -> None:
    """identification.png: estimate errors, window excitation, information condition number (docs/identification.md)."""
    from ..plotting.identification import plot_identification
    from ..plotting.output import save_figure

    files.extend(save_figure(plot_identification(result), out / "identification"))


class CaseInterrupted(KeyboardInterrupt):
    """A case command was interrupted (Ctrl-C) during its simulation; ``report`` (a :class:`CaseReport`, status
    "interrupted") names what was kept: the partial timeseries.csv, result.npz, metrics.json and report.html."""

    def __init__(self, report: CaseReport):
        super().__init__(f"interrupted at t = {report.metrics.get('t_reached', 0.0):.6g} s")
        self.report = report


def interrupted_outputs(out: Path, case, result, title: str, extra: dict | None = None) -> CaseReport:
    """Write what an interrupted run reached, marked interrupted: metrics.json, timeseries.csv, result.npz, summary.txt and
    report.html (no figures: Ctrl-C must stop within a second)."""
    metrics = {**result.metrics(), **(extra or {})}
    t = float(result.t[-1]) if result.t.size else 0.0
    metrics.update(
        status="interrupted",
        simulation_status=str(result.status),
        message=f"interrupted by the user (SIGINT) at t = {t:.6g} s of {case.t_final:g} s; the outputs hold the run up to then",
        partial=True,
        t_reached=t,
        converged=False,
        tracking_status="interrupted",
    )
    files = write_case_outputs(out, case, result, metrics, figures=())
    summary = (
        f"{title}: INTERRUPTED at t = {t:.6g} s of {case.t_final:g} s; partial timeseries.csv and result.npz "
        f"({result.t.size} samples), metrics.json and report.html marked interrupted in {out}"
    )
    files.append(atomic_write_text(out / "summary.txt", summary + "\n"))
    files.append(write_case_report(out, metrics, title=title, summary=summary, files=files))
    return CaseReport(out_dir=out, metrics=metrics, files=tuple(files), summary=summary, status="interrupted")


def failure_message(case, result) -> str | None:
    """The message of a failed run (as :class:`~nonholo.SimulationError` words it: the time and the cause), else None."""
    if RunStatus(result.status).ok:
        return None
    return str(SimulationError(f"simulation of {case.name!r} failed: {result.message}"))


def mark_failed(metrics: dict, case, result) -> None:
    """Mark ``metrics`` of a failed run: status "failed", the run status under ``simulation_status``, the message."""
    metrics["simulation_status"] = str(result.status)
    metrics["status"] = "failed"
    metrics["message"] = failure_message(case, result)
    metrics["partial"] = True
    metrics["t_reached"] = float(result.t[-1]) if result.t.size else 0.0


def write_case_outputs(out: Path, case, result, metrics: dict, figures=None) -> list[Path]:
    """Write metrics.json (with Assumption 1 and provenance), timeseries.csv and the figures.

    Parameters
    ----------
    out : Path or str
        Existing output folder.
    case : Case
        The simulated case.
    result : SimulationResult
        Its result.
    metrics : dict
        ``result.metrics()`` plus any case-specific entries; completed in place (a failed run's are
        marked by :func:`mark_failed`).
    figures : sequence of (stem, plot function (result, plant=None)), optional
        Defaults to :data:`nonholo.plotting.PAPER_FIGURES`, with
        :data:`~nonholo.plotting.figures.ELECTRIC_FIGURES` (currents, voltages, electrical estimates)
        for an electric drive. Each is written in the formats of
        :func:`nonholo.plotting.output.figure_formats` (png by default); the true plant is passed to
        draw λ_nat on the force figure.

    Returns
    -------
    list of Path
        The files written (atomically).
    """
    from ..plotting.figures import ELECTRIC_FIGURES, PAPER_FIGURES
    from ..plotting.output import save_figure

    out = Path(out)  # a str path too
    failed = not RunStatus(result.status).ok
    if figures is None:
        figures = PAPER_FIGURES + (ELECTRIC_FIGURES if result.electric else ())
    if failed and RunStatus(result.status) is not RunStatus.INTERRUPTED:
        mark_failed(metrics, case, result)
    metrics["assumption1"] = case.assumption.to_dict()
    metrics["units"] = result.metric_units()
    metrics["provenance"] = result.provenance
    files = [atomic_write_json(out / "metrics.json", metrics)]
    files += [result.to_csv(out / "timeseries.csv"), schema_path(out / "timeseries.csv"), result.save(out / RESULT_FILE)]
    skipped = {}
    for stem, fn in figures:
        try:
            fig = fn(result, plant=case.plant)
        except Exception as exc:  # a partial series may not plot; the failed run's data are written all the same
            if not failed:
                raise
            skipped[stem] = f"{type(exc).__name__}: {exc}"
            continue
        files.extend(save_figure(fig, out / stem))
    if skipped:
        metrics["figures_not_written"] = skipped
        files[0] = atomic_write_json(out / "metrics.json", metrics)
    return files
