"""The robustness study's own files of before: ``batch_runs.csv``, ``batch_summary.json``, ``batch_histograms``, its report.

Written from the sweep's table of finished runs, under the study's old column names (``m_true``, ``x0``,
``m_hat0``, …); see :mod:`nonholo.studies.robustness`.
"""

from __future__ import annotations

import io
import json
import math
import shlex
from pathlib import Path

import numpy as np

from ..compiled.batch import SCALAR_METRICS, BatchResult, verdict_name
from ..files import atomic_write_bytes, atomic_write_json, atomic_write_text
from ..report import write_summary_report
from ..results import run_context
from ..status import RunStatus, TrackingVerdict
from ..version import __version__
from .cluster import require
from .sweep import RESOLVED, summary_units
from .sweep_runs import table_columns

__all__ = ["WORST_RUNS", "write_study_files", "study_report", "finished_table"]

#: How many of the worst runs the summary names.
WORST_RUNS = 5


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


def write_study_files(sc, out: Path, n_runs: int, status: str, stats: dict, table) -> tuple[BatchResult, dict, list[Path]]:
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


def study_report(out: Path, summary: dict, text: str, sc, files) -> Path:
    """report.html of the study (batch_summary.json's tables, the nominal run's case, the figures among ``files``), replacing the sweep's."""
    from .report_case import saved_run_metrics

    title = "nonholo study: robustness of the paper case"
    return write_summary_report(out, summary, title=title, text=text, case=saved_run_metrics(out, sc.case, files), files=files)


def finished_table(out: Path):
    """The rows of the finished parts of an interrupted sweep (in run order), or None."""
    pa, pq = require("pyarrow"), require("pyarrow.parquet")
    tables = [pq.read_table(p) for p in sorted((out / "parts").glob("part-*.parquet"))]
    return pa.concat_tables(tables) if tables else None
