"""Writing result files: the helpers of :mod:`nonholo.files`, re-exported, and the pandas import.

Every file is written atomically (temporary file, then rename) with the
permissions of an ordinary ``open`` (``0o666 & ~umask``); JSON goes through
:func:`nonholo.files.to_jsonable`, which writes NaN and ±inf as ``null``.
"""

from __future__ import annotations

from ..errors import MissingExtraError
from ..files import atomic_write, atomic_write_bytes, atomic_write_json, atomic_write_text, dumps_json, to_jsonable

__all__ = ["atomic_write", "atomic_write_text", "atomic_write_bytes", "atomic_write_json", "to_jsonable", "dumps_json", "import_pandas"]


def import_pandas(what: str = "to_pandas()"):
    """pandas, for ``what`` (a method that returns a DataFrame).

    Raises
    ------
    MissingExtraError
        pandas is not installed; the message names the extra ``nonholo[pandas]`` that brings it.
    """
    try:
        import pandas
    except ImportError as exc:
        raise MissingExtraError(
            f"{what} needs pandas, which is not installed; install the extra: python -m pip install 'nonholo[pandas]'"
        ) from exc
    return pandas
