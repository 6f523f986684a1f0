"""The notebook view of a :class:`~nonholo.compiled.BatchResult` (``_repr_html_``)."""

from __future__ import annotations

import numpy as np

from ..results.notebook import badge_kind, card, histogram_svg, path_svg, quantity
from ..units import input_metric_units, unit_text

__all__ = ["batch_html", "batch_rows"]

#: Most runs whose paths the view draws.
MAX_PATHS = 20


def batch_rows(summary: dict, units: dict) -> list[tuple[str, str]]:
    """(name, value with unit) rows of a batch's (or sweep's) summary: medians and p95 of the key metrics."""

    def pct(name, unit, spec=".3g"):
        d = summary.get(name) or {}
        return f"median {quantity(d.get('p50'), unit, spec)}, p95 {quantity(d.get('p95'), unit, spec)}, max {quantity(d.get('max'), unit, spec)}"

    return [
        ("runs", f"{summary.get('n_runs', 0):,} ({summary.get('n_finished', summary.get('n_runs', 0)):,} ran)"),
        (
            "verdict rule",
            f"error ≤ {summary.get('tracking_threshold'):g} m over the final {quantity(summary.get('convergence_window'), 's')}",
        ),
        ("final position error", pct("final_position_error", "m")),
        ("settling time", pct("settling_time", "s")),
        ("peak input", pct("peak_torque", unit_text(units.get("peak_torque", "")))),
    ]


def batch_html(batch) -> str:
    """Counts and verdicts first, the metrics' percentiles with units, the paths of the first runs (or the error histogram)."""
    s = batch.summary()
    tau_units = (batch.names.get("units") or {}).get("tau")
    units = input_metric_units(tau_units) if tau_units else {}
    n, conv = s["n_runs"], s["n_converged"]
    badges = [
        (f"{conv:,} of {n:,} converged", "ok" if conv == n else "mid"),
        (f"{s['n_not_converged']:,} not converged", "ok" if not s["n_not_converged"] else "mid"),
        (f"{s['n_failed']:,} failed", "ok" if not s["n_failed"] else "bad"),
    ]
    if batch.partial:
        badges.insert(0, ("interrupted (partial)", badge_kind("interrupted")))
    notes = [f"{k}: {v} runs" for k, v in s["failures"].items()]
    tr = batch.trajectories
    if tr is not None and tr["q"].shape[2] >= 2:
        runs = range(min(MAX_PATHS, tr["q"].shape[0]))
        lines = [(tr["q"][i, :, 0], tr["q"][i, :, 1], "#1f77b4" if batch.converged[i] else "#cf222e", False) for i in runs]
        fig = path_svg(lines, title=f"paths of the first {len(lines)} runs [m] (red: not converged)")
    else:
        fig = histogram_svg(np.asarray(batch.metrics["final_position_error"]), threshold=batch.tracking_threshold)
    return card("BatchResult", badges, batch_rows(s, units), fig, notes)
