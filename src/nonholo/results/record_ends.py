"""The first and last records of a series and its peak magnitude, NaN (written null) for a run that recorded nothing."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["first", "last", "peak"]


def first(a: np.ndarray):
    """The first record of a series, NaN of its width when it has none."""
    return a[0] if len(a) else np.full(a.shape[1:], np.nan)


def last(a: np.ndarray):
    """The last record of a series, NaN of its width when it has none."""
    return a[-1] if len(a) else np.full(a.shape[1:], np.nan)


def peak(a: np.ndarray) -> float:
    """max |a| over every record, NaN when there is none."""
    return float(np.abs(a).max()) if a.size else math.nan
