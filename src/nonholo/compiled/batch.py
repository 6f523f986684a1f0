"""The batch engine: many compiled runs of one case, in parallel over the cores."""

from __future__ import annotations

import contextlib
import math
import threading
import time
from dataclasses import dataclass, field

import numba
import numpy as np

from ..conditions import disturbance_phases
from ..controllers.cascaded import ControllerGains
from ..errors import InputError, ShapeError
from ..results.identification import impossible_estimates
from ..simulation.executor import RESULT_INDEX
from ..simulation.options import RecordOptions, SolverOptions, ZeroOrderHold
from ..simulation.scipy_backend import check_delay, finite_horizon, sampled_steps
from ..status import TRACKING_THRESHOLD, RunStatus, TrackingVerdict, convergence_window
from .core import CompiledCase, check_method, compile_case

__all__ = ["BatchResult", "BatchInterrupted", "perturb", "run_batch", "batch_verdicts", "NO_VERDICT", "CHUNK_SECONDS"]

_RES = RESULT_INDEX

#: Scalar per-run metrics of a batch, in the order of :meth:`BatchResult.to_pandas`.
SCALAR_METRICS = (
    "final_position_error",
    "final_heading_error",
    "final_chained_error",
    "peak_torque",
    "settling_time",
    "t_end",
    "nfev",
    "steps",
    "rejected",
)


#: Verdict code of a run that did not finish (interrupted): it has no verdict.
NO_VERDICT = -1


def batch_verdicts(
    status: np.ndarray, final_position_error: np.ndarray, threshold: float, *, settling_time: np.ndarray, t_final: float
) -> np.ndarray:
    """:func:`nonholo.status.tracking_verdict` of every run, as ``TrackingVerdict.code`` (``NO_VERDICT`` if interrupted).

    A run is converged only if it reached t_final, its final position error is at most ``threshold`` and its
    ``settling_time`` (the first observed instant after the last one above ``threshold``, from the compiled
    core) is at most ``t_final − convergence_window(t_final)``.
    """
    status = np.asarray(status)
    pe = np.asarray(final_position_error, dtype=float)
    settled = np.asarray(settling_time, dtype=float) <= float(t_final) - convergence_window(t_final)  # False for NaN / inf
    out = np.full(status.shape, TrackingVerdict.DIVERGED.code, dtype=np.int64)
    ok = (status == RunStatus.SUCCESS.code) & np.isfinite(pe)
    conv = ok & (pe <= threshold) & settled
    out[conv] = TrackingVerdict.CONVERGED.code
    out[ok & ~conv] = TrackingVerdict.NOT_CONVERGED.code
    out[status == RunStatus.INTERRUPTED.code] = NO_VERDICT
    return out


@dataclass(frozen=True)
class BatchResult:
    """Per-run results of :func:`run_batch`.

    Attributes
    ----------
    metrics : dict of ndarray
        ``final_position_error`` (m), ``final_heading_error`` (rad, |wrapped|),
        ``final_chained_error`` (‖y‖), ``peak_torque`` (max |τ|),
        ``settling_time`` (s, the first observed instant after the last one
        with a position error above ``settling_threshold``, which is the
        tracking threshold; inf if still above at the end), ``t_end`` (s), ``nfev``, ``steps``, ``rejected`` — shape (N,) —
        and ``estimates`` (final β̂, shape (N, p)).  The final errors,
        settling time and estimates are NaN for failed and unfinished runs.
    status : ndarray of int, shape (N,)
        How the integration ended: 0 (reached t_final), else the ``code`` of a
        :class:`nonholo.RunStatus` member (``INTERRUPTED`` for a run that never
        ran because the batch was interrupted).
    messages : tuple of str
        What happened in each run; a run that reached t_final but did not
        track says so (its final position error against the threshold).
    final_state : ndarray, shape (N, 2n + p)
        z = (q, q̇, β̂) where each run stopped (NaN for unfinished runs).
    inputs : dict of ndarray
        The varied inputs: ``initial_state`` (N, 2n + p) and the packed
        per-run parameter matrix ``cfg`` (N, ·).
    trajectories : dict or None
        With ``keep_trajectories``: ``t`` (K,), ``q``, ``dq`` (N, K, n),
        ``beta_hat`` (N, K, p), NaN after a run stopped.
    stats : dict
        Wall time, runs per second, threads, method, tolerances, chunks, …
    names : dict
        Labels of q and β.
    verdict : ndarray of int, shape (N,)
        Whether each run tracked, as ``TrackingVerdict.code``: 0 converged
        (reached t_final and the position error stayed ≤ ``tracking_threshold``
        over the final :attr:`convergence_window`: the settling time is at most
        t_final − window), 1 not converged, 2 diverged (any integrator failure,
        or a non-finite final error); ``NO_VERDICT`` (−1) for an unfinished
        run.  Computed from ``status``, the final position error and the
        settling time when not given (then ``t_final`` is needed).
    tracking_threshold : float
        The position error (m) a converged run stayed under over the final
        window; the settling time is measured against it.
    partial : bool
        True when the batch was interrupted: only the runs with a status other
        than ``INTERRUPTED`` ran.
    t_final : float, optional
        The horizon, s (the convergence window is a share of it).
    """

    metrics: dict
    status: np.ndarray
    messages: tuple
    final_state: np.ndarray
    inputs: dict = field(repr=False)
    trajectories: dict | None = field(default=None, repr=False)
    stats: dict = field(default_factory=dict)
    names: dict = field(default_factory=dict)
    verdict: np.ndarray | None = field(default=None, repr=False)
    tracking_threshold: float = TRACKING_THRESHOLD
    partial: bool = False
    t_final: float | None = None

    def __post_init__(self) -> None:
        if self.verdict is None:
            if self.t_final is None:
                raise InputError("a BatchResult without verdicts needs t_final (the convergence window is a share of it)")
            v = batch_verdicts(
                self.status,
                self.metrics["final_position_error"],
                self.tracking_threshold,
                settling_time=self.metrics["settling_time"],
                t_final=self.t_final,
            )
            object.__setattr__(self, "verdict", v)

    @property
    def convergence_window(self) -> float:
        """The final window (s) over which a converged run's position error stayed under the threshold (NaN without t_final)."""
        return math.nan if self.t_final is None else convergence_window(self.t_final)

    @property
    def n_runs(self) -> int:
        """Number of runs (finished or not)."""
        return int(self.status.shape[0])

    @property
    def finished(self) -> np.ndarray:
        """Boolean mask of the runs that ran (all of them unless the batch was interrupted)."""
        return self.status != RunStatus.INTERRUPTED.code

    @property
    def n_finished(self) -> int:
        """Number of runs that ran."""
        return int(np.count_nonzero(self.finished))

    @property
    def n_interrupted(self) -> int:
        """Number of runs that did not run because the batch was interrupted."""
        return self.n_runs - self.n_finished

    @property
    def success(self) -> np.ndarray:
        """Boolean mask of the runs whose integration reached t_final (whether or not they tracked: see :attr:`converged`)."""
        return self.status == RunStatus.SUCCESS.code

    @property
    def converged(self) -> np.ndarray:
        """Boolean mask of the runs that reached t_final and stayed within the tracking threshold over the final window."""
        return self.verdict == TrackingVerdict.CONVERGED.code

    @property
    def n_converged(self) -> int:
        """Number of converged runs."""
        return int(np.count_nonzero(self.converged))

    @property
    def n_not_converged(self) -> int:
        """Number of runs that reached t_final but did not stay under the tracking threshold over the final window."""
        return int(np.count_nonzero(self.verdict == TrackingVerdict.NOT_CONVERGED.code))

    @property
    def n_failed(self) -> int:
        """Number of runs whose integration failed (did not reach t_final; unfinished runs are not counted)."""
        return int(np.count_nonzero(self.finished & ~self.success))

    @property
    def failed(self) -> np.ndarray:
        """Indices of the runs whose integration failed."""
        return np.nonzero(self.finished & ~self.success)[0]

    def verdict_of(self, i: int) -> TrackingVerdict | None:
        """The :class:`~nonholo.status.TrackingVerdict` of run i (None if it did not run)."""
        c = int(self.verdict[i])
        return None if c == NO_VERDICT else TrackingVerdict.from_code(c)

    def worst(self, k: int = 5) -> np.ndarray:
        """Indices of the (at most) k worst finished runs: failed ones first (earliest failure first), then the largest final position errors."""
        fin = np.nonzero(self.finished)[0]
        if not fin.size:
            return fin
        pe = np.asarray(self.metrics["final_position_error"], dtype=float)[fin]
        bad = ~self.success[fin] | ~np.isfinite(pe)
        t_end = np.asarray(self.metrics["t_end"], dtype=float)[fin]
        # sort keys (last is primary): failed first, then earliest stop / largest error
        order = np.lexsort((np.where(bad, 0.0, -np.nan_to_num(pe, nan=0.0)), np.where(bad, t_end, 0.0), ~bad))
        return fin[order[: max(0, int(k))]]

    def summary(self, percentiles=(5, 25, 50, 75, 95)) -> dict:
        """Counts, and percentiles, mean, min and max of each scalar metric over the runs that reached t_final.

        Returns
        -------
        dict
            ``{"n_runs", "n_finished", "n_interrupted", "partial", "n_converged", "n_not_converged",
            "n_failed", "tracking_threshold", "convergence_window", "failures": {status: count}, metric: {"p5": …, "mean": …, …}}``;
            ``n_failed`` counts integrator failures, ``n_not_converged`` the runs that reached t_final
            but were above ``tracking_threshold`` at an instant of the final ``convergence_window`` (s); ``settling_time`` percentiles count
            inf (never settled) as inf.
        """
        ok = self.success
        out: dict = {
            "n_runs": self.n_runs,
            "n_finished": self.n_finished,
            "n_interrupted": self.n_interrupted,
            "partial": bool(self.partial),
            "n_converged": self.n_converged,
            "n_not_converged": self.n_not_converged,
            "n_failed": self.n_failed,
            "tracking_threshold": float(self.tracking_threshold),
            "convergence_window": None if self.t_final is None else self.convergence_window,
        }
        fails: dict = {}
        for code in np.unique(self.status[self.finished & ~ok]):
            fails[RunStatus.from_code(int(code)).value] = int(np.count_nonzero(self.status == code))
        out["failures"] = fails
        for name in SCALAR_METRICS:
            v = np.asarray(self.metrics[name], dtype=float)[ok]
            d = {f"p{p:g}": _percentile(v, p) for p in percentiles}
            finite = v[np.isfinite(v)]
            d["mean"] = float(finite.mean()) if finite.size else math.nan
            d["min"] = float(v.min()) if v.size else math.nan
            d["max"] = float(v.max()) if v.size else math.nan
            out[name] = d
        est = np.asarray(self.metrics["estimates"])[ok]
        for j, nm in enumerate(self.names.get("beta", [f"beta{j}" for j in range(est.shape[1] if est.ndim == 2 else 0)])):
            v = est[:, j]
            out[f"estimate_{nm}"] = {**{f"p{p:g}": _percentile(v, p) for p in percentiles}, "mean": float(v.mean()) if v.size else math.nan}
        units = (self.names.get("units") or {}).get("beta")
        if units and est.ndim == 2:
            names = self.names.get("beta", ())
            out["n_impossible_estimates"] = sum(1 for row in est.tolist() if impossible_estimates(names, row, units))
        out["wall_time_s"] = self.stats.get("wall_time_s")
        out["runs_per_s"] = self.stats.get("runs_per_s")
        return out

    def _repr_html_(self) -> str:
        """The notebook view: counts and verdicts first, the metrics' percentiles with units, the paths or the error histogram."""
        from .notebook import batch_html

        return batch_html(self)

    def to_pandas(self):
        """One row per run: the scalar metrics, the final estimates, status, verdict and message (needs pandas)."""
        from ..results.io import import_pandas

        pd = import_pandas()

        cols = {name: np.asarray(self.metrics[name]) for name in SCALAR_METRICS}
        est = np.asarray(self.metrics["estimates"])
        for j, nm in enumerate(self.names.get("beta", [f"beta{j}" for j in range(est.shape[1])])):
            cols[f"{nm}_hat"] = est[:, j]
        cols["status"] = self.status
        cols["verdict"] = [verdict_name(int(c)) for c in self.verdict]
        cols["message"] = list(self.messages)
        return pd.DataFrame(cols)


def verdict_name(code: int) -> str:
    """The verdict's value for a ``BatchResult.verdict`` code ("" for ``NO_VERDICT``)."""
    return "" if code == NO_VERDICT else TrackingVerdict.from_code(code).value


class BatchInterrupted(KeyboardInterrupt):
    """:func:`run_batch` was interrupted (Ctrl-C): ``result`` holds the finished runs (``result.partial`` is True).

    A subclass of ``KeyboardInterrupt``, so an interrupt still stops the caller
    unless it asks for the partial result.
    """

    def __init__(self, result: BatchResult):
        super().__init__(f"batch interrupted after {result.n_finished} of {result.n_runs} runs")
        self.result = result


def _percentile(v: np.ndarray, p: float) -> float:
    """np.percentile that keeps inf (a run that never settled) instead of warning and giving NaN."""
    if not v.size:
        return math.nan
    with np.errstate(invalid="ignore"):
        x = float(np.percentile(v, p))
    if math.isnan(x) and not np.isnan(v).any():
        x = math.inf
    return x


# ----------------------------------------------------------------- inputs
def _rows(name: str, value, n_runs: int | None, width: int | None, allow_scalar: bool = False) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if allow_scalar and a.ndim == 0:
        return a
    if width is None:
        if a.ndim != 1:
            raise ShapeError(f"{name} must have shape (N,), got {a.shape}")
    elif a.ndim != 2 or a.shape[1] != width:
        raise ShapeError(f"{name} must have shape (N, {width}), got {a.shape}")
    if n_runs is not None and a.shape[0] != n_runs:
        raise ShapeError(f"{name} has {a.shape[0]} rows but the batch has {n_runs} runs")
    if not np.all(np.isfinite(a)):
        bad = np.unique(np.argwhere(~np.isfinite(a))[:, 0]).tolist()
        raise InputError(f"{name} has non-finite entries in run(s) {bad[:10]}; every entry must be a finite number")
    return a


_GAIN_KEYS = ("k1", "K", "P", "damping", "adaptation", "force_gain")
_GAIN_NDIM = {"k1": 0, "K": 1, "P": 2, "damping": 2, "adaptation": 2, "force_gain": 2}


def _gain_of_run(name: str, value, i: int, n_runs: int):
    """The value of gain ``name`` for run i: per-run arrays have one more leading axis of length N."""
    a = np.asarray(value, dtype=float)
    if a.ndim > _GAIN_NDIM[name] and a.shape[0] == n_runs and not (name == "K" and a.ndim == 1):
        return a[i]
    if name == "K" and a.ndim == 2 and a.shape[0] == n_runs:
        return a[i]
    return a


def apply_gains(cc: CompiledCase, CFG: np.ndarray, gains: dict, n_runs: int) -> None:
    """Per-run gains into the packed rows, each validated and packed by ``ControllerGains.build`` / ``packed()``."""
    unknown = sorted(set(gains) - set(_GAIN_KEYS))
    if unknown:
        raise InputError(f"unknown gain(s) {unknown}; valid keys are {list(_GAIN_KEYS)}")
    base = cc.case.controller.gains
    st = cc.structure
    lay = cc.layout
    defaults = {
        "k1": base.k1,
        "K": base.K,
        "P": base.P,
        "damping": base.damping,
        "adaptation": base.adaptation,
        "force_gain": base.force_gain,
    }
    for i in range(n_runs):
        values = {**defaults, **{k: _gain_of_run(k, v, i, n_runs) for k, v in gains.items()}}
        try:
            g = ControllerGains.build(**values, n=st.n, p=st.p, m=st.m, interconnection=base.interconnection)
        except InputError as exc:
            raise type(exc)(f"gains of run {i}: {exc}") from None
        for block, v in g.packed().items():
            o, size = lay.cfg[block]
            CFG[i, o : o + size] = np.asarray(v, dtype=float).ravel()


def _n_runs(n_runs, *arrays) -> int:
    sizes = {int(np.shape(a)[0]) for a in arrays if a is not None and np.ndim(a) >= 1}
    if n_runs is not None:
        if int(n_runs) != n_runs or n_runs < 1:
            raise InputError(f"n_runs={n_runs!r} must be a positive integer")
        sizes.add(int(n_runs))
    if not sizes:
        raise InputError("give n_runs or per-run arrays (initial_states, q0, dq0, plant_parameters, initial_estimates, gains)")
    if len(sizes) > 1:
        raise ShapeError(f"the per-run inputs disagree on the number of runs: {sorted(sizes)}")
    return sizes.pop()


#: Serialises parallel batches (numba's workqueue threading layer is not re-entrant).
_PARALLEL_LOCK = threading.Lock()

#: Runs handed to a thread at a time: dynamic scheduling keeps the cores busy
#: when some runs are much more expensive than others (e.g. a diverging run).
CHUNKSIZE = 0


@contextlib.contextmanager
def _threads(threads):
    limit = numba.config.NUMBA_NUM_THREADS
    if threads is not None and (int(threads) != threads or not 1 <= threads <= limit):
        raise InputError(f"threads={threads!r} must be an integer in [1, {limit}] (numba.config.NUMBA_NUM_THREADS)")
    with _PARALLEL_LOCK:
        old = numba.get_num_threads()
        if threads is not None:
            numba.set_num_threads(int(threads))
        old_chunk = numba.set_parallel_chunksize(CHUNKSIZE)
        try:
            yield numba.get_num_threads()
        finally:
            numba.set_parallel_chunksize(old_chunk)
            numba.set_num_threads(old)


def _check_batch_options(metrics_on, decimate, max_steps, tracking_threshold, progress, chunk) -> None:
    """Refuse malformed batch options before any run."""
    if metrics_on not in ("steps", "grid"):
        raise InputError(f"metrics_on={metrics_on!r}; expected 'steps' or 'grid'")
    if int(decimate) != decimate or decimate < 1:
        raise InputError(f"decimate={decimate!r} must be a positive integer")
    if int(max_steps) != max_steps or max_steps < 1:
        raise InputError(f"max_steps={max_steps!r} must be a positive integer")
    if isinstance(tracking_threshold, bool) or not isinstance(tracking_threshold, (int, float, np.integer, np.floating)):
        raise InputError(f"tracking_threshold={tracking_threshold!r} must be a positive distance in m")
    if not (math.isfinite(tracking_threshold) and tracking_threshold > 0):
        raise InputError(f"tracking_threshold={tracking_threshold!r} must be a positive finite distance in m")
    if progress is not None and not callable(progress):
        raise InputError(f"progress must be a callable (runs_done, n_runs) -> None, got {type(progress).__name__}")
    if chunk is not None and (isinstance(chunk, bool) or int(chunk) != chunk or chunk < 1):
        raise InputError(f"chunk={chunk!r} must be a positive integer (runs per chunk) or None")


def _batch_inputs(cc, n_runs, initial_states, q0, dq0, plant_parameters, initial_estimates, gains):
    """The per-run initial states Z0 (N, 2n + p) and packed parameters CFG (N, ·), checked."""
    gains = {} if gains is None else dict(gains)
    n, p = cc.structure.n, cc.structure.p
    per_run_ndim = {"k1": 1, "K": 2, "P": 3, "damping": 3, "adaptation": 3, "force_gain": 3}
    g_arrays = [v for key, v in gains.items() if np.ndim(v) == per_run_ndim.get(key, -1)]
    N = _n_runs(n_runs, initial_states, q0, dq0, plant_parameters, initial_estimates, *g_arrays)
    Z0 = np.tile(cc.z0, (N, 1))
    if initial_states is not None:
        if q0 is not None or dq0 is not None:
            raise InputError("give either initial_states or q0 / dq0, not both")
        Z0[:, : 2 * n] = _rows("initial_states", initial_states, N, 2 * n)
    if q0 is not None:
        Z0[:, :n] = _rows("q0", q0, N, n)
    if dq0 is not None:
        Z0[:, n : 2 * n] = _rows("dq0", dq0, N, n)
    CFG = np.tile(cc.cfg, (N, 1))
    if initial_estimates is not None:
        Z0[:, 2 * n : 2 * n + p] = _rows("initial_estimates", initial_estimates, N, p)
        _per_run_estimates(cc, CFG, Z0[:, 2 * n : 2 * n + p])
    if plant_parameters is not None:
        o, size = cc.layout.cfg["PP"]
        o2, _ = cc.layout.cfg["PP2"]
        step = cc.cfg[o2 : o2 + size] - cc.cfg[o : o + size]  # the payload's change of the kernel parameters
        CFG[:, o : o + size] = _rows("plant_parameters", plant_parameters, N, size)
        CFG[:, o2 : o2 + size] = CFG[:, o : o + size] + step
    if gains:
        apply_gains(cc, CFG, gains, N)
    return Z0, CFG


def _per_run_estimates(cc, CFG, B0) -> None:
    """Each run's β̂(0) is its leakage centre (SGB) and must lie in the projection box (SGL, SGU)."""
    o, p = cc.layout.cfg["SGB"]
    CFG[:, o : o + p] = B0
    lo = cc.cfg[cc.layout.cfg["SGL"][0] : cc.layout.cfg["SGL"][0] + p]
    hi = cc.cfg[cc.layout.cfg["SGU"][0] : cc.layout.cfg["SGU"][0] + p]
    outside = np.flatnonzero(np.any((B0 < lo) | (B0 > hi), axis=1))
    if outside.size:
        raise InputError(
            f"initial_estimates of run(s) {outside[:10].tolist()} lie outside the projection box [{lo.tolist()}, {hi.tolist()}] "
            "of the case's AdaptationSafeguards; start inside it or widen the bounds"
        )


def _grid(t_final: float, dt: float) -> np.ndarray:
    k = int(round(t_final / dt))
    return np.linspace(0.0, t_final, k + 1) if k >= 1 else np.array([0.0, t_final])


def _batch_grids(t_final, record, keep_trajectories, decimate, metrics_on):
    """(trajectory instants, metric instants); empty arrays when not wanted."""
    rec_t = _grid(t_final, record.interval * decimate) if keep_trajectories else np.zeros(0)
    met_t = _grid(t_final, record.interval) if metrics_on == "grid" else np.zeros(0)
    return rec_t, met_t


def _run_chunks(cc, method, t_final, Z0, CFG, args, rec_t, met_t, out, n_threads, chunk, progress, thr):
    """Run the batch chunk by chunk (Ctrl-C is honoured between chunks); returns (wall time, chunks, interrupted).

    ``thr`` (m) is the tracking threshold the core's settling time is measured against."""
    fn = cc.function(f"batch_{method}")
    N = Z0.shape[0]
    RES, REC, ZF = out["RES"], out["REC"], out["ZF"]
    n_chunks, interrupted = 0, False
    t0 = time.perf_counter()
    try:
        cc.warm(f"batch_{method}")  # compile or load before the first chunk (not interruptible inside)
        t0 = time.perf_counter()
        done, size = 0, (int(chunk) if chunk is not None else 2 * n_threads)
        while done < N:
            a, b = done, min(N, done + size)
            tc = time.perf_counter()
            fn(t_final, Z0[a:b], CFG[a:b], *args, thr, rec_t, REC[a:b], met_t, RES[a:b], ZF[a:b])
            elapsed = time.perf_counter() - tc
            done, n_chunks = b, n_chunks + 1
            if chunk is None:
                size = _next_chunk(b - a, elapsed, n_threads)
            if progress is not None:
                progress(done, N)
    except KeyboardInterrupt:
        interrupted = True
    return time.perf_counter() - t0, n_chunks, interrupted


def _run_sampled_chunks(cc, sampled, Z0, CFG, out, n_threads, chunk, progress, thr):
    """:func:`_run_chunks` for the digital controller (zoh_many); ``sampled`` = (n_steps, h, substeps, lag, phase, bound)."""
    n_steps, h, sub, lag, phase, bound = sampled
    fn = cc.function("zoh_many")
    N, nz = Z0.shape
    r, m = cc.structure.r, cc.structure.m
    n_chunks, interrupted = 0, False
    t0 = time.perf_counter()
    try:
        done, size = 0, (int(chunk) if chunk is not None else 2 * n_threads)
        while done < N:
            a, b = done, min(N, done + size)
            c = b - a
            tc = time.perf_counter()
            fn(
                n_steps, h, sub, n_steps + 1, bound, thr, lag, phase, Z0[a:b], CFG[a:b],
                np.zeros((c, lag + 2, r)), np.zeros((c, 0)), np.zeros((c, 0, nz)), np.zeros((c, 0, r)), np.zeros((c, 0, m)),
                out["RES"][a:b], out["ZF"][a:b],
            )  # fmt: skip
            elapsed = time.perf_counter() - tc
            done, n_chunks = b, n_chunks + 1
            if chunk is None:
                size = _next_chunk(c, elapsed, n_threads)
            if progress is not None:
                progress(done, N)
    except KeyboardInterrupt:
        interrupted = True
    return time.perf_counter() - t0, n_chunks, interrupted


def _apply_blocks(cc, CFG: np.ndarray, blocks: dict | None) -> None:
    """Per-run values of named cfg blocks into the packed rows (see ``run_batch(blocks=)``)."""
    if not blocks:
        return
    if not isinstance(blocks, dict):
        raise InputError(f"blocks must be a dict of block name to per-run values, got {type(blocks).__name__}")
    layout = cc.layout.cfg
    unknown = sorted(set(blocks) - set(layout))
    if unknown:
        raise InputError(f"unknown cfg block(s) {unknown}; valid names are {list(layout)}")
    if "SEED" in blocks:
        raise InputError("the SEED block is set by seeds=, not blocks=")
    N = CFG.shape[0]
    for name, value in blocks.items():
        o, size = layout[name]
        a = np.asarray(value, dtype=float)
        if a.ndim == 1 and size == 1:
            a = a[:, None]
        if a.shape != (N, size):
            raise ShapeError(f"blocks[{name!r}] must have shape ({N}, {size}){' or (N,)' if size == 1 else ''}, got {np.shape(value)}")
        if np.isnan(a).any():
            bad = np.unique(np.argwhere(np.isnan(a))[:, 0]).tolist()
            raise InputError(f"blocks[{name!r}] has NaN entries in run(s) {bad[:10]}")
        CFG[:, o : o + size] = a


def run_seed(seed: int, index) -> np.ndarray:
    """The default noise seed of run ``index`` of a batch seeded ``seed``: a SplitMix64 hash of both, < 2⁵³.

    Hashing (rather than ``seed + index``) keeps batches with different seeds apart: run k + 1 of seed 0
    is not run k of seed 1.
    """
    mask = np.uint64(0xFFFFFFFFFFFFFFFF)
    with np.errstate(over="ignore"):
        z = (np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.asarray(index, dtype=np.uint64) + np.uint64(1)) & mask
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(np.int64)


def _batch_seeds(cc, CFG, seeds) -> None:
    """The noise seed of each run (``seeds`` (N,), or :func:`run_seed` of the case's seed and the run index) and the
    phases of a band-limited disturbance drawn from it, so that a batch run is the single run with its seed."""
    o, _ = cc.layout.cfg["SEED"]
    N = CFG.shape[0]
    if seeds is None:
        s = run_seed(cc.case.conditions.seed, np.arange(N))
    else:
        s = np.asarray(seeds)
        if s.shape != (N,) or not np.issubdtype(s.dtype, np.integer) or np.any(s < 0) or np.any(s >= 2**53):
            raise InputError(f"seeds must be {N} integers in [0, 2**53), one per run; got shape {s.shape} and dtype {s.dtype}")
    CFG[:, o] = s.astype(float)
    d = cc.case.conditions.disturbance
    if d is not None and d.kind == "noise":
        od, size = cc.layout.cfg["DNP"]
        CFG[:, od : od + size] = np.array([disturbance_phases(int(v), size) for v in s])


def _batch_result(cc, Z0, CFG, out, rec_t, tracking_threshold, interrupted, t_final) -> BatchResult:
    """The BatchResult of the filled result rows (metrics NaN where a run failed or did not run)."""
    RES, REC, ZF = out["RES"], out["REC"], out["ZF"]
    n, p = cc.structure.n, cc.structure.p
    status = RES[:, _RES["status"]].astype(np.int64)
    ran = status != RunStatus.INTERRUPTED.code
    ok = status == RunStatus.SUCCESS.code
    t_end = np.where(ran, RES[:, _RES["t_end"]], np.nan)

    def nanif(a):
        return np.where(ok, a, np.nan)

    metrics = {
        "final_position_error": nanif(RES[:, _RES["final_position"]]),
        "final_heading_error": nanif(RES[:, _RES["final_heading"]]),
        "final_chained_error": nanif(RES[:, _RES["final_chained"]]),
        "peak_torque": np.where(ran, RES[:, _RES["peak"]], np.nan),
        "settling_time": nanif(RES[:, _RES["settling"]]),
        "iae": nanif(RES[:, _RES["iae"]]),
        "control_energy": np.where(ran, RES[:, _RES["energy"]], np.nan),
        "t_end": t_end,
        "nfev": RES[:, _RES["nfev"]].astype(np.int64),
        "steps": RES[:, _RES["steps"]].astype(np.int64),
        "rejected": RES[:, _RES["rejected"]].astype(np.int64),
        "estimates": np.where(ok[:, None], ZF[:, 2 * n : 2 * n + p], np.nan),
        "settling_threshold": float(tracking_threshold),
    }
    verdict = batch_verdicts(
        status, metrics["final_position_error"], tracking_threshold, settling_time=metrics["settling_time"], t_final=t_final
    )
    messages = tuple(_messages(status, t_end, metrics, verdict, tracking_threshold, t_final))
    traj = None
    if rec_t is not None:
        traj = {"t": rec_t, "q": REC[:, :, :n], "dq": REC[:, :, n : 2 * n], "beta_hat": REC[:, :, 2 * n : 2 * n + p]}
    stats = {"backend": "compiled", "nfev_total": int(metrics["nfev"].sum()), "compiled_core": cc.core.key}
    plant = cc.case.plant
    return BatchResult(
        metrics=metrics,
        status=status,
        messages=messages,
        final_state=ZF,
        inputs={"initial_state": Z0, "cfg": CFG},
        trajectories=traj,
        stats=stats,
        names={"q": plant.coordinate_names, "beta": plant.parameter_names, "units": {k: list(v) for k, v in plant.units.items()}},
        verdict=verdict,
        tracking_threshold=float(tracking_threshold),
        partial=interrupted,
        t_final=float(t_final),
    )


def run_batch(
    case,
    *,
    n_runs: int | None = None,
    initial_states=None,
    q0=None,
    dq0=None,
    plant_parameters=None,
    initial_estimates=None,
    gains: dict | None = None,
    t_final: float | None = None,
    solver: SolverOptions = SolverOptions(),
    record: RecordOptions = RecordOptions(),
    keep_trajectories: bool = False,
    decimate: int = 10,
    metrics_on: str = "steps",
    threads: int | None = None,
    max_steps: int | None = None,
    tracking_threshold: float = TRACKING_THRESHOLD,
    progress=None,
    chunk: int | None = None,
    seeds=None,
    blocks: dict | None = None,
) -> BatchResult:
    """Run many compiled simulations of one case with different inputs, in parallel.

    Every run is the continuous closed loop of ``case`` integrated like
    :func:`~nonholo.compiled.simulate_compiled`; what is not given per run is
    taken from the case.  Runs are distributed over numba's threads
    (``numba.set_num_threads`` or ``threads``); a run that fails (non-finite
    state, divergence bound, too small a step, more than ``max_steps``) is
    reported in ``status`` / ``messages`` and does not affect the others.
    Each run also gets a tracking verdict (``BatchResult.verdict``): a run
    that reached t_final but whose position error was above
    ``tracking_threshold`` at an observed instant of the final window
    (:func:`nonholo.status.convergence_window`) is *not converged*, and its
    message says so.

    The runs go to the compiled core in chunks of about
    :data:`CHUNK_SECONDS` of work each (compiled code cannot be interrupted
    inside a chunk), so Ctrl-C is honoured between chunks: the batch then
    raises :class:`BatchInterrupted` whose ``result`` holds the finished runs
    (``partial`` True, the others with status ``interrupted``).  The chunking
    does not change the results: each run is computed alone.

    Parameters
    ----------
    case : Case or CompiledCase
        The case to vary.
    n_runs : int, optional
        Number of runs (else the length of the per-run arrays).
    initial_states : array_like (N, 2n), optional
        (q(0), q̇(0)) of each run; or give ``q0`` (N, n) and/or ``dq0`` (N, n).
    plant_parameters : array_like (N, len(plant.kernel_parameters())), optional
        The true plant's kernel parameters of each run (the controller's
        model keeps the case's: the adaptive law does not know them).
    initial_estimates : array_like (N, p), optional
        β̂(0) of each run.
    gains : dict, optional
        Per-run controller gains: ``k1`` (N,), ``K`` (N, n−1), ``P``
        (N, n−1, n−1), ``damping`` (K_e), ``adaptation`` (Γ), ``force_gain``
        (K_λ); scalars and diagonals are expanded, validity is checked as
        in ``ControllerGains.build``.
    t_final : float, optional
        Horizon, s (default ``case.t_final``).
    solver : SolverOptions
        Method (RK45, DOP853 or RK23), tolerances, max_step, Baumgarte gain.
    record : RecordOptions
        ``divergence_bound``; ``interval`` sets the metric grid and, times
        ``decimate``, the trajectory grid.
    keep_trajectories : bool
        Also return q, q̇, β̂ of every run every ``record.interval · decimate`` s.
    decimate : int
        Trajectory sampling in record intervals.
    metrics_on : {"steps", "grid"}
        Where peak torque and settling time are evaluated: at the accepted
        integrator steps (free) or on the ``record.interval`` grid by dense
        output (the samples :meth:`SimulationResult.metrics` uses; about one
        extra right-hand side per grid point).
    threads : int, optional
        Number of threads for this call (default: numba's current setting).
    max_steps : int, optional
        Step limit per run (default ``solver.max_steps``).
    tracking_threshold : float
        Position error (m) a converged run stays at or under over the final window
        (:func:`nonholo.status.convergence_window`); the settling time is measured against it.
    progress : callable (runs_done, n_runs) -> None, optional
        Called after each chunk.
    chunk : int, optional
        Runs per chunk (default: sized from the measured speed to about
        :data:`CHUNK_SECONDS` of work, at least one run per thread).
    seeds : array_like of int (N,), optional
        Noise seed of each run (sensor noise, noise disturbance); default
        ``case.conditions.seed + i`` for run i.
    blocks : dict of str to array_like, optional
        Per-run values of packed ``cfg`` blocks by name (``cc.layout.cfg``:
        ``TL`` torque limits, ``FV`` viscous friction, ``NQS`` noise, ``BT``
        the true β, ``PP2`` the plant after a payload, ``SGB``, …), each of
        shape (N, size) or (N,) for a block of size 1, written after
        ``plant_parameters`` and ``gains``; ``SEED`` is set by ``seeds``.
        Values are not checked beyond their shape and not being NaN (±inf is
        allowed: ``TL``, ``TPAY``): the caller packs them as the objects do
        (``Conditions.packed``).  A block whose code the case's structure
        compiled out (the conditions' blocks when ``case.conditions`` is
        ideal, the safeguards' without safeguards) has no effect.

    Returns
    -------
    BatchResult

    Raises
    ------
    BatchInterrupted
        On KeyboardInterrupt between chunks, with the partial result.

    Notes
    -----
    With a digital controller (``case.conditions.control_rate``) every run
    is the sampled-data loop :func:`nonholo.loop.realtime.zoh` (its metrics
    at the control instants; ``solver`` and ``metrics_on`` do not apply, and
    trajectories are not kept).
    """
    cc = compile_case(case, warm=())
    t_final = finite_horizon(cc.case.t_final if t_final is None else t_final)
    method = check_method(solver)
    max_steps = solver.max_steps if max_steps is None else max_steps
    _check_batch_options(metrics_on, decimate, max_steps, tracking_threshold, progress, chunk)
    Z0, CFG = _batch_inputs(cc, n_runs, initial_states, q0, dq0, plant_parameters, initial_estimates, gains)
    _apply_blocks(cc, CFG, blocks)
    rec_t, met_t = _batch_grids(t_final, record, keep_trajectories, decimate, metrics_on)
    N, nz = Z0.shape
    out = {
        "RES": np.zeros((N, len(RESULT_INDEX))),
        "REC": np.full((N, len(rec_t), nz), np.nan) if keep_trajectories else np.zeros((N, 0, nz)),
        "ZF": np.full((N, nz), np.nan),
    }
    out["RES"][:, _RES["status"]] = RunStatus.INTERRUPTED.code  # overwritten by every run that runs
    _batch_seeds(cc, CFG, seeds)
    args = (float(solver.rtol), float(solver.atol), float(solver.max_step), 0.0, int(max_steps), float(record.divergence_bound))
    sampled = _sampled_arguments(cc, t_final, record, keep_trajectories)
    with _threads(threads) as n_threads:
        if sampled is None:
            wall, n_chunks, interrupted = _run_chunks(
                cc, method, t_final, Z0, CFG, args, rec_t, met_t, out, n_threads, chunk, progress, float(tracking_threshold)
            )
        else:
            wall, n_chunks, interrupted = _run_sampled_chunks(
                cc, sampled, Z0, CFG, out, n_threads, chunk, progress, float(tracking_threshold)
            )
            method = "RK4-ZOH"
    result = _batch_result(cc, Z0, CFG, out, rec_t if keep_trajectories else None, tracking_threshold, interrupted, t_final)
    result.stats.update(
        method=method,
        rtol=solver.rtol,
        atol=solver.atol,
        t_final=t_final,
        threads=n_threads,
        wall_time_s=wall,
        runs_per_s=int(np.count_nonzero(result.status != RunStatus.INTERRUPTED.code)) / wall if wall > 0 else math.inf,
        chunks=n_chunks,
        metrics_on=metrics_on,
        max_steps=int(max_steps),
    )
    if interrupted:
        raise BatchInterrupted(result)
    return result


def _sampled_arguments(cc, t_final, record, keep_trajectories):
    """(n_steps, h, substeps, lag, phase, bound) of a digital controller's batch, or None for continuous control."""
    cond = cc.case.conditions
    if not cond.sampled:
        return None
    if keep_trajectories:
        raise InputError(
            "keep_trajectories is not available with a digital controller (conditions.control_rate); simulate single runs to record them"
        )
    sampling = ZeroOrderHold(rate=cond.control_rate, substeps=cond.control_substeps)
    n_steps, h, _ = sampled_steps(t_final, sampling, record)
    lag, phase = cond.delay_steps(h)
    check_delay(lag, phase, h, n_steps)
    return n_steps, h, int(cond.control_substeps), lag, phase, float(record.divergence_bound)


#: Wall time (s) of work handed to the compiled core at a time: Ctrl-C is honoured between chunks.
CHUNK_SECONDS = 0.2


def _next_chunk(last: int, elapsed: float, n_threads: int) -> int:
    """Runs in the next chunk: about CHUNK_SECONDS of work at the last chunk's speed, growing at most 4× at a time."""
    if elapsed <= 0:
        return 4 * last
    target = int(last * CHUNK_SECONDS / elapsed)
    return max(n_threads, min(4 * last, target))


def _messages(status, t_end, metrics, verdict, threshold, t_final):
    """One message per run: the integrator's outcome, and whether a run that reached t_final stayed tracked."""
    done = RunStatus.SUCCESS.summary
    not_conv = TrackingVerdict.NOT_CONVERGED.code
    window = convergence_window(t_final)
    pes, settle = metrics["final_position_error"].tolist(), metrics["settling_time"].tolist()
    for c, t, pe, ts, v in zip(status.tolist(), t_end.tolist(), pes, settle, verdict.tolist(), strict=True):
        if c == RunStatus.SUCCESS.code:
            if v == not_conv and not pe <= threshold:
                yield (
                    f"{done}, but the final position error {pe:.3g} m exceeds the tracking threshold {threshold:g} m: "
                    "the run did not track (verdict not_converged)"
                )
            elif v == not_conv:
                yield (
                    f"{done}, but the position error was above the tracking threshold {threshold:g} m until {ts:.4g} s, inside the "
                    f"final {window:.4g} s window over which it must stay under it: the run did not stay tracked (verdict not_converged)"
                )
            elif v == TrackingVerdict.DIVERGED.code:
                yield f"{done}, but the final position error is not finite (verdict diverged)"
            else:
                yield done
        elif c == RunStatus.INTERRUPTED.code:
            yield RunStatus.INTERRUPTED.describe()
        else:
            yield RunStatus.from_code(c).describe(t)


def _std(name: str, value, size: int) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    a = np.broadcast_to(a, (size,)) if a.ndim == 0 else a
    if a.shape != (size,):
        raise ShapeError(f"{name} must be a scalar or have shape ({size},), got {a.shape}")
    if not np.all(np.isfinite(a) & (a >= 0)):
        raise InputError(f"{name} must be finite and non-negative standard deviations")
    return a


def perturb(
    case,
    n_runs: int,
    *,
    seed: int | None = None,
    seeds=None,
    q0=0.0,
    dq0=0.0,
    plant_parameters=0.0,
    initial_estimates=0.0,
) -> dict:
    """Random variations of a case for :func:`run_batch`, reproducible from a seed.

    Parameters
    ----------
    case : Case or CompiledCase
        The nominal case.
    n_runs : int
        Number of runs N.
    seed : int, optional
        Seed of one ``numpy.random.default_rng`` drawing all runs.
    seeds : array_like of int (N,), optional
        One seed per run instead: run i is drawn from ``default_rng(seeds[i])``
        alone, so it does not depend on the other runs.
    q0, dq0 : float or array_like (n,)
        Standard deviations of normal offsets added to q(0) (m, rad) and q̇(0).
    plant_parameters : float or array_like (len(kernel_parameters),)
        Relative standard deviations σ of the plant's kernel parameters:
        each is multiplied by exp(σ ξ), ξ standard normal (signs are kept).
    initial_estimates : float or array_like (p,)
        Relative standard deviations of β̂(0), likewise.

    Returns
    -------
    dict
        Keyword arguments for :func:`run_batch`: ``initial_states`` (N, 2n)
        and, where a spread was given, ``plant_parameters`` and
        ``initial_estimates``.
    """
    cc = compile_case(case, warm=())
    if int(n_runs) != n_runs or n_runs < 1:
        raise InputError(f"n_runs={n_runs!r} must be a positive integer")
    N = int(n_runs)
    n, p = cc.structure.n, cc.structure.p
    o, L = cc.layout.cfg["PP"]
    kp = cc.cfg[o : o + L]
    s_q, s_dq = _std("q0", q0, n), _std("dq0", dq0, n)
    s_pp, s_b = _std("plant_parameters", plant_parameters, L), _std("initial_estimates", initial_estimates, p)
    if seeds is not None:
        seeds = np.asarray(seeds)
        if seeds.shape != (N,):
            raise ShapeError(f"seeds must have shape ({N},), got {seeds.shape}")
        xi = np.empty((N, 2 * n + L + p))
        for i, s in enumerate(seeds):
            xi[i] = np.random.default_rng(int(s)).standard_normal(2 * n + L + p)
    else:
        xi = np.random.default_rng(seed).standard_normal((N, 2 * n + L + p))
    q = cc.z0[:n] + s_q * xi[:, :n]
    dq = cc.z0[n : 2 * n] + s_dq * xi[:, n : 2 * n]
    out = {"initial_states": np.hstack([q, dq])}
    if not np.all(np.isfinite(out["initial_states"])):
        raise InputError("the q0 / dq0 standard deviations are so large that some initial states are not finite numbers")
    if np.any(s_pp > 0):
        out["plant_parameters"] = _scaled("plant_parameters", kp, s_pp, xi[:, 2 * n : 2 * n + L])
    if np.any(s_b > 0):
        out["initial_estimates"] = _scaled("initial_estimates", cc.z0[2 * n : 2 * n + p], s_b, xi[:, 2 * n + L :])
    return out


def _scaled(name: str, nominal: np.ndarray, sigma: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """nominal · exp(σ ξ), refused if a non-zero nominal value would become 0 or inf (exp under- or overflows)."""
    with np.errstate(over="ignore", under="ignore"):
        v = nominal * np.exp(sigma * xi)
    bad = ((v == 0) | ~np.isfinite(v)) & (nominal != 0)
    if np.any(bad):
        runs = np.unique(np.nonzero(bad)[0])
        cols = sorted(set(np.nonzero(bad)[1].tolist()))
        raise InputError(
            f"{name}: the relative standard deviation(s) {sigma[cols].tolist()} of entries {cols} are so large that "
            f"exp(σ ξ) under- or overflows: {runs.size} run(s) (e.g. run {int(runs[0])}) would get a value of 0 or inf; "
            "use a spread of a few units at most (σ = 1 already spans a factor e² ≈ 7.4 at 2σ)"
        )
    return v
