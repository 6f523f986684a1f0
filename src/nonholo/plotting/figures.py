"""Figures of a simulation (analogs of the paper's Figs. 2–10).

Every function takes a :class:`~nonholo.results.SimulationResult`, an optional
``ax`` and returns the figure; axes carry units; nothing calls ``plt.show()``.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg", force=False)
import numpy as np

from .figures_base import (
    _positive,
    _time_axis,
    _true_values,
)
from .figures_electric import (  # noqa: F401 - importable from here as before
    _MOTOR_STYLES,
    ELECTRIC_FIGURES,
    _voltage_limit,
    plot_currents,
    plot_drive_comparison,
    plot_electrical_estimates,
    plot_voltages,
)
from .figures_force import (  # noqa: F401 - importable from here as before
    _natural_formula,
    natural_force,
    plot_force,
    plot_force_error_law,
)
from .figures_path import (  # noqa: F401 - importable from here as before
    _frame,
    _heading_arrows,
    _path_figure,
    plot_configuration,
    plot_path,
)
from .style import (
    ACTUAL,
    DESIRED,
    by_unit,
    input_limits,
    label,
    math_name,
    names_of,
    new_figure,
    pretty,
    projection_bounds,
    set_titles,
    units_of,
)
from .sweep import plot_batch_histograms  # noqa: F401  (the histograms of many runs; importable from here as before)

__all__ = [
    "plot_tracking_errors",
    "plot_chained_states",
    "plot_estimates",
    "plot_path",
    "plot_configuration",
    "plot_force",
    "plot_lyapunov",
    "plot_torques",
    "plot_force_error_law",
    "plot_currents",
    "plot_voltages",
    "plot_electrical_estimates",
    "plot_drive_comparison",
    "natural_force",
    "result_figures",
    "figure_kinds",
    "PAPER_FIGURES",
    "ELECTRIC_FIGURES",
    "RESULT_FIGURES",
]


def plot_tracking_errors(res, plant=None):
    """Fig. 2: chained tracking errors y_i = x_i − x_id, one row per unit, linear (left) and |y_i| on a log axis (right).

    Parameters
    ----------
    res : SimulationResult
        The run; the units of x are ``res.names["units"]["x"]`` (the transform's ``chained_units``).
    plant : MechanicalModel, optional
        Unused (every figure of :data:`RESULT_FIGURES` takes it).

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = res.y.shape[1]
    groups = by_unit(units_of(res, "x", n))
    fig, axes = new_figure(len(groups), 2, figsize=(10, 1.0 + 2.3 * len(groups)))
    for row, (unit, idx) in enumerate(groups):
        lin, log = axes[row]
        for i in idx:
            lin.plot(res.t, res.y[:, i], color=f"C{i}", lw=1.4, label=f"$y_{{{i + 1}}}$")
            log.semilogy(res.t, _positive(res.y[:, i]), color=f"C{i}", lw=1.2, label=f"$|y_{{{i + 1}}}|$")
        symbols = ", ".join(f"$y_{{{i + 1}}}$" for i in idx)
        lin.set_ylabel(label(symbols, unit))
        log.set_ylabel(label(", ".join(f"$|y_{{{i + 1}}}|$" for i in idx), unit))
        lin.axhline(0.0, color="0.5", lw=0.8, zorder=1)
        for a, is_log in ((lin, False), (log, True)):
            _time_axis(a, res, log=is_log)
            a.legend(loc="best", fontsize=8)
    axes[0, 1].set_title("magnitude on a log scale", fontsize=8, loc="right")
    for a in axes[-1]:
        a.set_xlabel("time t [s]")
    set_titles(fig, "Chained-form tracking errors $y = x - x_d$", res, axes[0, 0])
    return fig


def plot_chained_states(res, plant=None):
    """Figs. 3–5: each chained state x_i on its own axis (its unit) with x_id dashed on top."""
    n = res.y.shape[1]
    units = units_of(res, "x", n)
    fig, axes = new_figure(n, 1, figsize=(7.5, 1.2 + 1.9 * n))
    x = res.y + res.x_desired
    for i, a in enumerate(axes[:, 0]):
        a.plot(res.t, x[:, i], label=f"$x_{{{i + 1}}}$", **ACTUAL)
        a.plot(res.t, res.x_desired[:, i], label=f"$x_{{{i + 1}d}}$ (desired)", **DESIRED)
        a.set_ylabel(label(f"$x_{{{i + 1}}}$", units[i]))
        _time_axis(a, res)
        a.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("time t [s]")
    set_titles(fig, "Chained states and their references", res, axes[0, 0])
    return fig


#: Dash patterns of the true values on one axis, so that coinciding values stay visible.
_TRUE_DASHES = ((6, 3), (1.5, 2.5), (6, 2, 1.5, 2), (3, 3))


def plot_estimates(res, plant=None):
    """Figs. 6–7: the estimates β̂ with their true values, one axis per unit (never kg beside kg·m²).

    The true values are drawn on top in the estimate's colour with their own dash pattern and named
    beside the right edge (names stacked when values coincide, so none hides another); a payload's step
    of the true values and the projection box of the safeguards are drawn when the result records them.
    """
    p = res.beta_hat.shape[1]
    names, units = names_of(res, "beta", p), units_of(res, "beta", p)
    true, after = _true_values(res)
    payload_time = ((res.case_summary or {}).get("payload") or {}).get("time")
    bounds = projection_bounds(res)
    groups = by_unit(units)
    fig, axes = new_figure(len(groups), 1, figsize=(8.2, 1.4 + 2.3 * len(groups)))
    for (unit, idx), a in zip(groups, axes[:, 0]):
        for k, i in enumerate(idx):
            color = f"C{i}"
            a.plot(res.t, res.beta_hat[:, i], color=color, lw=1.6, zorder=2, label=f"estimate {math_name(names[i], hat=True)}")
            if true is None:
                continue
            level = np.full(res.t.shape, true[i])
            if after is not None and payload_time is not None:
                level = np.where(res.t >= payload_time, after[i], level)
            dashes = _TRUE_DASHES[k % len(_TRUE_DASHES)]
            a.plot(res.t, level, color=color, lw=1.4, zorder=4, dashes=dashes, label=f"true {math_name(names[i])}")
            if bounds is not None:
                for b in (bounds[0][i], bounds[1][i]):
                    if np.isfinite(b):
                        a.axhline(b, color=color, lw=0.8, ls=":", alpha=0.7, zorder=1)
        if true is not None:
            _name_true_values(a, idx, names, unit, true if after is None else after)
        a.set_ylabel(label(", ".join(math_name(names[i]) for i in idx), unit))
        _time_axis(a, res)
        a.legend(loc="best", fontsize=8, ncol=2 if len(idx) > 1 else 1)
    axes[-1, 0].set_xlabel("time t [s]")
    title = "Adaptive parameter estimates and the true values"
    if bounds is not None:
        title += " (dotted: projection box)"
    set_titles(fig, title, res, axes[0, 0])
    return fig


def _name_true_values(ax, idx, names, unit, values) -> None:
    """Name ``true value`` just outside the right edge of ``ax`` at its height, stacking the names of (nearly) equal values."""
    placed: list[float] = []
    for i in sorted(idx, key=lambda i: values[i]):
        v = float(values[i])
        stack = sum(1 for w in placed if abs(w - v) <= 1e-9 + 0.03 * max(abs(v), abs(w)))
        placed.append(v)
        ax.annotate(
            f"{math_name(names[i])} = {v:.3g}{' ' + unit if unit and unit != '1' else ''}",
            (1.0, v),
            xycoords=("axes fraction", "data"),
            xytext=(4, -12 * stack),
            textcoords="offset points",
            ha="left",
            va="center",
            fontsize=8,
            color=f"C{i}",
            annotation_clip=False,
        )


def plot_lyapunov(res, plant=None):
    """V of eq. (23) along the solution (log scale); V_e (E9) as well for an electric drive."""
    fig, axes = new_figure(1, 1, figsize=(7.5, 4.2))
    ax = axes[0, 0]
    ax.semilogy(res.t, _positive(res.V), color="C0", lw=1.5, label="V (23)")
    if res.electric:
        ax.semilogy(res.t, _positive(res.V_e), color="C2", lw=1.2, ls="--", label="$V_e$ (E9)")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("V")
    _time_axis(ax, res, log=True)
    ax.legend(loc="upper right", fontsize=8)
    set_titles(fig, "Lyapunov function along the run", res, ax)
    return fig


def plot_torques(res, plant=None):
    """The inputs against time, each on its own axis in its own unit, with the input limit when the result has one."""
    r = res.tau.shape[1]
    names, units = names_of(res, "tau", r), units_of(res, "tau", r)
    limits = input_limits(res)
    fig, axes = new_figure(r, 1, figsize=(7.5, 1.2 + 2.0 * r))
    for j, a in enumerate(axes[:, 0]):
        a.plot(res.t, res.tau[:, j], color=f"C{j}", lw=1.3, label=pretty(names[j]))
        if limits is not None and np.isfinite(limits[j]):
            for k, s in enumerate((1.0, -1.0)):
                a.axhline(s * limits[j], color="0.3", ls=":", lw=1.0, label="input limit" if k == 0 else None)
        a.set_ylabel(label(pretty(names[j]), units[j]))
        _time_axis(a, res)
        a.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("time t [s]")
    set_titles(fig, "Inputs", res, axes[0, 0])
    return fig


#: File stem and plot function of every figure ``nonholo paper`` writes.
PAPER_FIGURES = (
    ("fig02_tracking_errors", plot_tracking_errors),
    ("fig03_05_chained_states", plot_chained_states),
    ("fig06_07_estimates", plot_estimates),
    ("fig08_path", plot_path),
    ("fig09_configuration", plot_configuration),
    ("fig10_force", plot_force),
    ("lyapunov", plot_lyapunov),
    ("torques", plot_torques),
)


RESULT_FIGURES = {
    "tracking_errors": PAPER_FIGURES[0],
    "chained_states": PAPER_FIGURES[1],
    "estimates": PAPER_FIGURES[2],
    "path": PAPER_FIGURES[3],
    "configuration": PAPER_FIGURES[4],
    "force": PAPER_FIGURES[5],
    "lyapunov": PAPER_FIGURES[6],
    "torques": PAPER_FIGURES[7],
    "currents": ELECTRIC_FIGURES[0],
    "voltages": ELECTRIC_FIGURES[1],
    "electrical_estimates": ELECTRIC_FIGURES[2],
}

_ELECTRIC_KINDS = ("currents", "voltages", "electrical_estimates")


def figure_kinds(res) -> tuple[str, ...]:
    """The kinds of :data:`RESULT_FIGURES` that apply to ``res`` (the electric ones only for an electric drive)."""
    return tuple(k for k in RESULT_FIGURES if res.electric or k not in _ELECTRIC_KINDS)


def result_figures(res, kind: str = "all", *, plant=None):
    """The figures of one result, as the commands write them.

    Parameters
    ----------
    res : SimulationResult
        The run.
    kind : str
        A key of :data:`RESULT_FIGURES` or "all".
    plant : MechanicalModel, optional
        The true plant (overlays λ_nat on the force figure).

    Returns
    -------
    Figure or dict
        The figure of ``kind``, or ``{kind: Figure}`` of :func:`figure_kinds` for "all".

    Raises
    ------
    InputError
        ``kind`` is none of them (or an electric kind of a torque-driven result).
    """
    from ..errors import InputError

    kinds = figure_kinds(res)
    if kind == "all":
        return {k: RESULT_FIGURES[k][1](res, plant=plant) for k in kinds}
    if kind not in kinds:
        raise InputError(f"kind={kind!r} is not a figure of this result; give 'all' or one of {', '.join(kinds)}")
    return RESULT_FIGURES[kind][1](res, plant=plant)
