"""The electric drive's figures of a simulation (currents, voltages, electrical estimates; :mod:`nonholo.plotting.figures`)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg", force=False)
import numpy as np

from .figures_base import (
    _input_labels,
    _positive,
    _time_axis,
)
from .style import (
    ACTUAL,
    DESIRED,
    grid,
    label,
    names_of,
    new_figure,
    pretty,
    set_titles,
    units_of,
)


def plot_currents(res, plant=None):
    """Motor currents i with the law's reference i* = τ*/(N k_t) dashed on top (electric drive), A."""
    fig, axes = new_figure(1, 1, figsize=(7.5, 4.2))
    ax = axes[0, 0]
    for j, nme in enumerate(_input_labels(res)):
        ax.plot(res.t, res.current[:, j], color=f"C{j}", lw=1.6, zorder=2, label=f"i ({nme})")
        ax.plot(res.t, res.current_reference[:, j], color="k" if j == 0 else "0.45", lw=1.1, zorder=4, dashes=(5, 3), label=f"i* ({nme})")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("current [A]")
    _time_axis(ax, res)
    ax.legend(fontsize=8)
    set_titles(fig, "Motor currents and their references", res, ax)
    return fig


def _voltage_limit(res):
    loop = (res.provenance.get("drive") or {}).get("current_loop") or {}
    limits = [v for v in loop.get("voltage_limit") or [] if v is not None]
    return max(limits) if limits else None


def plot_voltages(res, plant=None):
    """Motor voltages v (electric drive), V, with the voltage limit when there is one."""
    fig, axes = new_figure(1, 1, figsize=(7.5, 4.2))
    ax = axes[0, 0]
    for j, nme in enumerate(_input_labels(res)):
        ax.plot(res.t, res.voltage[:, j], color=f"C{j}", lw=1.3, label=f"v ({nme})")
    limit = _voltage_limit(res)
    if limit is not None:
        for sign in (1, -1):
            ax.axhline(sign * limit, color="C3", ls=":", lw=1, label="voltage limit" if sign > 0 else None)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("voltage [V]")
    _time_axis(ax, res)
    ax.legend(fontsize=8)
    set_titles(fig, "Motor voltages", res, ax)
    return fig


#: Line style of each motor's electrical estimates: motor 1 wide and solid underneath, the next ones dashed
#: with markers on top, so that motors whose ratios coincide (identical motors) all stay visible.
_MOTOR_STYLES = (
    {"linestyle": "-", "linewidth": 2.6, "alpha": 0.55, "zorder": 2},
    {"dashes": (5, 3), "linewidth": 1.4, "marker": "o", "markersize": 3.5, "markevery": 0.1, "zorder": 3},
    {"dashes": (1.5, 2), "linewidth": 1.4, "marker": "s", "markersize": 3.0, "markevery": (0.05, 0.1), "zorder": 3},
    {"dashes": (6, 2, 1.5, 2), "linewidth": 1.4, "marker": "^", "markersize": 3.5, "markevery": (0.025, 0.1), "zorder": 3},
)


def plot_electrical_estimates(res, plant=None):
    """β̂_e = (L̂, R̂, k̂_b) per motor relative to the true values (dimensionless; 1 = exact).

    One colour per parameter and one line style per motor (motor 1 wide and solid, the others dashed with
    markers, on top), so that identical motors, whose ratios coincide, stay visible; the legend sits beside
    the axis, off the data.
    """
    fig, axes = new_figure(1, 1, figsize=(8.6, 4.4))
    ax = axes[0, 0]
    true = res.case_summary.get("true_electrical_parameters")
    scale = np.asarray(true, dtype=float) if true is not None else np.ones(res.electrical_estimates.shape[1])
    r = res.current.shape[1]
    for j in range(r):
        style = _MOTOR_STYLES[j % len(_MOTOR_STYLES)]
        for k, p in enumerate(("L", "R", "k_b")):
            i = 3 * j + k
            ax.plot(res.t, res.electrical_estimates[:, i] / scale[i], color=f"C{k}", label=f"{p}{j + 1} estimate / true", **style)
    ax.axhline(1.0, color="k", ls=":", lw=1.2, zorder=4, label="exact (1)")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("estimate / true value [-]")
    _time_axis(ax, res)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    set_titles(fig, "Electrical estimates (L, R, k_b per motor)", res, ax)
    return fig


def plot_drive_comparison(electric, torque, plant=None):
    """Torque-driven against voltage-driven: position error (log) and each input on its own axis, both runs."""
    r = torque.tau.shape[1]
    names, units = names_of(torque, "tau", r), units_of(torque, "tau", r)
    fig, axes = new_figure(1 + r, 1, figsize=(7.5, 3.2 + 2.0 * r))
    axes = axes[:, 0]
    for res, lab, style in ((torque, "torque-driven (τ from (27))", ACTUAL), (electric, "voltage-driven (motors)", DESIRED)):
        axes[0].semilogy(res.t, _positive(res.position_error), label=lab, **style)
    axes[0].set_ylabel("position error [m]")
    grid(axes[0], log=True)
    axes[0].legend(fontsize=8)
    for j in range(r):
        a = axes[1 + j]
        sym = pretty(names[j])
        a.plot(torque.t, torque.tau[:, j], label=f"{sym}, torque-driven", **ACTUAL)
        a.plot(electric.t, electric.tau[:, j], label=f"{sym} = N k_t i, voltage-driven", **DESIRED)
        a.set_ylabel(label(sym, units[j]))
        grid(a)
        a.legend(fontsize=8)
    axes[-1].set_xlabel("time t [s]")
    set_titles(fig, "Tracking: torque-driven against voltage-driven", electric, axes[0])
    return fig


#: File stem and plot function of the figures ``nonholo paper --drive electric`` adds.
ELECTRIC_FIGURES = (
    ("currents", plot_currents),
    ("voltages", plot_voltages),
    ("electrical_estimates", plot_electrical_estimates),
)

#: Every figure of one result: kind → (file stem, function (result, plant=None) → Figure). The stems are the
#: file names every command writes (``nonholo paper``, ``car``, ``run``): the same figure, the same name.
