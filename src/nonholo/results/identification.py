"""Identification figures of a run: persistent excitation and the estimate errors (docs/identification.md).

The regressor Φ (2 × p) of the law is recorded at every sample (the recorder's row block PHI, written by
:func:`nonholo.loop.identification.regressor_row`, the law's own kernel).  From it:

* the information matrix ``I(t) = ∫_0^t Φᵀ Φ dt`` (trapezoidal on the records) and its condition number;
* the excitation over a sliding window, ``λ_min(∫_{t−T}^{t} Φᵀ Φ dt)`` for every window end t ≥ T; the run is
  persistently exciting over T when the smallest of these stays away from zero (PE: ∫ Φᵀ Φ ≥ α I over every
  window);
* the relative estimate errors ``|β̂_j − β_j| / |β_j|`` where the true values are known;
* whether the estimates are *excited and settled* (``estimates_excited_and_settled``): excitation above
  :data:`EXCITATION_THRESHOLD` and each estimate moved by less than :data:`SETTLED_TOLERANCE` of its final value
  over the last window. This is what the rule checks — that the data could determine β and that the estimates
  stopped moving — not that they are *true*: with a wrong known parameter (the controller's r and L 5 % off, say)
  the estimates settle, excited, on wrong values (Î0 10.5 % off). ``estimates_trusted``, the rule's old name, is
  kept: it is the rule and, besides, false when an estimate is physically impossible. A condition of the run
  known to bias the estimates (a *caveat*: composite adaptation with measurement noise, whose filtered
  dynamics are built from the noisy q̇) makes both false and the verdict says why instead: excited and settled would then not mean
  identified;
* physically impossible estimates (``impossible_estimates``): a negative mass or inertia (a parameter in kg or
  kg·m², :data:`NONNEGATIVE_UNITS`).

Units: Φ β is a generalised force of the chained dynamics, so Φᵀ Φ integrates (force / parameter unit)² · s;
for the paper's robot (β = (m, I0) in kg, kg·m²) λ_min is in (N·m/kg)² s-like mixed units, and the threshold
is stated for that parametrisation.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "EXCITATION_WINDOW",
    "EXCITATION_THRESHOLD",
    "SETTLED_TOLERANCE",
    "NONNEGATIVE_UNITS",
    "impossible_estimates",
    "information_matrices",
    "window_excitation",
    "identification_metrics",
    "identification_caveats",
    "NOISE_CAVEAT",
    "IDENTIFICATION_KEYS",
]

#: Length T of the sliding window of the excitation diagnostic, s.
EXCITATION_WINDOW = 10.0
#: The smallest window eigenvalue λ_min(∫_{t−T}^t Φᵀ Φ dt) above which the run counts as exciting (the trust rule).
EXCITATION_THRESHOLD = 1e-2
#: Estimates are settled when each moved by less than this fraction of its final value over the last window.
SETTLED_TOLERANCE = 0.01

#: The keys :func:`identification_metrics` adds to metrics.json.
IDENTIFICATION_KEYS = (
    "estimate_errors",
    "excitation_window",
    "excitation_min_eigenvalue",
    "information_min_eigenvalue",
    "information_condition_number",
    "estimates_settled",
    "estimates_excited_and_settled",
    "estimates_trusted",
    "impossible_estimates",
    "estimates_caveats",
    "identification_verdict",
)

#: Units of the parameters that cannot be negative: a mass, a moment of inertia.
NONNEGATIVE_UNITS = ("kg", "kg·m²", "kg m^2", "kg*m^2")


def impossible_estimates(names, values, units) -> list[str]:
    """The estimates that are physically impossible: a mass or an inertia (:data:`NONNEGATIVE_UNITS`) below zero.

    Returns
    -------
    list of str
        One text per impossible estimate, ``"m = -1.79 kg < 0"``; empty when every estimate is possible.
    """
    out = []
    for nm, v, u in zip(names, values, units or ()):
        if u in NONNEGATIVE_UNITS and v is not None and math.isfinite(v) and v < 0:
            out.append(f"{nm} = {v:.4g} {u} < 0")
    return out


def _finite(x):
    x = float(x)
    return x if math.isfinite(x) else None


def information_matrices(t: np.ndarray, regressor: np.ndarray, columns=None) -> np.ndarray:
    """I(t_i) = ∫_0^{t_i} Φᵀ Φ dt at every record, shape (N, p, p) (trapezoidal).

    Parameters
    ----------
    t : ndarray, shape (N,)
        Record times, s.
    regressor : ndarray, shape (N, 2 p)
        Φ at each record, row-major (the result's ``regressor``).
    columns : sequence of int, optional
        The parameters to keep (the adapted ones); all by default.
    """
    t = np.asarray(t, dtype=float)
    N = t.size
    phi = np.asarray(regressor, dtype=float).reshape(N, 2, -1)
    if columns is not None:
        phi = phi[:, :, list(columns)]
    g = np.einsum("nai,naj->nij", phi, phi)
    out = np.zeros_like(g)
    if N > 1:
        dt = np.diff(t)[:, None, None]
        out[1:] = np.cumsum(0.5 * dt * (g[1:] + g[:-1]), axis=0)
    return out


def window_excitation(t: np.ndarray, info: np.ndarray, window: float) -> tuple[np.ndarray, np.ndarray]:
    """(t_end, λ_min) of ∫_{t−T}^{t} Φᵀ Φ dt for the record times t ≥ t_0 + T (I interpolated at t − T)."""
    t = np.asarray(t, dtype=float)
    if t.size < 2 or t[-1] - t[0] < window:
        return np.zeros(0), np.zeros(0)
    ends = np.nonzero(t >= t[0] + window - 1e-12)[0]
    starts = t[ends] - window
    flat = info.reshape(t.size, -1)
    lower = np.stack([np.interp(starts, t, flat[:, c]) for c in range(flat.shape[1])], axis=1).reshape(-1, *info.shape[1:])
    W = info[ends] - lower
    return t[ends], np.linalg.eigvalsh(0.5 * (W + np.swapaxes(W, 1, 2)))[:, 0]


def identification_metrics(
    t, beta_hat, regressor, true_beta, names, *, adapted=None, window: float = EXCITATION_WINDOW, units=None, caveats=()
) -> dict:
    """The identification keys of metrics.json (:data:`IDENTIFICATION_KEYS`).

    Parameters
    ----------
    t : ndarray, shape (N,)
    beta_hat : ndarray, shape (N, p)
    regressor : ndarray, shape (N, 2 p)
        Φ at each record ((N, 0): not recorded, the excitation keys are then None).
    true_beta : sequence of float or None
        The true β (after a payload, the values then); None when unknown (no errors).
    names : sequence of str
        Parameter names.
    adapted : sequence of str, optional
        The adapted parameters (the excitation is that of their columns); all by default.
    window : float
        T of the sliding window, s.
    units : sequence of str, optional
        β's units: a negative estimate of a mass or an inertia is flagged (``impossible_estimates``).
    caveats : sequence of str
        Conditions of the run known to bias the estimates (``estimates_caveats``); any makes
        ``estimates_excited_and_settled`` and ``estimates_trusted`` false, and the verdict names it.

    Returns
    -------
    dict
        ``estimate_errors`` {name: relative error} (None where the true value is 0 or unknown),
        ``excitation_min_eigenvalue`` (the smallest window λ_min over the run), the information matrix's
        smallest eigenvalue and condition number, ``estimates_settled``, ``estimates_excited_and_settled`` (the
        rule: excitation and settling, not truth), ``estimates_trusted`` (the rule, and no impossible estimate and
        no caveat), ``impossible_estimates`` (list of str), ``estimates_caveats`` and a one-line
        ``identification_verdict``.
    """
    t = np.asarray(t, dtype=float)
    beta_hat = np.asarray(beta_hat, dtype=float)
    names = list(names)
    out = dict.fromkeys(IDENTIFICATION_KEYS)
    out["excitation_window"] = float(window)
    out["impossible_estimates"] = []
    out["estimates_caveats"] = list(caveats)
    if t.size == 0:
        return out
    out["impossible_estimates"] = impossible_estimates(names, beta_hat[-1].tolist(), units)
    if true_beta is not None:
        tb = np.asarray(true_beta, dtype=float)
        out["estimate_errors"] = {
            nm: (_finite(abs(beta_hat[-1, j] - tb[j]) / abs(tb[j])) if tb[j] != 0 else None) for j, nm in enumerate(names)
        }
    cols = [j for j, nm in enumerate(names) if adapted is None or nm in adapted]
    regressor = np.asarray(regressor, dtype=float)
    if regressor.ndim == 2 and regressor.shape[1] == 2 * len(names) and cols:
        info = information_matrices(t, regressor, cols)
        ev = np.linalg.eigvalsh(0.5 * (info[-1] + info[-1].T))
        out["information_min_eigenvalue"] = _finite(ev[0])
        out["information_condition_number"] = _finite(ev[-1] / ev[0]) if ev[0] > 0 else None
        _, lam = window_excitation(t, info, window)
        out["excitation_min_eigenvalue"] = _finite(lam.min()) if lam.size else None
    last = t >= t[-1] - window
    if cols and t[-1] - t[0] >= window:
        seg = beta_hat[last][:, cols]
        scale = np.maximum(np.abs(seg[-1]), 1e-12)
        out["estimates_settled"] = bool(np.all((seg.max(axis=0) - seg.min(axis=0)) / scale <= SETTLED_TOLERANCE))
    exc = out["excitation_min_eigenvalue"]
    rule = bool(exc is not None and exc >= EXCITATION_THRESHOLD and out["estimates_settled"])
    out["estimates_excited_and_settled"] = rule and not caveats  # a known bias: settling would not mean identified
    out["estimates_trusted"] = bool(out["estimates_excited_and_settled"] and not out["impossible_estimates"])
    out["identification_verdict"] = _verdict(out, window)
    return out


def _verdict(m: dict, window: float) -> str:
    """One sentence for the summary: are the estimates excited and settled, and why (not); what that does not say."""
    exc = m["excitation_min_eigenvalue"]
    rule = (
        f"rule: min over {window:g} s windows of λ_min(∫Φᵀ Φ dt) ≥ {EXCITATION_THRESHOLD:g} and every estimate moved "
        f"< {100 * SETTLED_TOLERANCE:g} % over the last window; it checks excitation and settling, not the true values"
    )
    flags = ""
    if m["impossible_estimates"]:
        flags += f"; PHYSICALLY IMPOSSIBLE: {', '.join(m['impossible_estimates'])}"
    if m["estimates_caveats"]:
        measured = (
            "no excitation measured" if exc is None else f"excitation {exc:.3g}, settled: {'yes' if m['estimates_settled'] else 'no'}"
        )
        return (
            f"estimates not assessed: {'; '.join(m['estimates_caveats'])}; they may settle, excited, on biased values, so the "
            f"rule cannot vouch for them ({measured}; {rule}){flags}"
        )
    if exc is None:
        return f"estimates not assessed: the run is shorter than one excitation window ({rule}){flags}"
    if m["estimates_excited_and_settled"]:
        return f"estimates excited and settled: excitation {exc:.3g}, settled ({rule}){flags}"
    why = []
    if exc < EXCITATION_THRESHOLD:
        why.append(f"the reference is not persistently exciting (excitation {exc:.3g})")
    if not m["estimates_settled"]:
        why.append("the estimates are still moving")
    return f"estimates not identified: {' and '.join(why)} ({rule}){flags}"


#: Why composite adaptation under measurement noise cannot vouch for its estimates (a caveat of the verdict).
NOISE_CAVEAT = (
    "composite adaptation with measurement noise: the filtered dynamics are built from the measured q, q̇ "
    "(quadratic in q̇) and the noise reaches τ through the feedback, so the prediction error it adapts on is "
    "biased (m̂ 40 % off on the identification reference with 0.01 m/s velocity noise)"
)


def identification_caveats(case_summary: dict) -> list[str]:
    """What withholds the estimates' verdict for a run with this case summary: composite adaptation with noise."""
    return [NOISE_CAVEAT] if case_summary.get("composite") and case_summary.get("measurement_noise") else []
