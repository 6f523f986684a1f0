"""Writing result files: the helpers of :mod:`nonholo.files`, re-exported, and the pandas import.

Every file is written atomically (temporary file, then rename) with the
permissions of an ordinary ``open`` (``0o666 & ~umask``); JSON goes through
:func:`nonholo.files.to_jsonable`, which writes NaN and ±inf as ``null``.
"""

from __future__ import annotations

from ..files import atomic_write, atomic_write_bytes, atomic_write_json, atomic_write_text, dumps_json, to_jsonable

__all__ = ["atomic_write", "atomic_write_text", "atomic_write_bytes", "atomic_write_json", "to_jsonable", "dumps_json", "import_pandas"]


def import_pandas():
    """pandas, or an ImportError that names the extra to install."""
    try:
        import pandas
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("to_pandas() needs pandas: pip install 'nonholo[pandas]'") from exc
    return pandas
