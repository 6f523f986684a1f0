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

import time
import warnings
from pathlib import Path

from ..errors import ForceNotControllableWarning, InputError
from ..files import atomic_write_json, atomic_write_text
from ..scenarios import Scenario, ScenarioError, find_scenario, load_scenario
from ..scenarios.sweep import SweepSpec
from ..scenarios.validate import Problem
from .cluster import ChildRunner, require, run_chunks_on_dask
from .sweep_runs import ChunkRunner, table_columns
from .sweep_size import check_not_other_folder, check_output_size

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

from .sweep_finish import (  # noqa: F401 - re-exported
    _concatenate,
    _envelope_runs,
    _envelopes,
    _finalize,
    _fmt,
    _nominal,
    _now,
    _save_figure,
    _schema_document,
    _text,
    _write_reruns,
    read_runs,
    scenario_of_run,
    summary_units,
)
from .sweep_folder import (  # noqa: F401 - re-exported
    CSV,
    FIGURES,
    FORMAT,
    MANIFEST,
    PARTS,
    RERUNS,
    RESOLVED,
    SCHEMA,
    SUMMARY_JSON,
    SUMMARY_TXT,
    TABLE,
    SweepInterrupted,
    SweepReport,
    _allow,
    _check_folder,
    _chunk_table,
    _finished,
    _manifest,
    _pa_types,
    _part,
    _schema,
    _write_part,
    run_scenario_text,
)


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


def _interrupted(out: Path, run: _Run, spec: SweepSpec) -> SweepInterrupted:
    text = (
        f"nonholo sweep: interrupted after {run.done_runs:,} of {spec.n_runs:,} runs; the finished chunks are in {out / PARTS}: "
        "continue with the same command and --resume"
    )
    return SweepInterrupted(out, run.done_runs, spec.n_runs, text)
