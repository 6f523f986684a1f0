"""The result of a batch (:class:`BatchResult`), its verdicts and the interruption that keeps the finished runs."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..results.identification import impossible_estimates
from ..status import TRACKING_THRESHOLD, RunStatus, TrackingVerdict, convergence_window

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
    inputs : dict
        The varied inputs: ``initial_state`` (ndarray, N × (2n + p)) and the
        packed per-run parameter rows ``cfg`` (N, ·), a
        :class:`~nonholo.compiled.packed_rows.PackedRows` that holds the shared
        row once and only the columns some run changes (``cfg[i]`` is run i's
        row, ``np.asarray(cfg)`` all of them).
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
