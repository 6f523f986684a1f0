"""The report of a command of many runs (``nonholo sweep``, ``nonholo study``), built from its summary dictionary.

The summary is what the command writes as JSON (``summary.json``, ``batch_summary.json``): counts, percentile
blocks ``{"p5": …, "p50": …, "max": …}`` per metric (under ``metrics`` or at the top level), the worst runs, the
varied inputs, and a ``units`` map (metric → unit, from the sweep table's columns).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from .case import case_overview_sections, provenance_section
from .html import FIGURES_TITLE, Section, Table, write_report

__all__ = ["summary_sections", "write_summary_report"]

_PERCENTILES = ("p5", "p25", "p50", "p75", "p95", "mean", "min", "max")
_COUNTS = (
    ("n_runs", "runs"),
    ("n_finished", "finished"),
    ("n_converged", "converged"),
    ("n_not_converged", "not converged"),
    ("n_failed", "failed"),
    ("n_impossible_estimates", "runs with an impossible estimate"),
    ("converged_share", "converged share"),
    ("tracking_threshold", "tracking threshold"),
    ("convergence_window", "convergence window"),
    ("t_final", "t_final"),
)


def _percentile_blocks(summary: Mapping) -> dict:
    """{metric: percentile dict} from ``summary["metrics"]`` and from top-level entries that are percentile blocks."""
    blocks = dict(summary.get("metrics") or {})
    blocks.update({k: v for k, v in summary.items() if isinstance(v, Mapping) and "p50" in v})
    return blocks


def _warnings(summary: Mapping) -> list[str]:
    out = []
    status = summary.get("status")
    if status not in (None, "complete"):
        out.append(f"The command did not complete (status {status}): the tables cover the finished runs only.")
    n = summary.get("n_runs") or 0
    failed, lagging = summary.get("n_failed") or 0, summary.get("n_not_converged") or 0
    if failed:
        why = ", ".join(f"{k}: {v}" for k, v in (summary.get("failures") or {}).items())
        out.append(f"{failed} of {n} runs failed (the integrator stopped before t_final{': ' + why if why else ''}).")
    if lagging:
        win = summary.get("convergence_window")
        over = f" over the final {win:g} s" if isinstance(win, (int, float)) else ""
        out.append(
            f"{lagging} of {n} runs did not converge (the position error did not stay under {summary.get('tracking_threshold')} m{over})."
        )
    impossible = summary.get("n_impossible_estimates")
    if impossible:
        out.append(
            f"{impossible} of {n} runs ended with a physically impossible estimate (a negative mass or inertia; column "
            "impossible_estimates of the runs table)."
        )
    return out


#: The "Case" section when the command simulated no nominal run (no figures, or interrupted).
_NO_CASE = (
    "The base scenario's nominal run was not simulated by this command (it is simulated with the figures), so its model, "
    "parameters, gains and certificate are not shown here; the scenario is in scenario.resolved.toml."
)

#: What the "Case" section of a sweep's or a study's report shows.
CASE_NOTE = "the base scenario's nominal run (no draw applied), saved as result.npz; each run draws the keys listed under Varied inputs"


def summary_sections(summary: Mapping, *, text: str = "", provenance: Mapping | None = None, case: Mapping | None = None) -> list[Section]:
    """Warnings, outcome counts, varied inputs, the metrics' percentiles with units, figures, worst runs, the case, summary, provenance.

    ``case`` is the metrics.json dictionary of the base scenario's nominal run (see :func:`write_summary_report`).
    """
    units = summary.get("units") or {}
    secs = []
    warn = _warnings(summary)
    if warn:
        secs.append(Section("Warnings", warn, css_class="warnings"))
    counts = {label: summary.get(key) for key, label in _COUNTS if key in summary}
    secs.append(Section("Outcome", counts, units={"tracking threshold": "m", "t_final": "s"}))
    sweep = summary.get("sweep") or summary.get("perturbation") or {}
    if sweep.get("variables"):
        setup = {k: v for k, v in sweep.items() if k != "variables" and not isinstance(v, (Mapping, list))}
        secs.append(Section("Varied inputs", [sweep["variables"], setup], note="each run draws these keys of the scenario"))
    blocks = _percentile_blocks(summary)
    if blocks:
        rows = [{"metric": k, "unit": units.get(k, ""), **{p: v.get(p) for p in _PERCENTILES}} for k, v in blocks.items()]
        note = summary.get("percentiles_note") or "over the runs that reached t_final"
        secs.append(Section("Metrics", Table(rows=rows, columns=("metric", "unit", *_PERCENTILES)), note=note))
    secs.append(Section(FIGURES_TITLE, None))
    worst = summary.get("worst_runs") or []
    if worst:
        cols = [c for c in ("run", "status", "verdict", "final_position_error", "message", "rerun") if c in worst[0]]
        secs.append(Section("Worst runs", Table(rows=worst, columns=cols, units={"final_position_error": "m"})))
    secs += case_overview_sections(case, note=CASE_NOTE) if case else [Section("Case", _NO_CASE)]
    if text:
        secs.append(Section("Summary", text, preformatted=True))
    if provenance:
        secs.append(provenance_section(provenance))
    return secs


def write_summary_report(
    out_dir,
    summary: Mapping,
    *,
    title: str,
    text: str = "",
    provenance: Mapping | None = None,
    case: Mapping | None = None,
    figures=None,
    files: Sequence | None = None,
) -> Path:
    """Write ``report.html`` of a sweep or a study into ``out_dir`` (see :func:`nonholo.report.write_report`).

    Parameters
    ----------
    out_dir : path
        The output folder.
    summary : mapping
        The summary dictionary the command wrote (with its ``units``).
    title : str
        The page's title.
    text : str
        The printed summary (summary.txt).
    provenance : mapping, optional
        Versions, command line, git commit, the scenario file (default: ``summary["provenance"]``).
    case : mapping, optional
        The metrics.json dictionary of the base scenario's nominal run (with ``units``, ``provenance``,
        ``synthesis``): the report's "Case" and "Gains and certificate" sections.
    figures, files : sequence of path, optional
        The figures to embed (default: those among ``files``) and the files written (default: the folder's).
    """
    n, share = summary.get("n_runs"), summary.get("converged_share")
    subtitle = f"{n} runs" + (f" · {100 * share:.1f} % converged" if isinstance(share, (int, float)) else "")
    kind = "ok" if not summary.get("n_failed") and not summary.get("n_not_converged") else "mid"
    badges = [(f"status {summary.get('status', 'unknown')}", "ok" if summary.get("status") == "complete" else "bad")]
    if share is not None:
        badges.append((f"{summary.get('n_converged')} of {n} converged", kind))
    return write_report(
        out_dir,
        title=title,
        subtitle=subtitle,
        badges=badges,
        sections=summary_sections(summary, text=text, provenance=provenance or summary.get("provenance"), case=case),
        figures=figures,
        files=files,
    )
