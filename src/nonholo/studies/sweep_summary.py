"""Summaries of a sweep in bounded memory: counts, histograms, percentiles, the worst runs, success share per input.

:class:`SweepAccumulator` reads the results table one part at a time; it keeps fixed-size histograms (log-spaced
bins, :data:`BINS_PER_DECADE` per decade, for the positive metrics; :data:`SETTLING_BINS` linear bins for the
settling time), the exact count, sum, minimum and maximum of each metric, the :data:`WORST_RUNS` worst runs,
and converged counts per bin of each drawn input (equal-probability bins of its distribution, one per grid
value).  Percentiles are read from the histograms: within a factor 10^(1/BINS_PER_DECADE) (±2.3 %).
Its figures are :mod:`nonholo.plotting.sweep`'s (the accumulator has the counts and ``tracking_threshold``
of a :class:`~nonholo.compiled.BatchResult`, so the one histogram figure draws either).
"""

from __future__ import annotations

import math

import numpy as np

from ..scenarios.sweep import SweepSpec, Variable
from ..status import TRACKING_THRESHOLD, RunStatus, TrackingVerdict, convergence_window

__all__ = [
    "SweepAccumulator",
    "BINS_PER_DECADE",
    "LOG_RANGE",
    "SETTLING_BINS",
    "SHARE_BINS",
    "WORST_RUNS",
    "LOG_METRICS",
]

#: Resolution of the log-spaced histograms, and the decades they span (values outside land in the end bins).
BINS_PER_DECADE = 50
LOG_RANGE = (-16, 8)
#: Linear bins of the settling time on [0, t_final].
SETTLING_BINS = 400
#: Equal-probability bins of a drawn input for the success share.
SHARE_BINS = 20
#: How many of the worst runs the summary names.
WORST_RUNS = 5
#: Metrics histogrammed on log bins.
LOG_METRICS = ("final_position_error", "final_heading_error", "peak_torque", "control_energy", "iae")

_SUCCESS = RunStatus.SUCCESS.value
_CONVERGED = TrackingVerdict.CONVERGED.value


def _log_edges() -> np.ndarray:
    lo, hi = LOG_RANGE
    return np.logspace(lo, hi, (hi - lo) * BINS_PER_DECADE + 1)


class _Metric:
    """Exact count, sum, min, max and a fixed histogram of one metric over the runs that reached t_final."""

    def __init__(self, edges: np.ndarray, log: bool):
        self.edges, self.log = edges, log
        self.counts = np.zeros(edges.size - 1, dtype=np.int64)
        self.n = self.n_inf = 0
        self.total = 0.0
        self.min, self.max = math.inf, -math.inf

    def add(self, x: np.ndarray) -> None:
        x = x[~np.isnan(x)]
        inf = np.isinf(x)
        self.n_inf += int(np.count_nonzero(inf))
        f = x[~inf]
        if not f.size:
            return
        self.n += f.size
        self.total += float(f.sum())
        self.min, self.max = min(self.min, float(f.min())), max(self.max, float(f.max()))
        i = np.searchsorted(self.edges, f, side="right") - 1
        np.add.at(self.counts, np.clip(i, 0, self.counts.size - 1), 1)

    def quantile(self, q: float) -> float:
        """The q-quantile (inf counted above every finite value), from the histogram (the bin's geometric or plain centre)."""
        total = self.n + self.n_inf
        if not total:
            return math.nan
        rank = q * total
        if rank > self.n:
            return math.inf
        i = int(np.searchsorted(np.cumsum(self.counts), max(rank, 1e-300)))
        i = min(i, self.counts.size - 1)
        a, b = self.edges[i], self.edges[i + 1]
        mid = math.sqrt(a * b) if self.log else 0.5 * (a + b)
        return float(min(max(mid, self.min), self.max))

    def to_dict(self) -> dict:
        out = {f"p{p}": self.quantile(p / 100) for p in (5, 25, 50, 75, 95)}
        out.update(
            mean=self.total / self.n if self.n else math.nan,
            min=self.min if self.n else math.nan,
            max=self.max if self.n else math.nan,
            n=self.n,
            n_inf=self.n_inf,
        )
        return out


class _Share:
    """Runs and converged runs per bin of one drawn input."""

    def __init__(self, v: Variable):
        self.v = v
        if v.random:
            lo, hi = v.support()
            inner = v.at(np.linspace(0.0, 1.0, SHARE_BINS + 1)[1:-1])
            self.edges = np.unique(np.concatenate([[lo], inner, [hi]]))
        else:
            self.edges = np.unique(v.grid_values())
        size = self.edges.size if not v.random else max(self.edges.size - 1, 1)
        self.runs = np.zeros(size, dtype=np.int64)
        self.converged = np.zeros(size, dtype=np.int64)

    def add(self, x: np.ndarray, ok: np.ndarray) -> None:
        if self.v.random:
            i = np.clip(np.searchsorted(self.edges, x, side="right") - 1, 0, self.runs.size - 1)
        else:
            i = np.clip(np.searchsorted(self.edges, x), 0, self.runs.size - 1)
        np.add.at(self.runs, i, 1)
        np.add.at(self.converged, i, ok.astype(np.int64))

    def to_dict(self) -> dict:
        with np.errstate(invalid="ignore", divide="ignore"):
            share = np.where(self.runs > 0, self.converged / np.maximum(self.runs, 1), np.nan)
        centers = 0.5 * (self.edges[1:] + self.edges[:-1]) if self.v.random and self.edges.size > 1 else self.edges
        return {
            "key": self.v.path,
            "draw": self.v.describe(),
            "edges": self.edges.tolist() if self.v.random else None,
            "values": centers.tolist(),
            "runs": self.runs.tolist(),
            "converged": self.converged.tolist(),
            "share": share.tolist(),
        }


class SweepAccumulator:
    """The summary of a sweep's table, fed one part at a time (:meth:`add`), in memory independent of the runs.

    Parameters
    ----------
    spec : SweepSpec
    t_final : float
        The horizon (range of the settling-time histogram).
    inputs : sequence of str
        The input columns named with the worst runs.
    threshold : float
        The tracking threshold (m).
    """

    def __init__(self, spec: SweepSpec, t_final: float, inputs, threshold: float = TRACKING_THRESHOLD):
        self.spec, self.t_final, self.inputs, self.threshold = spec, float(t_final), tuple(inputs), float(threshold)
        self.metrics = {name: _Metric(_log_edges(), True) for name in LOG_METRICS}
        self.metrics["settling_time"] = _Metric(np.linspace(0.0, self.t_final, SETTLING_BINS + 1), False)
        self.shares = [_Share(v) for v in spec.variables]
        self.n = 0
        self.status: dict[str, int] = {}
        self.verdict: dict[str, int] = {}
        self.worst: list[dict] = []
        self.n_impossible = 0

    def add(self, cols: dict) -> None:
        """Add the runs of one part (``cols``: column name → numpy array or list of str)."""
        status = np.asarray(cols["status"], dtype=object)
        verdict = np.asarray(cols["verdict"], dtype=object)
        self.n += status.size
        for table, values in ((self.status, status), (self.verdict, verdict)):
            names, counts = np.unique(values.astype(str), return_counts=True)
            for k, c in zip(names.tolist(), counts.tolist()):
                table[k] = table.get(k, 0) + int(c)
        ok = status == _SUCCESS
        for name, m in self.metrics.items():
            m.add(np.asarray(cols[name], dtype=float)[ok])
        conv = verdict == _CONVERGED
        for s in self.shares:
            s.add(np.asarray(cols[s.v.path], dtype=float), conv)
        self._add_worst(cols, ok)
        if "impossible_estimates" in cols:
            self.n_impossible += sum(1 for x in cols["impossible_estimates"] if x)

    def _add_worst(self, cols: dict, ok: np.ndarray) -> None:
        """Failed runs first (earliest stop first), then the largest final position errors."""
        pe = np.asarray(cols["final_position_error"], dtype=float)
        t_end = np.asarray(cols["t_end"], dtype=float)
        bad = ~ok | ~np.isfinite(pe)
        order = np.lexsort((np.where(bad, 0.0, -np.nan_to_num(pe, nan=0.0)), np.where(bad, t_end, 0.0), ~bad))[:WORST_RUNS]
        for i in order.tolist():
            self.worst.append(
                {
                    "run": int(cols["run"][i]),
                    "status": str(cols["status"][i]),
                    "verdict": str(cols["verdict"][i]),
                    "final_position_error": float(pe[i]) if math.isfinite(pe[i]) else None,
                    "t_end": float(t_end[i]),
                    "message": str(cols["message"][i]),
                    "inputs": {k: np.asarray(cols[k])[i].item() for k in self.inputs},
                    "_key": (0 if bad[i] else 1, float(t_end[i]) if bad[i] else -float(np.nan_to_num(pe[i], nan=0.0)), int(cols["run"][i])),
                }
            )
        self.worst = sorted(self.worst, key=lambda w: w["_key"])[:WORST_RUNS]

    def histograms(self) -> dict:
        """{metric: (edges, counts, runs at inf)} of the runs that reached t_final (for the figure)."""
        return {name: (m.edges, m.counts, m.n_inf) for name, m in self.metrics.items()}

    # the counts under a BatchResult's names (what nonholo.plotting.sweep.plot_batch_histograms reads)
    @property
    def tracking_threshold(self) -> float:
        """The tracking threshold (m) of the verdicts."""
        return self.threshold

    @property
    def settling_threshold(self) -> float:
        """The position error (m) the settling time is measured against: the tracking threshold (the batch engine's)."""
        return self.threshold

    @property
    def convergence_window(self) -> float:
        """The final window (s) over which a converged run stayed under the threshold."""
        return convergence_window(self.t_final)

    @property
    def n_runs(self) -> int:
        """Runs read."""
        return self.n

    @property
    def n_converged(self) -> int:
        """Runs that reached t_final and stayed within the tracking threshold over the final window."""
        return self.verdict.get(_CONVERGED, 0)

    @property
    def n_not_converged(self) -> int:
        """Runs that reached t_final but were above the tracking threshold at an instant of the final window."""
        return self.verdict.get(TrackingVerdict.NOT_CONVERGED.value, 0)

    @property
    def n_failed(self) -> int:
        """Runs that stopped before t_final."""
        return self.n - self.status.get(_SUCCESS, 0)

    def to_dict(self) -> dict:
        """Counts, shares, metric percentiles, the worst runs and the success share per drawn input."""
        n = max(self.n, 1)
        conv, not_conv, failed = self.n_converged, self.n_not_converged, self.n_failed
        return {
            "n_runs": self.n,
            "n_converged": conv,
            "n_not_converged": not_conv,
            "n_failed": failed,
            "n_impossible_estimates": self.n_impossible,
            "converged_share": conv / n,
            "tracking_threshold": self.threshold,
            "convergence_window": self.convergence_window,
            "failures": {k: v for k, v in sorted(self.status.items()) if k != _SUCCESS},
            "metrics": {name: m.to_dict() for name, m in self.metrics.items()},
            "percentiles_note": f"from histograms with {BINS_PER_DECADE} log bins per decade (settling time: {SETTLING_BINS} bins "
            "on [0, t_final]); over the runs that reached t_final",
            "worst_runs": [{k: v for k, v in w.items() if k != "_key"} for w in self.worst],
            "success_share": [s.to_dict() for s in self.shares],
        }
