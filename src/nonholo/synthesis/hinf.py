"""H-infinity norm of a stable LTI system, numpy/scipy only.

The norm is used to check the bounded-real condition behind the quadratic
stability test of Jin & Fu, Section III-B: the closed loop
``Ẏ = (A + BK + E Σ F) Y`` with ``‖Σ‖ <= 1`` is quadratically stable if and
only if ``A + BK`` is Hurwitz and ``‖F (sI - A - BK)^{-1} E‖_∞ < 1``
(equivalence of (18) with the bounded-real lemma).

The algorithm is the quadratically convergent level-set iteration of
Bruinsma & Steinbuch (1990) built on the Hamiltonian test of Boyd,
Balakrishnan & Kabamba (1989): ``γ > σ_max(D)`` is a singular value of
``G(jω)`` if and only if ``jω`` is an eigenvalue of the Hamiltonian matrix
``H(γ)``.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError, ShapeError, check_finite, check_shape

__all__ = ["hinf_norm", "spectral_abscissa", "sigma_max_at"]

#: B or C whose largest entry is beyond 2^±this is rescaled before the iteration (see :func:`hinf_norm`).
_EXTREME_EXPONENT = 64


def spectral_abscissa(A) -> float:
    """Largest real part of the eigenvalues of a square matrix.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Square matrix.

    Returns
    -------
    float
        ``max Re λ_i(A)``; ``A`` is Hurwitz iff the value is negative.
    """
    A = _as_square("A", A)
    if A.shape[0] == 0:
        return -np.inf
    return float(np.max(np.linalg.eigvals(A).real))


def sigma_max_at(A, B, C, D, omega: float) -> float:
    """Largest singular value of ``G(jω) = C (jωI - A)^{-1} B + D``.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    C : ndarray, shape (p, n)
    D : ndarray, shape (p, m)
    omega : float
        Frequency in rad/s.

    Returns
    -------
    float
        ``σ_max(G(jω))``.
    """
    n = A.shape[0]
    try:
        G = C @ np.linalg.solve(1j * omega * np.eye(n) - A, B) + D
    except np.linalg.LinAlgError:  # jω is an eigenvalue of A (to rounding): the gain is unbounded there
        return math.inf
    return float(np.linalg.norm(G, 2))


def _as_square(name: str, A) -> np.ndarray:
    arr = np.asarray(A, dtype=float)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise ShapeError(f"{name} has shape {arr.shape}, expected a square 2-D array (n, n)")
    return check_finite(name, arr)


def _hamiltonian(A, B, C, D, gamma: float) -> np.ndarray:
    """Hamiltonian ``H(γ)`` of Boyd, Balakrishnan & Kabamba (1989), shape (2n, 2n).

    With ``R = DᵀD - γ²I`` and ``S = DDᵀ - γ²I``::

        H(γ) = [[A - B R⁻¹ Dᵀ C,      -γ B R⁻¹ Bᵀ          ],
                [γ Cᵀ S⁻¹ C,          -Aᵀ + Cᵀ D R⁻¹ Bᵀ    ]]

    For ``γ > σ_max(D)``, ``jω`` is an eigenvalue of ``H(γ)`` iff ``γ`` is a
    singular value of ``G(jω)``.
    """
    m = B.shape[1]
    p = C.shape[0]
    R = D.T @ D - gamma**2 * np.eye(m)
    S = D @ D.T - gamma**2 * np.eye(p)
    RiDtC = np.linalg.solve(R, D.T @ C)
    RiBt = np.linalg.solve(R, B.T)
    H11 = A - B @ RiDtC
    H12 = -gamma * (B @ RiBt)
    H21 = gamma * (C.T @ np.linalg.solve(S, C))
    H22 = -A.T + C.T @ D @ RiBt
    return np.block([[H11, H12], [H21, H22]])


def hinf_norm(A, B, C, D=None, *, rtol: float = 1e-9, max_iter: int = 100) -> float:
    """H-infinity norm of ``G(s) = C (sI - A)^{-1} B + D`` for Hurwitz ``A``.

    Bruinsma–Steinbuch level-set iteration: start from a lower bound
    ``γ_lb`` (``σ_max`` at ``ω = 0``, ``ω = ∞``, at the pole frequencies and
    on a coarse logarithmic grid around them) and set
    ``γ = (1 + 2 rtol) γ_lb``.  The imaginary-axis eigenvalues ``jω_i`` of
    the Hamiltonian ``H(γ)`` mark where ``σ_max(G(jω))`` crosses ``γ``;
    evaluating ``σ_max`` at the crossings and at their (arithmetic and
    geometric) midpoints raises ``γ_lb``.  The iteration stops when ``H(γ)``
    has no imaginary-axis eigenvalues (or no evaluation raises ``γ_lb`` any
    more), and ``γ`` is returned.

    In the paper this gives the quantity ``‖F (sI - A - BK)^{-1} E‖_∞`` whose
    being below one is equivalent to the Riccati inequality (18).

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B : array_like, shape (n, m)
        Input matrix.
    C : array_like, shape (p, n)
        Output matrix.
    D : array_like, shape (p, m), optional
        Feed-through matrix; zero if omitted.
    rtol : float, default 1e-9
        Relative accuracy: the true norm ``g`` satisfies
        ``g <= result <= g (1 + 2 rtol)`` up to rounding.
    max_iter : int, default 100
        Maximum number of level-set iterations.

    Returns
    -------
    float
        The H-infinity norm, or ``inf`` if ``A`` is not Hurwitz
        (spectral abscissa ``>= 0``).

    Raises
    ------
    ShapeError
        If the matrices have inconsistent shapes.
    InputError
        If an entry is not finite or ``rtol`` is not positive.

    References
    ----------
    N. A. Bruinsma and M. Steinbuch, "A fast algorithm to compute the
    H∞-norm of a transfer function matrix", Systems & Control Letters 14
    (1990) 287–293.
    """
    A = _as_square("A", A)
    n = A.shape[0]
    Barr = np.asarray(B, dtype=float)
    if Barr.ndim == 1:
        Barr = Barr.reshape(n, 1) if Barr.size == n else Barr
    if Barr.ndim != 2:
        raise ShapeError(f"B has shape {Barr.shape}, expected ({n}, m)")
    B = check_finite("B", check_shape("B", Barr, (n, Barr.shape[1])))
    m = B.shape[1]
    Carr = np.asarray(C, dtype=float)
    if Carr.ndim == 1:
        Carr = Carr.reshape(1, n) if Carr.size == n else Carr
    if Carr.ndim != 2:
        raise ShapeError(f"C has shape {Carr.shape}, expected (p, {n})")
    C = check_finite("C", check_shape("C", Carr, (Carr.shape[0], n)))
    p = C.shape[0]
    if D is None:
        D = np.zeros((p, m))
    Darr = np.asarray(D, dtype=float)
    if Darr.ndim < 2 and Darr.size == p * m:
        Darr = Darr.reshape(p, m)
    D = check_finite("D", check_shape("D", Darr, (p, m)))
    if not (np.isfinite(rtol) and rtol > 0):
        raise InputError(f"rtol must be a positive finite number, got {rtol!r}")

    sigma_d = float(np.linalg.norm(D, 2)) if D.size else 0.0
    if n == 0 or m == 0 or p == 0:
        return sigma_d
    # ‖c C G b B‖ = c b ‖C G B‖: B or C of extreme size (e.g. a tiny F = T I) is scaled by a power of two (exact)
    # to entries of order one, so that γ² in the Hamiltonian neither underflows (a singular R) nor overflows.
    b_exp = _binary_exponent(B)
    c_exp = _binary_exponent(C)
    if max(abs(b_exp), abs(c_exp)) > _EXTREME_EXPONENT and not np.any(D):
        B, C = np.ldexp(B, -b_exp), np.ldexp(C, -c_exp)
        return float(np.ldexp(_hinf_norm_scaled(A, B, C, D, rtol, max_iter, sigma_d=0.0), b_exp + c_exp))
    return _hinf_norm_scaled(A, B, C, D, rtol, max_iter, sigma_d=sigma_d)


def _binary_exponent(M: np.ndarray) -> int:
    """``e`` with ``max |M| = f 2^e``, ``0.5 <= f < 1`` (0 for a zero matrix)."""
    peak = float(np.max(np.abs(M))) if M.size else 0.0
    return int(np.frexp(peak)[1]) if peak > 0 else 0


def _hinf_norm_scaled(A, B, C, D, rtol: float, max_iter: int, *, sigma_d: float) -> float:
    """The Bruinsma–Steinbuch iteration of :func:`hinf_norm` on checked, scaled data."""
    poles = np.linalg.eigvals(A)
    if np.max(poles.real) >= 0.0:
        return float("inf")
    if not np.any(B) or not np.any(C):
        return sigma_d

    # Initial lower bound: ω = ∞ (σ(D)), ω = 0 and the pole frequencies.
    # A coarse log grid around the pole moduli keeps the first level away
    # from σ(D), where H(γ) is ill-conditioned (R nearly singular).
    freqs = {0.0}
    for lam in poles:
        freqs.add(float(abs(lam)))
        freqs.add(float(abs(lam.imag)))
    mods = np.abs(poles)
    w_lo = max(float(np.min(mods)), 1e-12) * 1e-2
    w_hi = max(float(np.max(mods)), 1e-12) * 1e2
    freqs.update(float(w) for w in np.geomspace(w_lo, w_hi, 41))
    gamma_lb = sigma_d
    for w in freqs:
        gamma_lb = max(gamma_lb, sigma_max_at(A, B, C, D, w))
    if gamma_lb <= 0.0:
        # Degenerate (e.g. G ≡ 0 through cancellations); probe a frequency grid.
        scale = max(1.0, float(np.max(np.abs(poles))))
        for w in np.logspace(-6, 6, 61) * scale:
            gamma_lb = max(gamma_lb, sigma_max_at(A, B, C, D, float(w)))
        if gamma_lb <= 0.0:
            return 0.0

    if not math.isfinite(gamma_lb):  # a pole on the imaginary axis (to rounding): unbounded gain
        return math.inf
    gamma = gamma_lb * (1.0 + 2.0 * rtol)
    for _ in range(max_iter):
        gamma = gamma_lb * (1.0 + 2.0 * rtol)
        H = _hamiltonian(A, B, C, D, gamma)
        ev = np.linalg.eigvals(H)
        # Loose test for "on the imaginary axis": spurious candidates only
        # cost extra evaluations, missed ones would break the upper bound.
        h_scale = max(1.0, float(np.linalg.norm(H, 1)))
        on_axis = np.abs(ev.real) <= 1e-6 * np.maximum(np.abs(ev), h_scale * 1e-3)
        omegas = np.unique(np.round(np.abs(ev.imag[on_axis]), 14))
        if omegas.size == 0:
            return float(gamma)
        probe = list(omegas)
        # Also probe below the first and above the last crossing, in case a
        # crossing pair was lost to rounding.
        probe.extend([0.5 * omegas[0], 2.0 * omegas[-1], 10.0 * omegas[-1]])
        lo, hi = omegas[:-1], omegas[1:]
        probe.extend(0.5 * (lo + hi))
        # Geometric means matter when the crossings span decades.
        probe.extend(np.sqrt(lo[lo > 0] * hi[lo > 0]))
        new_lb = max(sigma_max_at(A, B, C, D, float(w)) for w in probe)
        if new_lb <= gamma:
            # Crossing candidates were spurious or at a tangency: converged.
            return float(gamma)
        gamma_lb = new_lb
    return float(gamma_lb * (1.0 + 2.0 * rtol))
