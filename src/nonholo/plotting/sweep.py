"""Figures of many runs: a batch's or a sweep's histograms, the error envelope of a few runs, the success share.

:func:`plot_batch_histograms` is the one histogram figure: ``nonholo sweep`` and ``nonholo study`` write it
(``fig_histograms.png``; the study's ``batch_histograms.png`` is the same figure) and it draws a
:class:`~nonholo.compiled.BatchResult` as well.  The tracking threshold is the data's own
(``tracking_threshold``), the units are the base case's (``result.metric_units()``) and the case subtitle is
the nominal run's (:func:`~nonholo.plotting.style.set_titles`): nothing here knows a robot.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.ticker as mticker
import numpy as np

from ..units import unit_text
from .style import grid, label, new_figure, set_titles

__all__ = ["plot_batch_histograms", "plot_error_envelopes", "plot_success_share", "HISTOGRAM_METRICS"]

#: The metrics :func:`plot_batch_histograms` draws, one panel each (those the data hold), in order.
HISTOGRAM_METRICS = ("final_position_error", "settling_time", "peak_torque", "control_energy")

#: About this many bars across the occupied range of a panel.
_BARS = 60
_WITHIN, _ABOVE = "tab:blue", "tab:orange"
_THRESHOLD = {"color": "tab:red", "linestyle": "--", "linewidth": 1.6, "zorder": 5}


def _binned(values: np.ndarray, log: bool, edge: float | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """(edges, counts, runs at inf) of raw values: NaN left out, inf counted apart, log bins over the positive ones.

    ``edge`` (the tracking threshold) is made a bin edge, so that no bin holds runs on both sides of it.
    """
    x = np.asarray(values, dtype=float)
    x = x[~np.isnan(x)]
    n_inf = int(np.count_nonzero(np.isinf(x)))
    f = x[np.isfinite(x)]
    if log:
        f = f[f > 0]  # a log axis cannot show 0
    if not f.size:
        return (np.array([1.0, 10.0]) if log else np.array([0.0, 1.0])), np.zeros(1, dtype=np.int64), n_inf
    lo, hi = float(f.min()), float(f.max())
    if log:
        edges = np.geomspace(lo / 1.05, hi * 1.05, _BARS + 1)
    else:
        span = hi - lo if hi > lo else max(abs(hi), 1.0)
        edges = np.linspace(lo - 0.02 * span, hi + 0.02 * span, _BARS + 1)
    if edge is not None and edges[0] < edge < edges[-1]:
        edges = np.union1d(edges, [edge])
    return edges, np.histogram(f, bins=edges)[0], n_inf


def _histograms(batch) -> dict:
    """{metric: (edges, counts, n_inf)} of the runs that reached t_final: a summary's own or binned from a batch's arrays."""
    if hasattr(batch, "histograms"):
        return dict(batch.histograms())
    ok = np.asarray(batch.success, dtype=bool)
    thr = float(batch.tracking_threshold)
    return {
        name: _binned(
            np.asarray(batch.metrics[name], dtype=float)[ok], name != "settling_time", thr if name == "final_position_error" else None
        )
        for name in HISTOGRAM_METRICS
        if name in batch.metrics
    }


def _occupied(edges: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The occupied bins merged into about :data:`_BARS` bars: (edges, counts)."""
    nz = np.nonzero(counts)[0]
    if not nz.size:
        return edges[:1], counts[:0]
    lo, hi = nz[0], nz[-1] + 1
    step = max(1, (hi - lo) // _BARS)
    e = edges[lo : hi + 1 : step] if (hi - lo) % step == 0 else np.append(edges[lo:hi:step], edges[hi])
    return e, np.add.reduceat(counts[lo:hi], np.arange(0, hi - lo, step))


def _settling_threshold(batch):
    value = getattr(batch, "settling_threshold", None)
    if value is None:
        value = (getattr(batch, "metrics", None) or {}).get("settling_threshold")
    return None if value is None else float(value)


def _labels(batch, result) -> dict:
    """Axis label of each metric, the units from the base case's ``metric_units()`` (none known without a result)."""
    mu = result.metric_units() if result is not None else {}
    st = _settling_threshold(batch)
    settling = "settling time" + (f" (error last above {st:g} m)" if st is not None else "")
    return {
        "final_position_error": label("final position error", unit_text(mu.get("final_position_error", "m"))),
        "settling_time": label(settling, unit_text(mu.get("settling_time", "s"))),
        "peak_torque": label("peak input max |τ_j|", unit_text(mu.get("peak_torque", ""))),
        "control_energy": label("control energy ∫τᵀτ dt", unit_text(mu.get("control_energy", ""))),
    }


def plot_batch_histograms(batch, ax=None, *, result=None, title: str | None = None):
    """Histograms of the runs that reached t_final: final position error (log axis, the threshold marked), settling
    time, peak input and control energy (the panels the data hold).

    Parameters
    ----------
    batch : BatchResult or sweep summary
        The runs: a :class:`~nonholo.compiled.BatchResult` (its metric arrays, binned here) or a summary with
        ``histograms()`` → ``{metric: (edges, counts, n_inf)}`` (a sweep's
        :class:`~nonholo.studies.sweep_summary.SweepAccumulator`); either with ``tracking_threshold`` (m, the
        line drawn) and the counts ``n_runs``, ``n_converged``, ``n_not_converged``, ``n_failed``.
    ax : array of Axes, optional
        Where to draw, one per panel (a new figure when None).
    result : SimulationResult, optional
        The base case's (nominal) run: the units of the input metrics (``metric_units()``) and the case subtitle.
    title : str, optional
        The figure's title (default: the runs' counts).

    Returns
    -------
    Figure
    """
    thr = float(batch.tracking_threshold)
    hist = _histograms(batch)
    names = [n for n in HISTOGRAM_METRICS if n in hist]
    if ax is not None:
        axes = np.atleast_1d(ax).ravel()
        fig = axes[0].figure
    else:
        cols = 2 if len(names) > 1 else 1
        fig, grid_axes = new_figure(-(-len(names) // cols), cols, figsize=(5.2 * cols, 3.6 * -(-len(names) // cols) + 0.6), sharex=False)
        axes = grid_axes.ravel()
        for a in axes[len(names) :]:
            a.set_visible(False)
    labels = _labels(batch, result)
    for a, name in zip(axes, names):
        edges, counts, n_inf = hist[name]
        edges, counts = np.asarray(edges, dtype=float), np.asarray(counts)
        e, c = _occupied(edges, counts)
        # a log axis where the values span decades (and always for the error against its threshold)
        log = name == "final_position_error" or (name != "settling_time" and e.size > 1 and e[-1] > 10 * e[0] > 0)
        if name == "final_position_error" and c.size:
            # the bins up to the threshold and those above, merged apart (a bin of a summary that straddles it, at most
            # 10^(1/50) wide, counts by its centre)
            k = int(np.searchsorted(np.sqrt(edges[:-1] * edges[1:]), thr, side="right"))
            for part, color, what in (
                (slice(0, k), _WITHIN, "within the threshold"),
                (slice(k, counts.size), _ABOVE, "above: not converged"),
            ):
                pe, pc = _occupied(edges[part.start : part.stop + 1], counts[part])
                if pc.size:
                    a.bar(pe[:-1], pc, width=np.diff(pe), align="edge", color=color, alpha=0.85, label=what)
        elif c.size:
            a.bar(e[:-1], c, width=np.diff(e), align="edge", color=_WITHIN, alpha=0.85)
        if log:
            a.set_xscale("log")
            a.xaxis.set_minor_formatter(mticker.NullFormatter())  # minor labels of a narrow decade collide
        if name == "final_position_error":
            a.axvline(thr, label=f"tracking threshold {thr:g} m", **_THRESHOLD)
            lo, hi = a.get_xlim()
            a.set_xlim(min(lo, thr / 2), max(hi, thr * 2))  # the threshold always in view
            a.legend(fontsize=8, loc="best")
        a.set_xlabel(labels[name] + (f"  ({n_inf} never settled)" if name == "settling_time" and n_inf else ""))
        a.set_ylabel("runs")
        grid(a, log)
    counts_text = (
        f"{int(batch.n_runs):,} runs: {int(batch.n_converged):,} converged, {int(batch.n_not_converged):,} not converged, "
        f"{int(batch.n_failed):,} failed (histograms of the runs that reached t_final)"
    )
    head = counts_text if title is None else f"{title}\n{counts_text}"
    if result is not None:
        set_titles(fig, head, result, axes[0])
    else:
        fig.suptitle(head, fontsize=11, fontweight="bold")
    return fig


def plot_error_envelopes(envelopes: list[dict], threshold: float, *, nominal=None, ax=None):
    """Position error against time of runs simulated alone, the band between them, and the nominal run.

    Parameters
    ----------
    envelopes : list of dict
        ``{"run": id, "t": (N,), "error": (N,)}`` of each run (m).
    threshold : float
        The tracking threshold (m), dashed.
    nominal : SimulationResult, optional
        The base case's run (no draw applied): drawn black on top, and the case subtitle.
    ax : Axes, optional

    Returns
    -------
    Figure
    """
    if ax is not None:
        fig, a = ax.figure, ax
    else:
        fig, axes = new_figure(1, 1, figsize=(9.0, 4.8))
        a = axes[0, 0]
    colors = matplotlib.colormaps["viridis"](np.linspace(0.0, 0.85, max(len(envelopes), 1)))
    if envelopes:
        t = envelopes[0]["t"]
        if all(len(e["t"]) == len(t) and np.array_equal(e["t"], t) for e in envelopes):
            stack = np.vstack([np.maximum(e["error"], 1e-16) for e in envelopes])
            a.fill_between(t, stack.min(axis=0), stack.max(axis=0), color="0.85", alpha=0.6, zorder=1, label="envelope of the runs")
        for color, e in zip(colors, envelopes):
            a.plot(e["t"], np.maximum(e["error"], 1e-16), color=color, lw=1.3, alpha=0.9, zorder=2, label=f"run {e['run']}")
    if nominal is not None and nominal.t.size:
        nominal_style = {"color": "black", "linewidth": 1.5, "dashes": (5, 3), "zorder": 4}  # dashed on top: runs beneath show
        a.plot(nominal.t, np.maximum(nominal.position_error, 1e-16), label="nominal run (no draw)", **nominal_style)
    a.axhline(threshold, label=f"tracking threshold {threshold:g} m", **_THRESHOLD)
    a.set_yscale("log")
    a.set_xlabel("time t [s]")
    a.set_ylabel("position error [m]")
    grid(a, log=True)
    a.legend(
        fontsize=7, ncol=1 if len(envelopes) < 12 else 2, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0
    )  # off the data
    title = f"Position error of {len(envelopes)} runs drawn at random" + (" and of the nominal run" if nominal is not None else "")
    if nominal is not None:
        set_titles(fig, title, nominal, a)
    else:
        fig.suptitle(title, fontsize=11, fontweight="bold")
    return fig


def plot_success_share(shares: list[dict], threshold: float, *, units: dict | None = None, result=None):
    """Share of converged runs against each drawn input (equal-probability bins; one point per grid value).

    Parameters
    ----------
    shares : list of dict
        Per input: ``key``, ``values`` (bin centres or grid values) and ``share`` (the ``success_share`` entries of
        a sweep's summary).
    threshold : float
        The tracking threshold (m) that defines converged.
    units : dict, optional
        Unit of each input key (the results table's).
    result : SimulationResult, optional
        The base case's run, for the case subtitle.

    Returns
    -------
    Figure
    """
    units = units or {}
    cols = min(3, max(1, len(shares)))
    rows = max(1, -(-len(shares) // cols))
    fig, grid_axes = new_figure(rows, cols, figsize=(max(4.2 * cols, 8.0), 3.0 * rows + 0.8), sharex=False)
    axes = grid_axes.ravel()
    for a, s in zip(axes, shares):
        a.plot(s["values"], s["share"], "o-", ms=3, color=_WITHIN)
        a.set_ylim(-0.05, 1.05)
        unit = units.get(s["key"], "")
        a.set_xlabel(label(s["key"], "" if unit in ("–", "-") else unit))
        a.set_ylabel("converged share")
        grid(a)
    for a in axes[len(shares) :]:
        a.set_visible(False)
    title = f"Converged share (final position error ≤ {threshold:g} m) against each varied input"
    if result is not None:
        set_titles(fig, title, result, axes[0])
    else:
        fig.suptitle(title, fontsize=11, fontweight="bold")
    return fig
