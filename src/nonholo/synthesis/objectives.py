"""The objectives of the LMI (19) gain synthesis: one function each, called by ``synthesize_gain``.

Jin & Fu, Section III-B.  All objectives keep (19) as ``<= -margin I`` and
``X >= margin I`` (see :class:`~nonholo.synthesis.lmi_problem.Lmi19Problems`);
each returns the verified :class:`~nonholo.synthesis.lmi_problem.Candidate`
it selected:

:func:`solve_feasibility`
    Pure feasibility of (19) (with ``‖K‖ <= gain_bound`` if given).
:func:`solve_min_gain`
    Minimal LMI bound ``sqrt(μ/ν)`` on ``‖K‖_2`` (golden-section search on ``ν``).
:func:`solve_max_decay`
    Maximal decay rate ``α`` of ``A + BK + αI`` (bisection), ``‖K‖ <= gain_bound``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from ..errors import SynthesisError
from .lmi_problem import FEASIBLE_STATUSES, Candidate, SolveSession, raise_for_status, unverified_error

__all__ = [
    "OBJECTIVES",
    "DEFAULT_DECAY_GAIN_BOUND",
    "ObjectiveOutcome",
    "solve_objective",
    "solve_feasibility",
    "solve_min_gain",
    "solve_max_decay",
    "gain_bounded_candidate",
    "golden_section_min",
]

#: Valid values of ``objective`` in :func:`~nonholo.synthesis.synthesize_gain`.
OBJECTIVES = ("min_gain", "feasibility", "max_decay")

#: Bound on ``‖K‖_2`` of ``"max_decay"`` when none is given.
DEFAULT_DECAY_GAIN_BOUND = 10.0


@dataclass(frozen=True)
class ObjectiveOutcome:
    """What an objective selected.

    Attributes
    ----------
    candidate : Candidate
        The verified solution (``candidate.cert.admissible`` is true).
    decay_rate : float
        Decay rate ``α`` certified at ``candidate`` (maximised by ``"max_decay"``).
    gain_bound : float or None
        Bound on ``‖K‖`` in force (the default 10 for ``"max_decay"``).
    note : str
        Addition to the result message (e.g. an active gain bound).
    """

    candidate: Candidate
    decay_rate: float
    gain_bound: float | None
    note: str = ""


def solve_objective(
    objective: str, sess: SolveSession, T: float, *, gain_bound: float | None, decay_rate: float, search_iters: int, decay_tol: float
) -> ObjectiveOutcome:
    """Run ``objective`` (one of :data:`OBJECTIVES`) on ``sess`` with ``T`` and ``α`` already set on its model.

    Parameters
    ----------
    objective : {"min_gain", "feasibility", "max_decay"}
    sess : SolveSession
    T : float
        Uncertainty bound (for messages; ``sess.model.T`` holds it).
    gain_bound : float or None
        Bound on ``‖K‖_2``.
    decay_rate : float
        Required decay rate ``α >= 0``.
    search_iters : int
        Golden-section iterations of ``"min_gain"``.
    decay_tol : float
        Bisection tolerance on ``α`` of ``"max_decay"``.

    Returns
    -------
    ObjectiveOutcome
    """
    if objective == "feasibility":
        return solve_feasibility(sess, T, gain_bound=gain_bound, decay_rate=decay_rate)
    if objective == "min_gain":
        return solve_min_gain(sess, T, gain_bound=gain_bound, decay_rate=decay_rate, search_iters=search_iters)
    return solve_max_decay(sess, T, gain_bound=gain_bound, decay_rate=decay_rate, decay_tol=decay_tol)


# --------------------------------------------------------------------------
# feasibility
# --------------------------------------------------------------------------
def solve_feasibility(sess: SolveSession, T: float, *, gain_bound: float | None, decay_rate: float) -> ObjectiveOutcome:
    """Any solution of (19); with ``gain_bound``, ``[[g²ν, W], [Wᵀ, X]] >= 0``, ``X >= νI``, maximising ``ν``.

    Gains are solver dependent.

    Raises
    ------
    InfeasibleError, SynthesisError
        As :func:`~nonholo.synthesis.lmi_problem.raise_for_status`; or the solution fails verification.
    """
    if gain_bound is not None:
        return ObjectiveOutcome(gain_bounded_candidate(sess, T, gain_bound, decay_rate), decay_rate, gain_bound)
    status = sess.solve("feas")
    raise_for_status(status, sess, "feas", T, None, decay_rate)
    best = sess.candidate(status)
    if not sess.verified(best):
        raise unverified_error(best, sess, T)
    return ObjectiveOutcome(best, decay_rate, None)


def gain_bounded_candidate(sess: SolveSession, T: float, gain_bound: float, decay_rate: float) -> Candidate:
    """Verified solution of problem ``"gain"``: (19) with ``W X^{-1} Wᵀ <= g² ν``, ``X >= νI`` (so ``‖K‖ <= g``).

    Raises
    ------
    InfeasibleError, SynthesisError
        The solve fails, or its solution fails verification.
    """
    sess.model.g2.value = gain_bound**2
    status = sess.solve("gain")
    raise_for_status(status, sess, "gain", T, gain_bound, decay_rate)
    cand = sess.candidate(status, gain_bound)
    if not sess.verified(cand):
        raise unverified_error(cand, sess, T)
    return cand


# --------------------------------------------------------------------------
# min_gain
# --------------------------------------------------------------------------
def solve_min_gain(sess: SolveSession, T: float, *, gain_bound: float | None, decay_rate: float, search_iters: int) -> ObjectiveOutcome:
    """Minimise the bound ``sqrt(μ/ν)`` on ``‖K‖_2`` over (19) with ``X >= νI``, ``[[μ, W], [Wᵀ, X]] >= 0``.

    First ``ν_max = max λ_min(X)`` over (19) (one SDP), then a golden-section
    search over ``log ν ∈ [log(10^{-3} ν_max), log ν_max]`` of ``μ(ν)/ν``
    (quasiconvex, since ``μ(ν)`` is convex), each point one SDP.  The
    verified candidate with the smallest true ``‖K‖`` is returned.  If
    ``gain_bound`` is given and not met, the gain-bounded problem decides
    (:func:`gain_bounded_candidate`).

    Raises
    ------
    InfeasibleError, SynthesisError
        (19) infeasible, a solver failure, or no candidate passes verification.
    """
    cands = _golden_section_candidates(sess, T, decay_rate, search_iters)
    best = _smallest_verified(sess, cands)
    note = ""
    if gain_bound is not None and (best is None or best.norm > gain_bound):
        best = gain_bounded_candidate(sess, T, gain_bound, decay_rate)
        note = f" (gain bound {gain_bound:g} active)"
    if best is None:
        raise unverified_error(cands[0] if cands else None, sess, T)
    return ObjectiveOutcome(best, decay_rate, gain_bound, note)


def _golden_section_candidates(sess: SolveSession, T: float, decay_rate: float, search_iters: int) -> list[Candidate]:
    """All candidates of the ``ν_max`` solve and of the golden-section search of ``μ(ν)/ν``."""
    nu_max, first = _max_lambda_min_X(sess, T, decay_rate)
    cands = [] if first is None else [first]
    hi = math.log(nu_max * (1.0 - 1e-6))
    golden_section_min(lambda log_nu: _gain_bound_at(sess, math.exp(log_nu), cands), hi + math.log(1e-3), hi, search_iters)
    return cands


def _max_lambda_min_X(sess: SolveSession, T: float, decay_rate: float) -> tuple[float, Candidate | None]:
    """``ν_max = max λ_min(X)`` over (19) (problem ``"numax"``) and its candidate."""
    status = sess.solve("numax")
    raise_for_status(status, sess, "numax", T, None, decay_rate)
    nu_max = float(sess.model.nu.value)
    first = sess.candidate(status)
    if not nu_max > 0:
        raise SynthesisError(f"max lambda_min(X) over (19) is {nu_max}, expected > 0")
    return nu_max, first


def _gain_bound_at(sess: SolveSession, nu: float, cands: list[Candidate]) -> float:
    """``sqrt(μ(ν)/ν)`` from problem ``"mu"`` at ``ν_p = ν`` (``inf`` if it fails); appends its candidate."""
    model = sess.model
    model.nu_p.value = nu
    status = sess.solve("mu")
    if status not in FEASIBLE_STATUSES or model.mu.value is None:
        return math.inf
    bound = math.sqrt(max(float(model.mu.value), 0.0) / nu)
    cand = sess.candidate(status, bound)
    if cand is not None:
        cands.append(cand)
    return bound


def _smallest_verified(sess: SolveSession, cands: list[Candidate]) -> Candidate | None:
    """The verified candidate of smallest ``‖K‖`` (``None`` if none passes)."""
    for cand in sorted(cands, key=lambda c: c.norm):
        if sess.verified(cand):
            return cand
    return None


def golden_section_min(f: Callable[[float], float], lo: float, hi: float, iters: int) -> None:
    """Golden-section search of a quasiconvex ``f`` on ``[lo, hi]`` for ``iters`` steps.

    Only the evaluations matter (``f`` records what it needs); nothing is returned.
    """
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


# --------------------------------------------------------------------------
# max_decay
# --------------------------------------------------------------------------
def solve_max_decay(sess: SolveSession, T: float, *, gain_bound: float | None, decay_rate: float, decay_tol: float) -> ObjectiveOutcome:
    """Maximise ``α`` with ``A + BK + αI`` in (19) (``2αX`` in the (1,1) block), ``‖K‖ <= gain_bound``.

    ``gain_bound`` defaults to :data:`DEFAULT_DECAY_GAIN_BOUND` and is imposed
    as in :func:`gain_bounded_candidate`.  Bisection on
    ``α ∈ [decay_rate, decay_rate + |D| + g]`` (``α <= ρ(A + BK) <= |D| + ‖K‖``)
    to the absolute tolerance ``decay_tol``; the model's ``alpha`` is reset
    to ``decay_rate`` afterwards.

    Raises
    ------
    InfeasibleError, SynthesisError
        Not even ``decay_rate`` is certifiable, or its solution fails verification.
    """
    g = DEFAULT_DECAY_GAIN_BOUND if gain_bound is None else gain_bound
    best = gain_bounded_candidate(sess, T, g, decay_rate)
    achieved, best = _bisect_decay_rate(sess, best, g, decay_rate, decay_rate + abs(sess.model.D) + g, decay_tol)
    sess.model.alpha.value = decay_rate
    return ObjectiveOutcome(best, achieved, g)


def _bisect_decay_rate(sess: SolveSession, best: Candidate, g: float, lo: float, hi: float, tol: float) -> tuple[float, Candidate]:
    """Largest verified ``α`` in ``[lo, hi]`` (to ``tol``) of problem ``"gain"``, with its candidate."""
    model = sess.model
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        model.alpha.value = mid
        cand = sess.candidate(sess.solve("gain"), g)
        if sess.verified(cand):
            lo, best = mid, cand
        else:
            hi = mid
    return lo, best
