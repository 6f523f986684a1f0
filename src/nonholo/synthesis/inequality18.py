"""The residual of (18) at a given P, accepted only beyond a componentwise bound on its rounding error.

Jin & Fu, Section III-B: ``(A+BK)ᵀP + P(A+BK) + P E Eᵀ P + FᵀF < 0``.  The bound makes a certificate judged by
the accuracy of the arithmetic, not by the size of ``K`` or ``P``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["Inequality18Check", "check_inequality18"]

_EPS = np.finfo(float).eps
#: Safety factor on the componentwise rounding bound of the residual of (18).
_ROUNDING_SAFETY = 10.0
#: ``P`` counts as positive definite if ``λ_min(P) > _P_GUARD · eps · ‖P‖``.
_P_GUARD = 1e3


@dataclass(frozen=True)
class Inequality18Check:
    """(18) evaluated at a candidate ``P`` in floating point.

    Attributes
    ----------
    residual : float
        ``λ_max`` of the computed left side ``L`` of (18).
    residual_guard : float
        Bound on the error of ``residual`` due to rounding; (18) is certified
        if ``residual < -residual_guard``.
    p_min : float
        ``λ_min(P)``.
    p_guard : float
        ``P`` counts as positive definite if ``p_min > p_guard``
        (``1e3 · eps · ‖P‖_2``, i.e. ``cond(P) < 1/(1e3 eps)``).
    """

    residual: float
    residual_guard: float
    p_min: float
    p_guard: float

    @property
    def holds(self) -> bool:
        """``P > 0`` and (18) hold beyond rounding."""
        return self.p_min > self.p_guard and self.residual < -self.residual_guard

    def problems(self) -> list[str]:
        """The failed conditions, as messages (empty if :attr:`holds`)."""
        out = []
        if not self.p_min > self.p_guard:
            out.append(f"P is not positive definite (min eigenvalue {self.p_min:.6g})")
        if not self.residual < -self.residual_guard:
            out.append(
                f"(18) does not hold at P: max eigenvalue of its left side is {self.residual:.6g} (must be < {-self.residual_guard:.3g})"
            )
        return out


def check_inequality18(A_s, E, F, P) -> Inequality18Check:
    """Evaluate (18), ``A_sᵀP + P A_s + P E Eᵀ P + FᵀF < 0``, with a rigorous rounding guard.

    The left side ``L`` is computed in floating point.  Its componentwise
    error is at most ``γ_k (|A_s|ᵀ|P| + |P||A_s| + |P||EEᵀ||P| + |FᵀF|)``
    with ``γ_k = k eps / (1 - k eps)``, ``k = 2m + 4`` (Higham, *Accuracy
    and Stability of Numerical Algorithms*, §3.5), and the symmetric
    eigensolver adds at most about ``m eps ‖L‖_2``.  The guard is 10 times
    the sum (Frobenius norm of the componentwise bound).  Unlike a bound
    built from ``‖A_s‖ ‖P‖``, it is not inflated by large entries that do
    not meet in the products, so high-gain certificates are not rejected
    for their scaling alone.

    Parameters
    ----------
    A_s : ndarray, shape (m, m)
        Closed loop ``A + BK + αI``.
    E : ndarray, shape (m, q)
    F : ndarray, shape (m, m)
    P : ndarray, shape (m, m)
        Symmetric candidate certificate.

    Returns
    -------
    Inequality18Check

    Raises
    ------
    InputError
        The left side of (18) or its rounding bound overflows (entries of
        ``P`` or ``A_s`` far too large to be a certificate).
    """
    m = A_s.shape[0]
    G = E @ E.T
    with np.errstate(over="ignore", invalid="ignore"):
        FtF = F.T @ F
        L = A_s.T @ P + P @ A_s + P @ G @ P + FtF
        L = 0.5 * (L + L.T)
        aA, aP = np.abs(A_s), np.abs(P)
        bound = aA.T @ aP + aP @ aA + aP @ np.abs(G) @ aP + np.abs(FtF)
    if not (np.all(np.isfinite(L)) and np.all(np.isfinite(bound))):
        raise InputError(
            f"(18) cannot be evaluated in floating point: its left side overflows for max |P| = {float(np.max(np.abs(P))):.3g} "
            f"and max |A+BK| = {float(np.max(np.abs(A_s))):.3g}; a certificate P (and the gain K) must have entries of moderate size "
            "(P can be rescaled: (18) needs P E Eᵀ P of the order of FᵀF)"
        )
    eig_L = np.linalg.eigvalsh(L)
    k = 2 * m + 4
    gamma_k = k * _EPS / (1.0 - k * _EPS)
    guard = _ROUNDING_SAFETY * (gamma_k * float(np.linalg.norm(bound, "fro")) + m * _EPS * float(np.max(np.abs(eig_L))))
    eig_P = np.linalg.eigvalsh(P)
    nP = float(np.max(np.abs(eig_P)))
    return Inequality18Check(
        residual=float(eig_L[-1]),
        residual_guard=guard,
        p_min=float(eig_P[0]),
        p_guard=_P_GUARD * _EPS * max(nP, 1e-300),
    )
