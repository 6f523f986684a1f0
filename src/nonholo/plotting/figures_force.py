"""The force figures of a simulation (Fig. 10, the force-error law; :mod:`nonholo.plotting.figures`)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg", force=False)
import numpy as np

from .figures_base import (
    _time_axis,
    _true_values,
)
from .style import (
    ACTUAL,
    DESIRED,
    NATURAL,
    body_heading,
    grid,
    heading_index,
    label,
    names_of,
    new_figure,
    pretty,
    set_titles,
)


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
