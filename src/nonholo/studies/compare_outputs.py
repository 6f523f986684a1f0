"""The files of ``nonholo compare``: comparison.csv/.md, the mismatch table, figures, the record and report
(:func:`write_comparison`, :class:`CompareReport`; see :mod:`nonholo.studies.compare`)."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

from ..files import atomic_write_json, atomic_write_text
from .compare_conditions import (
    CONDITION_COLUMNS,
    not_comparable,
    shown_rows,
)
from .compare_result import COLUMNS, ROBUST_COLUMNS, ComparisonResult, _cell


def write_comparison(out: Path, result: ComparisonResult, robust: list[dict] | None = None) -> list[Path]:
    """comparison.csv, comparison.md and the overlay figures (and the robustness table and figure) into ``out``."""
    from ..plotting.comparison import plot_comparison_errors, plot_comparison_paths, plot_comparison_torques, plot_robustness

    files = [atomic_write_text(out / "comparison.csv", result.table_csv()), atomic_write_text(out / "comparison.md", result.table_md())]
    apart = not_comparable(result.rows)
    for fname, fn in (
        ("comparison_path.png", plot_comparison_paths),
        ("comparison_errors.png", plot_comparison_errors),
        ("comparison_torques.png", plot_comparison_torques),
    ):
        files.extend(_save(out / fname, fn(result.runs, apart=apart)))
    if robust:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(ROBUST_COLUMNS)
        for r in robust:
            w.writerow([_cell(r[c]) for c in ROBUST_COLUMNS])
        files.append(atomic_write_text(out / "comparison_robustness.csv", buf.getvalue()))
        files.extend(
            _save(out / "comparison_robustness.png", plot_robustness(robust, result=_recorded(result.runs), apart=not_comparable(robust)))
        )
    return files


def _recorded(runs: dict):
    """The paper controller's run, else the first that records its case (the kinematic ideal does not): the subtitle's."""
    recorded = [r for r in runs.values() if getattr(r, "provenance", None)]
    return runs["paper"] if "paper" in runs else (recorded[0] if recorded else None)


def _save(path: Path, fig) -> list[Path]:
    """The figure in every format of :func:`nonholo.plotting.output.figure_formats` (png by default)."""
    from ..plotting.output import save_figure

    return save_figure(fig, path)


def _write_record(out: Path, name: str, result: ComparisonResult, robust: list[dict], summary: str, files: list, case) -> list[Path]:
    """metrics.json (the tables, their units, provenance), result.npz (the paper controller's run) and report.html."""
    from ..report import Section, Table, case_overview_sections, format_value, provenance_section, write_report
    from ..results import RESULT_FILE
    from .report_case import run_metrics

    main = result.runs.get("paper") or next(iter(result.runs.values()))
    units = {**result.units, "target_energy": result.units["control_energy"]}
    units.update(median_final_error="m", p95_final_error="m", converged_share="", runs="", failed="")
    metrics = {
        "status": "complete",
        "scenario": name,
        "rule": result.rule,
        "target_energy": result.target_energy,
        "conditions": result.conditions,
        "comparison": [{c: r[c] for c in (*COLUMNS, "gains", "tuning", *CONDITION_COLUMNS)} for r in result.rows],
        "robustness": [{c: r[c] for c in ROBUST_COLUMNS} for r in robust],
        "saved_run": "paper" if "paper" in result.runs else next(iter(result.runs)),
        "units": units,
        "provenance": main.provenance,
    }
    written = [atomic_write_json(out / "metrics.json", metrics), main.save(out / RESULT_FILE)]
    lagging = [
        f"{r['controller']} did not converge (final position error {format_value(r['final_position_error'])} m)"
        for r in result.rows
        if not r["converged"]
    ]
    lagging += [
        f"{r['controller']} is not comparable with the others: {r['comparable_reason']}" for r in result.rows if not r["comparable"]
    ]
    sections = [Section("Warnings", lagging, css_class="warnings")] if lagging else []
    sections += [
        Section(
            "Comparison",
            Table(
                rows=shown_rows(metrics["comparison"]),
                columns=(*COLUMNS, "comparable", "conditions", "not_applied", "gains", "tuning"),
                units=units,
            ),
            note=f"{result.rule}. Conditions: {result.conditions or 'none (the ideal loop)'}",
        ),
        Section("Figures", None),
    ]
    if robust:
        table = Table(
            rows=shown_rows(metrics["robustness"]),
            columns=(*ROBUST_COLUMNS[: -len(CONDITION_COLUMNS)], "comparable", "conditions"),
            units=units,
        )
        sections.append(Section("Mismatch study", table, note="the kinematic ideal is left out: it has no masses or inertias to draw"))
    if "paper" in result.runs:  # the case and its certificate, shown by the paper controller's run
        note = "the paper controller's run (result.npz); the baselines run on the same plant, reference and initial state"
        sections += case_overview_sections(run_metrics(case, main), note=note)
    sections += [Section("Summary", summary, preformatted=True, note="summary.txt"), provenance_section(main.provenance)]
    title = f"nonholo compare {name}: the paper's controller against the baselines"
    written.append(write_report(out, title=title, subtitle=f"{len(result.rows)} controllers", sections=sections, files=[*files, *written]))
    return written


@dataclass(frozen=True)
class CompareReport:
    """What ``nonholo compare`` wrote: the folder, the files, the comparison, the robustness rows, a summary."""

    out_dir: Path
    files: tuple
    comparison: ComparisonResult
    robustness: tuple
    summary: str

    def _repr_html_(self) -> str:
        """The notebook view of the comparison (:meth:`ComparisonResult._repr_html_`)."""
        return self.comparison._repr_html_()


def _interrupted_report(out: Path, name: str, names, partial: ComparisonResult) -> CompareReport:
    """Write the finished controllers' rows (comparison.csv, comparison.md, summary.txt), marked interrupted."""
    done = [r["controller"] for r in partial.rows]
    files = [
        atomic_write_text(out / "comparison.csv", partial.table_csv()),
        atomic_write_text(out / "comparison.md", partial.table_md()),
    ]
    summary = (
        f"nonholo compare {name}: INTERRUPTED after {len(done)} of {len(names)} controllers "
        f"({', '.join(done) or 'none finished'}); their rows are in {out / 'comparison.csv'}"
    )
    files.append(atomic_write_text(out / "summary.txt", summary + "\n"))
    return CompareReport(out_dir=out, files=tuple(files), comparison=partial, robustness=(), summary=summary)
