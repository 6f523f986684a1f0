"""The series a case's blocks add to a result: their states in z and their record columns, with units and labels."""

from __future__ import annotations

import numpy as np

from ..loop.assemble import block_declarations

__all__ = ["block_series"]


def block_series(case, states: np.ndarray, records: dict) -> tuple[dict, dict]:
    """(series, names) of the active blocks: ``<block>.<name>`` → (N, size) for each state in z (from ``states``, its
    columns after the loop's own) and each record (from ``records``, the recorder's ``block_records``); names maps the
    same keys to ``{"kind", "units", "labels"}``."""
    series, names = {}, {}
    declared = block_declarations(case)
    o = states.shape[1] - sum(s["initial"].size for d in declared for s in d.states.values())
    for d in declared:
        for local, s in d.states.items():
            key, size = f"{d.name}.{local}", s["initial"].size
            series[key] = states[:, o : o + size].copy()
            names[key] = {"kind": "state", "units": list(s["units"]), "labels": list(s["labels"])}
            o += size
        for local, r in d.records.items():
            key = f"{d.name}.{local}"
            series[key] = np.asarray(records.get(key, np.zeros((states.shape[0], r["size"]))), dtype=float)
            names[key] = {"kind": "record", "units": list(r["units"]), "labels": list(r["labels"])}
    return series, names
