"""Writing figures: the file formats (``--format png|svg|pdf``) and the one function that saves a figure.

This module does not import matplotlib (the command line reads the formats before anything is plotted).
The formats of :func:`save_figure` default to those of the innermost :func:`figure_formats` block
(``("png",)`` outside any), so a command sets them once and every figure it writes follows::

    with figure_formats("png,pdf"):
        reproduce_paper("out")   # fig02_tracking_errors.png and .pdf, ...
"""

from __future__ import annotations

import collections
import contextlib
import contextvars
import io
import threading
from collections.abc import Iterable, Iterator
from pathlib import Path

from ..errors import InputError
from ..files import atomic_write

__all__ = [
    "FIGURE_FORMATS",
    "EMBEDDABLE_FORMATS",
    "DPI",
    "parse_formats",
    "figure_formats",
    "current_formats",
    "save_figure",
    "figure_preview",
]

#: The file formats a figure can be written in.
FIGURE_FORMATS = ("png", "svg", "pdf")

#: The formats a web page shows as they are (report.html embeds these; a PDF alone gets a PNG preview).
EMBEDDABLE_FORMATS = ("png", "svg")

#: Resolution of raster figures, dots per inch.
DPI = 150

#: PNG previews of the figures written in no embeddable format: resolved path → (size, mtime_ns, PNG bytes).
_PREVIEWS: collections.OrderedDict[Path, tuple[int, int, bytes]] = collections.OrderedDict()
_PREVIEW_LIMIT = 64
_PREVIEW_LOCK = threading.Lock()

_FORMATS: contextvars.ContextVar[tuple[str, ...]] = contextvars.ContextVar("nonholo_figure_formats", default=("png",))

#: Metadata left out so that a figure's file depends only on its content (no creation date).
_NO_DATE = {"png": {}, "svg": {"Date": None}, "pdf": {"CreationDate": None}}


def parse_formats(formats: str | Iterable[str]) -> tuple[str, ...]:
    """``"png,pdf"`` or ``["png", "pdf"]`` as a tuple of distinct formats, each one of :data:`FIGURE_FORMATS`.

    Raises
    ------
    InputError
        An empty list or a format that is not png, svg or pdf.
    """
    items = formats.split(",") if isinstance(formats, str) else list(formats)
    out = tuple(dict.fromkeys(str(f).strip().lower().lstrip(".") for f in items if str(f).strip()))
    bad = [f for f in out if f not in FIGURE_FORMATS]
    allowed = f"give one or more of {', '.join(FIGURE_FORMATS)} (e.g. 'png,pdf')"
    if not out:
        raise InputError(f"no figure format given ({formats!r}); {allowed}")
    if bad:
        raise InputError(f"figure format {', '.join(repr(f) for f in bad)} is not allowed; {allowed}")
    return out


@contextlib.contextmanager
def figure_formats(formats: str | Iterable[str]) -> Iterator[tuple[str, ...]]:
    """Within the block, :func:`save_figure` writes every figure in ``formats`` (see :func:`parse_formats`)."""
    token = _FORMATS.set(parse_formats(formats))
    try:
        yield _FORMATS.get()
    finally:
        _FORMATS.reset(token)


def current_formats() -> tuple[str, ...]:
    """The formats :func:`save_figure` uses when given none."""
    return _FORMATS.get()


def save_figure(fig, path, formats: str | Iterable[str] | None = None, *, dpi: int = DPI, close: bool = True) -> list[Path]:
    """Write ``fig`` once per format, atomically, beside ``path`` with the format's suffix.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : path-like
        Destination; its suffix (if any) is replaced by each format's (``out/fig08_path`` →
        ``out/fig08_path.png``).
    formats : str or iterable of str, optional
        Default: :func:`current_formats`.
    dpi : int
        Resolution of the png, dots per inch.
    close : bool
        Close the figure afterwards (frees its memory).

    Returns
    -------
    list of Path
        The files written, one per format, in the order given.

    Notes
    -----
    When none of the formats is one a web page shows (``pdf`` alone), a PNG of the same figure is rendered in
    memory and kept for :func:`figure_preview`, so that ``report.html`` embeds the figure all the same; no PNG
    file is written.
    """
    fmts = current_formats() if formats is None else parse_formats(formats)
    base = Path(path)
    if base.suffix.lower().lstrip(".") in FIGURE_FORMATS:
        base = base.with_suffix("")
    written = []
    try:
        for fmt in fmts:
            target = base.with_name(f"{base.name}.{fmt}")
            written.append(atomic_write(target, lambda tmp, fmt=fmt: fig.savefig(tmp, format=fmt, dpi=dpi, metadata=_NO_DATE[fmt])))
        if not set(fmts) & set(EMBEDDABLE_FORMATS):
            buffer = io.BytesIO()
            fig.savefig(buffer, format="png", dpi=dpi, metadata=_NO_DATE["png"])
            _keep_preview(written, buffer.getvalue())
    finally:
        if close:
            import matplotlib.pyplot as plt

            plt.close(fig)
    return written


def _keep_preview(paths: list[Path], png: bytes) -> None:
    """Keep ``png`` as the preview of each of ``paths`` (as they are on disk now); the oldest go beyond the limit."""
    with _PREVIEW_LOCK:
        for p in paths:
            key = Path(p).resolve()
            st = key.stat()
            _PREVIEWS[key] = (st.st_size, st.st_mtime_ns, png)
            _PREVIEWS.move_to_end(key)
        while len(_PREVIEWS) > _PREVIEW_LIMIT:
            _PREVIEWS.popitem(last=False)


def figure_preview(path) -> bytes | None:
    """The PNG rendering of a figure :func:`save_figure` wrote in this process in no embeddable format (a PDF).

    Parameters
    ----------
    path : path-like
        The figure file (e.g. ``out/fig02_tracking_errors.pdf``).

    Returns
    -------
    bytes or None
        The PNG, when ``path`` was written by :func:`save_figure` of this process and is unchanged since (same
        size and modification time); else None (the caller links the file instead).
    """
    key = Path(path).resolve()
    with _PREVIEW_LOCK:
        kept = _PREVIEWS.get(key)
    if kept is None:
        return None
    try:
        st = key.stat()
    except OSError:
        return None
    return kept[2] if (st.st_size, st.st_mtime_ns) == kept[:2] else None
