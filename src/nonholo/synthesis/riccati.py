"""The bounded-real Riccati certificate of (18): the stabilising P of (A+BK)ᵀP + P(A+BK) + P E Eᵀ P + FᵀF = −εI.

Jin & Fu, Section III-B; used by :func:`nonholo.synthesis.verify_gain` when no P is given.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg as sla

from ..errors import InputError, SynthesisError
from .hinf import hinf_norm

__all__ = ["riccati_certificate"]


def riccati_certificate(A_cl, E, F, *, gamma: float | None = None) -> np.ndarray:
    """Certificate ``P > 0`` of (18) from a bounded-real Riccati equation.

    Solves ``A_clᵀP + P A_cl + P E Eᵀ P + FᵀF + εI = 0`` for its stabilising
    solution (``A_cl + E Eᵀ P`` Hurwitz) with ``scipy.linalg.solve_continuous_are``
    (``R = -I``), falling back to the stable invariant subspace of the
    Hamiltonian ``[[A_cl, EEᵀ], [-(FᵀF + εI), -A_clᵀ]]``.  ``ε`` is chosen so
    that ``‖(FᵀF + εI)^{1/2} (sI - A_cl)^{-1} E‖_∞ = (1 + γ)/2`` with
    ``γ = ‖F (sI - A_cl)^{-1} E‖_∞ < 1``; then (18) holds with residual
    ``-ε``.  ``F`` must be a multiple of the identity (``F = T I``).

    Parameters
    ----------
    A_cl : ndarray, shape (m, m)
        Hurwitz closed-loop matrix.
    E : ndarray, shape (m, q)
    F : ndarray, shape (m, m)
        ``T I``.
    gamma : float, optional
        Precomputed ``‖F (sI - A_cl)^{-1} E‖_∞``.

    Returns
    -------
    ndarray, shape (m, m)
        Symmetric ``P``.

    Raises
    ------
    InputError
        ``F`` is not a multiple of the identity.
    SynthesisError
        If ``γ >= 1`` or the Riccati equation cannot be solved.
    """
    A_cl = np.asarray(A_cl, float)
    E = np.asarray(E, float)
    F = np.asarray(F, float)
    m = A_cl.shape[0]
    t = float(F[0, 0])
    if not np.allclose(F, t * np.eye(m)):
        raise InputError("riccati_certificate expects F = T I")
    if gamma is None:
        gamma = hinf_norm(A_cl, E, F)
    if not gamma < 1.0:
        raise SynthesisError(f"no certificate of (18): ||F(sI-A-BK)^-1 E||_inf = {gamma} >= 1")
    Q = _riccati_weight(gamma, t) * np.eye(m)
    P = _care_solution(A_cl, E, Q)
    if P is None:
        P = _hamiltonian_stable_solution(A_cl, E @ E.T, Q)
    return 0.5 * (P + P.T)


def _riccati_weight(gamma: float, t: float) -> float:
    """``q = T² + ε`` with ``‖√q (sI - A_cl)^{-1} E‖_∞ = (1 + γ)/2`` (``γ`` for weight ``T``)."""
    rho = 0.5 * (1.0 + gamma)
    return (rho * t / gamma) ** 2 if gamma > 0 else t**2 + 1.0


def _care_solution(A_cl: np.ndarray, E: np.ndarray, Q: np.ndarray) -> np.ndarray | None:
    """Stabilising ``P`` of ``A_clᵀP + P A_cl + P E Eᵀ P + Q = 0`` by scipy (``R = -I``); ``None`` on failure."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            P = sla.solve_continuous_are(A_cl, E, Q, -np.eye(E.shape[1]))
    except (np.linalg.LinAlgError, ValueError):
        return None
    return P if np.all(np.isfinite(P)) else None


def _hamiltonian_stable_solution(A_cl: np.ndarray, G: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """``P = U2 U1^{-1}`` from the stable invariant subspace of ``[[A_cl, G], [-Q, -A_clᵀ]]``, shape (m, m)."""
    m = A_cl.shape[0]
    H = np.block([[A_cl, G], [-Q, -A_cl.T]])
    try:
        _, Z, sdim = sla.schur(H, output="real", sort="lhp")
        if sdim != m:
            raise np.linalg.LinAlgError("stable subspace has wrong dimension")
        U1, U2 = Z[:m, :m], Z[m:, :m]
        return np.linalg.solve(U1.T, U2.T).T
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SynthesisError(f"bounded-real Riccati equation not solvable: {exc}") from exc
