"""The chained-form tracking-error system (16)–(17) and the numpy block matrix of LMI (19).

Jin & Fu, "Adaptive tracking control of a class of mechanical systems",
Section III-B.  With the chained-form tracking error ``Y = (y2, ..., yn)``,
``Y ∈ R^{n-1}``, the error dynamics are::

    Ẏ = (A + E Σ(t) F) Y + B (u2 - u2d),                      (16)–(17)

``A = D · (first subdiagonal)``, ``B = e1``, ``E = first subdiagonal of
ones``, ``F = T I`` and ``Σ(t) = (d(t) - D)/T · I`` with ``|Σ| <= 1``
(Assumption 1: ``|D| > T > 0``, ``|d(t) - D| < T``, ``d = u1d``).  The
controller ``u2 = u2d + K Y`` makes the error quadratically stable iff there
is ``P > 0`` with::

    (A+BK)ᵀP + P(A+BK) + P E Eᵀ P + FᵀF < 0                  (18)

equivalently ``A + BK`` Hurwitz and ``‖F (sI - A - BK)^{-1} E‖_∞ < 1``.
With ``X = P^{-1}`` and ``W = K X``, (18) is the LMI::

    [[A X + X Aᵀ + B W + Wᵀ Bᵀ,  E,   X Fᵀ],
     [Eᵀ,                        -I,   0  ],
     [F X,                        0,  -I  ]]  < 0,   X > 0    (19)

and ``K = W X^{-1}``.  A decay rate ``α`` replaces ``A + BK`` by
``A + BK + αI`` (adds ``2αX`` to the (1,1) block), which guarantees
``V = YᵀPY`` decays at least like ``e^{-2αt}``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import check_finite, check_shape
from .validation import check_assumption1, check_dimension, check_gain_shape, readonly_copy

__all__ = ["PAPER_GAIN", "ChainedErrorSystem", "chained_error_matrices", "lmi19_matrix"]

#: The gain reported in the paper for ``n = 3``, ``D = 1`` (Section IV), shape (1, 2).
PAPER_GAIN = np.array([[-1.1388, -1.5583]])
PAPER_GAIN.setflags(write=False)


@dataclass(frozen=True)
class ChainedErrorSystem:
    """Matrices of the chained-form tracking-error dynamics (16)–(17).

    ``Ẏ = (A + E Σ(t) F) Y + B (u2 - u2d)`` with ``Y ∈ R^{n-1}``.

    Attributes
    ----------
    n : int
        Dimension of the chained form (``n >= 3``).
    D : float
        Nominal value of ``d(t) = u1d(t)``.
    T : float
        Uncertainty bound, ``|d(t) - D| < T < |D|`` (Assumption 1).
    A : ndarray, shape (n-1, n-1)
        ``D`` on the first subdiagonal (``A[i+1, i] = D``), zero elsewhere.
    B : ndarray, shape (n-1, 1)
        First unit vector ``e1``.
    E : ndarray, shape (n-1, n-1)
        Ones on the first subdiagonal.
    F : ndarray, shape (n-1, n-1)
        ``T I``.

    All arrays are read-only.
    """

    n: int
    D: float
    T: float
    A: np.ndarray = field(repr=False)
    B: np.ndarray = field(repr=False)
    E: np.ndarray = field(repr=False)
    F: np.ndarray = field(repr=False)

    @property
    def m(self) -> int:
        """Dimension ``n - 1`` of the error state ``Y``."""
        return self.n - 1

    def closed_loop(self, K) -> np.ndarray:
        """``A + B K`` for ``K`` of shape (n-1,) or (1, n-1); shape (n-1, n-1)."""
        return self.A + self.B @ check_gain_shape(K, self.n)

    def uncertain_matrix(self, d: float) -> np.ndarray:
        """``A + E Σ F`` for a drift value ``d`` (``Σ = (d - D)/T``), shape (n-1, n-1)."""
        sigma = (float(d) - self.D) / self.T
        return self.A + sigma * (self.E @ self.F)


def chained_error_matrices(n: int, D: float, T: float) -> ChainedErrorSystem:
    """Build ``A, B, E, F`` of the error dynamics (16)–(17).

    Parameters
    ----------
    n : int
        Chained-form dimension, ``n >= 3``; the error has ``n - 1`` states.
    D : float
        Nominal drift (``d(t) = u1d(t)`` with ``|d(t) - D| < T``).
    T : float
        Uncertainty bound with ``0 < T < |D|`` (Assumption 1).

    Returns
    -------
    ChainedErrorSystem
        Frozen dataclass with read-only ``A (n-1, n-1)``, ``B (n-1, 1)``,
        ``E (n-1, n-1)``, ``F (n-1, n-1)``.

    Raises
    ------
    InputError
        ``n`` not an integer >= 3, ``T <= 0`` or non-finite values.
    AssumptionError
        ``|D| <= T`` (Assumption 1 violated).
    """
    n = check_dimension(n)
    D, T = check_assumption1(D, T)
    m = n - 1
    sub = np.eye(m, k=-1)
    B = np.zeros((m, 1))
    B[0, 0] = 1.0
    return ChainedErrorSystem(
        n=n,
        D=D,
        T=T,
        A=readonly_copy(D * sub),
        B=readonly_copy(B),
        E=readonly_copy(sub),
        F=readonly_copy(T * np.eye(m)),
    )


def lmi19_matrix(system: ChainedErrorSystem, X, W, decay_rate: float = 0.0) -> np.ndarray:
    """The block matrix of LMI (19) at ``X, W`` (numpy), shape (3(n-1), 3(n-1)).

    ``[[AX + XAᵀ + BW + WᵀBᵀ + 2αX, E, XFᵀ], [Eᵀ, -I, 0], [FX, 0, -I]]``;
    (19) holds iff this matrix is negative definite and ``X > 0``.

    Parameters
    ----------
    system : ChainedErrorSystem
    X : array_like, shape (n-1, n-1)
        Symmetric positive definite ``P^{-1}``.
    W : array_like, shape (1, n-1) or (n-1,)
        ``K X``.
    decay_rate : float, default 0
        ``α`` of the shifted LMI.

    Returns
    -------
    ndarray, shape (3(n-1), 3(n-1))
        The symmetric part of the block matrix.
    """
    m = system.m
    X = check_finite("X", check_shape("X", X, (m, m)))
    W = check_gain_shape(W, system.n, name="W")
    A, B, E, F = system.A, system.B, system.E, system.F
    I = np.eye(m)
    Z = np.zeros((m, m))
    M11 = A @ X + X @ A.T + B @ W + W.T @ B.T + 2.0 * decay_rate * X
    M = np.block([[M11, E, X @ F.T], [E.T, -I, Z], [F @ X, Z, -I]])
    return 0.5 * (M + M.T)
