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

from dataclasses import dataclass

import numpy as np

from ..errors import InputError, SynthesisError, check_finite, check_shape
from ..files import to_jsonable
from .error_system import ChainedErrorSystem, chained_error_matrices
from .hinf import hinf_norm
from .inequality18 import Inequality18Check, check_inequality18
from .riccati import riccati_certificate
from .validation import as_float_array, check_decay_rate, check_gain_shape, check_real, readonly_copy

__all__ = [
    "GainCertificate",
    "Inequality18Check",
    "riccati_certificate",
    "check_inequality18",
    "verify_gain",
    "check_gain",
]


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
