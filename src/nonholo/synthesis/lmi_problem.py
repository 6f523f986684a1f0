"""The cvxpy model of LMI (19), its solve sessions and their candidate gains.

Jin & Fu, Section III-B.  With ``X = P^{-1}`` and ``W = K X``, the
quadratic-stability condition (18) is the LMI::

    [[A X + X Aᵀ + B W + Wᵀ Bᵀ + 2αX,  E,   X Fᵀ],
     [Eᵀ,                              -I,   0  ],
     [F X,                              0,  -I  ]]  < 0,   X > 0    (19)

:class:`Lmi19Problems` holds the parametrised (DPP) cvxpy problems built on
(19) for one ``(n, D, margin)``; :class:`SolveSession` solves them (default
solver Clarabel), counts the solves and their time, and turns a solution
into a :class:`Candidate` ``K = W X^{-1}``, ``P = X^{-1}`` checked by
:func:`~nonholo.synthesis.certificate.verify_gain`.  cvxpy is imported only
when a problem is built.
"""

from __future__ import annotations

import functools
import inspect
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..errors import InfeasibleError, InputError, SynthesisError
from .certificate import GainCertificate, verify_gain

__all__ = [
    "FEASIBLE_STATUSES",
    "INFEASIBLE_STATUSES",
    "Lmi19Problems",
    "lmi19_problems",
    "Candidate",
    "SolveSession",
    "check_solver",
    "check_solver_options",
    "raise_for_status",
    "infeasible_error",
    "unverified_error",
]

#: cvxpy statuses after which the variables hold a (possibly inaccurate) solution.
FEASIBLE_STATUSES = ("optimal", "optimal_inaccurate")
#: cvxpy statuses that report (19) infeasible.
INFEASIBLE_STATUSES = ("infeasible", "infeasible_inaccurate", "unbounded", "unbounded_inaccurate")


class Lmi19Problems:
    """Parametrised (DPP) cvxpy problems built on LMI (19) for fixed ``n, D``.

    Instances are cached (:func:`lmi19_problems`) and mutated by each
    synthesis, so they are not thread-safe.

    Parameters ``T`` (uncertainty bound), ``alpha`` (decay rate), ``nu_p``
    (lower bound on ``X``) and ``g2`` (squared gain bound) can be changed
    without recompiling.  With ``S(μ) = [[μ, W], [Wᵀ, X]]``:

    ``feas``   find X, W with (19), X >= margin I.
    ``numax``  maximise ν s.t. (19), X >= ν I.
    ``mu``     minimise μ s.t. (19), X >= ν_p I, S(μ) >= 0  (ν_p parameter).
    ``gain``   maximise ν s.t. (19), X >= ν I, S(g2 ν) >= 0 (so ‖K‖² <= g2).

    ``S(μ) >= 0`` is ``K X Kᵀ = W X^{-1} Wᵀ <= μ``; with ``X >= νI`` it gives
    ``‖K‖² <= μ/ν`` (never looser than ``‖W‖/ν``).

    Parameters
    ----------
    n : int
        Chained-form dimension; the variables are ``X (n-1, n-1)``, ``W (1, n-1)``.
    D : float
        Nominal drift.
    margin : float
        Strictness margin: (19) ``<= -margin I`` and ``X >= margin I``.
    """

    def __init__(self, n: int, D: float, margin: float):
        import cvxpy as cp

        self.cp = cp
        self.n, self.D, self.margin = n, D, margin
        self.m = m = n - 1
        self.X = cp.Variable((m, m), symmetric=True, name="X")
        self.W = cp.Variable((1, m), name="W")
        self.nu = cp.Variable(name="nu")
        self.mu = cp.Variable(name="mu")
        self.T = cp.Parameter(nonneg=True, name="T", value=0.5 * abs(D))
        self.alpha = cp.Parameter(nonneg=True, name="alpha", value=0.0)
        self.nu_p = cp.Parameter(nonneg=True, name="nu_p", value=margin)
        self.g2 = cp.Parameter(nonneg=True, name="g2", value=1.0)
        self.problems = self._build_problems()
        for name, prob in self.problems.items():
            if not prob.is_dpp():  # pragma: no cover - construction invariant
                raise SynthesisError(f"internal error: problem {name!r} is not DPP")

    def lmi19_constraints(self) -> list:
        """(19) as ``<= -margin I`` (size 3(n-1)) and ``X >= margin I``."""
        cp, m, X, W = self.cp, self.m, self.X, self.W
        sub = np.eye(m, k=-1)
        A, E = self.D * sub, sub
        B = np.zeros((m, 1))
        B[0, 0] = 1.0
        I, Z = np.eye(m), np.zeros((m, m))
        M11 = A @ X + X @ A.T + B @ W + W.T @ B.T + 2 * self.alpha * X
        TX = self.T * X
        M = cp.bmat([[M11, E, TX], [E.T, -I, Z], [TX, Z, -I]])
        return [0.5 * (M + M.T) << -self.margin * np.eye(3 * m), X >> self.margin * I]

    def gain_schur(self, top):
        """``[[top, W], [Wᵀ, X]] >= 0``, i.e. ``W X^{-1} Wᵀ <= top`` (``top`` a scalar expression)."""
        cp, W, X = self.cp, self.W, self.X
        S = cp.bmat([[cp.reshape(top, (1, 1), order="F"), W], [W.T, X]])
        return 0.5 * (S + S.T) >> 0

    def _build_problems(self) -> dict:
        cp, X, nu, I = self.cp, self.X, self.nu, np.eye(self.m)
        base = self.lmi19_constraints()
        return {
            "feas": cp.Problem(cp.Minimize(0), base),
            "numax": cp.Problem(cp.Maximize(nu), [*base, X - nu * I >> 0]),
            "mu": cp.Problem(cp.Minimize(self.mu), [*base, X - self.nu_p * I >> 0, self.gain_schur(self.mu)]),
            "gain": cp.Problem(cp.Maximize(nu), [*base, X - nu * I >> 0, self.gain_schur(self.g2 * nu)]),
        }

    def num_variables(self, kind: str) -> int:
        """Number of scalar variables of problem ``kind``."""
        return int(self.problems[kind].size_metrics.num_scalar_variables)


@functools.lru_cache(maxsize=32)
def lmi19_problems(n: int, D: float, margin: float) -> Lmi19Problems:
    """Cached :class:`Lmi19Problems` for ``(n, D, margin)`` (compiled once, then re-parametrised)."""
    return Lmi19Problems(n, D, margin)


@dataclass
class Candidate:
    """A solution of (19) turned into a gain.

    Attributes
    ----------
    K : ndarray, shape (1, n-1)
        ``W X^{-1}``.
    X : ndarray, shape (n-1, n-1)
    W : ndarray, shape (1, n-1)
    P : ndarray, shape (n-1, n-1)
        ``X^{-1}``.
    status : str
        cvxpy status of the solve.
    alpha, T : float
        Decay rate and uncertainty bound of the solve.
    norm : float
        ``‖K‖_2``.
    bound : float
        LMI bound on ``‖K‖`` (``nan`` if none).
    cert : GainCertificate or None
        Set by :meth:`SolveSession.verified`.
    """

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


class SolveSession:
    """Bookkeeping of solves (count, time, solver, options) for one synthesis.

    Parameters
    ----------
    model : Lmi19Problems
    solver : str
        An installed cvxpy solver (see :func:`check_solver`).
    solver_options : dict or None
        Passed to ``Problem.solve``.
    """

    def __init__(self, model: Lmi19Problems, solver: str, solver_options: dict | None):
        self.model = model
        self.solver = solver
        self.options = dict(solver_options or {})
        self.n_solves = 0
        self.time = 0.0
        self.last_status = None

    def solve(self, kind: str) -> str:
        """Solve problem ``kind`` at the current parameters; the cvxpy status (or ``"solver_error (...)"``)."""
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
        except (TypeError, ValueError, OverflowError) as exc:
            if not self.options:
                raise
            # the solver refuses a setting (unknown name, wrong type or range): the caller's solver_options
            raise InputError(f"solver_options={_shown(self.options)} refused by {self.solver}: {exc}") from None
        finally:
            self.time += time.perf_counter() - t0
            self.n_solves += 1
        self.last_status = status
        return status

    def candidate(self, status: str, bound: float = float("nan")) -> Candidate | None:
        """Extract ``K = W X^{-1}``, ``P = X^{-1}`` after a solve; None if unusable."""
        mdl = self.model
        if status not in FEASIBLE_STATUSES or mdl.X.value is None or mdl.W.value is None:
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
        return Candidate(
            K=K,
            X=X,
            W=W,
            P=P,
            status=status,
            alpha=float(mdl.alpha.value),
            T=float(mdl.T.value),
            norm=float(np.linalg.norm(K)),
            bound=bound,
        )

    def verified(self, cand: Candidate | None) -> bool:
        """Whether ``cand`` passes :func:`verify_gain` with ``P = X^{-1}`` (the certificate is cached on it)."""
        if cand is None:
            return False
        if cand.cert is None:
            cand.cert = verify_gain(cand.K, self.model.n, self.model.D, cand.T, cand.P, decay_rate=cand.alpha)
        return cand.cert.admissible


def check_solver(solver) -> str:
    """Upper-case name of an installed cvxpy solver.

    Raises
    ------
    InputError
        Not a string, or not installed.
    """
    import cvxpy as cp

    if not isinstance(solver, str):
        raise InputError(f"solver must be a string such as 'CLARABEL', got {solver!r}")
    name = solver.upper()
    installed = cp.installed_solvers()
    if name not in installed:
        raise InputError(f"solver {solver!r} is not installed; installed: {installed}")
    return name


#: Keyword arguments of cvxpy's ``Problem.solve`` that solver_options may set (the others would change the problem).
_CVXPY_SOLVE_OPTIONS = ("verbose", "warm_start", "ignore_dpp", "enforce_dpp", "canon_backend")


def _shown(value, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _solver_settings(solver: str) -> tuple[str, ...] | None:
    """The names of the settings ``solver`` accepts, where the solver can tell (Clarabel); else None."""
    if solver != "CLARABEL":
        return None
    try:
        import clarabel

        names = {a for a in dir(clarabel.DefaultSettings()) if not a.startswith("_") and a != "default"}
    except Exception:  # pragma: no cover - Clarabel missing or without DefaultSettings
        return None
    return tuple(sorted(names | {"use_quad_obj"}))


def check_solver_options(solver: str, solver_options) -> dict:
    """``solver_options`` as a dict of settings for ``solver`` (an installed name from :func:`check_solver`).

    ``None`` means no settings.  Keys must be strings; ``solver`` itself and
    cvxpy's problem-changing arguments (``gp``, ``qcp``, ...) are refused, and
    for Clarabel every key must be one of its settings or one of
    :data:`_CVXPY_SOLVE_OPTIONS`.  Other solvers check their settings when
    called (a refusal is then an :class:`~nonholo.errors.InputError` too).

    Raises
    ------
    InputError
        Not a mapping, a key that is not a string, or an unknown setting
        (the valid ones are listed where the solver can tell).
    """
    if solver_options is None:
        return {}
    if not isinstance(solver_options, Mapping):
        raise InputError(
            f"solver_options={_shown(solver_options)} ({type(solver_options).__name__}) must be a dict of settings of "
            f"the solver {solver}, e.g. {{'max_iter': 200}} for CLARABEL, or None"
        )
    options = dict(solver_options)
    bad_keys = [k for k in options if not isinstance(k, str)]
    if bad_keys:
        raise InputError(f"solver_options keys must be setting names (strings); got {bad_keys[0]!r} ({type(bad_keys[0]).__name__})")
    import cvxpy as cp

    solve_args = set(inspect.signature(cp.Problem._solve).parameters) - {"self", "kwargs"}
    reserved = sorted((solve_args | {"solver", "method"}) - set(_CVXPY_SOLVE_OPTIONS))
    clash = sorted(set(options) & set(reserved))
    if clash:
        raise InputError(
            f"solver_options may not set {clash}: solver= chooses the solver, and {[r for r in reserved if r != 'solver']} would change the problem; "
            f"cvxpy's {list(_CVXPY_SOLVE_OPTIONS)} and the solver's own settings are allowed"
        )
    settings = _solver_settings(solver)
    if settings is not None:
        unknown = sorted(set(options) - set(settings) - set(_CVXPY_SOLVE_OPTIONS))
        if unknown:
            raise InputError(
                f"unknown solver_options {unknown} for {solver}; valid settings are {list(settings)} "
                f"and cvxpy's {list(_CVXPY_SOLVE_OPTIONS)}"
            )
    return options


def infeasible_error(status: str, sess: SolveSession, kind: str, T: float, gain_bound: float | None, decay: float) -> InfeasibleError:
    """:class:`InfeasibleError` naming the status, problem size, data and what to relax."""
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
        + (
            ", increase gain_bound (it is imposed through the sufficient bound W X^-1 W^T <= gain_bound^2 lambda_min(X))"
            if gain_bound is not None
            else ""
        )
        + (", lower decay_rate" if decay else "")
        + "; the LMI is more conservative for larger n "
        "(see max_feasible_uncertainty)."
    )


def raise_for_status(status: str, sess: SolveSession, kind: str, T: float, gain_bound: float | None, decay: float) -> None:
    """Return if ``status`` holds a solution; else raise :class:`InfeasibleError` or :class:`SynthesisError`."""
    if status in FEASIBLE_STATUSES:
        return
    if status in INFEASIBLE_STATUSES:
        raise infeasible_error(status, sess, kind, T, gain_bound, decay)
    raise SynthesisError(
        f"solver {sess.solver} failed on LMI (19) (n={sess.model.n}, D={sess.model.D:g}, "
        f"T={T:g}): status '{status}'. Try another solver (e.g. solver='SCS') or a "
        "larger margin."
    )


def unverified_error(cand: Candidate | None, sess: SolveSession, T: float) -> SynthesisError:
    """:class:`SynthesisError` for a solution that failed :func:`verify_gain` (or none usable)."""
    if cand is not None and cand.cert is not None:
        detail = cand.cert.message
    else:
        detail = "no usable solution (X not positive definite or missing)"
    return SynthesisError(
        f"the solution of LMI (19) from {sess.solver} (status '{sess.last_status}', "
        f"n={sess.model.n}, D={sess.model.D:g}, T={T:g}) failed independent "
        f"verification: {detail}. Try a larger margin or another solver."
    )
