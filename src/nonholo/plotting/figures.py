"""Figures of a simulation (analogs of the paper's Figs. 2–10).

Every function takes a :class:`~nonholo.results.SimulationResult`, an optional
``ax`` and returns the figure; axes carry units; nothing calls ``plt.show()``.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg", force=False)
import numpy as np

from .style import (
    ACTUAL,
    DESIRED,
    NATURAL,
    body_heading,
    by_unit,
    grid,
    heading_index,
    input_limits,
    label,
    mark_events,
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


def _positive(a: np.ndarray) -> np.ndarray:
    """|a| with exact zeros left out (NaN) so that a log axis shows the decay and no false floor."""
    a = np.abs(np.asarray(a, dtype=float))
    return np.where(a > 0, a, np.nan)


def _time_axis(ax, res, *, log=False) -> None:
    mark_events(ax, res)
    grid(ax, log)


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


def _true_values(res):
    """The true parameters (p,), and after the payload (or None), from the case summary."""
    cs = res.case_summary or {}
    true = cs.get("true_parameters")
    after = (cs.get("payload") or {}).get("true_parameters_after")
    return (None if true is None else np.asarray(true, dtype=float)), (None if after is None else np.asarray(after, dtype=float))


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


def natural_force(res, plant=None) -> np.ndarray | None:
    """λ_nat(t), shape (N, m): the constraint force the recorded motion (q, q̇) alone imposes (τ = 0), N.

    The run's own record (:attr:`~nonholo.results.SimulationResult.lam_natural`, made by the recorder kernel)
    when it has one, else computed on ``plant``; None when neither is there.  For a robot whose inputs
    cannot act along Jᵀ this is the recorded λ; for the two-wheeled robot with its centre of mass on the
    axle it is −m v ω.
    """
    recorded = getattr(res, "lam_natural", None)
    if recorded is not None and recorded.shape == res.lam.shape:
        return recorded
    if plant is None:
        return None
    from ..simulation.plant import constrained_dynamics

    zero = np.zeros(plant.n_inputs)
    out = np.empty((res.t.size, plant.n_constraints))
    for k in range(res.t.size):
        out[k] = constrained_dynamics(plant, res.q[k], res.dq[k], zero)[1]
    return out


def _natural_formula(res, lam_nat) -> str:
    """The legend's "= −m v ω" when λ_nat equals −m v ω of the recorded planar motion and the true m (to 1e-6), else "".

    v is the signed speed along the body's forward axis (:func:`~nonholo.plotting.style.body_heading`), ω = θ̇.
    """
    p = res.beta_hat.shape[1]
    names = names_of(res, "beta", p)
    true, _ = _true_values(res)
    h = heading_index(res)
    if lam_nat.shape[1] != 1 or "m" not in names or true is None or h is None:
        return ""
    th = body_heading(res)
    v = res.dq[:, 0] * np.cos(th) + res.dq[:, 1] * np.sin(th)
    formula = -true[names.index("m")] * v * res.dq[:, h]
    scale = max(float(np.abs(lam_nat).max()), 1e-12)
    for sign, text in ((1.0, " $= -m\\,v\\,\\omega$"), (-1.0, " $= m\\,v\\,\\omega$")):
        if float(np.abs(sign * formula - lam_nat[:, 0]).max()) <= 1e-6 * scale:
            return text
    return ""


def plot_force(res, plant=None):
    """Fig. 10: the constraint force λ, its reference λ_d (dashed, on top) and λ_nat (dotted), one axis per constraint.

    Parameters
    ----------
    res : SimulationResult
        The run.
    plant : MechanicalModel, optional
        The true plant, for a result that does not record λ_nat (the force the motion alone imposes,
        :func:`natural_force`; −m v ω for the paper's robot); without either the figure says that λ_nat is not
        drawn.
    """
    m = res.lam.shape[1]
    fig, axes = new_figure(m, 1, figsize=(7.5, 1.6 + 2.4 * m))
    lam_nat = natural_force(res, plant) if res.t.size else None
    formula = _natural_formula(res, lam_nat) if lam_nat is not None else ""
    unit = ((res.names.get("units") or {}).get("lambda") or ["N"] * m)[0]
    note = None
    if (res.case_summary or {}).get("force_controllable") is False:
        inputs = ", ".join(pretty(nme) for nme in names_of(res, "tau", res.tau.shape[1]))
        note = f"λ_d is not assignable with the inputs\n{inputs}: the motion sets λ"
    for j, a in enumerate(axes[:, 0]):
        sub = "" if m == 1 else f"{j + 1},"
        sym = "\\lambda" if m == 1 else f"\\lambda_{{{j + 1}}}"
        a.plot(res.t, res.lam[:, j], label=f"${sym}$ (plant)", **ACTUAL)
        a.plot(res.t, res.lam_desired[:, j], label=f"$\\lambda_{{{sub}d}}$ (desired)", **DESIRED)
        if lam_nat is not None:
            a.plot(res.t, lam_nat[:, j], label=f"$\\lambda_{{{sub}nat}}$ (the motion alone, τ = 0){formula}", **NATURAL)
        a.set_ylabel(label(f"${sym}$", unit))
        _time_axis(a, res)
        a.legend(loc="best", fontsize=8, title=note if j == 0 else None, title_fontsize=8)
    if lam_nat is None:
        axes[-1, 0].text(0.01, 0.02, "λ_nat not recorded: pass plant=", transform=axes[-1, 0].transAxes, fontsize=7, color="0.4")
    axes[-1, 0].set_xlabel("time t [s]")
    set_titles(fig, "Constraint force", res, axes[0, 0])
    return fig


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


def _input_labels(res) -> list[str]:
    return [pretty(n) for n in names_of(res, "tau", res.current.shape[1])]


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


def plot_force_error_law(sweep, ax=None):
    """|λ(t_f) − λ_d| against K_λ, simulated, beside the (1 + K_λ)⁻¹ λ_nat law.

    Parameters
    ----------
    sweep : ForceGainSweep
        The gains and the final errors; its ``result`` (one of the runs, when kept) gives the force's unit and
        the case subtitle.
    ax : Axes, optional
    """
    if ax is not None:
        fig = ax.figure
    else:
        fig, axes = new_figure(1, 1, figsize=(7.0, 4.4))
        ax = axes[0, 0]
    res = getattr(sweep, "result", None)
    unit = res.units["lambda"][0] if res is not None and res.lam.shape[1] else "N"
    k = np.asarray(sweep.gains)
    kk = np.concatenate(([k.min()], np.geomspace(max(k.min(), 1e-2), k.max(), 400)))
    lam_nat = float(np.median(sweep.lambda_natural))
    ax.plot(kk, np.abs(lam_nat) / (1.0 + kk), "-", label=r"law $|\lambda_{nat}|/(1+K_\lambda)$")
    ax.plot(k, np.abs(sweep.error_simulated), "o", label="simulation")
    ax.set_xscale("symlog", linthresh=0.1)
    ax.set_yscale("log")
    ax.set_xlabel(r"force gain $K_\lambda$")
    ax.set_ylabel(label(r"final force error $|\lambda - \lambda_d|$", unit))
    grid(ax, log=True)
    ax.legend(fontsize=8)
    title = f"Final force error against the force gain K_λ (t_f = {sweep.t_final:g} s)"
    if res is not None:
        set_titles(fig, title, res, ax)
    else:
        ax.set_title(title)
    return fig
