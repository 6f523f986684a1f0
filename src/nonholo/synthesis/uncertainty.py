"""Largest uncertainty bound ``T`` for which LMI (19) is feasible (Jin & Fu, Section III-B).

Measures the conservativeness of (19) as the chained-form dimension ``n``
grows: the error dynamics (16)–(17) have ``F = T I``, and (19) (with
``‖K‖ <= gain_bound`` if given) is feasible for all ``T`` below a supremum
that shrinks with ``n``.

Without a gain bound the supremum is approached only by gains of growing
norm, near which interior-point solvers fail at a distance that depends on
their version (Clarabel 0.11 stops 2.5e-3 below it at ``n = 5, D = 2``).  The
supremum is then bracketed without the solver
(:func:`~nonholo.synthesis.supremum.uncertainty_supremum`: a Riccati test
that no gain reaches the upper end, an explicit gain certified at the lower
end by :func:`~nonholo.synthesis.certificate.verify_gain`), and the LMI
bisection serves only as a fallback.  With a gain bound the bisection solves
(19); a trial ``T`` counts as feasible when the solver's gain is certified
either by the solver's ``P = X^{-1}`` or, failing that, by the bounded-real
Riccati certificate of the same gain.
"""

from __future__ import annotations

import warnings

from ..errors import AssumptionError, InaccurateSolveWarning, InputError
from .certificate import GainCertificate, verify_gain
from .lmi_problem import Candidate, SolveSession, check_solver, lmi19_problems
from .supremum import uncertainty_supremum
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
    """Largest ``T ∈ (0, |D|)`` for which LMI (19) is feasible, certified and within ``tol`` of the supremum.

    Without a gain bound, (19) is feasible at ``T`` iff some ``K`` satisfies
    (18) there (the LMI is exact for state feedback), and the supremum is
    bracketed without the LMI solver
    (:func:`~nonholo.synthesis.supremum.uncertainty_supremum`): the upper end
    is a level that no gain reaches (Hamiltonian test of the reduced H∞
    problem), the lower end — the value returned — is certified by
    :func:`verify_gain` of an explicit high-gain ``K``.  The bracket is
    about ``2e-4`` of the supremum wide (n = 3..12), so the result is within
    ``tol`` whatever the installed solver.  If that bracket is wider than
    ``tol`` (a very small ``tol``) the LMI bisection below is tried too, the
    larger certified value is returned and an :class:`InaccurateSolveWarning`
    says how far from the supremum it may be.

    With a gain bound, bisection on ``T`` solves (19) with ``‖K‖ <= gain_bound``:
    feasibility at a trial ``T`` means the solver's gain ``K = W X^{-1}``
    passes :func:`verify_gain` at ``T``, with ``P = X^{-1}`` or, if that
    badly scaled certificate is rejected, with the bounded-real Riccati
    certificate of ``K``.  Feasibility is monotone in ``T`` (``F = T I``
    enters (19) only through ``X Fᵀ F X``).  The bisection stops at a bracket
    of width ``tol/2``.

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
        A verified-feasible ``T`` (0.0 if even ``T = min(tol, |D|/2)`` is
        infeasible), within ``tol`` of the supremum without a gain bound.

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
    bracket = None if gain_bound is not None else uncertainty_supremum(n, D, decay_rate=alpha, tol=tol)
    if bracket is not None and bracket.width <= tol:
        return float(bracket.lower)
    sess = SolveSession(lmi19_problems(n, D, margin), solver, solver_options)
    probe = _UncertaintyProbe(sess, gain_bound, alpha, tol)
    found = _bisect_uncertainty(probe, abs(D), tol)
    if bracket is None:
        return found
    if bracket.upper - max(found, bracket.lower) > tol:
        warnings.warn(
            f"max_feasible_uncertainty(n={n}, D={D}): the certified T may be up to "
            f"{bracket.upper - max(found, bracket.lower):.3g} below the supremum {bracket.upper:.6g}, more than tol={tol:g}; "
            "pass a larger tol (the certified bracket is about 2e-4 of the supremum wide)",
            InaccurateSolveWarning,
            stacklevel=2,
        )
    return float(max(found, bracket.lower))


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
