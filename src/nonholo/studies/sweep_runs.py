"""One chunk of a sweep: the drawn inputs as batch-engine inputs, the batch, its outcomes; the table's columns.

:class:`RunMapper` maps each varied key onto the per-run inputs of :func:`nonholo.compiled.run_batch`
(initial states, initial estimates, the true plant's kernel parameters, gains, packed ``cfg`` blocks of the
conditions and the safeguards, noise seeds) without building a case per run: the base case is built once
(its LMI solved once) and compiled once.  :class:`ChunkRunner` runs a chunk and returns plain numpy arrays (and the messages);
it is what a Dask worker keeps (:mod:`nonholo.studies.cluster`).  :func:`table_columns` is the documented
schema of ``runs.parquet``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..compiled import compile_case, in_disk_cache, run_batch
from ..compiled.values import VALUE_NAMES, named_values
from ..loop.condition_blocks import condition_values
from ..results.identification import impossible_estimates
from ..scenarios import Scenario
from ..scenarios.sweep import SweepSpec, Variable
from .sweep_columns import (  # noqa: F401 - importable from here as before
    OUTCOME_METRICS,
    Column,
    _input_meaning,
    _key_unit,
    _parameter_unit,
    status_names,
    table_columns,
    verdict_names,
)

__all__ = ["RunMapper", "ChunkRunner", "Column", "table_columns", "OUTCOME_METRICS", "status_names", "verdict_names"]


# ------------------------------------------------------------------ mapping
def _plant_selection(plant) -> tuple[np.ndarray, np.ndarray] | None:
    """Indices of the parameter fields that are the plant's kernel parameters and β, if they are plain copies of them."""
    fields = [f.name for f in dataclasses.fields(plant.params)]
    base = np.array([float(getattr(plant.params, f)) for f in fields])
    try:
        probe = plant.replace(**{f: (v if v else 1.0) * (1.0 + 0.0137 * (j + 1)) for j, (f, v) in enumerate(zip(fields, base))})
    except Exception:  # a model that refuses the probe values: map run by run
        return None
    pv = np.array([float(getattr(probe.params, f)) for f in fields])

    def find(a, b):
        idx = []
        for x, y in zip(np.asarray(a, float), np.asarray(b, float)):
            hit = np.nonzero((base == x) & (pv == y))[0]
            if hit.size != 1:
                return None
            idx.append(int(hit[0]))
        return np.array(idx, dtype=np.int64)

    kp = find(plant.kernel_parameters(), probe.kernel_parameters())
    beta = find(plant.parameter_vector(), probe.parameter_vector())
    return None if kp is None or beta is None else (kp, beta)


def _entries(v: Variable) -> tuple[str, int | None]:
    name, _, index = v.path.partition("[")
    return name, int(index.rstrip("]")) if index else None


class RunMapper:
    """Per-run inputs of :func:`nonholo.compiled.run_batch` from a chunk's drawn inputs.

    Parameters
    ----------
    scenario : Scenario
        The base scenario (its case built once).
    spec : SweepSpec
    layout : dict
        ``cc.layout.cfg`` of the compiled case.
    """

    def __init__(self, scenario: Scenario, spec: SweepSpec, layout: dict):
        self.case = scenario.case
        self.spec = spec
        self.layout = layout
        self.by_target: dict[str, list[Variable]] = {}
        for v in spec.variables:
            self.by_target.setdefault(v.target, []).append(v)
        if spec.pose is not None:
            self.by_target.setdefault("q0", [])
        plant = self.case.plant
        self.fields = [f.name for f in dataclasses.fields(plant.params)]
        self.selection = _plant_selection(plant) if self.case.conditions.payload is None else None
        cond = self.case.conditions
        self.per_run_conditions = bool(self.by_target.get("conditions")) or (cond.payload is not None and bool(self.by_target.get("plant")))
        self.per_run_conditions |= cond.disturbance is not None and cond.disturbance.kind == "noise"
        sg = self.case.controller.safeguards
        self.per_run_safeguards = sg.active and bool(self.by_target.get("safeguards") or self.by_target.get("estimates"))
        self._memo: dict = {}

    # -------------------------------------------------------------- pieces
    def _state(self, d: dict, name: str, base: np.ndarray, N: int) -> np.ndarray | None:
        cols = {int(k[len(name) + 1 : -1]): v for k, v in d.items() if k.startswith(name + "[")}
        if not cols:
            return None
        out = np.tile(base, (N, 1))
        for i, v in cols.items():
            out[:, i] = v
        return out

    def _plant_rows(self, d: dict, N: int) -> np.ndarray | None:
        vs = self.by_target.get("plant")
        if not vs:
            return None
        params = self.case.plant.params
        rows = np.tile([float(getattr(params, f)) for f in self.fields], (N, 1))
        for v in vs:
            rows[:, self.fields.index(v.path.split(".", 1)[1])] = d[v.path]
        return rows

    def _plant_blocks(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(kernel parameters PP, true β BT) of every run."""
        if self.selection is not None:
            kp, beta = self.selection
            return rows[:, kp], rows[:, beta]
        pp, bt = [], []
        for row in rows:
            plant = self._plant_of(row)
            pp.append(plant.kernel_parameters())
            bt.append(plant.parameter_vector())
        return np.asarray(pp, dtype=float), np.asarray(bt, dtype=float)

    def _plant_of(self, row):
        key = ("plant", *row.tolist())
        if key not in self._memo:
            self._memo[key] = self.case.plant.replace(**dict(zip(self.fields, row.tolist())))
        return self._memo[key]

    def _gains(self, d: dict, N: int) -> dict:
        vs = self.by_target.get("gains")
        if not vs:
            return {}
        g = self.case.controller.gains
        out: dict = {}
        for v in vs:
            name, index = _entries(v)
            key = name.split(".", 1)[1]
            if key == "k1":
                out["k1"] = np.asarray(d[v.path], dtype=float)
                continue
            mat = out.get(key)
            if mat is None:
                mat = out[key] = np.tile(np.asarray(getattr(g, key), dtype=float), (N, 1, 1))
            diag = range(mat.shape[1]) if index is None else (index,)
            for i in diag:
                mat[:, i, i] = d[v.path]
        return out

    def _condition_changes(self, d: dict, i: int) -> dict:
        """The fields of Conditions (and of its disturbance and payload) that run i changes."""
        cond = self.case.conditions
        top: dict = {}
        dist: dict = {}
        pay: dict = {}
        for v in self.by_target.get("conditions", ()):
            name, index = _entries(v)
            x = float(d[v.path][i])
            parts = name.split(".")
            if parts[1] == "disturbance":
                dist[parts[2]] = _entry(getattr(cond.disturbance, parts[2]), index, x, v.size)
            elif parts[1] == "payload":
                if parts[2] == "add":
                    pay.setdefault("add", dict(cond.payload.add))[parts[3]] = x
                else:
                    pay[parts[2]] = x
            else:
                top[parts[1]] = _entry(top.get(parts[1], getattr(cond, parts[1])), index, x, v.size)
        if dist:
            top["disturbance"] = dataclasses.replace(cond.disturbance, **dist)
        if pay:
            top["payload"] = dataclasses.replace(cond.payload, **pay)
        return top

    def _conditions_blocks(self, d: dict, rows: np.ndarray | None, seeds: np.ndarray, N: int) -> dict:
        """The conditions' packed values of every run (their blocks' with the run's values, plant and seed)."""
        cond = self.case.conditions
        noisy = cond.disturbance is not None and cond.disturbance.kind == "noise"
        blocks: dict[str, list] = {}
        for i in range(N):
            changes = self._condition_changes(d, i)
            if noisy:
                changes["seed"] = int(seeds[i])
            plant = self._plant_of(rows[i]) if rows is not None else self.case.plant
            key = ("cond", repr(sorted(changes.items(), key=lambda kv: kv[0])), None if rows is None else tuple(rows[i].tolist()))
            if key not in self._memo:
                self._memo[key] = condition_values(dataclasses.replace(cond, **changes), plant, cond.in_loop)  # the base's blocks
            for name, value in self._memo[key].items():
                if name != VALUE_NAMES["conditions.seed"]:  # set by seeds=
                    blocks.setdefault(name, []).append(np.atleast_1d(np.asarray(value, dtype=float)))
        return {name: np.vstack(v) for name, v in blocks.items()}

    def _safeguard_blocks(self, d: dict, estimates: np.ndarray, N: int) -> dict:
        sg = self.case.controller.safeguards
        vs = self.by_target.get("safeguards", ())
        blocks: dict[str, list] = {}
        for i in range(N):
            changes: dict = {}
            for v in vs:
                name, index = _entries(v)
                field = name.split(".", 1)[1]
                changes[field] = _entry(changes.get(field, getattr(sg, field)), index, float(d[v.path][i]), v.size)
            packed = dataclasses.replace(sg, **changes).packed(estimates[i])
            for name, value in packed.items():
                blocks.setdefault(name, []).append(np.atleast_1d(np.asarray(value, dtype=float)))
        return {name: np.vstack(v) for name, v in blocks.items()}

    # -------------------------------------------------------------- all of them
    def inputs(self, d: dict) -> dict:
        """Keyword arguments of :func:`~nonholo.compiled.run_batch` for the runs of ``d`` (from :meth:`SweepSpec.draws`)."""
        N = int(np.asarray(d["run"]).size)
        case = self.case
        n = case.plant.n_coords
        z0 = np.concatenate([case.initial.q, case.initial.dq])
        kw: dict = {"n_runs": N, "seeds": np.asarray(d["conditions.seed"], dtype=np.int64)}
        q0 = self._state(d, "initial.q0", z0[:n], N)
        dq0 = self._state(d, "initial.dq0", z0[n:], N)
        if q0 is not None:
            kw["q0"] = q0
        if dq0 is not None:
            kw["dq0"] = dq0
        est = self._state(d, "controller.initial_estimates", np.asarray(case.controller.initial_estimates, dtype=float), N)
        if est is not None:
            kw["initial_estimates"] = est
        blocks: dict = {}
        rows = self._plant_rows(d, N)
        if rows is not None:
            kw["plant_parameters"], blocks["BT"] = self._plant_blocks(rows)
        gains = self._gains(d, N)
        if gains:
            kw["gains"] = gains
        if self.per_run_conditions:
            blocks.update(self._conditions_blocks(d, rows, kw["seeds"], N))
        if self.per_run_safeguards:
            base = np.tile(np.asarray(case.controller.initial_estimates, dtype=float), (N, 1)) if est is None else est
            blocks.update(self._safeguard_blocks(d, base, N))
        if blocks:
            kw["values"] = named_values(blocks)  # the conditions' block values and the safeguards' codes, by option name
        return kw


def _compiled_in_process(cc, kernel: str | None = None) -> bool:
    """Whether this process holds machine code of the case's core other than the cached ``kernel`` itself.

    A kernel read from the cache calls the other kernels of the core by name, and finds this process's own copy
    of them if there is one: one the process compiled, or one it read from the cache for another entry point
    (measured: a scipy-backend run, which reads ``rhs``, moves a later batch's results by 1e-15).  Either makes
    this process's results differ from a process that ran only ``kernel`` (in the last bit).
    """
    module = getattr(cc.core, "module", None)
    for name, value in vars(module).items() if module is not None else ():
        stats = getattr(value, "stats", None)
        if stats is None or not hasattr(stats, "cache_misses"):
            continue
        if sum(stats.cache_misses.values()) or (kernel is not None and name != kernel and getattr(value, "signatures", None)):
            return True
    return False


def _compile_in_child(scenario: Scenario) -> None:
    """Compile a sweep's batch kernel into the disk cache in a child process (nothing happens if that fails: the caller compiles)."""
    import os
    import subprocess
    import sys
    import tempfile

    from ..scenarios.loader import dumps_toml

    folder = str(scenario.file.parent) if scenario.file else "."
    allow = "1" if scenario.provenance.get("allow_code") else "0"
    fd, path = tempfile.mkstemp(suffix=".toml", prefix="nonholo-sweep-")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(dumps_toml(scenario.resolved))
        code = "import sys; from nonholo.studies.cluster import warm_file; warm_file(*sys.argv[1:5])"
        subprocess.run([sys.executable, "-c", code, path, scenario.name, folder, allow], capture_output=True, check=False, timeout=3600)
    except (OSError, subprocess.SubprocessError):
        pass
    finally:
        os.unlink(path)


def _entry(current, index: int | None, x: float, size: int):
    """A per-item value (tuple) with entry ``index`` set to x, or all entries when ``index`` is None; x for a one-number key."""
    if size == 0:
        return x
    if index is None:
        return (x,)
    items = list(current) if isinstance(current, (tuple, list)) else [current]
    if len(items) == 1 and size > 1:
        items = items * size
    items[index] = x
    return tuple(items)


# ------------------------------------------------------------------ a chunk
class ChunkRunner:
    """Runs chunks of a sweep on the batch engine: the base case compiled once, per-run inputs mapped.

    Parameters
    ----------
    scenario : Scenario
        The base scenario with its ``sweep``.
    threads : int, optional
        numba threads per chunk (default: numba's setting).
    """

    def __init__(self, scenario: Scenario, threads: int | None = None):
        self.scenario = scenario
        self.spec = scenario.sweep
        self.threads = threads
        self.cc = compile_case(scenario.case, warm=())
        self.mapper = RunMapper(scenario, self.spec, self.cc.layout.cfg)
        self.last_threads: int | None = None
        self.compiled_here = False

    def warm(self, child_first: bool = True) -> None:
        """Read the batch kernel from the disk cache before the first chunk (run 0 alone), compiling it first if needed.

        A process that compiles a kernel can differ from one that reads it from numba's cache in the last bit of a
        result (measured: 1e-15 m), so when the cache does not hold the kernel it is compiled in a child process
        first (``child_first``) and this process, like every other (a resumed sweep, the Dask workers), runs the
        cached code.  ``compiled_here`` says whether this process compiled a kernel of the core all the same (an
        earlier simulation in it, say): the sweep then runs its chunks in a child process.
        """
        name = "zoh_many" if self.scenario.case.conditions.sampled else f"batch_{self.scenario.solver.method}"
        fn = self.cc.function(name)
        if child_first and not in_disk_cache(fn):
            _compile_in_child(self.scenario)
        self.run(self.spec.draws(0, 1))
        self.compiled_here = _compiled_in_process(self.cc, name)

    def run(self, draws: dict, threads: int | None = None) -> dict:
        """Outcomes of the runs of ``draws``: plain numpy arrays (``status``, ``verdict`` codes, metrics) and ``message``, a list.

        ``threads`` overrides the runner's numba threads for this chunk.

        Raises
        ------
        nonholo.compiled.BatchInterrupted
            On Ctrl-C (the chunk is then incomplete and not kept).
        """
        s = self.scenario
        threads = self.threads if threads is None else threads
        res = run_batch(self.cc, solver=s.solver, record=s.record, threads=threads, **self.mapper.inputs(draws))
        self.last_threads = res.stats.get("threads")
        out = {name: np.asarray(res.metrics[name]) for name, *_ in OUTCOME_METRICS}
        est = np.asarray(res.metrics["estimates"], dtype=float)
        plant = s.case.plant
        for j, b in enumerate(plant.parameter_names):
            out[f"final_estimate.{b}"] = est[:, j]
        out["impossible_estimates"] = [
            "; ".join(impossible_estimates(plant.parameter_names, row.tolist(), plant.units["beta"])) for row in est
        ]
        out["status"] = np.asarray(res.status, dtype=np.int64)
        out["verdict"] = np.asarray(res.verdict, dtype=np.int64)
        out["message"] = list(res.messages)  # a list: numpy's fixed-width strings would cost 4 bytes × the longest message per run
        out["_wall_time_s"] = np.array([float(res.stats.get("wall_time_s", math.nan))])
        return out
