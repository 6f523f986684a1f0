"""The one conversion to JSON of nonholo's files: plain types, NaN and ±inf written as null.

Only the standard library and numpy are used.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from collections.abc import Mapping
from pathlib import PurePath
from typing import Any

import numpy as np

__all__ = ["to_jsonable", "dumps_json"]


def to_jsonable(obj: Any) -> Any:
    """``obj`` as plain JSON types (dict, list, str, int, float, bool, None).

    Conversions: mappings (keys become strings), lists, tuples and sets
    (sets sorted when possible), numpy arrays and scalars, dataclass
    instances (their fields), :class:`pathlib.PurePath` (a string), enums
    (their value), complex numbers (``{"real": ..., "imag": ...}``).

    **NaN, inf and −inf become None** (``null`` in JSON), in every file
    nonholo writes: JSON has no such numbers, and strings such as "inf" would
    turn a number column into mixed types.  A reader that needs to tell them
    apart must look at the quantity (e.g. ``max_step: null`` means unbounded).

    Raises
    ------
    TypeError
        For any other type, naming it.
    """
    if isinstance(obj, enum.Enum):
        return to_jsonable(obj.value)
    if obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, (complex, np.complexfloating)):
        return {"real": to_jsonable(obj.real), "imag": to_jsonable(obj.imag)}
    if isinstance(obj, Mapping):
        return {_key(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, (set, frozenset)):
        try:
            items = sorted(obj)
        except TypeError:
            items = list(obj)
        return [to_jsonable(v) for v in items]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return to_jsonable(obj.item())
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, PurePath):
        return str(obj)
    raise TypeError(f"cannot write {type(obj).__name__} ({obj!r:.80}) to JSON; convert it to numbers, strings, lists or dicts")


def _key(k: Any) -> str:
    return str(k.value if isinstance(k, enum.Enum) else k)


def dumps_json(obj: Any, *, indent: int | None = 2, sort_keys: bool = False) -> str:
    """``obj`` as JSON text, through :func:`to_jsonable` (NaN and ±inf written as null)."""
    return json.dumps(to_jsonable(obj), indent=indent, sort_keys=sort_keys, allow_nan=False)
