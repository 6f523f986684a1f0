"""Sweeps: a scenario run many times with the keys of its ``[sweep]`` table varied, locally or on a Dask cluster.

:func:`run_sweep` writes into one folder:

* ``sweep.json`` — the manifest: a hash of the resolved scenario (with its sweep) and of the table's columns,
  the sweep's description; ``--resume`` refuses a folder whose manifest does not match;
* ``scenario.resolved.toml`` — the scenario with every default filled in (what the Dask workers load);
* ``parts/part-NNNNNN.parquet`` — one file per finished chunk, written atomically as it completes: an
  interrupted or killed sweep continues where it stopped, and finished chunks are never run again;
* ``runs.parquet``, ``runs.csv`` — one row per run (the parts in chunk order), ``runs.schema.json`` — each
  column's type, unit and meaning (docs/sweeps.md);
* ``summary.json``, ``summary.txt`` — counts, percentiles, the worst runs, the success share per input;
* ``fig_histograms.png``, ``fig_envelopes.png``, ``fig_success_share.png`` (:mod:`nonholo.plotting.sweep`: the
  units and the case subtitle from the nominal run);
* ``result.npz`` — the base scenario's nominal run (with the figures), ``report.html`` — the page of it all;
* ``reruns/run-NNNNNN.toml`` — the worst runs as scenarios of their own (``nonholo run`` reruns one alone).

The draws are a function of (seed, key path, sample index) only (:mod:`nonholo.scenarios.sweep`) and every run
of the batch engine is computed alone, so the table is the same whatever the chunks' order, the threads, the
machines, or the interruptions.
"""

from __future__ import annotations

import datetime
import json
import math
import shlex
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ForceNotControllableWarning, InputError
from ..files import atomic_write, atomic_write_json, atomic_write_text
from ..report import write_summary_report
from ..results import RESULT_FILE, run_context
from ..scenarios import Scenario, ScenarioError, find_scenario, load_scenario, loads_scenario
from ..scenarios.loader import dumps_toml
from ..scenarios.sweep import SweepSpec, run_document, uniforms
from ..scenarios.validate import Problem
from ..status import convergence_window
from ..version import __version__
from .cluster import ChildRunner, require, run_chunks_on_dask
from .report_case import saved_run_metrics
from .sweep_runs import ChunkRunner, Column, status_names, table_columns, verdict_names
from .sweep_size import check_not_other_folder, check_output_size
from .sweep_summary import SweepAccumulator

__all__ = [
    "SweepReport",
    "SweepInterrupted",
    "load_sweep",
    "run_sweep",
    "read_runs",
    "run_scenario_text",
    "MANIFEST",
    "TABLE",
    "CSV",
    "SCHEMA",
]

MANIFEST, PARTS, TABLE, CSV, SCHEMA = "sweep.json", "parts", "runs.parquet", "runs.csv", "runs.schema.json"
RESOLVED, SUMMARY_JSON, SUMMARY_TXT, RERUNS = "scenario.resolved.toml", "summary.json", "summary.txt", "reruns"
FIGURES = ("fig_histograms.png", "fig_envelopes.png", "fig_success_share.png")
#: Version of the folder's layout (the manifest's ``format``).
FORMAT = 1


@dataclass(frozen=True)
class SweepReport:
    """What :func:`run_sweep` produced: the folder, the summary (``summary.json``), the printed text, the files."""

    out_dir: Path
    summary: dict
    text: str
    files: tuple[Path, ...] = ()
    status: str = "complete"
    scenario: Scenario | None = field(default=None, repr=False)

    def _repr_html_(self) -> str:
        """The notebook view: counts and verdicts first, the metrics with units, the histogram figure."""
        from .notebook import sweep_html

        return sweep_html(self, f"nonholo sweep {self.summary.get('scenario', '')}")


class SweepInterrupted(KeyboardInterrupt):
    """:func:`run_sweep` was interrupted (Ctrl-C): the finished chunks are kept; ``--resume`` continues."""

    def __init__(self, out_dir: Path, done: int, total: int, text: str):
        super().__init__(text)
        self.out_dir, self.done, self.total, self.text = out_dir, done, total, text


# ------------------------------------------------------------------ loading
def load_sweep(scenario, *, samples: int | None = None, seed: int | None = None, overrides: dict | None = None, allow_code: bool = False):
    """The scenario of a sweep: a file or a shipped name, with ``--samples`` / ``--seed`` applied.

    Raises
    ------
    ScenarioError
        A mistake in the file (every problem at once), or no ``[sweep]`` table.
    """
    path = find_scenario(str(scenario))
    changed = dict(overrides or {})
    if samples is not None:
        changed["sweep.samples"] = samples
    if seed is not None:
        changed["sweep.seed"] = seed
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)  # stated in nonholo run's summary
        loaded = load_scenario(path, allow_code=allow_code, overrides=changed)
    if loaded.sweep is None:
        raise ScenarioError(str(path), [Problem(str(path), "sweep", None, "missing; a sweep needs a [sweep] table (docs/sweeps.md)")])
    return loaded


def run_scenario_text(scenario: Scenario) -> str:
    """The resolved scenario as TOML text (what a Dask worker loads, and what the manifest hashes)."""
    return dumps_toml(scenario.resolved)


# ------------------------------------------------------------------ the folder
def _pa_types(pa) -> dict:
    return {"int64": pa.int64(), "float64": pa.float64(), "string": pa.string()}


def _schema(pa, columns: tuple[Column, ...]):
    types = _pa_types(pa)
    return pa.schema([pa.field(c.name, types[c.type]) for c in columns])


def _manifest(scenario: Scenario, columns: tuple[Column, ...]) -> dict:
    import hashlib

    text = run_scenario_text(scenario)
    cols = [c.to_dict() for c in columns]
    key = hashlib.sha256(f"{FORMAT}\0{__version__}\0{text}\0{json.dumps(cols)}".encode()).hexdigest()
    spec = scenario.sweep
    return {
        "format": FORMAT,
        "nonholo": __version__,
        "scenario": scenario.name,
        "key": key,
        "sweep": spec.to_dict(),
        "n_chunks": spec.n_chunks,
        "resolved": RESOLVED,
        "table": TABLE,
    }


def _part(out: Path, index: int) -> Path:
    return out / PARTS / f"part-{index:06d}.parquet"


def _check_folder(out: Path, manifest: dict, resume: bool) -> None:
    """Refuse a folder of another sweep (or of this one without --resume)."""
    path = out / MANIFEST
    if not path.is_file():
        return
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"{path} is not a readable sweep manifest ({exc}); remove it or use another --out") from None
    if not resume:
        raise InputError(f"{out} holds a sweep already ({MANIFEST}); continue it with --resume, or give another --out")
    if old.get("key") != manifest["key"]:
        what = [k for k in ("nonholo", "scenario", "sweep") if old.get(k) != manifest.get(k)] or ["the resolved scenario"]
        raise InputError(
            f"{out} holds another sweep: its {', '.join(what)} differ(s) from this one (manifest hash {str(old.get('key'))[:12]}… "
            f"against {manifest['key'][:12]}…); --resume needs the same scenario, --samples, --seed and nonholo version"
        )


def _finished(pq, out: Path, spec: SweepSpec, names: list[str]) -> set[int]:
    """Chunks whose part file exists, reads and has the expected rows and columns (others are run again)."""
    done = set()
    folder = out / PARTS
    if not folder.is_dir():
        return done
    for tmp in folder.glob(".part-*"):  # the temporary file of a part being written when the process was killed
        tmp.unlink(missing_ok=True)
    for path in folder.glob("part-*.parquet"):
        try:
            index = int(path.stem.split("-")[1])
            meta = pq.read_metadata(path)
            a, b = spec.chunk_range(index)
            ok = 0 <= index < spec.n_chunks and meta.num_rows == b - a and meta.schema.to_arrow_schema().names == names
        except Exception:  # a part that does not read (or any other damage) is run again
            ok = False
        if ok:
            done.add(index)
        else:
            path.unlink(missing_ok=True)
    return done


def _chunk_table(pa, schema, columns, draws: dict, outcome: dict):
    arrays = []
    for c, f in zip(columns, schema):
        if c.name == "status":
            values = status_names(outcome["status"])
        elif c.name == "verdict":
            values = verdict_names(outcome["verdict"])
        elif c.name in ("message", "impossible_estimates"):
            values = [str(m) for m in outcome[c.name]]
        else:
            values = np.asarray(draws[c.name] if c.name in draws else outcome[c.name])
        arrays.append(pa.array(values, type=f.type))
    return pa.Table.from_arrays(arrays, schema=schema)


def _write_part(pq, out: Path, index: int, table) -> None:
    atomic_write(_part(out, index), lambda tmp: pq.write_table(table, tmp))


# ------------------------------------------------------------------ running
class _Run:
    """The state of one sweep call: what is done, the writer of parts, progress."""

    def __init__(self, scenario: Scenario, out: Path, progress):
        self.pa = require("pyarrow")
        self.pq = require("pyarrow.parquet")
        self.scenario, self.spec, self.out, self.progress = scenario, scenario.sweep, out, progress
        self.columns = table_columns(self.spec, scenario)
        self.schema = _schema(self.pa, self.columns)
        self.done_runs = 0
        self.computed = 0

    def jobs(self, todo):
        for index in todo:
            yield index, self.spec.draws(*self.spec.chunk_range(index))

    def land(self, index: int, outcome: dict) -> None:
        """Write a finished chunk's part, then report progress."""
        a, b = self.spec.chunk_range(index)
        draws = self.spec.draws(a, b)
        _write_part(self.pq, self.out, index, _chunk_table(self.pa, self.schema, self.columns, draws, outcome))
        self.done_runs += b - a
        self.computed += 1
        if self.progress is not None:
            self.progress(self.done_runs, self.spec.n_runs)


def _run_local(run: _Run, todo: list[int], threads: int | None) -> dict:
    from ..compiled import BatchInterrupted

    t0 = time.perf_counter()
    runner = ChunkRunner(run.scenario, threads=threads)
    runner.warm()
    compiled_here = runner.compiled_here
    if compiled_here:  # this process compiled the kernel itself: run the chunks where it is read from the cache
        runner = ChildRunner(_payload(run.scenario), threads)
    warmup = time.perf_counter() - t0
    try:
        for index, draws in run.jobs(todo):
            run.land(index, runner.run(draws))
    except BatchInterrupted:
        raise KeyboardInterrupt from None
    finally:
        if compiled_here:
            runner.close()
    return {"where": "local", "threads": runner.last_threads or threads, "warmup_s": warmup, "compiled_here": compiled_here}


def _payload(scenario: Scenario) -> tuple[str, str, str, bool]:
    """What a worker needs to rebuild the sweep's runner: the resolved text, the name, the folder, whether code is allowed."""
    return run_scenario_text(scenario), scenario.name, str(scenario.file.parent if scenario.file else "."), _allow(scenario)


def run_sweep(
    scenario: Scenario,
    out_dir,
    *,
    scheduler: str | None = None,
    security=None,
    resume: bool = False,
    threads: int | None = None,
    progress=None,
    figures: bool = True,
) -> SweepReport:
    """Run the sweep of ``scenario`` (its ``sweep``, from :func:`load_sweep`) into ``out_dir``.

    Parameters
    ----------
    scenario : Scenario
        A scenario with a ``[sweep]`` table.
    out_dir : path
        The output folder (created); see the module docstring for what it holds.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:8786``, ``tls://host:8786``): the chunks run there as tasks.
        Without it the sweep runs in this process (no cluster, no network port).
    security : distributed.security.Security or path, optional
        TLS settings for the scheduler (a TOML file of ``Security``'s keyword arguments: see
        :func:`nonholo.studies.cluster.load_security`).
    resume : bool
        Continue the sweep in ``out_dir``: its finished chunks are kept, the others run.
    threads : int, optional
        numba threads of a local sweep (default: numba's setting).
    progress : callable (runs_done, n_runs), optional
        Called after each finished chunk.
    figures : bool
        Draw the figures and simulate the envelope runs.

    Returns
    -------
    SweepReport

    Raises
    ------
    InputError
        A folder of another sweep, a missing ``nonholo[cluster]`` extra (:class:`~nonholo.studies.cluster.MissingExtraError`),
        a scheduler that cannot be reached.
    SweepInterrupted
        On Ctrl-C: the finished chunks are kept, ``resume=True`` continues.
    """
    if scenario.sweep is None:
        raise InputError(f"the scenario {scenario.name!r} has no [sweep] table; see docs/sweeps.md")
    if scheduler is not None:
        require("distributed", "a Dask cluster")
        if security is not None and not hasattr(security, "get_connection_args"):
            from .cluster import load_security

            security = load_security(security)
    out = Path(out_dir)
    run = _Run(scenario, out, progress)
    manifest = _manifest(scenario, run.columns)
    check_not_other_folder(out, MANIFEST, resume)
    _check_folder(out, manifest, resume)
    check_output_size(out, scenario.sweep.n_runs, run.columns)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / RESOLVED, scenario.to_toml())
    atomic_write_json(out / MANIFEST, {**manifest, "status": "running"})
    spec = scenario.sweep
    done = _finished(run.pq, out, spec, run.schema.names)
    todo = [i for i in range(spec.n_chunks) if i not in done]
    run.done_runs = sum(spec.chunk_range(i)[1] - spec.chunk_range(i)[0] for i in done)
    t0 = time.perf_counter()
    try:
        if not todo:
            where = {"where": "dask" if scheduler else "local", "threads": None, "warmup_s": 0.0, "scheduler": scheduler, "workers": None}
        elif scheduler is None:
            where = _run_local(run, todo, threads)
        else:
            where = {"where": "dask", **run_chunks_on_dask(scheduler, security, _payload(scenario), run.jobs(todo), run.land)}
    except KeyboardInterrupt:
        raise _interrupted(out, run, spec) from None
    wall = time.perf_counter() - t0
    stats = {
        **where,
        "chunks": spec.n_chunks,
        "chunks_computed": run.computed,
        "chunks_resumed": len(done),
        "compute_wall_time_s": wall,
        "runs_per_s": (sum(spec.chunk_range(i)[1] - spec.chunk_range(i)[0] for i in todo) / (wall - where["warmup_s"])) if todo else None,
    }
    try:
        report = _finalize(run, stats, figures)
    except KeyboardInterrupt:
        text = (
            f"nonholo sweep: interrupted while writing the table of the {spec.n_runs:,} finished runs; run again with --resume to write it"
        )
        raise SweepInterrupted(out, spec.n_runs, spec.n_runs, text) from None
    atomic_write_json(out / MANIFEST, {**manifest, "status": "complete"})
    return report


def _allow(scenario: Scenario) -> bool:
    return bool(scenario.provenance.get("allow_code"))


def _interrupted(out: Path, run: _Run, spec: SweepSpec) -> SweepInterrupted:
    text = (
        f"nonholo sweep: interrupted after {run.done_runs:,} of {spec.n_runs:,} runs; the finished chunks are in {out / PARTS}: "
        "continue with the same command and --resume"
    )
    return SweepInterrupted(out, run.done_runs, spec.n_runs, text)


# ------------------------------------------------------------------ the table and its summary
def _concatenate(run: _Run, acc: SweepAccumulator) -> None:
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


def _schema_document(run: _Run) -> dict:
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


def _write_reruns(run: _Run, worst: list[dict]) -> list[dict]:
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


def _finalize(run: _Run, stats: dict, figures: bool) -> SweepReport:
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
