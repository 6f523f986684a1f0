"""The result of ``nonholo compare``: its columns (a contract), :class:`ComparisonResult` and the interruption that
keeps the finished rows (see :mod:`nonholo.studies.compare`)."""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from dataclasses import dataclass

from ..units import unit_text
from .compare_conditions import (
    CONDITION_COLUMNS,
    conditions_md,
)

#: Columns of comparison.csv (a contract).
COLUMNS = (
    "controller",
    "iae",
    "rms_position_error",
    "final_position_error",
    "settling_time",
    "peak_torque",
    "control_energy",
    "converged",
)

#: Columns of comparison_robustness.csv (the mismatch study's six, then :data:`CONDITION_COLUMNS`).
ROBUST_COLUMNS = ("controller", "runs", "converged_share", "median_final_error", "p95_final_error", "failed", *CONDITION_COLUMNS)


@dataclass(frozen=True)
class ComparisonResult:
    """One row per controller (``rows``: dicts with :data:`COLUMNS` plus ``gains`` and ``tuning``), the runs, the rule,
    the common control-energy target (in ``units["control_energy"]``), the tuned KanayamaGains by controller and
    ``units``, the columns' units (the paper run's :meth:`~nonholo.results.SimulationResult.metric_units`)."""

    rows: tuple
    runs: dict
    rule: str
    target_energy: float
    gains: dict
    units: dict = dataclasses.field(default_factory=dict)
    conditions: str = ""

    def _repr_html_(self) -> str:
        """The notebook view: each controller's verdict and key metrics, their paths (:mod:`nonholo.studies.notebook`)."""
        from .notebook import comparison_html

        return comparison_html(self)

    def table_csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow((*COLUMNS, "tuned", "gains", "tuning", *CONDITION_COLUMNS))
        for r in self.rows:  # tuned: the gains come from a nonholo tune study (compare --tune N)
            w.writerow(
                [_cell(r[c]) for c in COLUMNS]
                + [_cell(bool(r.get("tuned", False))), r["gains"], r["tuning"]]
                + [_cell(r[c]) for c in CONDITION_COLUMNS]
            )
        return buf.getvalue()

    def table_md(self) -> str:
        head = [f"{c} [{unit_text(self.units[c])}]" if self.units.get(c) else c for c in COLUMNS] + ["comparable"]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in self.rows:
            cells = [_cell(r[c], md=True) + ("" if c != "converged" or r["comparable"] else " †") for c in COLUMNS]
            lines.append("| " + " | ".join([*cells, _cell(r["comparable"], md=True)]) + " |")
        gains = [f"- `{r['controller']}`: {r['gains']} ({r['tuning']})" for r in self.rows]
        return "\n".join(
            [
                "# Controller comparison",
                "",
                "\n".join(lines),
                "",
                conditions_md(self.rows, self.conditions),
                "",
                f"**Tuning rule.** {self.rule}",
                "",
                "**Gains.**",
                *gains,
                "",
            ]
        )


class ComparisonInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`compare_controllers`: ``result`` holds the rows of the controllers that finished;
    :func:`run_compare` writes them and raises it again with ``report`` (its summary says what was kept)."""

    def __init__(self, result, report=None):
        super().__init__(f"comparison interrupted after {len(result.rows)} controller(s)")
        self.result, self.report = result, report


def _cell(v, md=False) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a" if md else ""
    if isinstance(v, bool):
        return "yes" if (v and md) else ("no" if md else str(v).lower())
    if isinstance(v, float):
        return f"{v:.4g}" if md else repr(v)
    return str(v)
