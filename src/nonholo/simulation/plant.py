"""The true constrained plant, eqs. (1)–(2).

At every evaluation q̈ and λ are solved jointly from the equations of motion
and the differentiated constraint (index-1 form):

    [ D   −Jᵀ ] [ q̈ ]   [ Bτ − C q̇ − G          ]
    [ J    0  ] [ λ  ] = [ −J̇ q̇ − α J q̇ (opt.)  ]

using the plant's own model, never the controller's.
"""

from __future__ import annotations

import numpy as np

from ..models.base import MechanicalModel

__all__ = ["constrained_dynamics", "force_sensitivity"]


def constrained_dynamics(model: MechanicalModel, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, stabilization: float = 0.0):
    """Accelerations and constraint force of the true plant.

    Parameters
    ----------
    model : MechanicalModel
        The plant.
    q, dq : ndarray, shape (n,)
        Configuration and velocity.
    tau : ndarray, shape (r,)
        Inputs.
    stabilization : float
        Baumgarte gain α ≥ 0 (1/s) on the velocity constraint; 0 is the exact
        index-1 model (the residual J q̇ is then only integration error).

    Returns
    -------
    ddq : ndarray, shape (n,)
        q̈.
    lam : ndarray, shape (m,)
        λ, the constraint force (N).
    """
    n, m = model.n, model.m
    D = model.mass_matrix(q)
    J = model.constraint_matrix(q)
    kkt = np.zeros((n + m, n + m))
    kkt[:n, :n] = D
    kkt[:n, n:] = -J.T
    kkt[n:, :n] = J
    rhs = np.empty(n + m)
    rhs[:n] = model.input_matrix(q) @ tau - model.coriolis_matrix(q, dq) @ dq - model.gravity(q)
    rhs[n:] = -model.constraint_drift(q, dq)
    if stabilization:
        rhs[n:] -= stabilization * (J @ dq)
    sol = np.linalg.solve(kkt, rhs)
    return sol[:n], sol[n:]


def force_sensitivity(model: MechanicalModel, q: np.ndarray) -> np.ndarray:
    """∂λ/∂τ = −(J D⁻¹ Jᵀ)⁻¹ J D⁻¹ B, shape (m, r); zero when λ is not assignable."""
    D = model.mass_matrix(q)
    J = model.constraint_matrix(q)
    DiJ = np.linalg.solve(D, J.T)
    DiB = np.linalg.solve(D, model.input_matrix(q))
    return -np.linalg.solve(J @ DiJ, J @ DiB)
