"""The records of a MuJoCo run and the result built from them."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import InputError
from ..results.simulation_result import SimulationResult
from ..sensors import ForceSensor
from ..simulation.executor import PythonExecutor
from ..simulation.options import ProgressOptions, SolverOptions, ZeroOrderHold
from ..simulation.records import build_result
from .mujoco_result import MujocoResult

__all__ = ["RunRecords", "progress_callback", "mujoco_result"]


def progress_callback(progress, t_final: float):
    """(callback or None, reporting interval in s)."""
    if progress is None:
        return None, t_final
    if isinstance(progress, ProgressOptions):
        return progress.callback, progress.every
    if not callable(progress):
        raise InputError(f"progress must be a callable (t, t_final) or a ProgressOptions, got {type(progress).__name__}")
    return progress, t_final / 100


class RunRecords:
    """Preallocated rows of a run (one per record instant)."""

    def __init__(self, capacity: int, p: int) -> None:
        self.n, self.steps = 0, 0
        self.t = np.empty(capacity)
        self.q, self.dq, self.beta, self.tau = (
            np.empty((capacity, 3)),
            np.empty((capacity, 3)),
            np.empty((capacity, p)),
            np.empty((capacity, 2)),
        )
        self.lam, self.lift = np.empty(capacity), np.empty(capacity)
        self.slip, self.normal, self.traction = np.empty((capacity, 2)), np.empty((capacity, 2)), np.empty((capacity, 2))

    def add(self, t, q, dq, beta, tau, lam, slip, normal, traction, lift) -> None:
        i = self.n
        self.t[i], self.q[i], self.dq[i], self.beta[i], self.tau[i] = t, q, dq, beta, tau
        self.lam[i], self.slip[i], self.normal[i], self.traction[i], self.lift[i] = lam, slip, normal, traction, lift
        self.n += 1

    def arrays(self) -> dict:
        names = ("t", "q", "dq", "beta", "tau", "lam", "slip", "normal", "traction", "lift")
        return {k: getattr(self, k)[: self.n].copy() for k in names}


def mujoco_result(case, rec, status, message, stats, t_final: float, control_rate: float) -> MujocoResult:
    """The run's :class:`MujocoResult` from its records (provenance of the plant still to add)."""
    arr = rec.arrays()
    N = arr["t"].size
    executor = PythonExecutor(case, ForceSensor())
    Z = np.hstack([arr["q"], arr["dq"], arr["beta"]])
    if Z.shape[1] != executor.nz:
        raise InputError(f"MujocoPlant drives torque inputs; the case's loop has {executor.nz} states, not (q, q̇, β̂)")
    applied = {"tau": arr["tau"], "lam_command": np.zeros((N, case.plant.n_constraints))}
    sampling = ZeroOrderHold(rate=float(control_rate))
    base = build_result(
        case,
        executor,
        arr["t"],
        Z,
        applied,
        status,
        message,
        stats,
        t_final=t_final,
        solver=SolverOptions(),
        sampling=sampling,
        force_sensor=None,
    )
    fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(SimulationResult) if f.init}
    fields["lam"] = arr["lam"].reshape(N, 1)
    result = MujocoResult(
        **fields,
        lam_model=base.lam,
        wheel_slip=arr["slip"],
        wheel_normal=arr["normal"],
        wheel_traction=arr["traction"],
        lift=arr["lift"],
    )
    return result
