"""The identification figure: estimate errors, sliding-window excitation and the information matrix (docs/identification.md)."""

from __future__ import annotations

import numpy as np

from ..results.identification import EXCITATION_THRESHOLD, EXCITATION_WINDOW, information_matrices, window_excitation
from .style import grid, math_name, names_of, new_figure, set_titles

__all__ = ["plot_identification"]

#: Floor of the log axes (a zero error or eigenvalue is drawn here).
_FLOOR = 1e-12


def plot_identification(res, window: float = EXCITATION_WINDOW, others=None):
    """Three panels against time: the relative estimate errors |β̂ − β|/|β| (log), the excitation
    λ_min(∫_{t−T}^t Φᵀ Φ dt) over the sliding window with the trust threshold, and the condition number of
    the information matrix ∫_0^t Φᵀ Φ dt.

    Parameters
    ----------
    res : SimulationResult
        A run with its regressor recorded.
    window : float
        T of the sliding window, s.
    others : sequence of (label, SimulationResult), optional
        Runs drawn beside ``res`` (dashed), e.g. the paper's law beside composite adaptation.
    """
    runs = [("", res)] + list(others or [])
    fig, axes = new_figure(3, 1, figsize=(8.2, 8.4))
    a_err, a_exc, a_cond = axes[:, 0]
    p = res.beta_hat.shape[1]
    names = names_of(res, "beta", p)
    true = (res.case_summary or {}).get("true_parameters")
    for k, (lab, run) in enumerate(runs):
        ls = "-" if k == 0 else "--"
        suffix = f" ({lab})" if lab else ""
        if true is not None:
            tb = np.asarray(true, float)
            for i in range(p):
                if tb[i] != 0:
                    err = np.maximum(np.abs(run.beta_hat[:, i] - tb[i]) / abs(tb[i]), _FLOOR)
                    a_err.semilogy(run.t, err, color=f"C{i}", ls=ls, lw=1.5, label=f"{math_name(names[i], hat=True)}{suffix}")
        if run.regressor.shape[1] == 2 * p:
            info = information_matrices(run.t, run.regressor)
            t_end, lam = window_excitation(run.t, info, window)
            a_exc.semilogy(t_end, np.maximum(lam, _FLOOR), color="k" if k == 0 else "0.5", ls=ls, lw=1.5, label=f"λ_min{suffix}")
            ev = np.linalg.eigvalsh(0.5 * (info + np.swapaxes(info, 1, 2)))
            ok = ev[:, 0] > 0
            a_cond.semilogy(run.t[ok], ev[ok, -1] / ev[ok, 0], color="k" if k == 0 else "0.5", ls=ls, lw=1.5, label=f"cond I(t){suffix}")
    a_err.axhline(0.02, color="tab:red", lw=1.0, ls=":", label="2 %")
    a_err.set_ylabel("relative error |β̂ − β|/|β|")
    a_exc.axhline(EXCITATION_THRESHOLD, color="tab:red", lw=1.0, ls=":", label=f"trust threshold {EXCITATION_THRESHOLD:g}")
    a_exc.set_ylabel(f"λ_min ∫ΦᵀΦ dt over {window:g} s")
    a_cond.set_ylabel("cond ∫₀ᵗ ΦᵀΦ dt")
    a_cond.set_xlabel("time t (s)")
    for a in axes[:, 0]:
        grid(a, log=True)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=8, loc="best")
    law = "composite adaptation" if (res.case_summary or {}).get("composite") else "the adaptive law (27)"
    set_titles(fig, f"Identification with {law}: estimate errors and persistent excitation", res)
    return fig
