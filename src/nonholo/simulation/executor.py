"""Runs the loop kernels of a case: the Python executor (kernels interpreted) and the record layout.

An executor evaluates the single text of the closed loop (:mod:`nonholo.loop`)
for one case: ``derivative`` for an integrator, ``outputs`` for the recorder and
``zoh`` for the sampled-data loop.  :class:`PythonExecutor` runs the kernels
as Python; :class:`nonholo.compiled.CompiledCase` offers the same three
methods on the compiled module.  The backends above take either.
"""

from __future__ import annotations

import numpy as np

from ..loop import closed_loop as loop_closed
from ..loop import recorder as loop_recorder
from ..loop import sampled as loop_sampled
from ..loop.assemble import loop_structure, pack_parameters
from ..loop.binding import PythonBinding
from ..loop.structure import RESULT_FIELDS, LoopStructure
from .case import Case

__all__ = ["PythonExecutor", "RECORD_NAMES", "split_records", "RESULT_INDEX"]

#: Names of the recorded row blocks (Layout.row) in a SimulationResult.
RECORD_NAMES = {
    "TAU": "tau",
    "LAM": "lam",
    "LAMD": "lam_desired",
    "LAMC": "lam_command",
    "Y": "y",
    "XI": "xi",
    "V": "V",
    "RES": "constraint_residual",
    "QD": "q_desired",
    "XD": "x_desired",
    "DDQ": "ddq",
    "RATE": "beta_rate",
    "VOLT": "voltage",
    "IREF": "current_reference",
    "VE": "V_e",
    "PHI": "regressor",
    "LNAT": "lam_natural",
}

#: Index of each field in the result vector of the integrators and the sampled loop.
RESULT_INDEX = {name: i for i, name in enumerate(RESULT_FIELDS)}


def split_records(st: LoopStructure, out: np.ndarray) -> dict:
    """The recorded matrix (N, NOUT) as named arrays (``tau``, ``lam``, …, ``V`` of shape (N,)).

    Without an electric drive ``voltage`` and ``current_reference`` are (N, 0) and ``V_e`` is ``V``
    (V_e of (E9) has no electrical part then).
    """
    res = {"block_records": {}}
    for key, (o, s) in st.layout.row.items():
        if "." in key:  # a block's record columns (<block>.<record>)
            res["block_records"][key] = out[:, o : o + s].copy()
        elif key in ("V", "VE"):
            res[RECORD_NAMES[key]] = out[:, o].copy() if s else None
        else:
            res[RECORD_NAMES[key]] = out[:, o : o + s].copy()
    if res["V_e"] is None:
        res["V_e"] = res["V"].copy()
    return res


class PythonExecutor:
    """The closed loop of ``case`` evaluated by running the loop kernels as Python.

    Parameters
    ----------
    case : Case
    force_sensor : ForceSensor
        The force sensor stage.
    """

    def __init__(self, case: Case, force_sensor) -> None:
        self.case = case
        ctrl = case.controller
        self.structure = loop_structure(case.plant, ctrl, force_sensor, case.conditions, case.blocks)
        self.cfg = pack_parameters(
            self.structure, case.plant, ctrl, force_sensor, case.plant_stabilization, case.conditions, case.drive, case.blocks
        )
        self.k = PythonBinding.of(self.structure)
        self.nz = self.k.NZ
        self.execution = "python"

    def derivative(self, t: float, z: np.ndarray, dz: np.ndarray, aux: np.ndarray) -> bool:
        """ż at (t, z) into dz (aux: the rhs aux row); False when not finite."""
        return bool(loop_closed.rhs(self.k, float(t), z, self.cfg, dz, aux))

    def outputs(self, ts, Z, tau=None) -> dict:
        """Every recorded quantity at (ts[i], Z[i]) (with the applied input ``tau`` (N, r) if given)."""
        ts = np.asarray(ts, dtype=float)
        out = np.zeros((len(ts), self.structure.layout.nout))
        Z = np.asarray(Z, dtype=float)
        if tau is None:
            loop_recorder.outputs_many(self.k, ts, Z, self.cfg, out)
        else:
            loop_recorder.held_outputs_many(self.k, ts, Z, self.cfg, np.asarray(tau, dtype=float), out)
        return split_records(self.structure, out)

    def zoh(self, n_steps, h, substeps, rec_every, bound, thr, lag, phase, z0, buf, rec_t, rec_z, rec_tau, rec_lamc, res, zf) -> int:
        """The sampled-data loop (see :func:`nonholo.loop.sampled.zoh`)."""
        return int(
            loop_sampled.zoh(
                self.k,
                int(n_steps),
                float(h),
                int(substeps),
                int(rec_every),
                float(bound),
                float(thr),
                int(lag),
                float(phase),
                np.asarray(z0, dtype=float),
                self.cfg,
                buf,
                rec_t,
                rec_z,
                rec_tau,
                rec_lamc,
                res,
                zf,
            )
        )
