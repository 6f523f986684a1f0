"""The supremum of ``T`` for which (18)–(19) admit a gain, bracketed without an LMI solver.

Without a bound on ``‖K‖``, LMI (19) is exact for state feedback: it is
feasible at ``T`` iff some ``K`` makes ``A_α = A + BK + αI`` Hurwitz with
``‖(sI - A_α)^{-1} E‖_∞ < 1/T`` (bounded-real lemma, (18) ⇔ (19)).  So

    sup T = 1 / inf_K ‖(sI - A - BK - αI)^{-1} E‖_∞,

which interior-point solvers approach only as ``‖K‖ → ∞`` and fail near
(the failure distance depends on the solver's version).  This module
computes the supremum by a regular H∞ problem instead.

In (16)–(17) the input acts on ``y2`` alone and the disturbance ``E w``
enters ``ξ = (y3, …, yn)`` alone, and the output ``F Y / T`` is all of
``Y = (y2, ξ)``.  With ``v = y2`` as the control, every ``K`` is a dynamic
state feedback (its state is ``y2``) of the reduced plant

    ξ' = (A_r + αI) ξ + B_r v + w,   z = (v, ξ),
    A_r = D·(subdiagonal),   B_r = D e1,

a full-information H∞ problem with ``D12 = e1`` for which no dynamic
controller beats the static one: level ``γ`` is achievable iff

    (A_r + αI)ᵀX + X (A_r + αI) + X (I/γ² - B_r B_rᵀ) X + I = 0

has a stabilising solution ``X >= 0`` (Doyle, Glover, Khargonekar & Francis
1989).  Bisection on ``γ`` with this Hamiltonian test gives ``γ_lo`` (not
achievable: no gain certifies ``T >= 1/γ_lo``, the *upper* end) and
``γ_hi`` (achievable).  The *lower* end is certified by an explicit gain:
``y2`` tracks the central reduced law ``v = c ξ`` (``c = -B_rᵀX``) with high
gain ``k``, ``K = [-(k + α), k c]``, whose own limit
``T_K = 1/‖(sI - A_α)^{-1} E‖_∞`` is checked independently by
:func:`~nonholo.synthesis.certificate.verify_gain` (Bruinsma–Steinbuch H∞
norm and a bounded-real Riccati certificate of (18)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .certificate import GainCertificate, verify_gain

__all__ = ["UncertaintySupremum", "uncertainty_supremum"]

#: The γ bisection stops at a relative bracket of this width.
_GAMMA_RTOL = 1e-12
#: Central gains are built at ``γ_hi (1 + margin)`` for each margin in turn, with the tracking gain
#: ``k (1 + Σ|c|)`` for each ``k``: a larger ``k`` brings ``T_K`` closer to the supremum (the gap is
#: about ``1/k``) until the closed loop is too stiff for the H∞ iteration.
_CENTRAL_MARGINS = (2e-3, 2e-4, 2e-5)
_TRACKING_GAINS = (1.0, 1e1, 1e2, 1e3, 1e4)
#: The certificate of a gain is sought at ``T_K (1 - δ)`` for each ``δ`` in turn (``P`` is singular at ``T_K``).
_BACKOFFS = (1e-7, 1e-6, 1e-5, 1e-4, 1e-3)


@dataclass(frozen=True)
class UncertaintySupremum:
    """A certified bracket ``lower <= sup T <= upper`` of the uncertainty bound of (18)–(19).

    Attributes
    ----------
    lower : float
        Largest ``T`` certified by :attr:`certificate` (``verify_gain`` of :attr:`K` at ``T = lower``).
    upper : float
        ``min(1/γ_lo, |D|)``: no gain makes (18) hold at ``T >= upper`` (``γ_lo`` fails the
        Hamiltonian test of the reduced H∞ problem; ``|D|`` is Assumption 1).
    K : ndarray, shape (1, n-1)
        The explicit high-gain law that certifies ``lower``.
    certificate : GainCertificate
        ``verify_gain(K, n, D, lower, decay_rate=α)``: admissible.
    n : int
    D : float
    decay_rate : float
    """

    lower: float
    upper: float
    K: np.ndarray
    certificate: GainCertificate
    n: int
    D: float
    decay_rate: float

    @property
    def width(self) -> float:
        """``upper - lower``, the uncertainty of the supremum."""
        return self.upper - self.lower


def uncertainty_supremum(n: int, D: float, *, decay_rate: float = 0.0, tol: float = 1e-3) -> UncertaintySupremum | None:
    """Bracket the supremum of ``T`` for which some ``K`` satisfies (18) (no gain bound).

    Parameters
    ----------
    n : int
        Chained-form dimension, ``>= 3`` (checked by the caller).
    D : float
        Nominal drift, nonzero.
    decay_rate : float, default 0
        ``α >= 0`` of ``A + BK + αI``.
    tol : float, default 1e-3
        Wanted width of the bracket: explicit gains are tried until ``upper - lower <= tol/2``.

    Returns
    -------
    UncertaintySupremum or None
        The certified bracket (its width may exceed ``tol/2`` if no explicit gain got closer);
        ``None`` if no level is achievable in ``[1e-6, 1e6]`` or no explicit gain is certified.
    """
    A_r, B_r = _reduced_plant(n, D, decay_rate)
    bracket = _gamma_bracket(A_r, B_r)
    if bracket is None:
        return None
    gamma_lo, gamma_hi = bracket
    upper = min(1.0 / gamma_lo, abs(D))
    best: UncertaintySupremum | None = None
    for margin in _CENTRAL_MARGINS:
        c = _central_gain(A_r, B_r, gamma_hi * (1.0 + margin))
        if c is None:
            continue
        for k in _TRACKING_GAINS:
            got = _certified(n, D, decay_rate, _tracking_gain(c, k, decay_rate), upper)
            if got is not None and (best is None or got.lower > best.lower):
                best = got
            if best is not None and upper - best.lower <= 0.5 * tol:
                return best
    return best


def _reduced_plant(n: int, D: float, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """``A_r + αI`` (n-2, n-2) and ``B_r`` (n-2, 1) of the reduced plant."""
    k = n - 2
    B_r = np.zeros((k, 1))
    B_r[0, 0] = D
    return D * np.eye(k, k=-1) + alpha * np.eye(k), B_r


def _riccati_solution(A_r: np.ndarray, B_r: np.ndarray, gamma: float) -> np.ndarray | None:
    """Stabilising ``X >= 0`` of the reduced H∞ Riccati equation at level ``γ``, or ``None``."""
    k = A_r.shape[0]
    H = np.block([[A_r, np.eye(k) / gamma**2 - B_r @ B_r.T], [-np.eye(k), -A_r.T]])
    ev = np.linalg.eigvals(H)
    if np.min(np.abs(ev.real)) <= 1e-10 * np.max(np.abs(ev)):
        return None  # eigenvalues on the imaginary axis: γ is not achievable
    _, Z, sdim = sla.schur(H, output="real", sort="lhp")
    X1, X2 = Z[:k, :k], Z[k:, :k]
    if sdim != k or np.linalg.cond(X1) > 1e10:
        return None
    X = np.linalg.solve(X1.T, X2.T).T
    X = 0.5 * (X + X.T)
    return X if np.min(np.linalg.eigvalsh(X)) >= 0.0 else None


def _gamma_bracket(A_r: np.ndarray, B_r: np.ndarray) -> tuple[float, float] | None:
    """``(γ_lo, γ_hi)``, not achievable and achievable, ``γ_hi/γ_lo - 1 <= 1e-12``; ``None`` if none in range."""
    lo, hi = 1e-6, 1e6
    if _riccati_solution(A_r, B_r, hi) is None:
        return None
    if _riccati_solution(A_r, B_r, lo) is not None:
        return lo, lo
    while hi / lo - 1.0 > _GAMMA_RTOL:
        mid = math.sqrt(lo * hi)
        if _riccati_solution(A_r, B_r, mid) is None:
            lo = mid
        else:
            hi = mid
    return lo, hi


def _central_gain(A_r: np.ndarray, B_r: np.ndarray, gamma: float) -> np.ndarray | None:
    """``c = -B_rᵀX`` (1, n-2), the central reduced law at level ``γ``."""
    X = _riccati_solution(A_r, B_r, gamma)
    return None if X is None else -(B_r.T @ X)


def _tracking_gain(c: np.ndarray, k: float, alpha: float) -> np.ndarray:
    """``K`` (1, n-1) of ``y2' + α y2 = k' (c ξ - y2)``, ``k' = k (1 + Σ|c|)``."""
    kk = k * (1.0 + float(np.abs(c).sum()))
    return np.hstack([[[-(kk + alpha)]], kk * c])


def _certified(n: int, D: float, alpha: float, K: np.ndarray, upper: float) -> UncertaintySupremum | None:
    """The bracket certified by ``K`` just below its own limit ``T_K`` (capped by ``upper``), or ``None``.

    At ``T_K`` itself (18) holds only with a singular ``P``, so the certificate is sought at
    ``T_K (1 - δ)`` for growing relative back-offs ``δ``.
    """
    probe = verify_gain(K, n, D, 0.5 * upper, decay_rate=alpha)
    if not probe.admissible:
        return None
    limit = min(probe.max_uncertainty, upper)
    for backoff in _BACKOFFS:
        t = limit * (1.0 - backoff)
        cert = verify_gain(K, n, D, t, decay_rate=alpha)
        if cert.admissible:
            return UncertaintySupremum(lower=t, upper=upper, K=cert.K, certificate=cert, n=n, D=D, decay_rate=alpha)
    return None
