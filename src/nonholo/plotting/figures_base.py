"""Helpers shared by the figures of a simulation (:mod:`nonholo.plotting.figures`)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg", force=False)
import numpy as np

from .style import (
    grid,
    mark_events,
    names_of,
    pretty,
)


def _positive(a: np.ndarray) -> np.ndarray:
    """|a| with exact zeros left out (NaN) so that a log axis shows the decay and no false floor."""
    a = np.abs(np.asarray(a, dtype=float))
    return np.where(a > 0, a, np.nan)


def _time_axis(ax, res, *, log=False) -> None:
    mark_events(ax, res)
    grid(ax, log)


def _input_labels(res) -> list[str]:
    return [pretty(n) for n in names_of(res, "tau", res.current.shape[1])]


def _true_values(res):
    """The true parameters (p,), and after the payload (or None), from the case summary."""
    cs = res.case_summary or {}
    true = cs.get("true_parameters")
    after = (cs.get("payload") or {}).get("true_parameters_after")
    return (None if true is None else np.asarray(true, dtype=float)), (None if after is None else np.asarray(after, dtype=float))
