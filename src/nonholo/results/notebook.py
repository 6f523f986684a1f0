"""How results show themselves in Jupyter (``_repr_html_``): status and verdicts first, key metrics with units, a small
path figure.

The figure is an inline SVG drawn here from the recorded points (no matplotlib: a notebook cell that only displays a
result should not import a plotting stack, and this module sits below :mod:`nonholo.plotting`). Every text is escaped.
"""

from __future__ import annotations

import html
import math
from collections.abc import Iterable, Sequence

import numpy as np

__all__ = ["card", "path_svg", "histogram_svg", "result_html", "badge_kind", "quantity"]

_STYLE = (
    "font-family:sans-serif;font-size:13px;border:1px solid #ccc;border-radius:6px;padding:8px 12px;display:inline-block;max-width:760px"
)
_BADGE = {"ok": "#1a7f37", "mid": "#9a6700", "bad": "#cf222e"}
#: Size of the path figure, px.
FIGURE_SIZE = (260, 200)
#: Most points of one drawn line (longer records are thinned evenly).
MAX_POINTS = 400


def badge_kind(verdict: str | None) -> str:
    """ok / mid / bad colour of a status or verdict word."""
    return {"success": "ok", "complete": "ok", "converged": "ok", "not_converged": "mid"}.get(str(verdict), "bad")


def quantity(value, unit: str = "", spec: str = ".4g") -> str:
    """``value unit`` (``"3.21 s"``); ``n/a`` for None or a non-finite value (``inf`` stays, e.g. never settled)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float, np.floating, np.integer)):
        text = format(float(value), spec) if not isinstance(value, (int, np.integer)) else f"{int(value):,}"
        return f"{text} {unit}".strip()
    return f"{value} {unit}".strip()


def card(
    title: str, badges: Sequence[tuple[str, str]], rows: Iterable[tuple[str, str]], figure: str = "", notes: Sequence[str] = ()
) -> str:
    """One HTML block: the title, coloured badges (text, kind), the warnings, a table of (name, value) rows, a figure."""
    b = " ".join(
        f'<span style="background:{_BADGE.get(k, "#57606a")};color:#fff;border-radius:4px;padding:1px 6px;margin-right:4px">'
        f"{html.escape(t)}</span>"
        for t, k in badges
    )
    n = "".join(f'<div style="color:#9a6700;margin:4px 0">⚠ {html.escape(x)}</div>' for x in notes)
    table = "".join(
        f'<tr><td style="padding:1px 10px 1px 0;color:#57606a">{html.escape(k)}</td><td>{html.escape(v)}</td></tr>' for k, v in rows
    )
    fig = f'<div style="margin-left:12px">{figure}</div>' if figure else ""
    return (
        f'<div class="nonholo-result" style="{_STYLE}"><div style="font-weight:bold;margin-bottom:4px">{html.escape(title)}</div>'
        f'<div style="margin-bottom:6px">{b}</div>{n}<div style="display:flex;align-items:flex-start"><table>{table}</table>{fig}'
        "</div></div>"
    )


def _thin(a: np.ndarray) -> np.ndarray:
    step = max(1, int(math.ceil(len(a) / MAX_POINTS)))
    return np.concatenate([a[::step], a[-1:]]) if len(a) else a


def path_svg(lines: Sequence[tuple[np.ndarray, np.ndarray, str, bool]], *, title: str = "path (x, y) [m]") -> str:
    """A small SVG of planar paths: each line (x (N,), y (N,), colour, dashed), equal axes, the title on top."""
    w, h = FIGURE_SIZE
    pts = [(np.asarray(x, dtype=float), np.asarray(y, dtype=float)) for x, y, _, _ in lines]
    finite = [np.isfinite(x) & np.isfinite(y) for x, y in pts]
    xs = np.concatenate([x[f] for (x, _), f in zip(pts, finite)]) if pts else np.zeros(0)
    ys = np.concatenate([y[f] for (_, y), f in zip(pts, finite)]) if pts else np.zeros(0)
    if not xs.size:
        return ""
    pad, top = 8.0, 18.0
    span = max(float(np.ptp(xs)), float(np.ptp(ys)), 1e-9)
    scale = min((w - 2 * pad) / span, (h - top - pad) / span)
    cx, cy = 0.5 * (xs.min() + xs.max()), 0.5 * (ys.min() + ys.max())
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" role="img">',
        f'<text x="{w / 2:.0f}" y="12" font-size="11" text-anchor="middle" fill="#57606a">{html.escape(title)}</text>',
        f'<rect x="0.5" y="{top - 2:.1f}" width="{w - 1}" height="{h - top + 1.5:.1f}" fill="none" stroke="#ddd"/>',
    ]
    for (x, y), f, (_, _, colour, dashed) in zip(pts, finite, lines):
        x, y = _thin(x[f]), _thin(y[f])
        px = w / 2 + (x - cx) * scale
        py = top + (h - top) / 2 - (y - cy) * scale
        d = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(px, py))
        dash = ' stroke-dasharray="4 3"' if dashed else ""
        out.append(f'<polyline points="{d}" fill="none" stroke="{html.escape(colour)}" stroke-width="1.3"{dash}/>')
    out.append("</svg>")
    return "".join(out)


def histogram_svg(values, *, threshold: float | None = None, title: str = "final position error [m] (log)") -> str:
    """A small SVG histogram of positive values on a log axis, the threshold as a vertical line."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v) & (v > 0)]
    if not v.size:
        return ""
    w, h = FIGURE_SIZE
    lo, hi = math.log10(v.min()), math.log10(v.max())
    if threshold:
        lo, hi = min(lo, math.log10(threshold)), max(hi, math.log10(threshold))
    lo, hi = lo - 0.1, hi + 0.1
    counts, _ = np.histogram(np.log10(v), bins=20, range=(lo, hi))
    top, bottom = 18.0, 16.0
    bw = (w - 16) / len(counts)
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" role="img">',
        f'<text x="{w / 2:.0f}" y="12" font-size="11" text-anchor="middle" fill="#57606a">{html.escape(title)}</text>',
    ]
    peak = max(int(counts.max()), 1)
    for i, c in enumerate(counts.tolist()):
        bh = (h - top - bottom) * c / peak
        out.append(f'<rect x="{8 + i * bw:.1f}" y="{h - bottom - bh:.1f}" width="{bw - 1:.1f}" height="{bh:.1f}" fill="#4c72b0"/>')
    if threshold:
        tx = 8 + (math.log10(threshold) - lo) / (hi - lo) * (w - 16)
        out.append(f'<line x1="{tx:.1f}" x2="{tx:.1f}" y1="{top}" y2="{h - bottom}" stroke="#cf222e" stroke-dasharray="3 2"/>')
    out.append(f'<text x="8" y="{h - 3}" font-size="10" fill="#57606a">{10**lo:.2g}</text>')
    out.append(f'<text x="{w - 8}" y="{h - 3}" font-size="10" text-anchor="end" fill="#57606a">{10**hi:.2g}</text>')
    out.append("</svg>")
    return "".join(out)


def _estimates_text(m: dict, units) -> str:
    names, est = m.get("parameter_names") or [], m.get("estimates") or []
    units = units if isinstance(units, list) else [""] * len(names)
    true = m.get("true_parameters") or [None] * len(names)
    parts = []
    for nm, v, u, tv in zip(names, est, units, true):
        t = "" if tv is None else f" (true {tv:.4g})"
        parts.append(f"{nm} = {quantity(v, u)}{t}")
    return ", ".join(parts) or "n/a"


def result_html(result) -> str:
    """The notebook view of a :class:`~nonholo.results.SimulationResult`."""
    m = result.metrics()
    u = result.metric_units()
    verdict = m["tracking_status"]
    window = m.get("convergence_window")
    badges = [
        (f"status {m['status']}", badge_kind(m["status"])),
        (f"tracking {verdict}", badge_kind(verdict)),
    ]
    if m.get("estimates_excited_and_settled") is not None:
        ok = m["estimates_excited_and_settled"]
        badges.append(("estimates excited and settled" if ok else "estimates not identified", "ok" if ok else "mid"))
    if m.get("impossible_estimates"):
        badges.append(("impossible estimate", "bad"))
    notes = [result.message] if verdict != "converged" else []
    notes += [f"physically impossible estimate: {x}" for x in m.get("impossible_estimates") or []]
    rows = [
        ("horizon", quantity(m.get("t_final"), "s")),
        ("verdict rule", f"error ≤ {m['tracking_threshold']:g} m over the final {quantity(window, 's')}"),
        ("final position error", quantity(m.get("final_position_error"), "m", ".3e")),
        ("final heading error", quantity(m.get("final_heading_error"), str(u.get("final_heading_error", "rad")), ".3e")),
        (
            "settling time",
            "never settled" if m.get("settling_time") is None and m["status"] == "success" else quantity(m.get("settling_time"), "s"),
        ),
        ("peak input", quantity(m.get("peak_torque"), _unit(u.get("peak_torque")))),
        ("control energy", quantity(m.get("control_energy"), _unit(u.get("control_energy")))),
        ("estimates", _estimates_text(m, u.get("estimates"))),
        ("wall time", quantity(m.get("wall_time_s"), "s", ".3g")),
    ]
    n = result.q.shape[1] if result.q.ndim == 2 else 0
    fig = ""
    if n >= 2 and result.t.size:
        fig = path_svg([(result.q_desired[:, 0], result.q_desired[:, 1], "#888", True), (result.q[:, 0], result.q[:, 1], "#1f77b4", False)])
    title = f"SimulationResult: {result.provenance.get('case', '') or 'run'}".rstrip(": ")
    return card(title, badges, rows, fig, notes)


def _unit(u) -> str:
    if isinstance(u, (list, tuple)):
        return ", ".join(dict.fromkeys(str(x) for x in u))
    return "" if u is None else str(u)
