"""The current gain of the voltage law: the bound the composite Lyapunov function V_e needs (docs/electric.md §4).

Along the electric loop ((E10), (E11))

    V̇_e = W_y(y) − [ξ; e]ᵀ [[Kd, −M/2], [−Mᵀ/2, K_i]] [ξ; e] + ξᵀ M s,      M = R2ᵀ B N k_t,

so the cross term ξᵀ M e of the torque error is dominated when K_i > ¼ λ_max(Mᵀ Kd⁻¹ M) (E12) (Schur
complement of the middle matrix).  :func:`current_gain_bound` computes that bound at a configuration;
:func:`resolve_current_loop` gives a current loop without a current gain :data:`CURRENT_GAIN_MARGIN` times
the largest bound along the reference, and warns when a given gain is below it.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from ..errors import NonholoWarning
from ..motors import CurrentLoop

__all__ = ["CURRENT_GAIN_MARGIN", "current_gain_bound", "reference_gain_bound", "resolve_current_loop"]

#: The default current gain K_i as a multiple of :func:`current_gain_bound` (the largest along the reference).
CURRENT_GAIN_MARGIN = 2.0

#: Instants (s) of the reference at which the bound is evaluated for the default gain.
BOUND_SAMPLES = np.linspace(0.0, 1.0, 11)


def current_gain_bound(model, transform, damping: np.ndarray, loop: CurrentLoop, q) -> float:
    """¼ λ_max(Mᵀ Kd⁻¹ M) at q (V/A), M = R2ᵀ B diag(N k_t), Kd = R2ᵀ K_e R2: the least K_i for which V̇_e ≤ W_y(y) + ξᵀ M s.

    Parameters
    ----------
    model : MechanicalModel
        The controller's model (B(q)).
    transform : ChainedTransform
        The chained transform (R2(q)).
    damping : ndarray, shape (n, n)
        K_e of the torque law.
    loop : CurrentLoop
        The current loop (its nominal N k_t).
    q : array_like, shape (n,)
        Configuration.
    """
    q = np.asarray(q, dtype=float)
    R2 = np.asarray(transform.velocity_matrix(q), dtype=float)
    M = R2.T @ np.asarray(model.input_matrix(q), dtype=float) * loop.torque_per_ampere(model.n_inputs)
    Kd = R2.T @ damping @ R2
    Kd = 0.5 * (Kd + Kd.T)
    return 0.25 * float(np.linalg.eigvalsh(M.T @ np.linalg.solve(Kd, M)).max())


def reference_gain_bound(model, transform, reference, damping: np.ndarray, loop: CurrentLoop) -> float:
    """The largest :func:`current_gain_bound` on q_d(t) at the instants :data:`BOUND_SAMPLES` (V/A)."""
    return max(current_gain_bound(model, transform, damping, loop, reference.sample(float(t)).q) for t in BOUND_SAMPLES)


def resolve_current_loop(model, transform, reference, damping: np.ndarray, loop: CurrentLoop) -> CurrentLoop:
    """``loop`` with its current gain: :data:`CURRENT_GAIN_MARGIN` × the largest bound on q_d([0, 1 s]) when None.

    A given gain below the bound is kept, with a :class:`~nonholo.errors.NonholoWarning` (V_e need not decrease).
    """
    bound = reference_gain_bound(model, transform, reference, damping, loop)
    if loop.current_gain is None:
        return dataclasses.replace(loop, current_gain=CURRENT_GAIN_MARGIN * bound)
    low = min(loop.gains(model.n_inputs))
    if low <= bound:
        warnings.warn(
            f"CurrentLoop.current_gain {low:.3g} V/A is not above the bound {bound:.3g} V/A = ¼ λ_max(Mᵀ Kd⁻¹ M) along the reference: "
            "the torque error is not dominated and V_e need not decrease (docs/electric.md §4); leave current_gain=None "
            f"for {CURRENT_GAIN_MARGIN:g} × the bound",
            NonholoWarning,
            stacklevel=3,
        )
    return loop
