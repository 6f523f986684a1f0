"""cvxpy-free certificate that a gain ``K`` satisfies the quadratic-stability condition (18).

Jin & Fu, Section III-B.  ``u2 = u2d + K Y`` makes the error dynamics
(16)–(17) quadratically stable iff there is ``P > 0`` with::

    (A+BK)ᵀP + P(A+BK) + P E Eᵀ P + FᵀF < 0                  (18)

equivalently (bounded-real lemma) ``A + BK`` Hurwitz and
``‖F (sI - A - BK)^{-1} E‖_∞ < 1``.  :func:`verify_gain` checks both sides:
the H∞ norm (Bruinsma–Steinbuch, :func:`~nonholo.synthesis.hinf.hinf_norm`)
and (18) itself at a given ``P`` or at the stabilising solution of a
bounded-real Riccati equation (:func:`riccati_certificate`).  The residual
of (18) is accepted only if it is negative beyond a componentwise bound on
the rounding error of its evaluation (:func:`check_inequality18`), so a
certificate is judged by the accuracy of the arithmetic, not by the size
of ``K`` or ``P``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..errors import InputError, SynthesisError, check_finite, check_shape
from ..files import to_jsonable
from .error_system import ChainedErrorSystem, chained_error_matrices
from .hinf import hinf_norm
from .validation import as_float_array, check_decay_rate, check_gain_shape, check_real, readonly_copy

__all__ = [
    "GainCertificate",
    "Inequality18Check",
    "riccati_certificate",
    "check_inequality18",
    "verify_gain",
    "check_gain",
]

_EPS = np.finfo(float).eps
#: Safety factor on the componentwise rounding bound of the residual of (18).
_ROUNDING_SAFETY = 10.0
#: ``P`` counts as positive definite if ``λ_min(P) > _P_GUARD · eps · ‖P‖``.
_P_GUARD = 1e3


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
        (18) ``< 0`` (beyond its rounding bound).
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
        eig = np.asarray(self.closed_loop_eigenvalues, complex)
        return to_jsonable(
            {
                "K": self.K,
                "P": self.P,
                "closed_loop_eigenvalues": {"real": eig.real, "imag": eig.imag},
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


# --------------------------------------------------------------------------
# Bounded-real Riccati certificate
# --------------------------------------------------------------------------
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


# --------------------------------------------------------------------------
# The residual of (18) and its rounding bound
# --------------------------------------------------------------------------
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


# --------------------------------------------------------------------------
# verify_gain / check_gain
# --------------------------------------------------------------------------
def verify_gain(K, n: int, D: float, T: float, P=None, *, decay_rate: float = 0.0, tol: float = 1e-9) -> GainCertificate:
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
        The residual of (18) must be negative beyond its rounding bound
        (:func:`check_inequality18`) and ``λ_min(P) > 1e3·eps·‖P‖``.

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
    K = check_gain_shape(K, sysm.n)
    alpha = check_decay_rate(decay_rate)
    tol = _check_tol(tol)
    user_P = P is not None
    if user_P:
        P = _symmetric_certificate(P, sysm.m)

    A_cl = sysm.closed_loop(K)
    eig = np.linalg.eigvals(A_cl)
    abscissa = float(np.max(eig.real))
    A_s = A_cl + alpha * np.eye(sysm.m)
    gamma = float(hinf_norm(A_s, sysm.E, sysm.F))
    max_unc = _max_uncertainty(sysm.T, gamma)
    problems = _frequency_domain_problems(abscissa + alpha, alpha, gamma, tol, max_unc, sysm.T)
    if not user_P and not problems:
        P = _riccati_certificate_or_problem(A_s, sysm, gamma, problems)
    check = None if P is None else check_inequality18(A_s, sysm.E, sysm.F, P)
    if check is not None:
        problems += check.problems()
    residual = float("nan") if check is None else check.residual
    p_min = float("nan") if check is None else check.p_min

    message = _verdict(problems, sysm, alpha, abscissa, gamma, residual, p_min, max_unc, user_P)
    return GainCertificate(
        K=readonly_copy(K),
        P=None if P is None else readonly_copy(P),
        closed_loop_eigenvalues=np.array(eig),
        spectral_abscissa=abscissa,
        hinf_norm=gamma,
        lmi_residual=residual,
        p_min_eigenvalue=p_min,
        max_uncertainty=max_unc,
        admissible=not problems,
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


def _check_tol(tol) -> float:
    tol = check_real("tol", tol)
    if tol < 0:
        raise InputError(f"tol must be >= 0, got {tol}")
    return tol


def _symmetric_certificate(P, m: int) -> np.ndarray:
    """``P`` of shape (m, m), finite and symmetric (to 1e-8 relative), symmetrised."""
    P = check_finite("P", check_shape("P", as_float_array("P", P, f"a symmetric ({m}, {m}) matrix"), (m, m)))
    asym = float(np.max(np.abs(P - P.T)))
    if asym > 1e-8 * max(1.0, float(np.max(np.abs(P)))):
        raise InputError(f"P must be symmetric; max |P - Pᵀ| = {asym:.3g}")
    return 0.5 * (P + P.T)


def _max_uncertainty(T: float, gamma: float) -> float:
    """``T / γ = 1/‖(sI - A_α)^{-1} E‖_∞``; ``inf`` for ``γ = 0``, 0 for a non-Hurwitz ``A_α``."""
    if np.isfinite(gamma) and gamma > 0:
        return float(T / gamma)
    return float("inf") if gamma == 0 else 0.0


def _frequency_domain_problems(shifted_abscissa: float, alpha: float, gamma: float, tol: float, max_unc: float, T: float) -> list[str]:
    """Failed conditions of the bounded-real test: ``A_α`` Hurwitz and ``γ < 1 - tol``."""
    problems = []
    if not shifted_abscissa < 0.0:
        problems.append(f"A+BK{'+alpha*I' if alpha else ''} is not Hurwitz (spectral abscissa {shifted_abscissa:.6g} >= 0)")
    if not gamma < 1.0 - tol:
        problems.append(f"||F(sI-A_cl)^-1 E||_inf = {gamma:.6g} is not < 1 (K tolerates only T < {max_unc:.6g}, requested T = {T:.6g})")
    return problems


def _riccati_certificate_or_problem(A_s: np.ndarray, sysm: ChainedErrorSystem, gamma: float, problems: list[str]) -> np.ndarray | None:
    """Riccati certificate of (18), or ``None`` with the reason appended to ``problems``."""
    try:
        return riccati_certificate(A_s, sysm.E, sysm.F, gamma=gamma)
    except SynthesisError as exc:
        problems.append(str(exc))
        return None


def _verdict(
    problems: list[str],
    sysm: ChainedErrorSystem,
    alpha: float,
    abscissa: float,
    gamma: float,
    residual: float,
    p_min: float,
    max_unc: float,
    user_P: bool,
) -> str:
    """Human-readable message of a :class:`GainCertificate`."""
    if problems:
        return "K is NOT admissible: " + "; ".join(problems)
    return (
        f"K is admissible for n={sysm.n}, D={sysm.D:g}, T={sysm.T:g}"
        + (f", decay rate {alpha:g}" if alpha else "")
        + f": Hurwitz (abscissa {abscissa:.4g}), ||F(sI-A_cl)^-1 E||_inf = "
        f"{gamma:.6g} < 1, (18) residual {residual:.3g} < 0 at "
        f"{'the given' if user_P else 'a Riccati'} P (min eig {p_min:.3g}); "
        f"tolerates T < {max_unc:.6g}"
    )
