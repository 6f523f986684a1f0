"""A self-contained HTML report: sections of tables and text, embedded figures, one CSS block; standard library only.

Everything a page shows is escaped with :func:`html.escape`; figures are embedded as ``data:`` URIs (PNG or SVG,
base64; a figure written as PDF alone is shown by the PNG preview :func:`nonholo.plotting.output.save_figure` kept
of it), so ``report.html`` can be mailed or archived alone.
"""

from __future__ import annotations

import base64
import dataclasses
import datetime
import functools
import hashlib
import html
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from ..errors import InputError
from ..files import atomic_write_text
from ..plotting.output import figure_preview

__all__ = ["REPORT_FILE", "FIGURES_TITLE", "Heading", "Section", "Table", "write_report", "render_report", "figure_files", "format_value"]

#: File name of the report in every output folder.
REPORT_FILE = "report.html"

#: Title of the figures' section; a :class:`Section` with this title and no content marks where the figures go.
FIGURES_TITLE = "Figures"

#: Figure suffixes embedded (in this order of preference for one figure written in several formats).
_EMBED = {".png": "image/png", ".svg": "image/svg+xml"}
_LINK_ONLY = (".pdf",)


class Heading(str):
    """A sub-heading inside a section's content (rendered as ``<h3>``)."""


@dataclass(frozen=True)
class Table:
    """Rows of a table: ``rows`` are mappings (one per row) keyed by ``columns``; ``units`` per column (optional)."""

    rows: Sequence[Mapping]
    columns: Sequence[str] = ()
    units: Mapping[str, str] = field(default_factory=dict)

    def column_names(self) -> list[str]:
        if self.columns:
            return list(self.columns)
        seen: dict[str, None] = {}
        for row in self.rows:
            seen.update(dict.fromkeys(row))
        return list(seen)


@dataclass(frozen=True)
class Section:
    """One section of a report.

    ``content`` is a str (a paragraph; ``preformatted`` keeps its lines), a mapping (a two-column table of names and
    values, with ``units`` mapping a name to its unit), a :class:`Table`, or a sequence of those (shown in turn).
    ``css_class`` marks the section (``"warnings"`` is drawn as an alert box).
    """

    title: str
    content: object
    units: Mapping[str, object] = field(default_factory=dict)
    note: str = ""
    preformatted: bool = False
    css_class: str = ""


@functools.cache
def _stylesheet() -> str:
    """The report's CSS (``report.css`` beside this module, installed with the package), read once."""
    return resources.files(__package__).joinpath("report.css").read_text(encoding="utf-8")


# ------------------------------------------------------------------ values
def format_value(value) -> str:
    """A value as the report shows it: numbers to 6 significant digits, None as "—", lists and mappings inline, others as text."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "NaN"
        if math.isinf(value):
            return "∞" if value > 0 else "−∞"
        return format(value, ".6g")
    if isinstance(value, str):
        return value
    if isinstance(value, Mapping):
        return ", ".join(f"{k} = {format_value(v)}" for k, v in value.items()) or "{}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return f"{type(value).__name__}({', '.join(f'{f.name}={format_value(getattr(value, f.name))}' for f in dataclasses.fields(value))})"
    return str(value)


def _is_number(value) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, (int, float)) or value is None:
        return True
    return isinstance(value, (list, tuple)) and all(_is_number(v) for v in value)


def _unit_text(unit) -> str:
    if unit is None or unit == "":
        return ""
    if isinstance(unit, (list, tuple)):
        parts = [str(u) if u else "–" for u in unit]
        return parts[0] if len(set(parts)) == 1 else "[" + ", ".join(parts) + "]"
    return str(unit)


# ------------------------------------------------------------------ pieces
def _esc(text) -> str:
    return html.escape(str(text), quote=True)


def _anchor(title: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in title.lower()).strip("-") or "section"


def _mapping_table(values: Mapping, units: Mapping) -> str:
    with_units = any(_unit_text(units.get(k)) for k in values)
    head = "<tr><th>name</th><th>value</th>" + ("<th>unit</th>" if with_units else "") + "</tr>"
    rows = []
    for key, value in values.items():
        cls = ' class="num"' if _is_number(value) else ""
        unit = f'<td class="unit">{_esc(_unit_text(units.get(key)))}</td>' if with_units else ""
        rows.append(f"<tr><th>{_esc(key)}</th><td{cls}>{_esc(format_value(value))}</td>{unit}</tr>")
    return f"<table><thead>{head}</thead><tbody>{''.join(rows)}</tbody></table>"


def _rows_table(table: Table) -> str:
    cols = table.column_names()

    def head(c: str) -> str:
        unit = _unit_text(table.units.get(c))
        return f"<th>{_esc(c)}" + (f' <span class="note">[{_esc(unit)}]</span>' if unit else "") + "</th>"

    body = []
    for row in table.rows:
        cells = []
        for c in cols:
            v = row.get(c)
            cls = ' class="num"' if _is_number(v) else (' class="wide"' if isinstance(v, str) and len(v) > 40 else "")
            cells.append(f"<td{cls}>{_esc(format_value(v))}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{''.join(head(c) for c in cols)}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _content(content, units: Mapping, preformatted: bool) -> str:
    if content is None:
        return ""
    if isinstance(content, Heading):
        return f"<h3>{_esc(content)}</h3>"
    if isinstance(content, str):
        return f"<pre>{_esc(content)}</pre>" if preformatted else f"<p>{_esc(content)}</p>"
    if isinstance(content, Table):
        return _rows_table(content)
    if isinstance(content, Mapping):
        return _mapping_table(content, units)
    if isinstance(content, Sequence):
        return _blocks(content, units, preformatted)
    raise InputError(f"report section content of type {type(content).__name__}; give a str, a mapping, a Table or a list of them")


def _blocks(items: Sequence, units: Mapping, preformatted: bool) -> str:
    """A list of contents; a heading and the item after it form one block, laid side by side where the page is wide."""
    blocks, i = [], 0
    while i < len(items):
        if isinstance(items[i], Heading) and i + 1 < len(items):
            blocks.append(_content(items[i], units, preformatted) + _content(items[i + 1], units, preformatted))
            i += 2
        else:
            blocks.append(_content(items[i], units, preformatted))
            i += 1
    return '<div class="blocks">' + "".join(f'<div class="block">{b}</div>' for b in blocks) + "</div>"


def _warnings_html(items: Sequence[str]) -> str:
    return "<ul>" + "".join(f"<li>{_esc(w)}</li>" for w in items) + "</ul>"


def _section_html(sec: Section) -> str:
    cls = f' class="{_esc(sec.css_class)}"' if sec.css_class else ""
    body = _warnings_html(sec.content) if sec.css_class == "warnings" else _content(sec.content, sec.units, sec.preformatted)
    note = f'<p class="note">{_esc(sec.note)}</p>' if sec.note else ""
    return f'<section id="{_anchor(sec.title)}"{cls}><h2>{_esc(sec.title)}</h2>{note}{body}</section>'


# ------------------------------------------------------------------ figures
def figure_files(out_dir, files=None) -> list[Path]:
    """The figures to embed: of ``files`` (or, when None, of every file in ``out_dir``), one file per figure.

    A figure written in several formats is embedded once (PNG, else SVG); a PDF alone is shown by its PNG preview
    (when this process wrote it) or linked.  A file with the same bytes as one chosen before (a figure kept under a
    second name) is left out.  The order is that of ``files`` (sorted file names when globbing); files that are not
    figures (CSV, JSON, …) are left out.
    """
    out_dir = Path(out_dir)
    pool = sorted(out_dir.iterdir()) if files is None else [Path(f) for f in files]
    by_stem: dict[Path, list[Path]] = {}
    for f in pool:
        if f.suffix.lower() in (*_EMBED, *_LINK_ONLY) and f.is_file():
            by_stem.setdefault(f.with_suffix(""), []).append(f)
    chosen, seen = [], set()
    for group in by_stem.values():
        best = sorted(group, key=lambda f: [*_EMBED, *_LINK_ONLY].index(f.suffix.lower()))[0]
        digest = hashlib.sha256(best.read_bytes()).digest()
        if digest not in seen:
            seen.add(digest)
            chosen.append(best)
    return chosen


def _figure_html(path: Path, out_dir: Path) -> tuple[str, bool]:
    """(the figure's HTML, whether it is embedded)."""
    try:
        rel = path.relative_to(out_dir).as_posix()
    except ValueError:
        rel = path.name
    caption = path.stem.replace("_", " ")
    mime = _EMBED.get(path.suffix.lower())
    link = f'<a href="{_esc(rel)}">{_esc(rel)}</a>'
    if mime is not None:
        content, caption_html = path.read_bytes(), _esc(rel)
    else:  # a PDF: its PNG preview, when this process wrote it
        content, mime = figure_preview(path), "image/png"
        caption_html = f"{link} (shown here as PNG)"
    if content is None:
        return f"<figure><p>{link} (not embedded: open the file)</p></figure>", False
    data = base64.b64encode(content).decode("ascii")
    return (
        f'<figure><img src="data:{mime};base64,{data}" alt="{_esc(caption)}" data-file="{_esc(rel)}">'
        f"<figcaption>{caption_html}</figcaption></figure>"
    ), True


# ------------------------------------------------------------------ page
def render_report(
    *,
    title: str,
    subtitle: str = "",
    badges: Sequence[tuple[str, str]] = (),
    sections: Sequence[Section] = (),
    figures: Sequence[Path] = (),
    out_dir=".",
    files: Sequence[str] = (),
) -> str:
    """The report as HTML text (see :func:`write_report`)."""
    out_dir = Path(out_dir)
    secs = list(sections)
    placed = any(s.title == FIGURES_TITLE and s.content is None for s in secs)
    if not figures:
        secs = [s for s in secs if not (s.title == FIGURES_TITLE and s.content is None)]
    elif not placed:
        secs.append(Section(FIGURES_TITLE, None))
    if files:
        secs.append(Section("Files", ", ".join(files), note="written into this folder beside this page"))
    nav = "".join(f'<a href="#{_anchor(s.title)}">{_esc(s.title)}</a>' for s in secs)
    parts, linked = [], 0
    for s in secs:
        if s.title == FIGURES_TITLE and s.content is None:
            shown = [_figure_html(f, out_dir) for f in figures]
            linked += sum(1 for _, embedded in shown if not embedded)
            figs = "".join(h for h, _ in shown)
            parts.append(f'<section id="figures"><h2>Figures</h2><div class="figures">{figs}</div></section>')
        else:
            parts.append(_section_html(s))
    if linked:
        kept = f"{linked} of {len(figures)} figures {'is' if linked == 1 else 'are'} linked, not embedded: keep the folder with it"
    else:
        kept = "a self-contained page: every figure is embedded" if figures else "a self-contained page"
    badge_html = "".join(f'<span class="badge {_esc(kind)}">{_esc(text)}</span>' for text, kind in badges)
    stamp = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{_esc(title)}</title><style>{_stylesheet()}</style></head><body>"
        f'<header><h1 id="title">{_esc(title)}</h1>'
        + (f"<p>{badge_html}</p>" if badge_html else "")
        + (f"<p>{_esc(subtitle)}</p>" if subtitle else "")
        + f"</header><nav>{nav}</nav><main>{''.join(parts)}</main>"
        f"<footer>written by nonholo on {_esc(stamp)} — {_esc(kept)}</footer></body></html>\n"
    )


def write_report(
    out_dir,
    *,
    title: str,
    subtitle: str = "",
    badges: Sequence[tuple[str, str]] = (),
    sections: Sequence[Section] = (),
    figures=None,
    files=None,
) -> Path:
    """Write ``report.html`` into ``out_dir``, atomically.

    Parameters
    ----------
    out_dir : path
        The output folder (existing).
    title, subtitle : str
        The page's heading and the line under it.
    badges : sequence of (text, kind)
        Short status labels under the title; kind "ok", "mid" or "bad" colours them.
    sections : sequence of Section
        In order; a :class:`Section` with ``css_class="warnings"`` and a list of str is drawn as an alert box.
    figures : sequence of path, optional
        The figure files to embed (:func:`figure_files` picks one format per figure); default the figures among
        ``files``, so a command that lists the files it wrote embeds its own figures and never an earlier run's left
        in a reused folder.
    files : sequence of path, optional
        The files the command wrote (listed at the end); default the folder's files (and then its figures: give
        ``files`` or ``figures`` when the folder may hold other runs' files).

    Returns
    -------
    Path
        ``out_dir / "report.html"``.
    """
    out = Path(out_dir)
    if not out.is_dir():
        raise InputError(f"write_report: {out} is not a folder; give the output folder the command wrote")
    figs = figure_files(out, files if figures is None else figures)
    if files is None:
        names = sorted(p.name for p in out.iterdir() if p.is_file() and not p.name.startswith("."))
    else:
        names = [Path(f).name for f in files]
    names = sorted(set(names) | {REPORT_FILE})
    text = render_report(title=title, subtitle=subtitle, badges=badges, sections=sections, figures=figs, out_dir=out, files=names)
    return atomic_write_text(out / REPORT_FILE, text)
