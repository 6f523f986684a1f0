"""The series a case's blocks add to a result: their states in z and their record columns, with units and labels."""

from __future__ import annotations

import numpy as np

from ..loop.assemble import block_declarations, loop_structure, pack_parameters
from ..loop.binding import PythonBinding
from ..sensors import ForceSensor

__all__ = ["block_series", "initial_block_states"]


def initial_block_states(case, z0: np.ndarray) -> np.ndarray:
    """z(0) with the blocks' states as their kernels at the ``initial`` hook set them from (q(0), q̇(0)) (``z0`` holds
    their declared initial values; unchanged without such a kernel)."""
    if not any(h == "initial" for d in block_declarations(case) for h, _ in d.kernels):
        return z0
    sensor = ForceSensor()
    st = loop_structure(case.plant, case.controller, sensor, case.conditions, case.blocks)
    cfg = pack_parameters(st, case.plant, case.controller, sensor, case.plant_stabilization, case.conditions, case.drive, case.blocks)
    z = np.array(z0, dtype=float)
    PythonBinding.of(st).hk_initial(np.asarray(case.initial.q, float), np.asarray(case.initial.dq, float), cfg, z)
    return z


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
