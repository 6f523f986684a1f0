"""What every figure of a result shares: styles, labels with units from the result, the case subtitle, event marks.

Nothing here knows a robot: names and units are read from ``result.names`` (the model's and the
transform's, recorded by the simulation; :func:`nonholo.units.guess_unit` for a result without them),
parameters and conditions from ``result.provenance`` and ``result.case_summary``.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt
import numpy as np

from ..units import guess_unit

__all__ = [
    "ACTUAL",
    "DESIRED",
    "NATURAL",
    "units_of",
    "names_of",
    "pretty",
    "math_name",
    "label",
    "by_unit",
    "case_subtitle",
    "set_titles",
    "mark_events",
    "input_limits",
    "projection_bounds",
    "heading_index",
    "body_heading",
    "grid",
    "new_figure",
]

#: The actual (measured, simulated) signal: solid, drawn first.
ACTUAL = {"color": "tab:blue", "linestyle": "-", "linewidth": 1.6, "zorder": 2}
#: The desired signal: dashed, a contrasting colour, drawn on top of the actual one.
DESIRED = {"color": "tab:red", "linestyle": "--", "linewidth": 1.5, "zorder": 4, "dashes": (5, 3)}
#: A model prediction overlaid on a signal (e.g. the natural constraint force): dotted, on top.
NATURAL = {"color": "black", "linestyle": ":", "linewidth": 1.8, "zorder": 5}

_GREEK = {
    "alpha": "α",
    "beta": "β",
    "gamma": "γ",
    "delta": "δ",
    "theta": "θ",
    "phi": "φ",
    "psi": "ψ",
    "tau": "τ",
    "lambda": "λ",
    "omega": "ω",
}

_KIND_PREFIX = {"q": "q", "tau": "τ", "beta": "β", "x": "x", "u": "u"}


def pretty(name: str) -> str:
    """A name with a leading Greek word written as its letter (``theta`` → θ, ``tau_right`` → τ_right)."""
    for word, letter in _GREEK.items():
        if name == word or name.startswith(word + "_"):
            return letter + name[len(word) :]
    return name


def _math_word(word: str) -> str:
    return "\\" + word if word in _GREEK else word


def math_name(name: str, hat: bool = False) -> str:
    """A name as mathtext: ``I_phi`` → ``$I_{\\phi}$``, ``I0`` → ``$I_{0}$``, ``theta`` → ``$\\theta$``; ``hat`` puts a hat on the base."""
    base, sep, sub = name.partition("_")
    if not sep:
        stripped = base.rstrip("0123456789")
        if stripped and stripped != base:
            base, sub = stripped, base[len(stripped) :]
    body = _math_word(base)
    body = f"\\hat{{{body}}}" if hat else body
    if sub:
        body += "_{" + ",".join(_math_word(w) for w in sub.split("_")) + "}"
    return f"${body}$"


def names_of(res, kind: str, count: int) -> list[str]:
    """The ``count`` names of ``kind`` ("q", "tau", "beta"; "x" and "u" are x1…, u1…) recorded in the result."""
    if kind in ("x", "u"):
        return [f"{kind}{i + 1}" for i in range(count)]
    given = list((getattr(res, "names", None) or {}).get(kind) or ())
    return given if len(given) == count else [f"{_KIND_PREFIX[kind]}{i + 1}" for i in range(count)]


def units_of(res, kind: str, count: int) -> list[str]:
    """Units of the ``count`` quantities of ``kind`` from ``result.names["units"]`` ("" where none is known).

    A result recorded without units (an older one) gets the units :func:`nonholo.units.guess_unit`
    reads from the names of q, τ and β; the chained states x and inputs u then have none.
    """
    given = list(((getattr(res, "names", None) or {}).get("units") or {}).get(kind) or ())
    if len(given) == count:
        return [str(u) for u in given]
    if kind in ("q", "tau", "beta"):
        return [guess_unit(n, kind) for n in names_of(res, kind, count)]
    return [""] * count


def label(symbol: str, unit: str) -> str:
    """An axis label: ``x [m]``; a pure number ("1") is ``[-]``; an unknown unit is left out."""
    if unit == "1":
        return f"{symbol} [-]"
    return f"{symbol} [{unit}]" if unit else symbol


def by_unit(units: list[str]) -> list[tuple[str, list[int]]]:
    """The indices of ``units`` grouped by unit, in order of first appearance (one axis per group)."""
    groups: dict[str, list[int]] = {}
    for i, u in enumerate(units):
        groups.setdefault(u, []).append(i)
    return list(groups.items())


def _fmt(v) -> str:
    return f"{v:.3g}" if isinstance(v, (int, float)) and math.isfinite(v) else str(v)


def case_subtitle(res) -> str:
    """One or two lines naming the case and its key parameters (true values with units, gains, horizon, conditions)."""
    prov, cs = res.provenance or {}, res.case_summary or {}
    info = prov.get("case_info") or {}
    head = str(prov.get("case") or "case")
    model = info.get("model") or prov.get("plant")
    if model:
        head += f" ({model})"
    params = prov.get("plant_parameters") or {}
    declared = prov.get("plant_parameter_units") or {}  # the model's (older results: read from the names)
    parts = [
        ", ".join(
            f"{pretty(k)} = {_fmt(v)}" + (f" {u}" if (u := declared.get(k, guess_unit(k, "beta"))) else "") for k, v in params.items()
        )
    ]
    gains = []
    if cs.get("k1") is not None:
        gains.append(f"k1 = {_fmt(cs['k1'])}")
    if cs.get("K") is not None:
        gains.append("K = [" + ", ".join(_fmt(float(k)) for k in np.ravel(cs["K"])) + "]")
    if gains:
        parts.append(", ".join(gains))
    if res.t.size:
        parts.append(f"t_f = {_fmt(float(res.t[-1]))} s")
    extra = _condition_words(res)
    line1 = f"{head}: " + " · ".join(p for p in parts[:1] if p)
    line2 = " · ".join(p for p in (*parts[1:], *extra) if p)
    return f"{line1}\n{line2}" if line2 else line1


def _condition_words(res) -> list[str]:
    """Short words for the conditions the result records: sampling, drive, torque limit, payload, projection."""
    prov, cs = res.provenance or {}, res.case_summary or {}
    words = []
    sampling = prov.get("sampling") or {}
    rate = (res.stats or {}).get("control_rate_hz") or sampling.get("rate_hz")
    if rate:
        words.append(f"sampled at {float(rate):g} Hz")
    if cs.get("drive") == "electric":
        words.append("DC-motor drive")
    limits = input_limits(res)
    if limits is not None and np.isfinite(limits).any():
        units = set(units_of(res, "tau", res.tau.shape[1]))
        unit = f" {units.pop()}" if len(units) == 1 else ""
        words.append("input limit " + ", ".join(_fmt(float(v)) for v in np.unique(limits[np.isfinite(limits)])) + unit)
    payload = cs.get("payload")
    if payload:
        words.append(f"payload at t = {_fmt(payload['time'])} s")
    if projection_bounds(res) is not None:
        words.append("β̂ projected")
    return words


def set_titles(fig, title: str, res, top_axes=None) -> None:
    """``title`` as the figure's title and the case subtitle (small, grey) under it."""
    fig.suptitle(f"{title}", fontsize=11, fontweight="bold")
    target = top_axes if top_axes is not None else fig.axes[0]
    target.set_title(case_subtitle(res), fontsize=7.5, color="0.3", loc="left")


def mark_events(ax, res) -> None:
    """Vertical lines at the times where the result's conditions change (the payload's pick-up)."""
    payload = (res.case_summary or {}).get("payload")
    if payload and payload.get("time") is not None:
        ax.axvline(float(payload["time"]), color="0.35", linestyle="-.", linewidth=0.9, zorder=1, label="payload picked up")


def input_limits(res):
    """The input limit |τ_j| ≤ limit_j of each input (inf: none) from the recorded conditions, or None."""
    cond = (res.provenance or {}).get("conditions") or {}
    lim = cond.get("torque_limit")
    if lim is None:
        return None
    r = res.tau.shape[1]
    arr = np.asarray([np.inf if v is None else float(v) for v in np.ravel(lim)], dtype=float)
    arr = np.broadcast_to(arr, (r,)) if arr.size == 1 else arr
    return arr if arr.size == r else None


def projection_bounds(res):
    """``(lower, upper)`` of the estimates' projection box, each of shape (p,), from the recorded safeguards, or None."""
    sg = (res.provenance or {}).get("safeguards") or {}
    lo, hi = sg.get("projection_lower"), sg.get("projection_upper")
    if lo is None and hi is None:
        return None
    p = res.beta_hat.shape[1]

    def expand(v, fill):
        if v is None:
            return np.full(p, fill)
        a = np.asarray([fill if x is None else float(x) for x in np.ravel(v)], dtype=float)
        return np.broadcast_to(a, (p,)).copy() if a.size == 1 else a

    return expand(lo, -np.inf), expand(hi, np.inf)


def heading_index(res) -> int | None:
    """The index of the heading angle in q: the first angle coordinate after the planar position (None if there is none)."""
    n = res.q.shape[1]
    units = units_of(res, "q", n)
    for i in range(2, n):
        if units[i] == "rad":
            return i
    return None


def body_heading(res):
    """The direction the body points in the plane, shape (N,), rad: the heading angle q[h] plus the offset of its forward axis.

    The forward axis is the one of (cos θ, sin θ) and (−sin θ, cos θ) that the recorded planar velocity follows
    (models differ in where θ = 0 points: the paper's robot moves along (−sin θ, cos θ)); without a heading
    coordinate, the direction of the planar velocity. None for a run without samples.
    """
    if not res.t.size:
        return None
    h = heading_index(res)
    dx, dy = res.dq[:, 0], res.dq[:, 1]
    if h is None:
        return np.arctan2(dy, dx)
    th = res.q[:, h]
    along = float(np.abs(dx * np.cos(th) + dy * np.sin(th)).sum())
    across = float(np.abs(-dx * np.sin(th) + dy * np.cos(th)).sum())
    return th + (np.pi / 2 if across > along else 0.0)


def grid(ax, log: bool = False) -> None:
    """The light grid of every axis (major and minor on a log axis)."""
    ax.grid(True, which="both" if log else "major", alpha=0.3, linewidth=0.6)


def new_figure(nrows: int = 1, ncols: int = 1, *, figsize=(7.0, 4.0), sharex=True, **kw):
    """A constrained-layout figure and its axes as a 2-D array."""
    fig, axes = plt.subplots(nrows, ncols, figsize=figsize, sharex=sharex, squeeze=False, layout="constrained", **kw)
    return fig, axes
