"""The symbolic derivation of a Lagrangian model (sympy): D, C, G, J̇ q̇, the null space R, the regressor Y and Y0,
and the source of its generated kernels (:mod:`nonholo.codegen`).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import codegen
from ..errors import InputError
from .lagrangian_checks import _free, _fresh, _numeric, _short, _simp


# ----------------------------------------------------------------- symbolic
@dataclass(frozen=True)
class LagrangianSymbolic:
    """The symbolic quantities of a :class:`LagrangianModel` (sympy objects).

    Attributes
    ----------
    q, dq : tuple of sympy.Symbol
        Coordinates and velocities, length n.
    dq_ref, ddq_ref : tuple of sympy.Symbol
        Reference velocity and acceleration symbols of the regressor, length n.
    parameters : tuple of sympy.Symbol
        All parameters, in the order of ``kernel_parameters()``.
    unknown : tuple of sympy.Symbol
        The unknown parameters β, in order.
    kinetic_energy, potential_energy : sympy.Expr
    mass_matrix, coriolis_matrix : sympy.Matrix, (n, n)
    gravity : sympy.Matrix, (n, 1)
    input_matrix : sympy.Matrix, (n, r)
    constraint_matrix : sympy.Matrix, (m, n)
    constraint_drift : sympy.Matrix, (m, 1)
        J̇(q, q̇) q̇.
    null_space : sympy.Matrix, (n, n − m)
    regressor : sympy.Matrix, (n, p)
    known_terms : sympy.Matrix, (n, 1)
        Y0: the terms of D q̈_r + C q̇_r + G independent of the unknowns.
    """

    q: tuple
    dq: tuple
    dq_ref: tuple
    ddq_ref: tuple
    parameters: tuple
    unknown: tuple
    kinetic_energy: Any
    potential_energy: Any
    mass_matrix: Any
    coriolis_matrix: Any
    gravity: Any
    input_matrix: Any
    constraint_matrix: Any
    constraint_drift: Any
    null_space: Any
    regressor: Any
    known_terms: Any


_SYMBOLIC_FIELDS = [f.name for f in dataclasses.fields(LagrangianSymbolic)]


# ------------------------------------------------------------- null space
def _common_factor_free(col):
    """Divide a column by the product of factors common to all its nonzero entries."""
    import sympy

    entries = [_simp(e) for e in col]
    nonzero = [e for e in entries if e != 0]
    if not nonzero:
        return sympy.Matrix(entries)
    common = None
    for e in nonzero:
        f = sympy.factor(e)
        coeff, factors = f.as_coeff_mul()
        bag: dict = {}
        if coeff.is_Rational and coeff != 1:
            bag[abs(coeff)] = 1
        for fac in factors:
            base, exp = fac.as_base_exp()
            if exp.is_Integer and exp > 0:
                bag[base] = bag.get(base, 0) + int(exp)
        common = bag if common is None else {b: min(k, bag[b]) for b, k in common.items() if b in bag}
    divisor = sympy.Integer(1)
    for b, k in (common or {}).items():
        divisor *= b**k
    out = [_simp(e / divisor) for e in entries]
    return sympy.Matrix(out)


def _build_null_space(J, q, params, rng):
    """A basis of ker J by Cramer's rule on the best-conditioned pivot columns."""
    import sympy

    m, n = J.shape
    ones = {s: 1.0 for s in params}
    samples = rng.uniform(-1.0, 1.0, (24, n))
    best, best_score = None, -1.0
    for piv in itertools.combinations(range(n), m):
        JP = J[:, list(piv)]
        det = _simp(JP.det())
        if det == 0:
            continue
        adj = JP.adjugate()
        cols = []
        for f in (j for j in range(n) if j not in piv):
            xp = -(adj * J[:, f])
            col = sympy.zeros(n, 1)
            for k, i in enumerate(piv):
                col[i] = xp[k]
            col[f] = det
            col = _common_factor_free(col)
            if col[f].could_extract_minus_sign():
                col = -col
            cols.append(col)
        R = sympy.Matrix.hstack(*cols)
        fn = _numeric(R, q, ones)
        score = math.inf
        for qs in samples:
            try:
                s = np.linalg.svd(fn(*qs), compute_uv=False)
            except Exception:
                score = 0.0
                break
            if not np.all(np.isfinite(s)):
                score = 0.0
                break
            score = min(score, float(s[-1] / max(1.0, s[0])))
        if score > best_score * (1 + 1e-9):
            best, best_score = R, score
    if best is None:
        raise InputError(f"constraints J(q) = {_short(J)} has rank < {m} everywhere: the constraints are dependent; remove redundant rows")
    return best


def _check_null_space(R, J, q, values, rng, given: bool):
    import sympy

    m, n = J.shape
    JR = (J * R).applyfunc(_simp)
    if JR != sympy.zeros(m, n - m):
        f = _numeric(JR, q, values)
        worst = max(float(np.abs(f(*rng.uniform(-1, 1, n))).max()) for _ in range(16))
        if worst > 1e-9:
            what = "null_space" if given else "the computed null space"
            raise InputError(
                f"{what} R(q) does not satisfy J(q) R(q) = 0: J R = {_short(JR)} (max |J R| = {worst:.3g} at random states); "
                "give a matrix whose columns are admissible velocities"
            )
    f = _numeric(R, q, values)
    deficient = 0
    for _ in range(16):
        s = np.linalg.svd(f(*rng.uniform(-1, 1, n)), compute_uv=False)
        if s[-1] <= 1e-10 * max(1.0, s[0]):
            deficient += 1
    if deficient > 8:
        raise InputError(f"null_space R(q) has rank < {n - m} at most random states; its columns must be independent")


# -------------------------------------------------------------- derivation
def _mass_matrix(T, dq):
    """D = ∂²T/∂q̇², refusing a T that is not ½ q̇ᵀ D(q) q̇."""
    import sympy

    dqv = sympy.Matrix(dq)
    D = sympy.hessian(T, dq).applyfunc(_simp)
    if _free(D) & set(dq):
        raise InputError(
            f"kinetic_energy is not quadratic in the velocities: ∂²T/∂q̇² = {_short(D)} still depends on "
            f"{sorted(map(str, _free(D) & set(dq)))}; "
            "the class (1) needs T = ½ q̇ᵀ D(q) q̇"
        )
    rest = _simp(T - (dqv.T * D * dqv)[0, 0] / 2)
    if rest != 0:
        raise InputError(
            f"kinetic_energy has terms that are not quadratic in the velocities (T − ½ q̇ᵀ D q̇ = {_short(rest)}); "
            "the class (1) needs T = ½ q̇ᵀ D(q) q̇ (no linear or constant terms in q̇)"
        )
    return D


def _coriolis_matrix(D, q, dq):
    """C from the Christoffel symbols of the first kind (Ḋ − 2C skew)."""
    import sympy

    n = len(q)
    dD = [D.diff(qi) for qi in q]
    C = sympy.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = _simp(sum(sympy.Rational(1, 2) * (dD[i][k, j] + dD[j][k, i] - dD[k][i, j]) * dq[i] for i in range(n)))
    return C


def _gravity(V, q):
    """G = ∂V/∂q as a column."""
    import sympy

    return sympy.Matrix([_simp(sympy.diff(V, qi)) for qi in q])


def _constraint_drift(J, q, dq):
    """J̇(q, q̇) q̇ = Σ_i (∂J/∂q_i) q̇_i q̇."""
    import sympy

    Jdot = sum((J.diff(q[i]) * dq[i] for i in range(len(q))), sympy.zeros(*J.shape))
    return (Jdot * sympy.Matrix(dq)).applyfunc(_simp)


def _null_space(J, q, params, values, R_user, rng):
    """The given basis of ker J (simplified) or a computed one, checked J R = 0 and full rank."""
    if R_user is None:
        R = _build_null_space(J, q, params, rng)
        _check_null_space(R, J, q, values, rng, given=False)
    else:
        R = R_user.applyfunc(_simp)
        _check_null_space(R, J, q, values, rng, given=True)
    return R


def _reference_symbols(q, taken: set) -> tuple[tuple, tuple]:
    """Fresh symbols q̇_r and q̈_r (one per coordinate) that clash with nothing in ``taken``."""
    import sympy

    dq_ref = tuple(sympy.Symbol(_fresh(f"{s.name}_dot_r", taken)) for s in q)
    ddq_ref = tuple(sympy.Symbol(_fresh(f"{s.name}_ddot_r", taken)) for s in q)
    return dq_ref, ddq_ref


def _check_linear_in_unknowns(Ei, i: int, name: str, beta: list) -> None:
    """Refuse a row of D q̈_r + C q̇_r + G with a term of second order in β, naming it."""
    import sympy

    terms = sympy.Add.make_args(Ei)
    for a, b in itertools.combinations_with_replacement(beta, 2):
        if _simp(sympy.diff(Ei, a, b)) != 0:
            bad = [t for t in terms if sympy.diff(t, a, b) != 0]
            shown = ", ".join(_short(t, 60) for t in bad[:3]) or _short(Ei)
            raise InputError(
                f"the dynamics are not linear in the unknown parameters {[str(s) for s in beta]}: row {i} ({name}) of "
                f"D q̈_r + C q̇_r + G contains {shown}, which is nonlinear in {sorted({str(a), str(b)})}. "
                "The adaptive law needs D q̈_r + C q̇_r + G = Y β; introduce a new symbol for the combination "
                "(e.g. mass times length, or an inertia about a fixed point) and list it in unknown="
            )


def _regressor(E, q, unknown):
    """(Y, Y0) with E = Y β + Y0 (Property 2 with known terms), E = D q̈_r + C q̇_r + G; refuses E not linear in β.

    Y0 = E at β = 0: the terms no unknown multiplies, made of the known parameters (docs/derivation.md §11).
    """
    import sympy

    n = len(q)
    beta = list(unknown)
    zero = {b: 0 for b in beta}
    Y = sympy.zeros(n, len(beta))
    Y0 = sympy.zeros(n, 1)
    for i in range(n):
        Ei = sympy.expand(E[i])
        _check_linear_in_unknowns(Ei, i, str(q[i]), beta)
        Y0[i] = _simp(Ei.xreplace(zero))
        for j, b in enumerate(beta):
            Y[i, j] = _simp(sympy.diff(Ei, b).xreplace(zero))
    return Y, Y0


def _derive(q, dq, T, V, J, B, params, unknown, R_user, values) -> dict:
    """Every symbolic quantity of the model, keyed as the fields of :class:`LagrangianSymbolic`."""
    import sympy

    rng = np.random.default_rng(0)
    D = _mass_matrix(T, dq)
    C = _coriolis_matrix(D, q, dq)
    G = _gravity(V, q)
    drift = _constraint_drift(J, q, dq)
    R = _null_space(J, q, params, values, R_user, rng)
    taken = {str(s) for s in _free(T) | _free(V) | _free(J) | _free(B) | set(q) | set(dq) | set(params)}
    dq_ref, ddq_ref = _reference_symbols(q, taken)
    Y, Y0 = _regressor(D * sympy.Matrix(ddq_ref) + C * sympy.Matrix(dq_ref) + G, q, unknown)
    return {
        "q": tuple(q),
        "dq": tuple(dq),
        "dq_ref": dq_ref,
        "ddq_ref": ddq_ref,
        "parameters": tuple(params),
        "unknown": tuple(unknown),
        "kinetic_energy": T,
        "potential_energy": V,
        "mass_matrix": D,
        "coriolis_matrix": C,
        "gravity": G,
        "input_matrix": B,
        "constraint_matrix": J,
        "constraint_drift": drift,
        "null_space": R,
        "regressor": Y,
        "known_terms": Y0,
    }


def _build_source(key: str, sym: dict) -> str:
    import sympy

    q, dq, dqr, ddqr, params = sym["q"], sym["dq"], sym["dq_ref"], sym["ddq_ref"], sym["parameters"]
    K = codegen.KernelSpec
    specs = [
        K("mass_matrix", (("q", q),), sym["mass_matrix"]),
        K("coriolis_matrix", (("q", q), ("dq", dq)), sym["coriolis_matrix"]),
        K("gravity", (("q", q),), sym["gravity"], vector=True),
        K("input_matrix", (("q", q),), sym["input_matrix"]),
        K("constraint_matrix", (("q", q),), sym["constraint_matrix"]),
        K("constraint_drift", (("q", q), ("dq", dq)), sym["constraint_drift"], vector=True),
        K("null_space", (("q", q),), sym["null_space"]),
        K("regressor", (("q", q), ("dq", dq), ("dq_ref", dqr), ("ddq_ref", ddqr)), sym["regressor"]),
        K("known_terms", (("q", q), ("dq", dq), ("dq_ref", dqr), ("ddq_ref", ddqr)), sym["known_terms"], vector=True),
    ]
    meta = {
        "kind": "lagrangian",
        "n": len(q),
        "m": int(sym["constraint_matrix"].shape[0]),
        "r": int(sym["input_matrix"].shape[1]),
        "coordinate_names": [str(s) for s in q],
        "parameter_fields": [str(s) for s in params],
        "unknown": [str(s) for s in sym["unknown"]],
        "known_terms": bool(any(e != 0 for e in sym["known_terms"])),
        "symbolic": {k: sympy.srepr(sympy.ImmutableMatrix(v) if isinstance(v, sympy.MatrixBase) else v) for k, v in sym.items()},
    }
    return codegen.generate_source(key, specs, params, meta)
