"""Figures of a MuJoCo run beside the ideal-constraint simulation, and of the limits study (docs/mujoco.md).

Every function takes results (a :class:`~nonholo.plants.MujocoResult` and a
:class:`~nonholo.results.SimulationResult` of the same case), an optional ``ax`` and returns the figure;
nothing calls ``plt.show()``.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt
import numpy as np

from .style import set_titles

__all__ = [
    "plot_mujoco_path",
    "plot_mujoco_errors",
    "plot_wheel_slip",
    "plot_lateral_force",
    "plot_limits",
    "MUJOCO_FIGURES",
]

_IDEAL = {"color": "tab:blue", "lw": 1.2}
_MUJOCO = {"color": "tab:red", "lw": 1.2}


def _axes(ax, nrows=1, figsize=(7, 4)):
    if ax is not None:
        return ax.figure, ax
    fig, ax = plt.subplots(nrows, 1, figsize=figsize, sharex=True, layout="constrained")
    return fig, ax


def _speed_rate(res):
    """Forward speed v (m/s) and yaw rate ω (rad/s) of the records."""
    th = res.q[:, 2]
    return -res.dq[:, 0] * np.sin(th) + res.dq[:, 1] * np.cos(th), res.dq[:, 2]


def plot_mujoco_path(mj, ideal, ax=None):
    """The x–y paths of the MuJoCo and the ideal run on top of the desired circle."""
    fig, ax = _axes(ax, figsize=(5.5, 5.5))
    ax.plot(ideal.q[:, 0], ideal.q[:, 1], label="ideal constraint", **_IDEAL)
    ax.plot(mj.q[:, 0], mj.q[:, 1], ls=":", label="MuJoCo", **_MUJOCO)
    ax.plot(mj.q_desired[:, 0], mj.q_desired[:, 1], "k--", lw=1.2, zorder=5, label="desired $q_d$ (on top)")
    ax.plot(mj.q[0, 0], mj.q[0, 1], "ko", ms=4, label="start", zorder=6)
    _end_inset(ax, mj, ideal)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    set_titles(fig, "Path of the axle centre", mj, ax)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return fig


def _end_inset(ax, mj, ideal, half_width=0.01):
    """A magnified view around the final desired position (the paths overlap at full scale)."""
    xd, yd = mj.q_desired[-1, :2]
    inset = ax.inset_axes([0.3, 0.3, 0.4, 0.4])
    dt = float(mj.t[-1] - mj.t[-2]) if mj.t.size > 1 else 0.0
    span = 4.0 * half_width / max(float(np.hypot(*mj.dq[-1, :2])), 1e-9) + 3.0 * dt  # long enough to cross the window
    for res, style, ls in ((ideal, _IDEAL, "-"), (mj, _MUJOCO, ":")):
        last = res.t >= res.t[-1] - span
        inset.plot(res.q[last, 0], res.q[last, 1], ls=ls, **style)
        inset.plot(res.q[-1, 0], res.q[-1, 1], "o", ms=4, color=style["color"])
    last = mj.t >= mj.t[-1] - span
    inset.plot(mj.q_desired[last, 0], mj.q_desired[last, 1], "k--", lw=1, zorder=5)
    inset.plot(xd, yd, "k+", ms=8)
    inset.set_xlim(xd - half_width, xd + half_width)
    inset.set_ylim(yd - half_width, yd + half_width)
    inset.set_aspect("equal")
    inset.tick_params(labelsize=6)
    inset.set_title(f"±{half_width * 100:g} cm around $q_d(t_f)$ (+); dots: $q(t_f)$", fontsize=6)
    inset.grid(True, alpha=0.3)


def plot_mujoco_errors(mj, ideal, ax=None):
    """Position and heading errors of both runs against time, on log axes."""
    if ax is not None:
        fig, axes = ax.figure, np.atleast_1d(ax)
    else:
        fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True, layout="constrained")
    for res, style, label in ((ideal, _IDEAL, "ideal constraint"), (mj, _MUJOCO, "MuJoCo")):
        axes[0].semilogy(res.t, np.maximum(res.position_error, 1e-12), label=label, **style)
        axes[-1].semilogy(res.t, np.maximum(np.abs(res.heading_error), 1e-12), label=label, **style)
    axes[0].set_ylabel("position error [m]")
    axes[-1].set_ylabel(r"|heading error| [rad]")
    axes[-1].set_xlabel("time t [s]")
    set_titles(fig, "Tracking error: MuJoCo robot against the ideal-constraint model", mj, axes[0])
    for a in axes:
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    return fig


def plot_wheel_slip(mj, ax=None, threshold=None):
    """Longitudinal slip of each wheel and the lateral slip J q̇ of the axle centre (symmetric log axis)."""
    fig, ax = _axes(ax)
    ax.plot(mj.t, mj.wheel_slip[:, 0], lw=1, label="right wheel: rim speed − ground speed")
    ax.plot(mj.t, mj.wheel_slip[:, 1], lw=1, ls="--", label="left wheel: rim speed − ground speed")
    ax.plot(mj.t, mj.constraint_residual[:, 0], lw=1, label="lateral: $J\\dot q$ (axle centre)")
    if threshold is not None:
        for k, s in enumerate((threshold, -threshold)):
            ax.axhline(s, color="0.5", ls=":", lw=0.8, label=f"slip threshold ±{threshold:g} m/s" if k == 0 else None)
    ax.set_yscale("symlog", linthresh=1e-3)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("slip speed [m/s]")
    set_titles(fig, "Measured slip (MuJoCo)", mj, ax)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def plot_lateral_force(mj, ideal, translational_mass=None, ax=None):
    """The measured lateral contact force against −m v ω (nonholo's model) and −M v ω (the robot's mass)."""
    fig, ax = _axes(ax)
    ax.plot(ideal.t, ideal.lam[:, 0], label="ideal simulation: λ", **_IDEAL)
    ax.plot(mj.t, mj.lam[:, 0], label="MuJoCo: measured lateral contact force", **_MUJOCO)
    ax.plot(mj.t, mj.lam_model[:, 0], "k--", lw=1, label="$-m\\,v\\,\\omega$ (model's m, measured v, ω)")
    if translational_mass is not None:
        v, w = _speed_rate(mj)
        ax.plot(
            mj.t,
            -translational_mass * v * w,
            color="tab:green",
            ls=":",
            lw=1.5,
            label=f"$-M\\,v\\,\\omega$, M = {translational_mass:.3g} kg",
        )
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("force along $J^T$ [N]")
    set_titles(fig, "Constraint force: measured contact force and the prediction", mj, ax)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


#: (file stem, function of (mj, ideal, effective parameters)) of ``nonholo paper --plant mujoco``.
MUJOCO_FIGURES = (
    ("mujoco_path", lambda mj, ideal, eff: plot_mujoco_path(mj, ideal)),
    ("mujoco_tracking_error", lambda mj, ideal, eff: plot_mujoco_errors(mj, ideal)),
    ("mujoco_slip", lambda mj, ideal, eff: plot_wheel_slip(mj, threshold=0.05)),
    ("mujoco_lateral_force", lambda mj, ideal, eff: plot_lateral_force(mj, ideal, translational_mass=eff.total_mass)),
)


def _sweep(axes, groups, key, lines):
    """Max wheel slip (top) and final position error (bottom) against ``key`` for each (label, rows, marker); lost runs: ×."""
    top, bottom = axes
    for label, rows, marker in groups:
        if not rows:
            continue
        x = np.array([r[key] for r in rows])
        ok = np.array([r["status"] == "success" for r in rows])
        slip = np.array([np.nan if r["max_wheel_slip"] is None else r["max_wheel_slip"] for r in rows])
        err = np.array([np.nan if r["final_position_error"] is None else r["final_position_error"] for r in rows])
        (line,) = top.loglog(x, slip, marker=marker, ms=4, lw=1, label=label)
        bottom.loglog(x[ok], err[ok], marker=marker, ms=4, lw=1, color=line.get_color(), label=f"{label}: tracked")
        for a, y in ((top, slip), (bottom, np.full(x.shape, 10.0))):
            if (~ok).any():
                a.loglog(x[~ok], y[~ok], "x", color=line.get_color(), ms=8, mew=1.5, label=f"{label}: run lost" if a is bottom else None)
    for value, text in lines:
        for a in axes:
            a.axvline(value, color="0.4", ls="--", lw=0.8)
        top.annotate(
            text,
            (value, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(3, -3),
            textcoords="offset points",
            fontsize=7,
            va="top",
            color="0.3",
        )
    top.axhline(0.05, color="0.6", ls=":", lw=0.8)
    top.annotate(
        "slip threshold 0.05 m/s",
        (0.99, 0.05),
        xycoords=("axes fraction", "data"),
        xytext=(0, 2),
        textcoords="offset points",
        fontsize=7,
        ha="right",
        color="0.4",
    )
    top.set_ylabel("max wheel slip [m/s]")
    bottom.axhline(0.02, color="0.6", ls=":", lw=0.8)
    bottom.set_ylabel("final position error [m]")
    bottom.set_ylim(1e-3, 30)
    for a in axes:
        a.grid(True, which="both", alpha=0.3)
    top.legend(fontsize=7, loc="lower left")
    bottom.legend(fontsize=7, loc="center left")


def _plain_ticks(ax, ticks) -> None:
    ax.set_xticks(ticks)
    ax.set_xticklabels([f"{t:g}" for t in ticks])
    ax.minorticks_off()


def plot_limits(study, ax=None):
    """The limits study: the wheels' slip and the final position error against μ and against the robot's mass (lost runs: ×).

    ``ax`` is a (2, 2) array of axes (rows: slip, error; columns: friction, mass) or None.
    """
    if ax is not None:
        axes = np.asarray(ax).reshape(2, 2)
        fig = axes[0, 0].figure
    else:
        fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex="col", layout="constrained")
    starts = (("paper", "from the paper's q(0)", "o"), ("on_reference", "started on the circle", "s"))
    groups = [(label, [r for r in study.friction_rows if r["start"] == s], mk) for s, label, mk in starts]
    _sweep(axes[:, 0], groups, "wheel_friction", study.friction_lines())
    axes[0, 0].set_title(f"Friction sweep (m = {study.nominal_mass:.3g} kg, I0 = {study.nominal_inertia:.3g} kg·m²)")
    axes[1, 0].set_xlabel("wheel friction coefficient μ")
    _plain_ticks(axes[1, 0], [0.1, 0.2, 0.5, 1, 2, 5, 10, 20])
    series = list(dict.fromkeys(r["series"] for r in study.mass_rows))
    groups = [(name.replace("mass, ", ""), [r for r in study.mass_rows if r["series"] == name], mk) for name, mk in zip(series, "o^v")]
    _sweep(axes[:, 1], groups, "m", [])
    axes[0, 1].set_title("Mass sweep from the paper's q(0) (I0 kept)")
    axes[1, 1].set_xlabel("effective mass m [kg]")
    _plain_ticks(axes[1, 1], [0.2, 0.3, 0.5, 1, 2, 4])
    return fig
