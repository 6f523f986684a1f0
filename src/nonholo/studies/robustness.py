"""Robustness study (``nonholo study``): the sweep of the shipped scenario ``robustness`` (scenarios/robustness.toml).

The study is defined by the scenario: the paper case over random initial poses around the reference circle,
±50 % errors in the initial parameter estimates and ±20 % in the true plant parameters.  It runs on
:func:`nonholo.studies.sweep.run_sweep` (locally or on a Dask cluster, resumable) and writes the sweep's
folder, plus the study's own files of before: ``batch_runs.csv`` (one row per run with every effective input
under its old name: ``m_true``, ``x0``, ``m_hat0``, …), ``batch_summary.json`` and ``batch_histograms.png`` (the sweep's ``fig_histograms.png`` under its old name).
The old perturbation options stay as replacements of the scenario's draws: ``q0_std`` (normal offsets of q(0)
instead of the poses), ``parameter_std`` and ``estimate_std`` (log-normal factors exp(σ ξ) of the true
parameters and of β̂(0)).
"""

from __future__ import annotations

import io
import json
import math
import numbers
import shlex
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..compiled.batch import SCALAR_METRICS, BatchResult, verdict_name
from ..errors import ForceNotControllableWarning, InputError
from ..files import atomic_write_bytes, atomic_write_json, atomic_write_text
from ..report import write_summary_report
from ..results import run_context
from ..scenarios import find_scenario, loads_scenario
from ..scenarios.loader import dumps_toml
from ..scenarios.sweep import Variable
from ..simulation.options import SolverOptions
from ..status import RunStatus, TrackingVerdict
from ..version import __version__
from .cluster import require
from .sweep import RESOLVED, SweepInterrupted, read_runs, run_sweep, scenario_of_run, summary_units
from .sweep_runs import table_columns

__all__ = [
    "RobustnessReport",
    "StudyInterrupted",
    "robustness_study",
    "check_study_inputs",
    "study_run_case",
    "rerun_study_run",
    "WORST_RUNS",
    "STUDY_SCENARIO",
]

#: How many of the worst runs the summary names.
WORST_RUNS = 5
#: The shipped scenario that defines the study.
STUDY_SCENARIO = "robustness"


@dataclass(frozen=True)
class RobustnessReport:
    """What :func:`robustness_study` produced.

    ``status`` is "complete", or "interrupted" when the sweep was stopped (Ctrl-C): then ``batch_runs.csv``
    holds the finished runs only, and ``nonholo study --resume`` continues.
    """

    out_dir: Path
    summary: dict
    files: tuple[Path, ...]
    text: str
    status: str = "complete"
    batch: object = field(default=None, repr=False)

    def _repr_html_(self) -> str:
        """The notebook view: counts and verdicts first, the metrics with units, the histogram figure."""
        from .notebook import sweep_html

        return sweep_html(self, "nonholo study (robustness)")


class StudyInterrupted(SweepInterrupted):
    """:func:`robustness_study` was interrupted: ``report`` says what was kept."""

    def __init__(self, report: RobustnessReport, done: int, total: int):
        super().__init__(report.out_dir, done, total, report.text)
        self.report = report
        self.result = report.batch


# ------------------------------------------------------------------ inputs
def _real(name: str, value, *, minimum: float = 0.0, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)):
        raise InputError(f"{name}={value!r} must be a finite number")
    if float(value) < minimum or (strict and float(value) <= minimum):
        raise InputError(f"{name}={value!r} must be {'>' if strict else '>='} {minimum:g}")
    return float(value)


def _spread(name: str, sigma: float) -> None:
    """Refuse a log-normal spread whose extreme draws are 0 or inf (exp under- or overflows)."""
    lo, hi = Variable(name, "lognormal", (1.0, sigma), low=0.0, relative=True, base=1.0).support()
    if not (lo > 0 and math.isfinite(hi)):
        raise InputError(
            f"{name}={sigma!r} (--{name.replace('_', '-')}) is too large: exp(σ ξ) under- or overflows, so some runs would get "
            "a value of 0 or inf; use a spread of a few units at most (σ = 1 already spans a factor e² ≈ 7.4 at 2σ)"
        )


def check_study_inputs(n_runs, seed, q0_std, parameter_std, estimate_std, t_final):
    """Refuse bad study inputs before anything runs (None: the scenario's); returns q0_std as an array of 3 (or None)."""
    if n_runs is not None and (isinstance(n_runs, bool) or not isinstance(n_runs, numbers.Integral) or n_runs < 1):
        raise InputError(f"n_runs={n_runs!r} must be a positive integer")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0):
        raise InputError(f"seed={seed!r} must be a non-negative integer")
    q = None
    if q0_std is not None:
        try:
            q = np.asarray(q0_std, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"q0_std={q0_std!r} must be 1 or 3 standard deviations (m, m, rad)") from None
        q = np.broadcast_to(q, (3,)).copy() if q.ndim == 0 or q.shape == (1,) else q
        if q.shape != (3,) or not np.all(np.isfinite(q)) or np.any(q < 0):
            raise InputError(f"q0_std={q0_std!r} must be 1 or 3 finite, non-negative standard deviations (m, m, rad)")
    for name, value in (("parameter_std", parameter_std), ("estimate_std", estimate_std)):
        if value is not None:
            _spread(name, _real(name, value))
    if t_final is not None:
        _real("t_final", t_final, strict=True)
    return q


def _replace_draws(doc: dict, prefix: str, draws: dict) -> None:
    """Drop the [sweep.vary] entries of ``prefix`` and add ``draws``."""
    vary = doc.setdefault("sweep", {}).setdefault("vary", {})
    for key in [k for k in vary if k.startswith(prefix)]:
        del vary[key]
    vary.update(draws)


def _study_document(scenario, n_runs, seed, q0_std, parameter_std, estimate_std, t_final, solver) -> tuple[dict, Path]:
    """The robustness scenario's document with the study's options applied (the old options replace draws)."""
    path = find_scenario(scenario)
    doc = tomllib.loads(path.read_text(encoding="utf-8"))
    sweep = doc.setdefault("sweep", {})
    if n_runs is not None:
        sweep["samples"] = int(n_runs)
    if seed is not None:
        sweep["seed"] = int(seed)
    sim = doc.setdefault("simulation", {})
    if t_final is not None:
        sim["t_final"] = float(t_final)
    if solver is not None:
        sim.update(method=solver.method, rtol=float(solver.rtol), atol=float(solver.atol), max_step=float(solver.max_step))
        sim["max_steps"] = int(solver.max_steps)
    if q0_std is not None:
        sweep.pop("pose", None)
        q0 = doc.get("initial", {}).get("q0", [3.0, 0.0, 0.5])
        _replace_draws(doc, "initial.q0", {f"initial.q0[{i}]": {"normal": [float(q0[i]), float(s)]} for i, s in enumerate(q0_std) if s > 0})
    for value, prefix, names in (
        (parameter_std, "plant.", [f"plant.{k}" for k in ("m", "I0", "r", "L")]),
        (estimate_std, "controller.initial_estimates", [f"controller.initial_estimates[{j}]" for j in range(2)]),
    ):
        if value is not None:
            _replace_draws(doc, prefix, {k: {"lognormal": [1.0, float(value)], "relative": True} for k in names} if value > 0 else {})
    return doc, path


# ------------------------------------------------------------------ the old files
def _effective_inputs(sc, table) -> dict[str, np.ndarray]:
    """Every run's true plant parameters, q(0), q̇(0), β̂(0) under the study's old column names."""
    case = sc.case
    n = len(table)
    cols = set(table.column_names)

    def column(path, base):
        return table.column(path).to_numpy() if path in cols else np.full(n, float(base))

    out = {}
    params = case.plant.params
    for f in params.__dataclass_fields__:
        out[f"{f}_true"] = column(f"plant.{f}", getattr(params, f))
    names = case.plant.coordinate_names
    for i, q in enumerate(names):
        out[f"{q}0"] = column(f"initial.q0[{i}]", case.initial.q[i])
    for i, q in enumerate(names):
        out[f"d{q}0"] = column(f"initial.dq0[{i}]", case.initial.dq[i])
    for j, b in enumerate(case.plant.parameter_names):
        out[f"{b}_hat0"] = column(f"controller.initial_estimates[{j}]", case.controller.initial_estimates[j])
    return out


def _batch_of(sc, table, n_runs: int) -> BatchResult:
    """A BatchResult of the table's runs (the study's summary, worst runs and histograms are its methods); unfinished runs interrupted."""
    codes = {m.value: m.code for m in RunStatus}
    vcodes = {v.value: v.code for v in TrackingVerdict}
    rows = table.column("run").to_numpy()
    p = len(sc.case.plant.parameter_names)
    status = np.full(n_runs, RunStatus.INTERRUPTED.code, dtype=np.int64)
    status[rows] = [codes[s] for s in table.column("status").to_pylist()]
    verdict = np.full(n_runs, -1, dtype=np.int64)
    verdict[rows] = [vcodes.get(v, -1) for v in table.column("verdict").to_pylist()]
    metrics = {}
    for name in (*SCALAR_METRICS, "iae", "control_energy"):
        v = np.full(n_runs, np.nan)
        v[rows] = table.column(name).to_numpy()
        metrics[name] = v
    est = np.full((n_runs, p), np.nan)
    for j, b in enumerate(sc.case.plant.parameter_names):
        est[rows, j] = table.column(f"final_estimate.{b}").to_numpy()
    metrics["estimates"] = est
    messages = [RunStatus.INTERRUPTED.describe()] * n_runs
    for i, m in zip(rows.tolist(), table.column("message").to_pylist()):
        messages[i] = m
    n = sc.case.plant.n_coords
    return BatchResult(
        metrics=metrics,
        status=status,
        messages=tuple(messages),
        final_state=np.full((n_runs, 2 * n + p), np.nan),
        inputs={},
        names={
            "q": sc.case.plant.coordinate_names,
            "beta": sc.case.plant.parameter_names,
            "units": {k: list(v) for k, v in sc.case.plant.units.items()},
        },
        verdict=verdict,
        partial=bool(np.any(status == RunStatus.INTERRUPTED.code)),
        t_final=float(sc.t_final),
    )


def _batch_csv(batch: BatchResult, table, inputs: dict) -> str:
    """One row per finished run: run, status, verdict, metrics, final estimates, every effective input, message."""
    rows = table.column("run").to_numpy()
    status = {m.code: m.value for m in RunStatus}
    beta = list(batch.names["beta"])
    header = [*SCALAR_METRICS, *(f"{b}_hat" for b in beta), *inputs]
    cols = [batch.metrics[k][rows] for k in SCALAR_METRICS] + [batch.metrics["estimates"][rows, j] for j in range(len(beta))]
    text_cols = [[f"{float(v):.10g}" for v in c.tolist()] for c in cols]
    text_cols += [[repr(float(v)) for v in np.asarray(c).tolist()] for c in inputs.values()]  # exactly: 17 digits round-trip
    buf = io.StringIO()
    buf.write(",".join(["run", "status", "verdict", *header, "message"]) + "\n")
    for j, i in enumerate(rows.tolist()):
        msg = batch.messages[i].replace('"', "'")
        buf.write(f'{i},{status[int(batch.status[i])]},{verdict_name(int(batch.verdict[i]))},{",".join(c[j] for c in text_cols)},"{msg}"\n')
    return buf.getvalue()


def _rerun_snippet(out: Path, run: int) -> str:
    code = f"from nonholo.studies.robustness import rerun_study_run; r = rerun_study_run({json.dumps(str(out))}, {run}); print(r.message)"
    return "python -c " + shlex.quote(code)


def _worst(batch: BatchResult, out: Path) -> list[dict]:
    rows = []
    for i in batch.worst(WORST_RUNS).tolist():
        pe = float(batch.metrics["final_position_error"][i])
        rows.append(
            {
                "run": i,
                "status": RunStatus.from_code(int(batch.status[i])).value,
                "verdict": verdict_name(int(batch.verdict[i])),
                "final_position_error": pe if math.isfinite(pe) else None,
                "message": batch.messages[i],
                "rerun": _rerun_snippet(out, i),
            }
        )
    return rows


def _study_summary(batch: BatchResult, sc, out: Path, status: str, stats: dict) -> dict:
    summary = {"status": status, **batch.summary()}
    summary["stats"] = {
        **stats,
        "method": sc.solver.method,
        "rtol": sc.solver.rtol,
        "atol": sc.solver.atol,
        "max_steps": sc.solver.max_steps,
    }
    summary["perturbation"] = {"scenario": sc.name, **sc.sweep.to_dict(), "t_final": sc.t_final, "resolved": RESOLVED}
    summary["case_options"] = {k: v for k, v in sc.resolved.items() if k != "sweep"}
    summary["worst_runs"] = _worst(batch, out)
    first = summary["worst_runs"][0]["rerun"] if summary["worst_runs"] else _rerun_snippet(out, 0)
    summary["rerun"] = "rerun a run alone with nonholo.studies.robustness.rerun_study_run(out_dir, run), e.g. " + first
    return summary


def _histograms_alias(out: Path) -> list[Path]:
    """``batch_histograms.*``, the study's old name of the sweep's histogram figure: a copy of ``fig_histograms.*``.

    Both names are kept (a contract); the figure is one (:func:`nonholo.plotting.sweep.plot_batch_histograms` of the
    whole sweep, drawn by :func:`~nonholo.studies.sweep.run_sweep`), in every format the sweep wrote.
    """
    from ..plotting.output import current_formats
    from .sweep import FIGURES

    stem = Path(FIGURES[0]).stem
    return [
        atomic_write_bytes(out / f"batch_histograms.{fmt}", (out / f"{stem}.{fmt}").read_bytes())
        for fmt in current_formats()
        if (out / f"{stem}.{fmt}").exists()
    ]


def _write_study_files(sc, out: Path, n_runs: int, status: str, stats: dict, table) -> tuple[BatchResult, dict, list[Path]]:
    batch = _batch_of(sc, table, n_runs)
    summary = _study_summary(batch, sc, out, status, stats)
    summary["units"] = summary_units(table_columns(sc.sweep, sc))
    summary["provenance"] = {**sc.provenance, "nonholo": __version__, **run_context()}
    files = [
        atomic_write_text(out / "batch_runs.csv", _batch_csv(batch, table, _effective_inputs(sc, table))),
        atomic_write_json(out / "batch_summary.json", summary),
    ]
    if status == "complete":
        files.extend(_histograms_alias(out))
    return batch, summary, files


def _study_report(out: Path, summary: dict, text: str, sc, files) -> Path:
    """report.html of the study (batch_summary.json's tables, the nominal run's case, the figures among ``files``), replacing the sweep's."""
    from .report_case import saved_run_metrics

    title = "nonholo study: robustness of the paper case"
    return write_summary_report(out, summary, title=title, text=text, case=saved_run_metrics(out, sc.case, files), files=files)


def _finished_table(out: Path):
    """The rows of the finished parts of an interrupted sweep (in run order), or None."""
    pa, pq = require("pyarrow"), require("pyarrow.parquet")
    tables = [pq.read_table(p) for p in sorted((out / "parts").glob("part-*.parquet"))]
    return pa.concat_tables(tables) if tables else None


# ------------------------------------------------------------------ the study
def robustness_study(
    out_dir,
    *,
    n_runs: int | None = None,
    seed: int | None = None,
    q0_std=None,
    parameter_std: float | None = None,
    estimate_std: float | None = None,
    t_final: float | None = None,
    solver: SolverOptions | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    progress=None,
    scenario: str = STUDY_SCENARIO,
    scheduler: str | None = None,
    security=None,
    resume: bool = False,
    threads: int | None = None,
) -> RobustnessReport:
    """Run the robustness sweep (scenario ``robustness``) and write the sweep's folder and the study's files.

    Parameters
    ----------
    out_dir : path
    n_runs, seed : int, optional
        The sweep's ``samples`` and ``seed`` (default: the scenario's).
    q0_std : float or (3,) floats, optional
        Normal offsets of q(0) (m, m, rad) instead of the scenario's poses around the circle.
    parameter_std, estimate_std : float, optional
        Log-normal relative spreads σ (factors exp(σ ξ)) of the true m, I0, r, L and of β̂(0), instead of the
        scenario's uniform ±20 % and ±50 %.
    t_final : float, optional
    solver : SolverOptions, optional
        Or ``rtol`` / ``atol`` alone (default: the scenario's).
    progress : callable (runs_done, n_runs), optional
    scenario : str
        The scenario (a file or a shipped name) that defines the study.
    scheduler, security, resume, threads
        As :func:`nonholo.studies.sweep.run_sweep`.

    Raises
    ------
    InputError
        On a bad input, before anything runs.
    StudyInterrupted
        On Ctrl-C, after writing ``batch_runs.csv`` (the finished runs) and ``batch_summary.json`` with status
        "interrupted"; ``resume=True`` continues.
    """
    q0_std = check_study_inputs(n_runs, seed, q0_std, parameter_std, estimate_std, t_final)
    if solver is not None and not isinstance(solver, SolverOptions):
        raise InputError(f"solver must be a nonholo SolverOptions, got {type(solver).__name__}")
    doc, path = _study_document(scenario, n_runs, seed, q0_std, parameter_std, estimate_std, t_final, solver)
    doc.setdefault("simulation", {}).update(
        {k: float(_real(k, v, strict=True)) for k, v in (("rtol", rtol), ("atol", atol)) if v is not None}
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        sc = loads_scenario(dumps_toml(doc), name=path.stem, folder=path.parent)
    out = Path(out_dir)
    try:
        report = run_sweep(sc, out, progress=progress, scheduler=scheduler, security=security, resume=resume, threads=threads)
    except SweepInterrupted as exc:
        table = _finished_table(out)
        if table is None:
            raise
        batch, summary, files = _write_study_files(sc, out, sc.sweep.n_runs, "interrupted", {}, table)
        text = (
            f"nonholo study: interrupted after {batch.n_finished} of {batch.n_runs} runs; kept the finished runs in {files[0]} and "
            f"{files[1]} (status interrupted); continue with the same command and --resume"
        )
        rep = RobustnessReport(out_dir=out, summary=summary, files=tuple(files), text=text, status="interrupted", batch=batch)
        raise StudyInterrupted(rep, exc.done, exc.total) from None
    table = read_runs(out)
    batch, summary, files = _write_study_files(sc, out, sc.sweep.n_runs, "complete", report.summary["stats"], table)
    text = report.text + "\n  rerun one alone in Python (a SimulationResult):\n    " + summary["worst_runs"][0]["rerun"]
    _study_report(out, summary, text, sc, (*report.files, *files))  # report.html, already among the sweep's files
    return RobustnessReport(out_dir=out, summary=summary, files=(*report.files, *files), text=text, batch=batch)


def _study_scenario(out: Path):
    try:
        text = (out / RESOLVED).read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{out} does not hold a readable study ({RESOLVED}): {exc}") from None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        return loads_scenario(text, name=STUDY_SCENARIO)


def study_run_case(out_dir, run: int):
    """The single-run :class:`~nonholo.Case` of run ``run`` of a study (or any sweep) written in ``out_dir``.

    The run's drawn inputs are recomputed from the sweep in ``scenario.resolved.toml`` (they are a function of
    the seed and the run only) and set in the scenario, whose case is then built.

    Returns
    -------
    case : Case
    options : dict
        ``t_final`` and ``solver`` of the study, for :func:`nonholo.simulate`.
    """
    sc = _study_scenario(Path(out_dir))
    alone = scenario_of_run(sc, int(run))
    return alone.case, {"t_final": alone.t_final, "solver": alone.solver}


def rerun_study_run(out_dir, run: int, *, backend: str = "compiled", **simulate_options):
    """Simulate run ``run`` of the study in ``out_dir`` alone (see :func:`study_run_case`); returns its SimulationResult."""
    from ..backends import simulate

    case, options = study_run_case(out_dir, run)
    options.update(simulate_options)
    return simulate(case, options.pop("t_final"), backend=backend, **options)
