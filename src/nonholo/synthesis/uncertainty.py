"""Largest uncertainty bound ``T`` for which LMI (19) is feasible (Jin & Fu, Section III-B).

Measures the conservativeness of (19) as the chained-form dimension ``n``
grows: the error dynamics (16)–(17) have ``F = T I``, and (19) (with
``‖K‖ <= gain_bound`` if given) is feasible for all ``T`` below a supremum
that shrinks with ``n``.  Without a gain bound the supremum is approached
only by gains of growing norm, whose solutions ``X`` of (19) are badly
conditioned; a trial ``T`` therefore counts as feasible when the solver's
gain is certified either by the solver's ``P = X^{-1}`` or, failing that,
by the bounded-real Riccati certificate of the same gain
(:func:`~nonholo.synthesis.certificate.verify_gain` without ``P``).
"""

from __future__ import annotations

from ..errors import AssumptionError, InputError
from .certificate import GainCertificate, verify_gain
from .lmi_problem import Candidate, SolveSession, check_solver, lmi19_problems
from .validation import check_decay_rate, check_dimension, check_gain_bound, check_positive, check_real

__all__ = ["max_feasible_uncertainty"]

#: A gain found at a trial ``T`` is also tried at its own limit ``T_K`` minus this fraction of ``tol``.
_LIFT_BACKOFF = 0.1
#: The bisection stops at a bracket of this fraction of ``tol``.
_BRACKET_FRACTION = 0.5
#: Relative slack on ``‖K‖ <= gain_bound`` for a solver's gain (solver accuracy).
_GAIN_BOUND_SLACK = 1e-6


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
    (19) (with ``‖K‖ <= gain_bound`` if given) whose gain ``K = W X^{-1}``
    passes :func:`verify_gain` at ``T``, with ``P = X^{-1}`` or, if that
    badly scaled certificate is rejected, with the bounded-real Riccati
    certificate of ``K`` (:func:`check_gain`).  Without a gain bound, a
    certified ``K`` also certifies every ``T`` below its own limit
    ``T_K = 1/‖(sI - A - BK - αI)^{-1} E‖_∞`` ((18) for some ``K`` is then
    equivalent to (19)), so the lower end of the bisection moves to
    ``T_K - tol/10`` when ``K`` is certified there.  Feasibility is
    monotone in ``T`` (``F = T I`` enters (19) only through ``X Fᵀ F X``).
    The bisection stops at a bracket of width ``tol/2``, leaving room for
    solves that fail near the supremum.  Measures the conservativeness of
    (19) as ``n`` grows.

    Without a gain bound the supremum is reached only as ``‖K‖ → ∞``
    (e.g. ``1/√2`` for ``n = 4``, ``D = 1``), and Clarabel fails (numerical
    error, iteration limit, or an "infeasible_inaccurate" status) within
    about ``5e-4·|D|`` to ``1e-3·|D|`` of it.  The result is within ``tol``
    of the supremum as long as those failures stay within ``tol/2`` of it.
    Measured against the exact supremum (n = 3..7): at most ``8e-4`` below
    it for ``|D| <= 1`` with the default ``tol``; the gap grows with ``|D|``,
    so for ``|D| > 1`` pass ``tol >= 1e-3·|D|`` (gap at most ``0.9·tol``
    measured at ``|D| = 2, 3``).

    Parameters
    ----------
    n : int
        Chained-form dimension, ``>= 3``.
    D : float, default 1.0
        Nominal drift, nonzero.
    gain_bound : float, optional
        Bound on ``‖K‖_2``; ``None`` for none.
    tol : float, default 1e-3
        Absolute tolerance on ``T``, in ``(0, |D|)``.
    decay_rate : float, optional
        Required decay rate ``α`` (``A + BK + αI`` in (18)–(19)).
    margin, solver, solver_options
        As in :func:`synthesize_gain`.

    Returns
    -------
    float
        A verified-feasible ``T`` within ``tol`` of the supremum (0.0 if
        even ``T = min(tol, |D|/2)`` is infeasible).

    Raises
    ------
    InputError
        Bad ``n``, ``tol``, ``margin``, ``gain_bound``, ``decay_rate`` or solver.
    AssumptionError
        ``D = 0``.
    """
    n = check_dimension(n)
    D = check_real("D", D)
    if D == 0.0:
        raise AssumptionError("Assumption 1 requires |D| > T > 0, so D must be nonzero")
    gain_bound = check_gain_bound(gain_bound)
    alpha = check_decay_rate(decay_rate)
    tol = check_real("tol", tol)
    if not 0 < tol < abs(D):
        raise InputError(f"tol must be in (0, |D|) = (0, {abs(D)}), got {tol}")
    margin = check_positive("margin", margin)
    solver = check_solver(solver)
    sess = SolveSession(lmi19_problems(n, D, margin), solver, solver_options)
    probe = _UncertaintyProbe(sess, gain_bound, alpha, tol)
    return _bisect_uncertainty(probe, abs(D), tol)


class _UncertaintyProbe:
    """Trial solves of (19) at a given ``T`` and the largest ``T`` their gain certifies."""

    def __init__(self, sess: SolveSession, gain_bound: float | None, alpha: float, tol: float):
        self.sess = sess
        self.gain_bound = gain_bound
        self.alpha = alpha
        self.tol = tol
        self.kind = "feas" if gain_bound is None else "gain"
        sess.model.alpha.value = alpha
        if gain_bound is not None:
            sess.model.g2.value = gain_bound**2

    def certified_bound(self, t: float, cap: float) -> float | None:
        """Largest ``T ∈ [t, cap]`` certified for the solver's gain at ``t``; ``None`` if none at ``t``.

        Parameters
        ----------
        t : float
            Trial uncertainty bound, ``0 < t <= cap``.
        cap : float
            Upper end of the current bracket (``< |D|``).
        """
        self.sess.model.T.value = t
        cand = self.sess.candidate(self.sess.solve(self.kind))
        if cand is None or not self._within_gain_bound(cand):
            return None
        cert = self._certificate(cand, t)
        if cert is None:
            return None
        return self._lifted(cand, t, cert, cap)

    def _within_gain_bound(self, cand: Candidate) -> bool:
        return self.gain_bound is None or cand.norm <= self.gain_bound * (1.0 + _GAIN_BOUND_SLACK)

    def _certificate(self, cand: Candidate, t: float) -> GainCertificate | None:
        """The solver's certificate ``P = X^{-1}`` if it passes, else the Riccati certificate of ``K`` if it passes."""
        if self.sess.verified(cand):
            return cand.cert
        return self._riccati_certificate(cand, t)

    def _riccati_certificate(self, cand: Candidate, t: float) -> GainCertificate | None:
        model = self.sess.model
        cert = verify_gain(cand.K, model.n, model.D, t, None, decay_rate=self.alpha)
        return cert if cert.admissible else None

    def _lifted(self, cand: Candidate, t: float, cert: GainCertificate, cap: float) -> float:
        """``min(T_K - tol/10, cap)`` if the gain is certified there (``T_K`` its own limit), else ``t``.

        Only without a gain bound: then (18) for some ``K`` is equivalent to (19), whereas the
        gain bound of (19) is only sufficient for ``‖K‖ <= gain_bound``.
        """
        if self.gain_bound is not None:
            return t
        target = min(cert.max_uncertainty - _LIFT_BACKOFF * self.tol, cap)
        if not target > t:
            return t
        return target if self._riccati_certificate(cand, target) is not None else t


def _bisect_uncertainty(probe: _UncertaintyProbe, abs_D: float, tol: float) -> float:
    """Bisection on ``T ∈ (0, |D|)`` to a bracket of width ``tol/2``; the certified lower end."""
    hi = abs_D * (1.0 - 1e-9)
    if probe.certified_bound(hi, hi) is not None:
        return float(hi)
    lo = probe.certified_bound(min(tol, 0.5 * hi), hi)
    if lo is None:
        return 0.0
    while hi - lo > _BRACKET_FRACTION * tol:
        mid = 0.5 * (lo + hi)
        got = probe.certified_bound(mid, hi)
        if got is None:
            hi = mid
        else:
            lo = got
    return float(lo)
