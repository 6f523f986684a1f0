"""``synthesize_gain``: the gain ``K`` of ``u2 = u2d + K Y`` from LMI (19), certified by (18).

Jin & Fu, Section III-B.  Validates the request, solves the chosen objective
(:mod:`~nonholo.synthesis.objectives`) on the cached cvxpy model
(:mod:`~nonholo.synthesis.lmi_problem`) and returns a
:class:`~nonholo.synthesis.result.SynthesisResult` whose gain passed the
cvxpy-free check :func:`~nonholo.synthesis.certificate.verify_gain`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import InaccurateSolveWarning, InputError
from .error_system import ChainedErrorSystem, chained_error_matrices
from .lmi_problem import SolveSession, check_solver, check_solver_options, lmi19_problems, unverified_error
from .objectives import OBJECTIVES, ObjectiveOutcome, solve_objective
from .result import SynthesisResult
from .validation import check_decay_rate, check_gain_bound, check_positive, check_positive_int, readonly_copy

__all__ = ["synthesize_gain"]


@dataclass(frozen=True)
class _Options:
    """Validated options of :func:`synthesize_gain`."""

    objective: str
    margin: float
    gain_bound: float | None
    decay_rate: float
    solver: str
    search_iters: int
    decay_tol: float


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
        Settings of the solver, passed to ``Problem.solve`` (for Clarabel,
        unknown names are refused with the valid ones listed).
    search_iters : int, default 24
        Golden-section iterations for ``"min_gain"``.
    decay_tol : float, default 1e-4
        Absolute bisection tolerance on ``α`` for ``"max_decay"``.

    Returns
    -------
    SynthesisResult
        ``K`` of shape (1, n-1), ``P, X`` of shape (n-1, n-1), verified by
        :func:`verify_gain` with ``P = X^{-1}``.

    Raises
    ------
    InputError
        Bad ``n``, ``T <= 0``, ``margin <= 0``, ``gain_bound <= 0``,
        unknown objective or solver, ``solver_options`` that is not a dict
        of the solver's settings (or that the solver refuses).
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
    opts = _check_options(objective, gain_bound, decay_rate, margin, solver, search_iters, decay_tol)
    solver_options = check_solver_options(opts.solver, solver_options)
    sess = SolveSession(lmi19_problems(sysm.n, sysm.D, opts.margin), opts.solver, solver_options)
    sess.model.T.value = sysm.T
    sess.model.alpha.value = opts.decay_rate
    outcome = solve_objective(
        opts.objective,
        sess,
        sysm.T,
        gain_bound=opts.gain_bound,
        decay_rate=opts.decay_rate,
        search_iters=opts.search_iters,
        decay_tol=opts.decay_tol,
    )
    cert = outcome.candidate.cert
    if cert is None or not cert.admissible:  # pragma: no cover - guarded by the objectives
        raise unverified_error(outcome.candidate, sess, sysm.T)
    _warn_if_inaccurate(outcome, sysm, opts.solver)
    return _result(sysm, opts, outcome, sess)


def _check_options(objective, gain_bound, decay_rate, margin, solver, search_iters, decay_tol) -> _Options:
    """Validate the options of :func:`synthesize_gain` (in the order of its signature)."""
    if not isinstance(objective, str) or objective not in OBJECTIVES:
        raise InputError(f"unknown objective {objective!r}; valid objectives: {', '.join(OBJECTIVES)}")
    margin = check_positive("margin", margin)
    gain_bound = check_gain_bound(gain_bound)
    alpha = check_decay_rate(decay_rate)
    solver = check_solver(solver)
    search_iters = check_positive_int("search_iters", search_iters)
    decay_tol = check_positive("decay_tol", decay_tol)
    return _Options(objective, margin, gain_bound, alpha, solver, search_iters, decay_tol)


def _warn_if_inaccurate(outcome: ObjectiveOutcome, sysm: ChainedErrorSystem, solver: str) -> None:
    """:class:`InaccurateSolveWarning` (at the caller of :func:`synthesize_gain`) for an ``optimal_inaccurate`` solve."""
    best = outcome.candidate
    if best.status != "optimal_inaccurate":
        return
    warnings.warn(
        f"solver {solver} reported 'optimal_inaccurate' for LMI (19) (n={sysm.n}, D={sysm.D:g}, "
        f"T={sysm.T:g}); the solution passed independent verification "
        f"(residual {best.cert.lmi_residual:.3g})",
        InaccurateSolveWarning,
        stacklevel=3,
    )


def _result(sysm: ChainedErrorSystem, opts: _Options, outcome: ObjectiveOutcome, sess: SolveSession) -> SynthesisResult:
    """The :class:`SynthesisResult` of a verified outcome."""
    best = outcome.candidate
    bound = best.bound if np.isfinite(best.bound) else float("nan")
    message = (
        f"{opts.objective}: K = {np.array2string(best.K.ravel(), precision=5)}, "
        f"||K|| = {best.norm:.5g}{outcome.note}, decay rate {outcome.decay_rate:.5g}, "
        f"{sess.n_solves} SDP solve(s) with {opts.solver}; {best.cert.message}"
    )
    return SynthesisResult(
        K=readonly_copy(best.K),
        P=readonly_copy(best.P),
        X=readonly_copy(best.X),
        W=readonly_copy(best.W),
        n=sysm.n,
        D=sysm.D,
        T=sysm.T,
        objective=opts.objective,
        decay_rate=float(outcome.decay_rate),
        gain_norm=best.norm,
        status=best.status,
        solver=opts.solver,
        solve_time_s=sess.time,
        n_solves=sess.n_solves,
        certificate=best.cert,
        message=message,
        requested_decay_rate=opts.decay_rate,
        gain_bound=outcome.gain_bound,
        gain_norm_bound=bound,
    )
