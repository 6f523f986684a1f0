"""The notebook views (``_repr_html_``) of a sweep's, a study's and a comparison's results."""

from __future__ import annotations

import base64
import html
from pathlib import Path

from ..compiled.notebook import batch_rows
from ..results.notebook import badge_kind, card, path_svg, quantity

__all__ = ["sweep_html", "comparison_html", "tuning_html"]

#: Colours of the controllers' paths, in order.
_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2")


def _png(path: Path, width: int = 300) -> str:
    """An inline <img> of a PNG the command wrote (empty if it is not there)."""
    if not path.is_file():
        return ""
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img width="{width}" alt="{html.escape(path.name)}" src="data:image/png;base64,{data}"/>'


def sweep_html(report, title: str) -> str:
    """A sweep's (or study's) counts and verdicts, the metrics' percentiles with units, its histogram figure."""
    s = report.summary
    metrics = s.get("metrics") or {k: s.get(k) for k in ("final_position_error", "settling_time", "peak_torque")}
    n, conv = s.get("n_runs", 0), s.get("n_converged", 0)
    badges = [
        (f"status {report.status}", badge_kind(report.status)),
        (f"{conv:,} of {n:,} converged", "ok" if n and conv == n else "mid"),
        (f"{s.get('n_failed', 0):,} failed", "ok" if not s.get("n_failed") else "bad"),
    ]
    counts = {**s, **metrics}
    rows = [*batch_rows(counts, s.get("units") or {}), ("folder", str(report.out_dir))]
    impossible = s.get("n_impossible_estimates")
    notes = [f"{impossible:,} run(s) ended with a physically impossible estimate (negative mass or inertia)"] if impossible else []
    fig = _png(Path(report.out_dir) / "fig_histograms.png")
    return card(title, badges, rows, fig, notes)


def comparison_html(comparison) -> str:
    """One line per controller (verdict, final error, settling, control energy) and their paths in one figure."""
    rows, lines, bad = [], [], []
    units = comparison.units
    for i, r in enumerate(comparison.rows):
        name = r["controller"]
        verdict = "converged" if r.get("converged") else "not converged"
        if not r.get("converged"):
            bad.append(name)
        rows.append(
            (
                name,
                f"{verdict}; final error {quantity(r.get('final_position_error'), 'm', '.3e')}, settling "
                f"{quantity(r.get('settling_time'), 's', '.3g')}, energy {quantity(r.get('control_energy'), str(units.get('control_energy', '')), '.3g')}",
            )
        )
        res = comparison.runs.get(name)
        if res is not None and getattr(res, "q", None) is not None and res.q.shape[1] >= 2:
            if not lines:
                lines.append((res.q_desired[:, 0], res.q_desired[:, 1], "#888", True))
            lines.append((res.q[:, 0], res.q[:, 1], _COLOURS[i % len(_COLOURS)], False))
    n = len(comparison.rows)
    badges = [(f"{n - len(bad)} of {n} controllers converged", "ok" if not bad else "mid")]
    legend = ", ".join(f"{r['controller']} ({_COLOURS[i % len(_COLOURS)]})" for i, r in enumerate(comparison.rows))
    rows.append(("tuning rule", comparison.rule))
    fig = path_svg(lines, title="paths [m]; desired dashed") if lines else ""
    return card("Controller comparison", badges, rows, fig, [f"colours: {legend}"] if lines else [])


def tuning_html(result) -> str:
    """A tuning study's status, the best trial against the default gains on the same draws, the counts, its history figure."""
    best, default, counts = result.best, result.default, result.counts
    n, feasible = counts.get("trials", 0), counts.get("complete", 0)
    badges = [
        (f"status {result.status}", badge_kind("converged" if best is not None else "not_converged")),
        (f"{feasible} of {n} trials met the constraints", "ok" if feasible else "bad"),
    ]
    rows = [("controller", result.controller), ("objective", result.objective)]
    if best is not None:
        gain = best.get("improvement")
        rows.append(
            (
                "best",
                f"{best['value']:.4g} (trial {best['number']})" + (f", {100 * gain:.1f} % below the default" if gain is not None else ""),
            )
        )
        rows.append(
            ("best gains", ", ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}" for k, v in best["params"].items()))
        )
    rows.append(("default gains", f"{default['value']:.4g} ({default['state']})"))
    rows += [
        ("trials failed / infeasible", f"{counts.get('failed', 0)} / {counts.get('infeasible', 0)}"),
        ("study", f"{result.study_name} in {result.storage}"),
    ]
    notes = (
        [] if best is not None else ["no trial met the constraints" + (f"; closest: {result.closest['reason']}" if result.closest else "")]
    )
    fig = next((_png(Path(f)) for f in result.files if Path(f).name == "tuning.png"), "")
    return card(f"nonholo tune: {result.controller}", badges, rows, fig, notes)
