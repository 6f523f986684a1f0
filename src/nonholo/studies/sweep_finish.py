"""A finished sweep's table, summary, reruns and figures (see :mod:`nonholo.studies.sweep`; ``run`` is its ``_Run``)."""

from __future__ import annotations

import datetime
import math
import shlex
import time
import warnings
from pathlib import Path

import numpy as np

from ..errors import ForceNotControllableWarning, InputError
from ..files import atomic_write, atomic_write_json, atomic_write_text
from ..report import write_summary_report
from ..results import RESULT_FILE, run_context
from ..scenarios import Scenario, loads_scenario
from ..scenarios.loader import dumps_toml
from ..scenarios.sweep import SweepSpec, run_document, uniforms
from ..status import convergence_window
from ..version import __version__
from .cluster import require
from .report_case import saved_run_metrics
from .sweep_folder import (
    CSV,
    FIGURES,
    RERUNS,
    SCHEMA,
    SUMMARY_JSON,
    SUMMARY_TXT,
    TABLE,
    SweepReport,
    _allow,
    _part,
)
from .sweep_summary import SweepAccumulator


def _concatenate(run, acc: SweepAccumulator) -> None:
    """runs.parquet and runs.csv from the parts in chunk order, one part in memory at a time; feeds ``acc``."""
    pq = run.pq
    csv = require("pyarrow.csv")
    out, spec = run.out, run.spec

    def both(tmp_parquet: str) -> None:
        def write(tmp_csv: str) -> None:
            with pq.ParquetWriter(tmp_parquet, run.schema) as pw, csv.CSVWriter(tmp_csv, run.schema) as cw:
                for index in range(spec.n_chunks):
                    table = pq.read_table(_part(out, index), schema=run.schema)
                    pw.write_table(table)
                    cw.write_table(table)
                    acc.add({name: table.column(name).to_numpy(zero_copy_only=False) for name in table.column_names})

        atomic_write(out / CSV, write)

    atomic_write(out / TABLE, both)


def read_runs(out_dir, columns=None):
    """The results table of the sweep in ``out_dir`` as a :class:`pyarrow.Table` (``columns``: a subset)."""
    pq = require("pyarrow.parquet")
    path = Path(out_dir) / TABLE
    try:
        return pq.read_table(path, columns=columns)
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read the sweep table {path}: {exc}") from None


def _schema_document(run) -> dict:
    return {
        "table": TABLE,
        "csv": CSV,
        "rows": run.spec.n_runs,
        "scenario": run.scenario.name,
        "columns": [c.to_dict() for c in run.columns],
        "note": "one row per run, in run order; NaN (empty in JSON) marks a metric a failed run does not have; see docs/sweeps.md",
    }


def _envelope_runs(spec: SweepSpec) -> list[int]:
    """``envelope_runs`` run ids drawn from the sweep's seed (distinct, sorted)."""
    k = min(spec.envelope_runs, spec.n_runs)
    picks: list[int] = []
    u = uniforms(spec.seed, "sweep.envelope_runs", np.arange(8 * k + 32))
    for x in (u * spec.n_runs).astype(np.int64).tolist():
        if x not in picks:
            picks.append(x)
        if len(picks) == k:
            break
    return sorted(picks)


def scenario_of_run(scenario: Scenario, run: int) -> Scenario:
    """Run ``run`` of a sweep as a scenario of its own (its drawn inputs set, no ``[sweep]``); builds its case."""
    doc = run_document(scenario.resolved, scenario.sweep, run)
    folder = scenario.file.parent if scenario.file else Path(".")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        return loads_scenario(dumps_toml(doc), name=f"{scenario.name}-run-{run}", folder=folder, allow_code=_allow(scenario))


def _envelopes(scenario: Scenario) -> list[dict]:
    from ..backends import simulate

    out = []
    for i in _envelope_runs(scenario.sweep):
        alone = scenario_of_run(scenario, i)
        res = simulate(alone.case, solver=alone.solver, record=alone.record, backend="compiled")
        out.append({"run": i, "t": np.asarray(res.t), "error": np.asarray(res.position_error), "status": str(res.status)})
    return out


def _write_reruns(run, worst: list[dict]) -> list[dict]:
    """The worst runs as scenario files of their own; each with the command that reruns it."""
    sc, out = run.scenario, run.out
    code = " --allow-code" if _allow(sc) else ""
    rows = []
    for w in worst:
        doc = run_document(sc.resolved, sc.sweep, w["run"])
        doc["name"] = f"{sc.name}-run-{w['run']}"
        doc["description"] = f"run {w['run']} of the sweep {sc.name} in {out} (its drawn inputs set)"
        doc["simulation"]["backend"] = "compiled"  # the batch engine's integrator, step for step
        path = out / RERUNS / f"run-{w['run']:06d}.toml"
        head = f"# Run {w['run']} of the sweep {sc.name!r} ({out}), alone. Rerun it with:\n#   nonholo run {path} --out DIR{code}\n\n"
        atomic_write_text(path, head + dumps_toml(doc))
        rows.append(
            {
                **w,
                "scenario": str(path),
                "rerun": f"nonholo run {shlex.quote(str(path))} --out {shlex.quote(str(path.with_suffix('')))}{code}",
            }
        )
    return rows


def _save_figure(path: Path, fig) -> list[Path]:
    """The figure in every format of :func:`nonholo.plotting.output.figure_formats` (png by default)."""
    from ..plotting.output import save_figure

    return save_figure(fig, path)


def _finalize(run, stats: dict, figures: bool) -> SweepReport:
    out, spec, sc = run.out, run.spec, run.scenario
    t0 = time.perf_counter()
    acc = SweepAccumulator(spec, sc.t_final, spec.inputs())
    _concatenate(run, acc)
    files = [out / TABLE, out / CSV, atomic_write_json(out / SCHEMA, _schema_document(run))]
    body = acc.to_dict()
    body["worst_runs"] = _write_reruns(run, body["worst_runs"])
    if figures:
        from ..plotting.sweep import plot_batch_histograms, plot_error_envelopes, plot_success_share

        nominal = _nominal(sc)
        title = f"Sweep {sc.name} around the nominal case"
        files.extend(_save_figure(out / FIGURES[0], plot_batch_histograms(acc, result=nominal, title=title)))
        envelopes = _envelopes(sc) if spec.envelope_runs else []
        files.extend(_save_figure(out / FIGURES[1], plot_error_envelopes(envelopes, acc.threshold, nominal=nominal)))
        body["envelope_runs"] = [{"run": e["run"], "status": e["status"], "final_position_error": float(e["error"][-1])} for e in envelopes]
        if acc.shares:
            units = {c.name: c.unit for c in run.columns}
            share = plot_success_share(body["success_share"], acc.threshold, units=units, result=nominal)
            files.extend(_save_figure(out / FIGURES[2], share))
        files.append(nominal.save(out / RESULT_FILE))
    stats["finalize_wall_time_s"] = time.perf_counter() - t0
    summary = {
        "status": "complete",
        "scenario": sc.name,
        "family": sc.family,
        "t_final": sc.t_final,
        "sweep": spec.to_dict(),
        **body,
        "stats": stats,
        "units": summary_units(run.columns),
        "provenance": {**sc.provenance, "nonholo": __version__, **run_context(), "created": _now()},
    }
    text = _text(summary, out)
    files += [atomic_write_json(out / SUMMARY_JSON, summary), atomic_write_text(out / SUMMARY_TXT, text + "\n")]
    case = saved_run_metrics(out, sc.case, files)  # the report's case: the nominal run's result.npz, when this sweep wrote it
    files.append(write_summary_report(out, summary, title=f"nonholo sweep {sc.name}", text=text, case=case, files=files))
    return SweepReport(out_dir=out, summary=summary, text=text, files=tuple(files), scenario=sc)


def summary_units(columns) -> dict:
    """The ``units`` map of summary.json: each metric's unit from its column of the table, and the horizon's and threshold's."""
    units = {c.name: c.unit for c in columns if c.unit and c.unit != "–"}
    estimates = [c.name for c in columns if c.name.startswith("final_estimate.") and c.name in units]
    units.update({"estimate_" + name.split(".", 1)[1]: units[name] for name in estimates})  # batch_summary.json's keys
    return {**units, "t_final": "s", "tracking_threshold": "m", "convergence_window": "s"}


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def _nominal(scenario: Scenario):
    """The base scenario's run (no draw applied): the folder's result.npz (what ``nonholo animate`` reads), the figures' units and subtitle."""
    from ..backends import simulate

    return simulate(scenario.case, solver=scenario.solver, record=scenario.record, backend="compiled")


def _fmt(x, spec: str) -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def _text(summary: dict, out: Path) -> str:
    sw, st, m, units = summary["sweep"], summary["stats"], summary["metrics"], summary["units"]
    thr, n = summary["tracking_threshold"], max(summary["n_runs"], 1)
    win = summary.get("convergence_window") or convergence_window(summary["t_final"])
    if not st["chunks_computed"]:
        where = "nothing left to compute"
    elif st["where"] == "dask":
        where = f"Dask at {st['scheduler']} ({st['workers']} workers, {st['threads']} threads)"
    else:
        where = f"{st['threads'] or 'all'} local threads" + (", in a child process" if st.get("compiled_here") else "")
    rate = f", {st['runs_per_s']:,.0f} runs/s" if st.get("runs_per_s") else ""
    fails = summary["failures"]
    pe, ts = m["final_position_error"], m["settling_time"]
    lines = [
        f"nonholo sweep {summary['scenario']}: {summary['n_runs']:,} runs ({sw['grid_points']} grid point(s) × {sw['samples']} samples, "
        f"seed {sw['seed']}), t_final = {summary['t_final']:g} s; {st['chunks_computed']} chunk(s) computed here"
        + (f", {st['chunks_resumed']} resumed" if st["chunks_resumed"] else "")
        + f" ({where}{rate})",
        *(f"  varied: {k} = {v}" for k, v in sw["variables"].items()),
        f"  converged (position error <= {thr:g} m over the final {win:g} s): {summary['n_converged']:,} "
        f"({100 * summary['n_converged'] / n:.1f} %)",
        f"  not converged (reached t_final, but above {thr:g} m within the final {win:g} s): {summary['n_not_converged']:,}",
        f"  failed (the integrator stopped before t_final): {summary['n_failed']:,}"
        + (" (" + ", ".join(f"{k}: {v}" for k, v in fails.items()) + ")" if fails else ""),
        *(
            [
                f"  PHYSICALLY IMPOSSIBLE estimates (negative mass or inertia) at t_final: {summary['n_impossible_estimates']:,} runs "
                "(column impossible_estimates)"
            ]
            if summary.get("n_impossible_estimates")
            else []
        ),
        f"  final position error [m] of the runs that reached t_final: median {_fmt(pe['p50'], '.3e')}, p95 {_fmt(pe['p95'], '.3e')}, "
        f"max {_fmt(pe['max'], '.3e')}",
        f"  settling time ({thr:g} m) [s]: median {_fmt(ts['p50'], '.3g')}, p95 {_fmt(ts['p95'], '.3g')}",
        f"  peak input max |τ_j| [{units['peak_torque']}]: median {_fmt(m['peak_torque']['p50'], '.3g')}, "
        f"max {_fmt(m['peak_torque']['max'], '.3g')}; "
        f"control energy ∫τᵀτ dt [{units['control_energy']}]: median {_fmt(m['control_energy']['p50'], '.3g')}",
    ]
    worst = summary["worst_runs"]
    if worst:
        lines.append("  worst runs:")
        for w in worst:
            err = "n/a" if w["final_position_error"] is None else f"{w['final_position_error']:.3e} m"
            why = "" if w["status"] == "success" else f" ({w['message']})"
            lines.append(f"    run {w['run']}: {w['verdict']}, final position error {err}{why}")
        lines.append(f"  rerun one alone (the worst, run {worst[0]['run']}):")
        lines.append(f"    {worst[0]['rerun']}")
    lines.append(f"  wrote {TABLE}, {CSV}, {SCHEMA}, {SUMMARY_JSON}, the figures and {RERUNS}/ to {out}")
    return "\n".join(lines)
