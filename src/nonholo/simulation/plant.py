"""Python faces of the plant and loop kernels: the constrained dynamics and one closed-loop evaluation.

The true plant (1)–(2) is the loop kernel :func:`nonholo.loop.plant.plant_accel`
(q̈ and λ solved jointly through the Schur complement S = J D⁻¹ Jᵀ)::

    [ D   −Jᵀ ] [ q̈ ]   [ Bτ − C q̇ − G          ]
    [ J    0  ] [ λ  ] = [ −J̇ q̇ − α J q̇ (opt.)  ]

These functions run that text as Python for one state.
"""

from __future__ import annotations

import types
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, check_shape
from ..loop import plant as loop_plant
from ..loop.assemble import stage_kernels
from ..loop.hooks import HOOKS, hook_flag
from ..loop.structure import ROLES, python_kernel
from ..sensors import ForceSensor
from .case import Case
from .executor import PythonExecutor

__all__ = ["constrained_dynamics", "force_sensitivity", "closed_loop_step", "LoopEvaluation"]


def _plant_binding(model, stabilization: float):
    kernels = stage_kernels(model, "pl", "plant model")
    pp = np.asarray(model.kernel_parameters(), dtype=float).ravel() if hasattr(model, "kernel_parameters") else np.zeros(0)
    pp = pp if pp.size else np.zeros(1)
    k = types.SimpleNamespace(
        N=model.n_coords,
        M=model.n_constraints,
        R=model.n_inputs,
        LPP=pp.size,
        O_PP=0,
        O_STAB=pp.size,
        **{hook_flag(hook): False for hook in HOOKS},  # the plant alone: no block acts
        **{f"pl_{name}": python_kernel(kernels[name]) for name in ROLES["pl"]},
    )
    return k, np.concatenate((pp, [float(stabilization)]))


def constrained_dynamics(model, q, dq, tau, stabilization: float = 0.0):
    """Accelerations and constraint force of a plant under τ.

    Parameters
    ----------
    model : MechanicalModel
        The plant.
    q, dq : array_like, shape (n,)
        Configuration and velocity.
    tau : array_like, shape (r,)
        Inputs.
    stabilization : float
        Baumgarte gain α ≥ 0 (1/s) on the velocity constraint.

    Returns
    -------
    ddq : ndarray, shape (n,)
        q̈.
    lam : ndarray, shape (m,)
        λ, the constraint force (N).
    """
    k, cfg = _plant_binding(model, stabilization)
    ddq, lam = np.empty(model.n_coords), np.empty(model.n_constraints)
    loop_plant.plant_accel(
        k,
        0.0,
        check_shape("q", q, (model.n_coords,)),
        check_shape("dq", dq, (model.n_coords,)),
        check_shape("tau", tau, (model.n_inputs,)),
        cfg,
        ddq,
        lam,
    )
    return ddq, lam


def force_sensitivity(model, q) -> np.ndarray:
    """∂λ/∂τ = −(J D⁻¹ Jᵀ)⁻¹ J D⁻¹ B, shape (m, r); zero when λ is not assignable."""
    k, cfg = _plant_binding(model, 0.0)
    n, m, r = model.n_coords, model.n_constraints, model.n_inputs
    q = check_shape("q", q, (n,))
    Dl, Di, J, DiJt = np.empty((n, n)), np.empty(n), np.empty((m, n)), np.empty((n, m))
    Sl, Si, hv, rb, Bp = np.empty((m, m)), np.empty(m), np.empty(n), np.empty(m), np.empty((n, r))
    loop_plant.plant_prepare(k, q, np.zeros(n), cfg[:-1], 0.0, Dl, Di, J, DiJt, Sl, Si, hv, rb, Bp)
    sens = np.empty((m, r))
    loop_plant.force_sensitivity(k, Dl, Di, J, Sl, Si, Bp, sens)
    return sens


@dataclass(frozen=True)
class LoopEvaluation:
    """One evaluation of the continuous closed loop (the recorder's row).

    Attributes
    ----------
    tau : ndarray (r,)
    ddq : ndarray (n,)
    lam, lam_command, lam_desired : ndarray (m,)
    beta_rate : ndarray (p,)
    y : ndarray (n,)
    xi : ndarray (2,)
    V : float
    q_desired, x_desired : ndarray (n,)
    """

    tau: np.ndarray
    ddq: np.ndarray
    lam: np.ndarray
    lam_command: np.ndarray
    lam_desired: np.ndarray
    beta_rate: np.ndarray
    y: np.ndarray
    xi: np.ndarray
    V: float
    q_desired: np.ndarray
    x_desired: np.ndarray


def _executor(case: Case, force_sensor) -> PythonExecutor:
    sensor = ForceSensor() if force_sensor is None else force_sensor
    key = ("python-executor", sensor)
    if key not in case.memo:
        case.memo[key] = PythonExecutor(case, sensor)
    return case.memo[key]


def closed_loop_step(case: Case, t: float, q, dq, beta_hat, force_sensor: ForceSensor | None = None) -> LoopEvaluation:
    """The closed loop of ``case`` at (t, q, q̇, β̂): control law, exact force loop and plant, run as Python."""
    if case.drive is not None:
        raise InputError(
            "closed_loop_step evaluates a torque-driven loop at (t, q, q̇, β̂); an electric case's state also holds "
            "(i, i_f, β̂_e): use nonholo.simulation.executor.PythonExecutor(case, ForceSensor()).outputs(ts, Z)"
        )
    ex = _executor(case, force_sensor)
    z = np.concatenate(
        (
            check_shape("q", q, (case.plant.n_coords,)),
            check_shape("dq", dq, (case.plant.n_coords,)),
            check_shape("beta_hat", beta_hat, (case.plant.n_params,)),
        )
    )
    out = ex.outputs(np.array([float(t)]), z.reshape(1, -1))
    return LoopEvaluation(
        tau=out["tau"][0],
        ddq=out["ddq"][0],
        lam=out["lam"][0],
        lam_command=out["lam_command"][0],
        lam_desired=out["lam_desired"][0],
        beta_rate=out["beta_rate"][0],
        y=out["y"][0],
        xi=out["xi"][0],
        V=float(out["V"][0]),
        q_desired=out["q_desired"][0],
        x_desired=out["x_desired"][0],
    )
