"""Overlay figures of a controller comparison (``nonholo compare``).

Each takes ``{controller name: result}`` (a SimulationResult, or the
kinematic ideal's KinematicResult, which has no torque) and returns a figure.
``apart`` ({name: the conditions it did not run under}) marks the runs that
are not comparable with the others: drawn grey and dash-dotted, labelled †
with what they missed, and named in a footnote.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt
import numpy as np

from .style import DESIRED, grid, label, names_of, new_figure, pretty, set_titles, units_of

__all__ = ["plot_comparison_paths", "plot_comparison_errors", "plot_comparison_torques", "plot_robustness"]

_STYLE = {"kinematic": dict(linestyle=":", linewidth=1.2)}

#: How a run that did not see every condition is drawn.
_APART = dict(color="0.45", linestyle="-.", linewidth=1.3)


def _look(i: int, name: str, apart: dict, default: dict) -> tuple[str, dict]:
    """(legend label, line style) of run ``name``: its colour and style, or grey dash-dot and † when it is apart."""
    if name in apart:
        return f"{name} † (not run under {apart[name].replace('; ', ', ')})", dict(_APART)
    return name, {"color": f"C{i}", **_STYLE.get(name, default)}


def _footnote(fig, apart: dict) -> None:
    """The † note under the axes (the constrained layout leaves it a strip at the bottom)."""
    if apart:
        fig.get_layout_engine().set(rect=(0.0, 0.03, 1.0, 0.97))
        fig.text(
            0.01,
            0.005,
            "† not comparable: did not run under every condition of the scenario (see comparison.md)",
            fontsize=7.5,
            color="0.3",
            va="bottom",
        )


def plot_comparison_paths(runs: dict, *, apart: dict | None = None):
    """x–y paths of every controller, the desired path drawn last (on top), dashed and black."""
    apart = apart or {}
    fig, ax = plt.subplots(figsize=(8.6, 6), layout="constrained")
    first = next(iter(runs.values()))
    for i, (name, r) in enumerate(runs.items()):
        text, look = _look(i, name, apart, {"linewidth": 1.4})
        ax.plot(r.q[:, 0], r.q[:, 1], label=text, **look)
        if r.q.shape[0]:
            ax.plot(r.q[-1, 0], r.q[-1, 1], "s", color=look["color"], ms=5, zorder=8)
    ax.plot(first.q_desired[:, 0], first.q_desired[:, 1], label="desired", **{**DESIRED, "color": "k", "zorder": 10})
    ax.plot(first.q[0, 0], first.q[0, 1], "ko", label="start", zorder=11)
    ax.plot(first.q_desired[-1, 0], first.q_desired[-1, 1], "kX", ms=8, label="desired end (■: each run's end)", zorder=11)
    units = units_of(first, "q", first.q.shape[1])
    ax.set_xlabel(label("x", units[0]))
    ax.set_ylabel(label("y", units[1]))
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)  # beside the paths, not over them
    _titles(fig, "Paths under the scenario's conditions" if apart else "Paths under identical conditions", runs, ax)
    _footnote(fig, apart)
    return fig


def _titles(fig, title: str, runs: dict, ax) -> None:
    """The title and the case subtitle of the first run that records its case (the kinematic ideal does not)."""
    recorded = [r for r in runs.values() if getattr(r, "provenance", None)]
    if recorded:
        set_titles(fig, title, recorded[0], ax)
    else:
        fig.suptitle(title, fontsize=11, fontweight="bold")


def plot_comparison_errors(runs: dict, *, apart: dict | None = None):
    """Planar position error of every controller, linear and log scale."""
    apart = apart or {}
    fig, axes = plt.subplots(2, 1, figsize=(7.5, 6), sharex=True, layout="constrained")
    for i, (name, r) in enumerate(runs.items()):
        e = np.hypot(*(r.q[:, :2] - r.q_desired[:, :2]).T)
        text, look = _look(i, name, apart, {})
        for ax in axes:
            ax.plot(r.t, e, label=text, **look)
    axes[1].set_yscale("log")
    axes[0].set_ylabel("position error [m]")
    axes[1].set_ylabel("position error [m] (log)")
    axes[1].set_xlabel("time t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    _titles(fig, "Tracking error", runs, axes[0])
    _footnote(fig, apart)
    return fig


def plot_comparison_torques(runs: dict, *, apart: dict | None = None):
    """Each input on its own axis, every torque-level controller overlaid."""
    apart = apart or {}
    torque = {k: r for k, r in runs.items() if hasattr(r, "tau")}
    first = next(iter(torque.values()))
    r_inputs = first.tau.shape[1]
    names, units = names_of(first, "tau", r_inputs), units_of(first, "tau", r_inputs)
    fig, axes = plt.subplots(r_inputs, 1, figsize=(7.5, 2.6 * r_inputs), sharex=True, layout="constrained", squeeze=False)
    for i, (name, r) in enumerate(runs.items()):
        if name not in torque:
            continue
        text, look = _look(i, name, apart, {"linewidth": 1.0})
        for j in range(r_inputs):
            axes[j, 0].plot(r.t, r.tau[:, j], label=text, **look)
    for j in range(r_inputs):
        axes[j, 0].set_ylabel(label(pretty(names[j]), units[j]))
        axes[j, 0].grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time t [s]")
    axes[0, 0].legend(fontsize=8)
    _titles(fig, "Inputs (the kinematic ideal has none)", torque, axes[0, 0])
    _footnote(fig, {k: v for k, v in apart.items() if k in torque})
    return fig


def plot_robustness(rows: list[dict], *, result=None, apart: dict | None = None):
    """Empirical distribution of the final position error per controller, with the tracking threshold.

    Parameters
    ----------
    rows : list of dict
        One per controller (:func:`nonholo.studies.compare.compare_robustness`): ``controller``, ``runs``,
        ``_errors`` (final position errors, m), ``_threshold`` (the tracking threshold, m) and ``_mismatch``
        (what was drawn: the parameters' names and spreads).
    result : SimulationResult, optional
        The nominal run (the paper controller's), for the case subtitle.
    apart : dict, optional
        {controller: the conditions it did not run under} of the rows that are not comparable.

    Returns
    -------
    Figure
    """
    apart = apart or {}
    fig, axes = new_figure(1, 1, figsize=(7.5, 4.8))
    ax = axes[0, 0]
    for i, row in enumerate(rows):
        e = np.sort(np.asarray(row["_errors"], dtype=float))
        e = e[np.isfinite(e)]
        text, look = _look(i, row["controller"], apart, {})
        if e.size:
            ax.step(np.maximum(e, 1e-12), np.arange(1, e.size + 1) / row["runs"], where="post", label=text, **look)
    for thr in sorted({float(row["_threshold"]) for row in rows}):
        ax.axvline(thr, color="k", linestyle="--", label=f"tracking threshold {thr:g} m")
    ax.set_xscale("log")
    ax.set_xlabel("final position error [m]")
    ax.set_ylabel("share of runs at or below")
    ax.set_ylim(0, 1.02)
    grid(ax, log=True)
    ax.legend(fontsize=8)
    drawn = "; ".join(dict.fromkeys(str(row["_mismatch"]) for row in rows))
    title = f"Mismatch study: {rows[0]['runs']} draws\n{drawn}" if rows else "Mismatch study"
    if result is not None:
        set_titles(fig, title, result, ax)
    else:
        fig.suptitle(title, fontsize=11, fontweight="bold")
    _footnote(fig, apart)
    return fig
