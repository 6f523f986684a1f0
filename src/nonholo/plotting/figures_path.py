"""The path and configuration figures of a simulation (Figs. 8 and 9; :mod:`nonholo.plotting.figures`)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg", force=False)
import numpy as np

from .figures_base import (
    _time_axis,
)
from .style import (
    ACTUAL,
    DESIRED,
    body_heading,
    grid,
    label,
    math_name,
    names_of,
    new_figure,
    set_titles,
    units_of,
)


def _frame(ax, xs, ys, margin=0.08) -> None:
    """Equal aspect with every point inside and a margin of ``margin`` × the larger span."""
    x0, x1 = np.nanmin(xs), np.nanmax(xs)
    y0, y1 = np.nanmin(ys), np.nanmax(ys)
    span = max(x1 - x0, y1 - y0, 1e-6)
    pad = margin * span
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal", adjustable="box")


def _heading_arrows(ax, x, y, heading, color, count=8, length=0.035) -> None:
    """``count`` arrows along the path at equal time steps pointing along ``heading`` (rad), ``length`` × the frame."""
    n = len(x)
    if n < 2:
        return
    at = np.unique(np.linspace(0, n - 1, count + 1).round().astype(int))
    span = max(np.ptp(x), np.ptp(y), 1e-6)
    ax.quiver(
        x[at],
        y[at],
        np.cos(heading[at]),
        np.sin(heading[at]),
        color=color,
        angles="xy",
        scale_units="xy",
        scale=1.0 / (length * span),
        width=0.0045,
        headwidth=4.5,
        headlength=5,
        zorder=7,
        label="heading θ",
    )


def _path_figure(xs, ys, margin=0.08):
    """A figure whose axes box has the path's aspect ratio (equal scales), and whether the legend goes below it."""
    span_x = float(np.ptp(xs)) if xs.size else 1.0
    span_y = float(np.ptp(ys)) if ys.size else 1.0
    big = max(span_x, span_y, 1e-6)
    ratio = (span_y + 2 * margin * big) / (span_x + 2 * margin * big)
    wide = ratio < 0.6
    width = 9.0 if wide else 6.4
    height = float(np.clip(width * ratio, 2.2, 7.5)) + (2.0 if wide else 0.6)
    fig, axes = new_figure(1, 1, figsize=(width, height), sharex=False)
    return fig, axes[0, 0], wide


def plot_path(res, plant=None):
    """Fig. 8: the x–y path of the robot and the desired one on top, start and end marked, heading arrows, equal scales."""
    units = units_of(res, "q", res.q.shape[1])
    x, y = res.q[:, 0], res.q[:, 1]
    xd, yd = res.q_desired[:, 0], res.q_desired[:, 1]
    xs, ys = np.concatenate([x, xd]), np.concatenate([y, yd])
    fig, ax, wide = _path_figure(xs, ys)
    ax.plot(x, y, label="robot $q$", **ACTUAL)
    ax.plot(xd, yd, label="desired $q_d$", **DESIRED)
    heading = body_heading(res)
    if heading is not None:
        _heading_arrows(ax, x, y, heading, "#08306b")
    if x.size:
        ax.plot(x[0], y[0], "o", color=ACTUAL["color"], ms=8, zorder=6, label="robot start")
        ax.plot(x[-1], y[-1], "s", color=ACTUAL["color"], ms=7, zorder=6, label="robot end")
        ax.plot(xd[0], yd[0], "o", mfc="white", mec=DESIRED["color"], mew=1.8, ms=9, zorder=7, label="desired start")
        ax.plot(xd[-1], yd[-1], "X", color=DESIRED["color"], ms=9, zorder=7, label="desired end")
        _frame(ax, xs, ys)
    ax.set_xlabel(label("x", units[0]))
    ax.set_ylabel(label("y", units[1]))
    grid(ax)
    if wide:
        fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncol=4, fontsize=8, frameon=False)
    else:
        ax.legend(loc="best", fontsize=8, framealpha=0.85)
    set_titles(fig, "Geometric path", res, ax)
    return fig


def plot_configuration(res, plant=None):
    """Fig. 9: each coordinate q_i (its unit) with q_id dashed on top."""
    n = res.q.shape[1]
    names, units = names_of(res, "q", n), units_of(res, "q", n)
    fig, axes = new_figure(n, 1, figsize=(7.5, 1.2 + 1.9 * n))
    for i, a in enumerate(axes[:, 0]):
        sym = math_name(names[i])
        a.plot(res.t, res.q[:, i], label=f"{sym}", **ACTUAL)
        a.plot(res.t, res.q_desired[:, i], label=math_name(names[i] + "_d") + " (desired)", **DESIRED)
        a.set_ylabel(label(sym, units[i]))
        _time_axis(a, res)
        a.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("time t [s]")
    set_titles(fig, "Configuration tracking", res, axes[0, 0])
    return fig
