"""Self-contained HTML reports of the output folders (``report.html``).

:func:`write_report` renders sections (text, name/value tables, row tables) and embeds the figure files of a
folder; :func:`write_case_report` builds a single run's report from its metrics.json dictionary.  Studies and
the command line call them; this package imports neither.
"""

from .case import case_overview_sections, case_sections, case_warnings, provenance_section, status_badges, write_case_report
from .html import FIGURES_TITLE, REPORT_FILE, Heading, Section, Table, figure_files, format_value, render_report, write_report
from .summary import summary_sections, write_summary_report

__all__ = [
    "REPORT_FILE",
    "FIGURES_TITLE",
    "Heading",
    "Section",
    "Table",
    "write_report",
    "render_report",
    "figure_files",
    "format_value",
    "write_case_report",
    "case_sections",
    "case_overview_sections",
    "case_warnings",
    "provenance_section",
    "status_badges",
    "summary_sections",
    "write_summary_report",
]
