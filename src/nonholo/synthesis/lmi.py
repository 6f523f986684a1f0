"""LMI synthesis and independent verification of the linear tracking gain.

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

Public functions
----------------
chained_error_matrices
    The matrices ``A, B, E, F`` of (16)–(17).
verify_gain, check_gain
    cvxpy-free certificate of a gain: eigenvalues, H∞ norm, a Riccati
    certificate ``P`` of (18) and the largest admissible uncertainty.
synthesize_gain
    Solve (19) with a well-posed objective (default: minimal ``‖K‖``).
max_feasible_uncertainty
    Largest ``T`` for which (19) is feasible (bisection).
lmi19_matrix
    The numpy block matrix of (19) at given ``X, W`` (for checks).
"""

from __future__ import annotations

import functools
import math
import numbers
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg as sla

from ..errors import (
    AssumptionError,
    InaccurateSolveWarning,
    InfeasibleError,
    InputError,
    ShapeError,
    SynthesisError,
    check_finite,
    check_shape,
)
from .hinf import hinf_norm

__all__ = [
    "ChainedErrorSystem",
    "GainCertificate",
    "SynthesisResult",
    "OBJECTIVES",
    "PAPER_GAIN",
    "chained_error_matrices",
    "lmi19_matrix",
    "riccati_certificate",
    "verify_gain",
    "check_gain",
    "synthesize_gain",
    "max_feasible_uncertainty",
]

#: Valid values of ``objective`` in :func:`synthesize_gain`.
OBJECTIVES = ("min_gain", "feasibility", "max_decay")

#: The gain reported in the paper for ``n = 3``, ``D = 1`` (Section IV).
PAPER_GAIN = np.array([[-1.1388, -1.5583]])
PAPER_GAIN.setflags(write=False)

_DEFAULT_DECAY_GAIN_BOUND = 10.0
_EPS = np.finfo(float).eps

_FEASIBLE = ("optimal", "optimal_inaccurate")
_INFEASIBLE = ("infeasible", "infeasible_inaccurate", "unbounded", "unbounded_inaccurate")


# --------------------------------------------------------------------------
# Input validation
# --------------------------------------------------------------------------
def _check_n(n) -> int:
    if isinstance(n, bool) or not isinstance(n, numbers.Integral):
        raise InputError(
            f"n must be an integer >= 3 (dimension of the chained form), got {n!r}"
        )
    if n < 3:
        raise InputError(
            f"n must be >= 3 (the chained-form error Y = (y2..yn) needs n-1 >= 2 "
            f"states), got n={n}"
        )
    return int(n)


def _check_scalar(name: str, value) -> float:
    if isinstance(value, bool):
        raise InputError(f"{name} must be a real number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {v}")
    return v


def _check_assumption1(D, T) -> tuple[float, float]:
    D = _check_scalar("D", D)
    T = _check_scalar("T", T)
    if T <= 0.0:
        raise InputError(
            f"T must be > 0 (bound of the uncertainty |d(t) - D| < T), got T={T}"
        )
    if not abs(D) > T:
        raise AssumptionError(
            f"Assumption 1 requires |D| > T > 0, got D={D}, T={T} (|D|={abs(D)}); "
            "choose the nominal drift D and the bound T with T < |D|"
        )
    return D, T


def _check_decay(decay_rate) -> float:
    if decay_rate is None:
        return 0.0
    a = _check_scalar("decay_rate", decay_rate)
    if a < 0.0:
        raise InputError(f"decay_rate must be >= 0, got {a}")
    return a


def _check_gain_bound(gain_bound) -> float | None:
    if gain_bound is None:
        return None
    g = _check_scalar("gain_bound", gain_bound)
    if g <= 0.0:
        raise InputError(f"gain_bound must be > 0 (a bound on ||K||_2), got {g}")
    return g


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


def _jsonable(x: Any) -> Any:
    """Plain-python, strict-JSON version of ``x`` (non-finite floats -> None)."""
    if x is None or isinstance(x, (bool, str)):
        return x
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, numbers.Integral):
        return int(x)
    if isinstance(x, numbers.Real):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, numbers.Complex):
        return {"real": _jsonable(x.real), "imag": _jsonable(x.imag)}
    if isinstance(x, np.ndarray):
        if np.iscomplexobj(x):
            return {"real": _jsonable(x.real), "imag": _jsonable(x.imag)}
        return [_jsonable(v) for v in x.tolist()] if x.ndim else _jsonable(x.item())
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    raise TypeError(f"cannot convert {type(x).__name__} to JSON")


# --------------------------------------------------------------------------
# The error system (16)–(17)
# --------------------------------------------------------------------------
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
        return self.A + self.B @ _check_gain_shape(K, self.n)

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
    n = _check_n(n)
    D, T = _check_assumption1(D, T)
    m = n - 1
    sub = np.eye(m, k=-1)
    B = np.zeros((m, 1))
    B[0, 0] = 1.0
    return ChainedErrorSystem(
        n=n,
        D=D,
        T=T,
        A=_readonly(D * sub),
        B=_readonly(B),
        E=_readonly(sub),
        F=_readonly(T * np.eye(m)),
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
    """
    m = system.m
    X = check_finite("X", check_shape("X", X, (m, m)))
    W = _check_gain_shape(W, system.n, name="W")
    A, B, E, F = system.A, system.B, system.E, system.F
    I = np.eye(m)
    M11 = A @ X + X @ A.T + B @ W + W.T @ B.T + 2.0 * decay_rate * X
    M = np.block([[M11, E, X @ F.T], [E.T, -I, np.zeros((m, m))], [F @ X, np.zeros((m, m)), -I]])
    return 0.5 * (M + M.T)


def _check_gain_shape(K, n: int, name: str = "K") -> np.ndarray:
    m = n - 1
    arr = np.asarray(K, dtype=float)
    if arr.shape == (m,):
        arr = arr.reshape(1, m)
    if arr.shape != (1, m):
        raise ShapeError(
            f"{name} has shape {arr.shape}, expected ({m},) or (1, {m}) for n={n} "
            f"(one gain per error state y2..y{n})"
        )
    return check_finite(name, arr)


# --------------------------------------------------------------------------
# Verification (no cvxpy)
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class GainCertificate:
    """cvxpy-free certificate that ``u2 = u2d + K Y`` satisfies (18).

    Attributes
    ----------
    K : ndarray, shape (1, n-1)
        The gain checked.
    P : ndarray, shape (n-1, n-1) or None
        Certificate of (18): given by the caller, or the stabilising solution
        of a bounded-real Riccati equation; ``None`` if no certificate exists
        (``K`` not admissible) or the Riccati solve failed.
    closed_loop_eigenvalues : ndarray, shape (n-1,), complex
        Eigenvalues of ``A + BK`` (not shifted by the decay rate).
    spectral_abscissa : float
        ``max Re λ(A + BK)``.
    hinf_norm : float
        ``‖F (sI - A_α)^{-1} E‖_∞`` with ``A_α = A + BK + αI`` (``inf`` if
        ``A_α`` is not Hurwitz).
    lmi_residual : float
        Largest eigenvalue of the left side of (18) at ``P`` (with ``A_α``);
        negative for a valid certificate, ``nan`` if ``P`` is ``None``.
    p_min_eigenvalue : float
        Smallest eigenvalue of ``P`` (``nan`` if ``P`` is ``None``).
    max_uncertainty : float
        Largest ``T`` for which ``K`` is admissible (with decay ``α``):
        ``1 / ‖(sI - A_α)^{-1} E‖_∞`` (since ``F = T I``); 0 if ``A_α`` is not
        Hurwitz.
    admissible : bool
        ``A_α`` Hurwitz, ``hinf_norm < 1 - tol``, ``P > 0`` and residual of
        (18) ``< 0`` (beyond a rounding guard).
    message : str
        Human-readable verdict naming any failed condition.
    n, D, T, decay_rate
        The data of the check.
    """

    K: np.ndarray
    P: np.ndarray | None
    closed_loop_eigenvalues: np.ndarray
    spectral_abscissa: float
    hinf_norm: float
    lmi_residual: float
    p_min_eigenvalue: float
    max_uncertainty: float
    admissible: bool
    message: str
    n: int = 0
    D: float = float("nan")
    T: float = float("nan")
    decay_rate: float = 0.0

    def __bool__(self) -> bool:  # pragma: no cover - convenience
        return bool(self.admissible)

    def to_dict(self) -> dict:
        """JSON-serialisable dictionary (lists/floats; non-finite -> ``None``;
        eigenvalues as ``{"real": [...], "imag": [...]}``)."""
        return _jsonable(
            {
                "K": self.K,
                "P": self.P,
                "closed_loop_eigenvalues": np.asarray(self.closed_loop_eigenvalues, complex),
                "spectral_abscissa": self.spectral_abscissa,
                "hinf_norm": self.hinf_norm,
                "lmi_residual": self.lmi_residual,
                "p_min_eigenvalue": self.p_min_eigenvalue,
                "max_uncertainty": self.max_uncertainty,
                "admissible": bool(self.admissible),
                "message": self.message,
                "n": self.n,
                "D": self.D,
                "T": self.T,
                "decay_rate": self.decay_rate,
            }
        )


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
        raise SynthesisError(
            f"no certificate of (18): ||F(sI-A-BK)^-1 E||_inf = {gamma} >= 1"
        )
    rho = 0.5 * (1.0 + gamma)
    q = (rho * t / gamma) ** 2 if gamma > 0 else t**2 + 1.0
    Q = q * np.eye(m)
    G = E @ E.T
    P = None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            P = sla.solve_continuous_are(A_cl, E, Q, -np.eye(E.shape[1]))
    except (np.linalg.LinAlgError, ValueError):
        P = None
    if P is None or not np.all(np.isfinite(P)):
        H = np.block([[A_cl, G], [-Q, -A_cl.T]])
        try:
            _, Z, sdim = sla.schur(H, output="real", sort="lhp")
            if sdim != m:
                raise np.linalg.LinAlgError("stable subspace has wrong dimension")
            U1, U2 = Z[:m, :m], Z[m:, :m]
            P = np.linalg.solve(U1.T, U2.T).T
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise SynthesisError(f"bounded-real Riccati equation not solvable: {exc}") from exc
    return 0.5 * (P + P.T)


def verify_gain(K, n: int, D: float, T: float, P=None, *, decay_rate: float = 0.0,
                tol: float = 1e-9) -> GainCertificate:
    """Independent (cvxpy-free) check that ``K`` satisfies (18).

    Computes the eigenvalues of ``A + BK``, the H∞ norm
    ``‖F (sI - A_α)^{-1} E‖_∞`` (``A_α = A + BK + αI``) by the
    Bruinsma–Steinbuch method, the residual of (18) at ``P``, ``λ_min(P)`` and
    ``max_uncertainty = 1/‖(sI - A_α)^{-1} E‖_∞``.  If ``P`` is ``None`` and
    ``K`` passes the frequency-domain test, a certificate ``P`` is computed
    from the bounded-real Riccati equation (:func:`riccati_certificate`).

    Parameters
    ----------
    K : array_like, shape (n-1,) or (1, n-1)
        Gain of ``u2 = u2d + K Y``.
    n : int
        Chained-form dimension (``>= 3``).
    D, T : float
        Nominal drift and uncertainty bound (Assumption 1: ``|D| > T > 0``).
    P : array_like, shape (n-1, n-1), optional
        Candidate certificate of (18) (e.g. ``X^{-1}`` from (19)).
    decay_rate : float, default 0
        ``α >= 0``; checks (18) for ``A + BK + αI``.
    tol : float, default 1e-9
        Required margin of the H∞ test: admissible needs ``hinf < 1 - tol``.
        The residual and ``λ_min(P)`` must be negative/positive beyond a
        rounding guard ``1e3·eps·scale``.

    Returns
    -------
    GainCertificate

    Raises
    ------
    ShapeError
        ``K`` or ``P`` has the wrong shape.
    InputError
        Non-finite entries, bad ``n``/``T``/``tol``, non-symmetric ``P``.
    AssumptionError
        ``|D| <= T``.
    """
    sysm = chained_error_matrices(n, D, T)
    m = sysm.m
    K = _check_gain_shape(K, sysm.n)
    alpha = _check_decay(decay_rate)
    tol = _check_scalar("tol", tol)
    if tol < 0:
        raise InputError(f"tol must be >= 0, got {tol}")
    user_P = P is not None
    if user_P:
        P = check_finite("P", check_shape("P", P, (m, m)))
        asym = float(np.max(np.abs(P - P.T)))
        if asym > 1e-8 * max(1.0, float(np.max(np.abs(P)))):
            raise InputError(f"P must be symmetric; max |P - Pᵀ| = {asym:.3g}")
        P = 0.5 * (P + P.T)

    A_cl = sysm.A + sysm.B @ K
    eig = np.linalg.eigvals(A_cl)
    abscissa = float(np.max(eig.real))
    A_s = A_cl + alpha * np.eye(m)
    shifted_abscissa = abscissa + alpha
    gamma = hinf_norm(A_s, sysm.E, sysm.F)
    max_unc = float(sysm.T / gamma) if np.isfinite(gamma) and gamma > 0 else (
        float("inf") if gamma == 0 else 0.0)

    problems: list[str] = []
    if not shifted_abscissa < 0.0:
        problems.append(
            f"A+BK{'+alpha*I' if alpha else ''} is not Hurwitz "
            f"(spectral abscissa {shifted_abscissa:.6g} >= 0)"
        )
    if not gamma < 1.0 - tol:
        problems.append(
            f"||F(sI-A_cl)^-1 E||_inf = {gamma:.6g} is not < 1 (K tolerates only "
            f"T < {max_unc:.6g}, requested T = {sysm.T:.6g})"
        )
    if not user_P and not problems:
        try:
            P = riccati_certificate(A_s, sysm.E, sysm.F, gamma=gamma)
        except SynthesisError as exc:
            problems.append(str(exc))
            P = None

    if P is not None:
        G = sysm.E @ sysm.E.T
        FtF = sysm.F.T @ sysm.F
        L = A_s.T @ P + P @ A_s + P @ G @ P + FtF
        L = 0.5 * (L + L.T)
        residual = float(np.max(np.linalg.eigvalsh(L)))
        p_min = float(np.min(np.linalg.eigvalsh(P)))
        nP = float(np.linalg.norm(P, 2))
        scale = (2.0 * float(np.linalg.norm(A_s, 2)) * nP
                 + nP**2 * float(np.linalg.norm(G, 2)) + float(np.linalg.norm(FtF, 2)))
        guard = 1e3 * _EPS * max(scale, 1.0)
        if not p_min > 1e3 * _EPS * max(nP, 1e-300):
            problems.append(f"P is not positive definite (min eigenvalue {p_min:.6g})")
        if not residual < -guard:
            problems.append(
                f"(18) does not hold at P: max eigenvalue of its left side is "
                f"{residual:.6g} (must be < {-guard:.3g})"
            )
    else:
        residual = float("nan")
        p_min = float("nan")

    admissible = not problems
    if admissible:
        message = (
            f"K is admissible for n={sysm.n}, D={sysm.D:g}, T={sysm.T:g}"
            + (f", decay rate {alpha:g}" if alpha else "")
            + f": Hurwitz (abscissa {abscissa:.4g}), ||F(sI-A_cl)^-1 E||_inf = "
            f"{gamma:.6g} < 1, (18) residual {residual:.3g} < 0 at "
            f"{'the given' if user_P else 'a Riccati'} P (min eig {p_min:.3g}); "
            f"tolerates T < {max_unc:.6g}"
        )
    else:
        message = "K is NOT admissible: " + "; ".join(problems)

    return GainCertificate(
        K=_readonly(K),
        P=None if P is None else _readonly(P),
        closed_loop_eigenvalues=np.array(eig),
        spectral_abscissa=abscissa,
        hinf_norm=float(gamma),
        lmi_residual=residual,
        p_min_eigenvalue=p_min,
        max_uncertainty=max_unc,
        admissible=admissible,
        message=message,
        n=sysm.n,
        D=sysm.D,
        T=sysm.T,
        decay_rate=alpha,
    )


def check_gain(K, n: int, D: float, T: float, *, decay_rate: float = 0.0) -> GainCertificate:
    """Check a user-given gain (e.g. :data:`PAPER_GAIN`); see :func:`verify_gain`.

    Parameters
    ----------
    K : array_like, shape (n-1,) or (1, n-1)
    n : int
    D, T : float
    decay_rate : float, default 0

    Returns
    -------
    GainCertificate
        With a Riccati certificate ``P`` when ``K`` is admissible.
    """
    return verify_gain(K, n, D, T, None, decay_rate=decay_rate)


# --------------------------------------------------------------------------
# cvxpy model of (19)
# --------------------------------------------------------------------------
class _Lmi19:
    """Parametrised (DPP) cvxpy problems built on LMI (19) for fixed ``n, D``.

    Instances are cached (:func:`_lmi19`) and mutated by each synthesis, so
    they are not thread-safe.

    Parameters ``T`` (uncertainty bound), ``alpha`` (decay rate), ``nu``
    (lower bound on ``X``) and ``g2`` (squared gain bound) can be changed
    without recompiling.  With ``S(μ) = [[μ, W], [Wᵀ, X]]``:

    ``feas``   find X, W with (19), X >= margin I.
    ``numax``  maximise ν s.t. (19), X >= ν I.
    ``mu``     minimise μ s.t. (19), X >= ν_p I, S(μ) >= 0  (ν_p parameter).
    ``gain``   maximise ν s.t. (19), X >= ν I, S(g2 ν) >= 0 (so ‖K‖² <= g2).
    """

    def __init__(self, n: int, D: float, margin: float):
        import cvxpy as cp

        self.cp = cp
        self.n, self.D, self.margin = n, D, margin
        m = n - 1
        self.m = m
        sub = np.eye(m, k=-1)
        A = D * sub
        B = np.zeros((m, 1))
        B[0, 0] = 1.0
        E = sub
        I = np.eye(m)
        Z = np.zeros((m, m))
        self.X = X = cp.Variable((m, m), symmetric=True, name="X")
        self.W = W = cp.Variable((1, m), name="W")
        self.nu = nu = cp.Variable(name="nu")
        self.mu = mu = cp.Variable(name="mu")
        self.T = T = cp.Parameter(nonneg=True, name="T", value=0.5 * abs(D))
        self.alpha = alpha = cp.Parameter(nonneg=True, name="alpha", value=0.0)
        self.nu_p = nu_p = cp.Parameter(nonneg=True, name="nu_p", value=margin)
        self.g2 = g2 = cp.Parameter(nonneg=True, name="g2", value=1.0)

        M11 = A @ X + X @ A.T + B @ W + W.T @ B.T + 2 * alpha * X
        TX = T * X
        M = cp.bmat([[M11, E, TX], [E.T, -I, Z], [TX, Z, -I]])
        Ms = 0.5 * (M + M.T)
        big = np.eye(3 * m)
        base = [Ms << -margin * big, X >> margin * I]
        # [[μ, W], [Wᵀ, X]] >= 0  <=>  K X Kᵀ = W X⁻¹ Wᵀ <= μ, and with X >= νI
        # this gives ‖K‖² <= μ/ν (never looser than ‖W‖/ν).
        def schur(top):
            S = cp.bmat([[cp.reshape(top, (1, 1), order="F"), W], [W.T, X]])
            return 0.5 * (S + S.T) >> 0

        self.problems = {
            "feas": cp.Problem(cp.Minimize(0), base),
            "numax": cp.Problem(cp.Maximize(nu), base + [X - nu * I >> 0]),
            "mu": cp.Problem(cp.Minimize(mu), base + [X - nu_p * I >> 0, schur(mu)]),
            "gain": cp.Problem(cp.Maximize(nu), base + [X - nu * I >> 0, schur(g2 * nu)]),
        }
        for name, prob in self.problems.items():
            if not prob.is_dpp():  # pragma: no cover - construction invariant
                raise SynthesisError(f"internal error: problem {name!r} is not DPP")

    def num_variables(self, kind: str) -> int:
        return int(self.problems[kind].size_metrics.num_scalar_variables)


@functools.lru_cache(maxsize=32)
def _lmi19(n: int, D: float, margin: float) -> _Lmi19:
    return _Lmi19(n, D, margin)


@dataclass
class _Candidate:
    K: np.ndarray
    X: np.ndarray
    W: np.ndarray
    P: np.ndarray
    status: str
    alpha: float
    T: float
    norm: float
    bound: float
    cert: GainCertificate | None = None


class _Session:
    """Bookkeeping of solves (count, time, solver, options) for one synthesis."""

    def __init__(self, model: _Lmi19, solver: str, solver_options: dict | None):
        self.model = model
        self.solver = solver
        self.options = dict(solver_options or {})
        self.n_solves = 0
        self.time = 0.0
        self.last_status = None

    def solve(self, kind: str) -> str:
        cp = self.model.cp
        prob = self.model.problems[kind]
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                prob.solve(solver=self.solver, **self.options)
            status = str(prob.status)
        except cp.error.SolverError as exc:
            status = f"solver_error ({exc})"
        finally:
            self.time += time.perf_counter() - t0
            self.n_solves += 1
        self.last_status = status
        return status

    def candidate(self, status: str, bound: float = float("nan")) -> _Candidate | None:
        """Extract ``K = W X^{-1}``, ``P = X^{-1}`` after a solve; None if unusable."""
        mdl = self.model
        if status not in _FEASIBLE or mdl.X.value is None or mdl.W.value is None:
            return None
        X = 0.5 * (mdl.X.value + mdl.X.value.T)
        W = np.asarray(mdl.W.value, float).reshape(1, mdl.m)
        if not (np.all(np.isfinite(X)) and np.all(np.isfinite(W))):
            return None
        try:
            c = np.linalg.cholesky(X)
        except np.linalg.LinAlgError:
            return None
        Xinv = sla.cho_solve((c, True), np.eye(mdl.m))
        P = 0.5 * (Xinv + Xinv.T)
        K = W @ P
        return _Candidate(K=K, X=X, W=W, P=P, status=status, alpha=float(mdl.alpha.value),
                          T=float(mdl.T.value), norm=float(np.linalg.norm(K)), bound=bound)

    def verified(self, cand: _Candidate | None) -> bool:
        if cand is None:
            return False
        if cand.cert is None:
            cand.cert = verify_gain(cand.K, self.model.n, self.model.D, cand.T, cand.P,
                                    decay_rate=cand.alpha)
        return cand.cert.admissible


def _infeasible_error(status: str, sess: _Session, kind: str, T: float,
                      gain_bound: float | None, decay: float) -> InfeasibleError:
    mdl = sess.model
    extra = ""
    if gain_bound is not None:
        extra += f", gain_bound={gain_bound:g}"
    if decay:
        extra += f", decay_rate={decay:g}"
    return InfeasibleError(
        f"LMI (19) is infeasible: solver {sess.solver} returned status '{status}' "
        f"for n={mdl.n} ({mdl.num_variables(kind)} scalar variables, LMI block of size "
        f"{3 * mdl.m}x{3 * mdl.m}), D={mdl.D:g}, T={T:g}{extra}. "
        "Hint: reduce T (the uncertainty bound of Assumption 1)"
        + (", increase gain_bound (it is imposed through the sufficient bound "
           "W X^-1 W^T <= gain_bound^2 lambda_min(X))" if gain_bound is not None else "")
        + (", lower decay_rate" if decay else "")
        + "; the LMI is more conservative for larger n "
        "(see max_feasible_uncertainty)."
    )


def _raise_for_status(status: str, sess: _Session, kind: str, T: float,
                      gain_bound: float | None, decay: float) -> None:
    if status in _FEASIBLE:
        return
    if status in _INFEASIBLE:
        raise _infeasible_error(status, sess, kind, T, gain_bound, decay)
    raise SynthesisError(
        f"solver {sess.solver} failed on LMI (19) (n={sess.model.n}, D={sess.model.D:g}, "
        f"T={T:g}): status '{status}'. Try another solver (e.g. solver='SCS') or a "
        "larger margin."
    )


# --------------------------------------------------------------------------
# Synthesis
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class SynthesisResult:
    """Result of :func:`synthesize_gain`.

    Attributes
    ----------
    K : ndarray, shape (1, n-1)
        Gain, ``K = W X^{-1}``.
    P : ndarray, shape (n-1, n-1)
        ``X^{-1}``, certificate of (18).
    X : ndarray, shape (n-1, n-1)
        LMI variable of (19).
    W : ndarray, shape (1, n-1)
        LMI variable ``W = K X``.
    n : int
    D, T : float
    objective : str
        One of :data:`OBJECTIVES`.
    decay_rate : float
        Decay rate ``α`` certified by (19) at the returned solution (the
        requested one, or the maximised one for ``"max_decay"``).
    requested_decay_rate : float
        The ``decay_rate`` argument (0 if not given).
    gain_bound : float or None
        Bound on ``‖K‖`` imposed (``None`` if none).
    gain_norm : float
        ``‖K‖_2`` of the returned gain.
    gain_norm_bound : float
        LMI bound ``sqrt(μ/ν) >= ‖K‖`` (or the imposed ``gain_bound``) when
        available, ``nan`` otherwise.
    status : str
        cvxpy status of the solve that produced ``K``.
    solver : str
    solve_time_s : float
        Wall time spent in ``Problem.solve`` (all solves).
    n_solves : int
        Number of SDPs solved.
    certificate : GainCertificate
        :func:`verify_gain` applied with ``P``.
    message : str
    """

    K: np.ndarray
    P: np.ndarray
    X: np.ndarray
    W: np.ndarray
    n: int
    D: float
    T: float
    objective: str
    decay_rate: float
    gain_norm: float
    status: str
    solver: str
    solve_time_s: float
    n_solves: int
    certificate: GainCertificate
    message: str
    requested_decay_rate: float = 0.0
    gain_bound: float | None = None
    gain_norm_bound: float = float("nan")

    def to_dict(self) -> dict:
        """JSON-serialisable dictionary (plain lists/floats, non-finite -> None)."""
        return _jsonable(
            {
                "K": self.K,
                "P": self.P,
                "X": self.X,
                "W": self.W,
                "n": self.n,
                "D": self.D,
                "T": self.T,
                "objective": self.objective,
                "decay_rate": self.decay_rate,
                "requested_decay_rate": self.requested_decay_rate,
                "gain_bound": self.gain_bound,
                "gain_norm": self.gain_norm,
                "gain_norm_bound": self.gain_norm_bound,
                "status": self.status,
                "solver": self.solver,
                "solve_time_s": self.solve_time_s,
                "n_solves": self.n_solves,
                "certificate": self.certificate.to_dict(),
                "message": self.message,
            }
        )


def _check_solver(solver) -> str:
    import cvxpy as cp

    if not isinstance(solver, str):
        raise InputError(f"solver must be a string such as 'CLARABEL', got {solver!r}")
    name = solver.upper()
    installed = cp.installed_solvers()
    if name not in installed:
        raise InputError(f"solver {solver!r} is not installed; installed: {installed}")
    return name


def _golden_min(f, lo: float, hi: float, iters: int) -> None:
    """Golden-section search of a quasiconvex ``f`` on ``[lo, hi]`` (values only)."""
    r = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    c = b - r * (b - a)
    d = a + r * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iters):
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - r * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + r * (b - a)
            fd = f(d)


def synthesize_gain(
    n: int,
    D: float,
    T: float,
    *,
    objective: str = "min_gain",
    gain_bound: float | None = None,
    decay_rate: float | None = None,
    margin: float = 1e-6,
    solver: str = "CLARABEL",
    solver_options: dict | None = None,
    search_iters: int = 24,
    decay_tol: float = 1e-4,
) -> SynthesisResult:
    """Synthesise ``K`` of ``u2 = u2d + K Y`` from LMI (19) and certify it.

    Objectives (all with (19) as ``<= -margin I`` and ``X >= margin I``):

    ``"min_gain"`` (default)
        Minimise the bound ``sqrt(μ/ν)`` on ``‖K‖_2``, where ``X >= νI`` and
        ``[[μ, W], [Wᵀ, X]] >= 0`` (i.e. ``K X Kᵀ = W X^{-1} Wᵀ <= μ``, so
        ``‖K‖² <= μ/λ_min(X) <= μ/ν``; this bound is never looser than the
        ``‖W‖/ν`` bound of ``[[ωI, W], [Wᵀ, ωI]] >= 0``).  First
        ``ν_max = max λ_min(X)`` over (19) (one SDP), then a golden-section
        search over ``log ν ∈ [log(10^{-3} ν_max), log ν_max]`` of
        ``μ(ν)/ν`` (quasiconvex, since ``μ(ν)`` is convex), each point one
        SDP of a compiled DPP problem.  The verified candidate with the
        smallest true ``‖K‖`` is returned.  If ``gain_bound`` is given and
        not met, the gain-bounded problem decides.
    ``"feasibility"``
        Pure feasibility of (19).  If ``gain_bound`` is given, ``‖K‖ <=
        gain_bound`` is imposed through the same bound
        (``[[g²ν, W], [Wᵀ, X]] >= 0``, ``X >= νI``, maximising ``ν``).
        Gains are solver dependent.
    ``"max_decay"``
        Maximise ``α`` with ``A + BK + αI`` in (19) (``2αX`` added to the
        (1,1) block) by bisection, subject to ``‖K‖ <= gain_bound``
        (default 10) imposed as for ``"feasibility"``.

    The gain bound is sufficient, not necessary: (19) with the bound may be
    infeasible although some ``K`` with ``‖K‖ <= gain_bound`` satisfies (18)
    (``gain_norm_bound`` of a ``"min_gain"`` result is the smallest bound
    this formulation can certify).

    Parameters
    ----------
    n : int
        Chained-form dimension, ``>= 3``.
    D, T : float
        Nominal drift and uncertainty bound, ``|D| > T > 0`` (Assumption 1).
    objective : {"min_gain", "feasibility", "max_decay"}
    gain_bound : float, optional
        Upper bound on ``‖K‖_2`` (> 0).
    decay_rate : float, optional
        Required decay rate ``α >= 0`` (lower bound for ``"max_decay"``).
    margin : float, default 1e-6
        Strictness margin of the LMIs.
    solver : str, default "CLARABEL"
        cvxpy SDP solver.
    solver_options : dict, optional
        Passed to ``Problem.solve``.
    search_iters : int, default 24
        Golden-section iterations for ``"min_gain"``.
    decay_tol : float, default 1e-4
        Absolute bisection tolerance on ``α`` for ``"max_decay"``.

    Returns
    -------
    SynthesisResult
        Verified by :func:`verify_gain` with ``P = X^{-1}``.

    Raises
    ------
    InputError
        Bad ``n``, ``T <= 0``, ``margin <= 0``, ``gain_bound <= 0``,
        unknown objective or solver.
    AssumptionError
        ``|D| <= T`` (Assumption 1).
    InfeasibleError
        The solver reports (19) infeasible (status, size, D, T in the message).
    SynthesisError
        Solver failure, or a solution that fails verification.

    Warns
    -----
    InaccurateSolveWarning
        The returned solution came from an ``optimal_inaccurate`` solve but
        passed verification.
    """
    sysm = chained_error_matrices(n, D, T)
    n, D, T = sysm.n, sysm.D, sysm.T
    if not isinstance(objective, str) or objective not in OBJECTIVES:
        raise InputError(
            f"unknown objective {objective!r}; valid objectives: {', '.join(OBJECTIVES)}"
        )
    margin = _check_scalar("margin", margin)
    if margin <= 0:
        raise InputError(f"margin must be > 0, got {margin}")
    gain_bound = _check_gain_bound(gain_bound)
    alpha0 = _check_decay(decay_rate)
    solver = _check_solver(solver)
    if isinstance(search_iters, bool) or not isinstance(search_iters, numbers.Integral) \
            or search_iters < 1:
        raise InputError(f"search_iters must be a positive integer, got {search_iters!r}")
    decay_tol = _check_scalar("decay_tol", decay_tol)
    if decay_tol <= 0:
        raise InputError(f"decay_tol must be > 0, got {decay_tol}")

    model = _lmi19(n, D, margin)
    sess = _Session(model, solver, solver_options)
    model.T.value = T
    model.alpha.value = alpha0
    extra_msg = ""

    if objective == "feasibility":
        kind = "feas" if gain_bound is None else "gain"
        if gain_bound is not None:
            model.g2.value = gain_bound**2
        status = sess.solve(kind)
        _raise_for_status(status, sess, kind, T, gain_bound, alpha0)
        best = sess.candidate(status, float("nan") if gain_bound is None else gain_bound)
        if not sess.verified(best):
            raise _unverified(best, sess, T)
        achieved = alpha0

    elif objective == "min_gain":
        status = sess.solve("numax")
        _raise_for_status(status, sess, "numax", T, None, alpha0)
        nu_max = float(model.nu.value)
        cands: list[_Candidate] = []
        c0 = sess.candidate(status)
        if c0 is not None:
            cands.append(c0)
        if not nu_max > 0:
            raise SynthesisError(f"max lambda_min(X) over (19) is {nu_max}, expected > 0")

        def f(log_nu: float) -> float:
            nu = math.exp(log_nu)
            model.nu_p.value = nu
            st = sess.solve("mu")
            if st not in _FEASIBLE or model.mu.value is None:
                return math.inf
            bound = math.sqrt(max(float(model.mu.value), 0.0) / nu)
            c = sess.candidate(st, bound)
            if c is not None:
                cands.append(c)
            return bound

        hi = math.log(nu_max * (1.0 - 1e-6))
        _golden_min(f, hi + math.log(1e-3), hi, search_iters)
        best = None
        for c in sorted(cands, key=lambda c: c.norm):
            if sess.verified(c):
                best = c
                break
        if gain_bound is not None and (best is None or best.norm > gain_bound):
            model.g2.value = gain_bound**2
            status = sess.solve("gain")
            _raise_for_status(status, sess, "gain", T, gain_bound, alpha0)
            c = sess.candidate(status, gain_bound)
            if not sess.verified(c):
                raise _unverified(c, sess, T)
            best = c
            extra_msg = f" (gain bound {gain_bound:g} active)"
        if best is None:
            raise _unverified(cands[0] if cands else None, sess, T)
        achieved = alpha0

    else:  # max_decay
        g = _DEFAULT_DECAY_GAIN_BOUND if gain_bound is None else gain_bound
        gain_bound = g
        model.g2.value = g**2
        status = sess.solve("gain")
        _raise_for_status(status, sess, "gain", T, g, alpha0)
        best = sess.candidate(status, g)
        if not sess.verified(best):
            raise _unverified(best, sess, T)
        lo, hi = alpha0, alpha0 + abs(D) + g  # α <= ρ(A+BK) <= |D| + ‖K‖
        while hi - lo > decay_tol:
            mid = 0.5 * (lo + hi)
            model.alpha.value = mid
            st = sess.solve("gain")
            c = sess.candidate(st, g)
            if sess.verified(c):
                lo, best = mid, c
            else:
                hi = mid
        achieved = lo
        model.alpha.value = alpha0

    cert = best.cert
    if cert is None or not cert.admissible:  # pragma: no cover - guarded above
        raise _unverified(best, sess, T)
    if best.status == "optimal_inaccurate":
        warnings.warn(
            f"solver {solver} reported 'optimal_inaccurate' for LMI (19) (n={n}, D={D:g}, "
            f"T={T:g}); the solution passed independent verification "
            f"(residual {cert.lmi_residual:.3g})",
            InaccurateSolveWarning,
            stacklevel=2,
        )
    bound = best.bound if np.isfinite(best.bound) else float("nan")
    message = (
        f"{objective}: K = {np.array2string(best.K.ravel(), precision=5)}, "
        f"||K|| = {best.norm:.5g}{extra_msg}, decay rate {achieved:.5g}, "
        f"{sess.n_solves} SDP solve(s) with {solver}; {cert.message}"
    )
    return SynthesisResult(
        K=_readonly(best.K),
        P=_readonly(best.P),
        X=_readonly(best.X),
        W=_readonly(best.W),
        n=n,
        D=D,
        T=T,
        objective=objective,
        decay_rate=float(achieved),
        gain_norm=best.norm,
        status=best.status,
        solver=solver,
        solve_time_s=sess.time,
        n_solves=sess.n_solves,
        certificate=cert,
        message=message,
        requested_decay_rate=alpha0,
        gain_bound=gain_bound,
        gain_norm_bound=bound,
    )


def _unverified(cand: _Candidate | None, sess: _Session, T: float) -> SynthesisError:
    detail = cand.cert.message if (cand is not None and cand.cert is not None) else \
        "no usable solution (X not positive definite or missing)"
    return SynthesisError(
        f"the solution of LMI (19) from {sess.solver} (status '{sess.last_status}', "
        f"n={sess.model.n}, D={sess.model.D:g}, T={T:g}) failed independent "
        f"verification: {detail}. Try a larger margin or another solver."
    )


def max_feasible_uncertainty(
    n: int,
    D: float = 1.0,
    *,
    gain_bound: float | None = None,
    tol: float = 1e-3,
    decay_rate: float | None = None,
    margin: float = 1e-6,
    solver: str = "CLARABEL",
    solver_options: dict | None = None,
) -> float:
    """Largest ``T ∈ (0, |D|)`` for which LMI (19) is feasible (bisection on ``T``).

    Feasibility at a trial ``T`` means: the solver returns a solution of
    (19) (with ``‖K‖ <= gain_bound`` if given) that passes
    :func:`verify_gain` with ``P = X^{-1}``.  Feasibility is monotone in
    ``T`` (``F = T I`` enters (19) only through ``X Fᵀ F X``).  Measures the
    conservativeness of (19) as ``n`` grows.

    Parameters
    ----------
    n : int
        Chained-form dimension, ``>= 3``.
    D : float, default 1.0
        Nominal drift, nonzero.
    gain_bound : float, optional
        Bound on ``‖K‖_2``; ``None`` for none.
    tol : float, default 1e-3
        Absolute bisection tolerance on ``T``.
    decay_rate : float, optional
        Required decay rate.
    margin, solver, solver_options
        As in :func:`synthesize_gain`.

    Returns
    -------
    float
        A verified-feasible ``T`` within ``tol`` of the supremum (0.0 if
        even ``T = tol·|D|`` is infeasible).
    """
    n = _check_n(n)
    D = _check_scalar("D", D)
    if D == 0.0:
        raise AssumptionError("Assumption 1 requires |D| > T > 0, so D must be nonzero")
    gain_bound = _check_gain_bound(gain_bound)
    alpha = _check_decay(decay_rate)
    tol = _check_scalar("tol", tol)
    if not 0 < tol < abs(D):
        raise InputError(f"tol must be in (0, |D|) = (0, {abs(D)}), got {tol}")
    margin = _check_scalar("margin", margin)
    if margin <= 0:
        raise InputError(f"margin must be > 0, got {margin}")
    solver = _check_solver(solver)
    model = _lmi19(n, D, margin)
    sess = _Session(model, solver, solver_options)
    model.alpha.value = alpha
    kind = "feas" if gain_bound is None else "gain"
    if gain_bound is not None:
        model.g2.value = gain_bound**2

    def feasible(t: float) -> bool:
        model.T.value = t
        st = sess.solve(kind)
        return sess.verified(sess.candidate(st))

    lo, hi = 0.0, abs(D) * (1.0 - 1e-9)
    if feasible(hi):
        return float(hi)
    t0 = min(tol, 0.5 * hi)
    if not feasible(t0):
        return 0.0
    lo = t0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if feasible(mid):
            lo = mid
        else:
            hi = mid
    return float(lo)
