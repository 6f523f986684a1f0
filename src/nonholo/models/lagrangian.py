"""Models of the class (1)–(2) derived from a Lagrangian with sympy.

:func:`from_lagrangian` takes the kinetic and potential energy, the
constraint matrix J(q) and the input matrix B(q) as sympy expressions and
returns a :class:`LagrangianModel` — a :class:`~nonholo.models.KernelModel`
with the same interface as the hand-written robot:

* ``D(q) = ∂²T/∂q̇²`` (T must be a quadratic form in q̇),
* ``C(q, q̇)`` from the Christoffel symbols of the first kind,
  ``C_kj = Σ_i ½(∂D_kj/∂q_i + ∂D_ki/∂q_j − ∂D_ij/∂q_k) q̇_i``, so that
  ``Ḋ − 2C`` is skew (Property 1),
* ``G(q) = ∂V/∂q``, ``J``, ``J̇ q̇ = Σ_i (∂J/∂q_i) q̇_i q̇``, ``B``,
* a basis ``R(q)`` of ker J (given, or built by Cramer's rule on the best
  conditioned pivot columns, common factors removed, checked ``J R = 0``),
* the regressor ``Y(q, q̇, q̇_r, q̈_r)`` and the known terms
  ``Y0(q, q̇, q̇_r, q̈_r)`` with ``D q̈_r + C q̇_r + G = Y β + Y0``
  (Property 2, eq. 3 corrected; docs/derivation.md §11), β the ``unknown``
  parameters in order and Y0 the terms no unknown multiplies (made of the
  known parameters, those in ``parameters`` and not in ``unknown``);
  dynamics that are not linear in β are refused, naming the offending term.

The numeric code is generated once (see :mod:`nonholo.codegen`) and cached
on disk and in-process.
"""

from __future__ import annotations

import dataclasses
import itertools
import keyword
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .. import codegen
from ..errors import InputError, ShapeError
from ..units import guess_unit
from .base import KernelModel, ModelKernels, validate_parameters, zero_known_terms

__all__ = ["from_lagrangian", "LagrangianModel", "LagrangianSymbolic"]

_KERNEL_NAMES = ModelKernels._fields
#: Version of the generated kernel set (part of the cache key: 2 added ``known_terms``).
KERNEL_SET_VERSION = 2
#: Random configurations (q ∈ [−1, 1]^n, seed 0) at which D > 0 is checked.
PD_SAMPLES = 16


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


# ------------------------------------------------------------------ checks
def _symbol_list(label: str, value) -> list:
    import sympy

    if isinstance(value, sympy.MatrixBase):
        value = list(value)
    if isinstance(value, sympy.Basic) or not isinstance(value, (list, tuple)):
        raise InputError(f"{label} must be a list of sympy symbols, got {type(value).__name__}; e.g. {label}=[x, y, theta]")
    out = []
    for i, s in enumerate(value):
        if not isinstance(s, sympy.Symbol):
            raise InputError(f"{label}[{i}] = {s!r} is not a sympy Symbol; pass plain symbols (sympy.symbols('x y theta'))")
        out.append(s)
    dup = sorted({str(s) for s in out if out.count(s) > 1})
    if dup:
        raise InputError(f"{label} lists {dup} more than once; every coordinate must appear exactly once")
    return out


def _matrix(label: str, value, shape_hint: str):
    import sympy

    try:
        M = sympy.Matrix(value)
    except Exception as exc:
        raise InputError(f"{label} must be a sympy Matrix {shape_hint}, got {type(value).__name__} ({exc})") from None
    if M.has(*_NON_FINITE()):
        raise InputError(f"{label} = {_short(M)} has non-finite entries (nan, oo or zoo); every entry must be a finite expression")
    return M


def _NON_FINITE() -> tuple:
    import sympy

    return (sympy.nan, sympy.zoo, sympy.oo, -sympy.oo)


def _energy(label: str, value):
    """T or V as a sympy expression: text is parsed, None and what is not a finite scalar expression refused."""
    import sympy

    if value is None:
        raise InputError(f"{label} must be a sympy expression (or 0), got None")
    try:
        e = sympy.sympify(value)
    except (sympy.SympifyError, SyntaxError, TypeError, ValueError) as exc:
        raise InputError(
            f"{label}={_short(repr(value))} cannot be read as a sympy expression: {_short(' '.join(str(exc).split()), 200)}"
        ) from None
    if not isinstance(e, sympy.Expr):
        raise InputError(f"{label} must be a scalar sympy expression, got {type(e).__name__} ({_short(e)})")
    if e.has(*_NON_FINITE()):
        raise InputError(f"{label} = {_short(e)} is not finite (contains nan, oo or zoo)")
    return e


def _free(expr) -> set:
    return set(expr.free_symbols) if hasattr(expr, "free_symbols") else set()


def _short(expr, limit: int = 100) -> str:
    s = str(expr)
    return s if len(s) <= limit else s[: limit - 3] + "..."


def _fresh(name: str, taken: set) -> str:
    while name in taken:
        name += "_"
    taken.add(name)
    return name


def _class_name(name: str) -> str:
    parts = re.split(r"[^0-9A-Za-z]+", name)
    base = "".join(p[:1].upper() + p[1:] for p in parts if p) or "Lagrangian"
    if base[0].isdigit():
        base = "M" + base
    return base


def _simp(e):
    import sympy

    e = sympy.sympify(e)
    if e.is_number or e.is_Symbol:
        return e
    try:
        return sympy.simplify(e) if sympy.count_ops(e) < 400 else sympy.expand(e)
    except Exception:  # pragma: no cover - simplify is a heuristic
        return sympy.expand(e)


def _numeric(exprs, args, values):
    """A numpy function of the q symbols with the parameter values substituted."""
    import sympy

    fn = sympy.lambdify(args, sympy.Matrix(exprs).xreplace(values), "numpy")
    return lambda *a: np.array(fn(*a), dtype=float)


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


# ------------------------------------------------------------------ model
class LagrangianModel(KernelModel):
    """Base class of the models made by :func:`from_lagrangian`.

    Each call of :func:`from_lagrangian` with a new structure creates a
    subclass carrying the generated kernels, its frozen parameter dataclass
    ``Parameters`` (one float field per parameter symbol, SI units) and the
    default values.  Instances are immutable; :meth:`replace` changes values.

    Parameters
    ----------
    params : Parameters, optional
        Parameter values; defaults to the values given to :func:`from_lagrangian`.

    Attributes
    ----------
    Parameters : type
        The generated frozen dataclass.
    parameter_names : tuple of str
        The unknown parameters β (what the controller adapts).
    all_parameter_names : tuple of str
        Every parameter, in the order of :meth:`kernel_parameters`.
    """

    Parameters: type
    all_parameter_names: tuple[str, ...] = ()
    _defaults: ClassVar[dict] = {}
    _unknown_index: tuple[int, ...] = ()
    _module: Any = None
    _spec: ClassVar[dict] = {}

    def __init__(self, params=None) -> None:
        cls = type(self)
        if cls is LagrangianModel:
            raise TypeError("LagrangianModel is a base class; build a model with nonholo.from_lagrangian(...)")
        self.params = params if params is not None else cls.Parameters(**cls._defaults)
        if not isinstance(self.params, cls.Parameters):
            raise TypeError(f"params must be {cls.Parameters.__name__}, got {type(self.params).__name__}")
        self._check_positive_definite()

    def _check_positive_definite(self) -> None:
        rng = np.random.default_rng(0)
        for q in rng.uniform(-1.0, 1.0, (PD_SAMPLES, self.n)):
            try:
                with np.errstate(over="ignore", invalid="ignore"):  # huge parameter values: refused just below
                    D = self.mass_matrix(q)
            except OverflowError:
                D = np.full((self.n, self.n), np.inf)
            if not np.all(np.isfinite(D)):
                raise InputError(
                    f"{self.name}: the mass matrix D(q) is not finite at q = {np.round(q, 4).tolist()} with {self.params}; "
                    "give finite parameter values of physical size"
                )
            ev = np.linalg.eigvalsh(0.5 * D + 0.5 * D.T)  # halves first: D + Dᵀ may overflow
            if ev[0] <= 1e-10 * max(1.0, abs(ev[-1])):
                raise InputError(
                    f"{self.name}: the mass matrix D(q) = ∂²T/∂q̇² is not positive definite at q = {np.round(q, 4).tolist()} "
                    f"with {self.params} (eigenvalues {[float(format(e, '.6g')) for e in ev]}); D is singular or indefinite. Every "
                    "velocity must carry kinetic energy: check that T has a term for each coordinate and that masses "
                    "and inertias are positive"
                )

    def kernel_parameters(self) -> np.ndarray:
        """All parameter values, ordered as ``all_parameter_names``."""
        return np.array([getattr(self.params, f) for f in self.all_parameter_names], dtype=float)

    def parameter_vector(self) -> np.ndarray:
        """The true values of the unknown parameters β, ordered as ``parameter_names``."""
        return self._kp()[list(self._unknown_index)].copy()

    @property
    def symbolic(self) -> LagrangianSymbolic:
        """The sympy expressions the kernels were generated from."""
        cls = type(self)
        cached = cls.__dict__.get("_symbolic_cache")
        if cached is None:
            import sympy

            meta = codegen.metadata(cls._module)["symbolic"]
            values = {}
            for k in _SYMBOLIC_FIELDS:
                v = sympy.sympify(meta[k])
                values[k] = sympy.Matrix(v) if isinstance(v, sympy.MatrixBase) else v
            cached = LagrangianSymbolic(**values)
            cls._symbolic_cache = cached
        return cached

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other.params == self.params  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((type(self), self.params))

    def __reduce__(self):
        cls = type(self)
        return (_rebuild, (cls._spec, dataclasses.asdict(self.params)))


def _rebuild(spec: dict, values: dict) -> LagrangianModel:
    spec = dict(spec)
    params = spec.pop("parameters")
    return from_lagrangian(parameters={s: values[str(s)] for s in params}, **spec)


_CLASSES: dict = {}


def _parameters_class(cname: str, name: str, fields: Sequence[str], units: Mapping | None = None) -> type:
    """The frozen dataclass ``<cname>Parameters`` with one float field per parameter, validated on creation.

    Each field's unit is in its metadata (``"unit"``): the one given in ``units``, else read from the name.
    """
    units = dict(units or {})

    def __post_init__(self) -> None:
        validate_parameters(self)

    Parameters = dataclasses.make_dataclass(
        f"{cname}Parameters",
        [(f, float, dataclasses.field(metadata={"unit": units.get(f) or guess_unit(f, "beta")})) for f in fields],
        frozen=True,
        namespace={"__post_init__": __post_init__, "__doc__": f"Parameters of the {name} model (SI units): {', '.join(fields)}."},
    )
    Parameters.__module__ = __name__
    return Parameters


def _model_class(key: str, module, meta: dict, name: str, input_names: tuple, defaults: dict, spec: dict, units=()) -> type:
    """The subclass of :class:`LagrangianModel` for this structure, name, defaults and units (made once, then reused)."""
    ck = (key, name, input_names, tuple(defaults.items()), tuple(units))
    cls = _CLASSES.get(ck)
    if cls is not None:
        return cls
    fields = meta["parameter_fields"]
    cname = _class_name(name)
    Parameters = _parameters_class(cname, name, fields, dict(units))
    kernels = ModelKernels(**{k: getattr(module, k) for k in _KERNEL_NAMES})
    if not meta["known_terms"]:
        kernels = kernels._replace(known_terms=zero_known_terms)  # Y0 ≡ 0: the loop folds the known-term code away
    unknown = meta["unknown"]
    attrs = {
        "__doc__": (
            f"{name}: model generated by nonholo.from_lagrangian; q = ({', '.join(meta['coordinate_names'])}), β = ({', '.join(unknown)})."
        ),
        "__module__": __name__,
        "n": meta["n"],
        "m": meta["m"],
        "r": meta["r"],
        "name": name,
        "coordinate_names": tuple(meta["coordinate_names"]),
        "input_names": input_names,
        "parameter_names": tuple(unknown),
        "all_parameter_names": tuple(fields),
        **_unit_attributes(dict(units), tuple(meta["coordinate_names"]), input_names, tuple(unknown)),
        "kernels": kernels,
        "Parameters": Parameters,
        "_defaults": dict(defaults),
        "_unknown_index": tuple(fields.index(u) for u in unknown),
        "_module": module,
        "_spec": spec,
        "key": key,
    }
    cls = type(f"{cname}Model", (LagrangianModel,), attrs)
    _CLASSES[ck] = cls
    return cls


# -------------------------------------------------------------- public API
def from_lagrangian(
    *,
    q: Sequence,
    dq: Sequence,
    kinetic_energy,
    constraints,
    input_matrix,
    parameters: Mapping,
    unknown: Sequence,
    potential_energy=0,
    null_space=None,
    name: str = "lagrangian",
    input_names: Sequence[str] | None = None,
    units: Mapping[str, str] | None = None,
) -> LagrangianModel:
    """A model of the class (1)–(2) from its Lagrangian (sympy).

    Parameters
    ----------
    q, dq : sequence of sympy.Symbol, length n
        Generalised coordinates and their velocities (distinct symbols).
    kinetic_energy : sympy.Expr
        T(q, q̇) = ½ q̇ᵀ D(q) q̇, in J; may involve parameter symbols.
    constraints : sympy.Matrix, shape (m, n), 1 ≤ m < n
        J(q) of the constraint J(q) q̇ = 0 (one row per constraint).
    input_matrix : sympy.Matrix, shape (n, r)
        B(q): the generalised force of the inputs τ is B τ.
    parameters : mapping sympy.Symbol -> float
        Every parameter symbol with its true value (SI units); the order is
        that of :meth:`LagrangianModel.kernel_parameters`.
    unknown : sequence of sympy.Symbol
        The parameters β the controller adapts (a subset of ``parameters``);
        D q̈_r + C q̇_r + G must be affine in them: ``Y β + Y0`` with Y0
        (:meth:`~nonholo.models.MechanicalModel.known_terms`) the terms of the
        known parameters, which the controller feeds forward.
    potential_energy : sympy.Expr, default 0
        V(q), in J.
    null_space : sympy.Matrix, shape (n, n − m), optional
        A basis R(q) of ker J; computed symbolically when omitted.
    name : str
        Model name (reports, class name).
    input_names : sequence of str, optional
        Names of τ; default ``tau_1 … tau_r``.
    units : mapping str -> str, optional
        SI units by coordinate, input or parameter name, known or unknown (e.g.
        ``{"phi": "rad", "f_drive": "N", "R": "Ω"}``); the others are read from the
        names (:func:`nonholo.units.guess_unit`).  Figures, tables and reports show them
        (:attr:`~nonholo.models.MechanicalModel.physical_units`).

    Returns
    -------
    LagrangianModel
        With ``parameter_names`` (unknowns), ``coordinate_names``,
        ``input_names``, ``name``, ``kernel_parameters()``,
        ``parameter_vector()``, ``replace(**values)`` and ``symbolic``.

    Raises
    ------
    InputError
        Ill-posed input: q/dq of different lengths or not symbols, symbols
        without a value (listed), non-finite values, unknown parameters not
        in ``parameters``, T not quadratic in q̇, dynamics not linear in the
        unknowns (the term is named),
        D not positive definite at random states, a null space with J R ≠ 0.
    ShapeError
        ``constraints`` not m × n with 1 ≤ m < n, ``input_matrix`` not n × r,
        ``null_space`` not n × (n − m).

    Examples
    --------
    >>> x, y, th, dx, dy, dth, m, I0 = sympy.symbols("x y theta dx dy dtheta m I0")  # doctest: +SKIP
    >>> model = from_lagrangian(q=[x, y, th], dq=[dx, dy, dth],               # doctest: +SKIP
    ...     kinetic_energy=(m * (dx**2 + dy**2) + I0 * dth**2) / 2,
    ...     constraints=sympy.Matrix([[sympy.cos(th), sympy.sin(th), 0]]),
    ...     input_matrix=B, parameters={m: 0.5, I0: 0.5}, unknown=[m, I0])
    """
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"name must be a non-empty string (the model name), got {name!r}")
    qs, dqs = _check_coordinates(q, dq)
    params, values = _check_parameters(parameters, qs, dqs)
    unk = _check_unknown(unknown, values)
    T, V, J, B, R_user = _check_expressions(kinetic_energy, potential_energy, constraints, input_matrix, null_space, len(qs))
    _check_free_symbols(qs, dqs, params, unk, T=T, V=V, J=J, B=B, R=R_user)
    _check_finite_at_values(values, T=T, V=V, J=J, B=B, R=R_user)
    input_names = _input_names(input_names, B.shape[1])
    unit_items = _check_units(units, [str(x) for x in qs], input_names, [str(s) for s in params])
    return _make_model(qs, dqs, T, V, J, B, R_user, params, values, unk, name, input_names, unit_items)


def _check_units(units, coordinates, inputs, parameters) -> tuple:
    """``units`` as sorted (name, unit) pairs, every name one of the model's coordinates, inputs or parameters."""
    if units is None:
        return ()
    if not isinstance(units, Mapping):
        raise InputError(f"units must be a dict {{name: unit}}, got {type(units).__name__}")
    valid = [*coordinates, *inputs, *parameters]
    for key, value in units.items():
        if key not in valid:
            raise InputError(f"units names {key!r}, which is not a coordinate, input or parameter; valid names: {valid}")
        if not isinstance(value, str):
            raise InputError(f"units[{key!r}] = {value!r} must be a string such as 'm', 'rad' or 'N·m'")
    return tuple(sorted(units.items()))


def _unit_attributes(units: dict, coordinates: tuple, inputs: tuple, unknown: tuple) -> dict:
    """The class attributes coordinate_units, input_units, parameter_units (given or read from the names)."""
    out = {}
    for attr, kind, names in (("coordinate_units", "q", coordinates), ("input_units", "tau", inputs), ("parameter_units", "beta", unknown)):
        out[attr] = tuple(units.get(n, guess_unit(n, kind)) for n in names)
    return out


# ---------------------------------------------------------- input checks
def _check_coordinates(q, dq) -> tuple[list, list]:
    """q and dq as lists of distinct symbols, n ≥ 2 of each, no symbol in both."""
    qs = _symbol_list("q", q)
    dqs = _symbol_list("dq", dq)
    n = len(qs)
    if n < 2:
        raise InputError(f"q has {n} coordinate(s); a nonholonomic system needs at least 2 (n ≥ 3 for a chained form)")
    if len(dqs) != n:
        raise InputError(f"q has {n} symbols but dq has {len(dqs)}; give one velocity symbol per coordinate, in the same order")
    both = sorted(str(s) for s in set(qs) & set(dqs))
    if both:
        raise InputError(f"symbols {both} appear in both q and dq; velocities need their own symbols (e.g. dx for x)")
    return qs, dqs


def _parameter_value(s, v, coordinates: set) -> float:
    """The finite float value of parameter ``s``, checking the symbol can name a field."""
    import sympy

    if not isinstance(s, sympy.Symbol):
        raise InputError(f"parameter key {s!r} is not a sympy Symbol; use the symbols of the expressions as keys")
    if s in coordinates:
        raise InputError(f"{s} is a coordinate or velocity and cannot also be a parameter")
    if not (s.name.isidentifier() and not keyword.iskeyword(s.name)) or s.name.startswith("_"):
        raise InputError(
            f"parameter name {s.name!r} is not a valid field name; use a Python identifier without a leading underscore (e.g. 'I_c')"
        )
    if isinstance(v, (str, bytes, bytearray, bool, np.bool_)):  # float("0.2") would pass a string for a number
        raise InputError(f"parameter {s} = {v!r} ({type(v).__name__}) is not a number; give its true value in SI units")
    try:
        fv = float(v)
    except (TypeError, ValueError):
        raise InputError(f"parameter {s} = {v!r} is not a number; give its true value in SI units") from None
    if not math.isfinite(fv):
        raise InputError(f"parameter {s} = {v!r} is not finite; give a finite value in SI units")
    return fv


def _check_parameters(parameters, qs, dqs) -> tuple[list, dict]:
    """The parameter symbols in order and their values {symbol: float}; names must be unique."""
    if not isinstance(parameters, Mapping):
        raise InputError(f"parameters must be a dict {{symbol: value}}, got {type(parameters).__name__}")
    coordinates = set(qs) | set(dqs)
    params: list = []
    values: dict = {}
    for s, v in parameters.items():
        values[s] = _parameter_value(s, v, coordinates)
        params.append(s)
    names = [s.name for s in params]
    dup = sorted({nm for nm in names if names.count(nm) > 1})
    if dup:
        raise InputError(f"parameters has several symbols named {dup} (different assumptions?); parameter names must be unique")
    return params, values


def _check_unknown(unknown, values: dict) -> list:
    """The unknown parameter symbols β, each with a value in ``values``."""
    if not isinstance(unknown, (list, tuple)) or not unknown:
        raise InputError("unknown must be a non-empty list of parameter symbols (the inertial parameters the controller adapts)")
    unk = _symbol_list("unknown", list(unknown))
    missing_u = sorted(str(s) for s in unk if s not in values)
    if missing_u:
        raise InputError(f"unknown parameters {missing_u} are not in parameters; give each a true value in parameters={{...}}")
    return unk


def _check_expressions(kinetic_energy, potential_energy, constraints, input_matrix, null_space, n: int):
    """T, V and the matrices J (m × n, 1 ≤ m < n), B (n × r) and R (n × (n − m) or None)."""

    T = _energy("kinetic_energy", kinetic_energy)
    V = _energy("potential_energy", potential_energy)
    J = _matrix("constraints", constraints, "(m × n)")
    B = _matrix("input_matrix", input_matrix, "(n × r)")
    m = J.shape[0]
    if J.shape[1] != n or not 1 <= m < n:
        raise ShapeError(
            f"constraints has shape {J.shape}, expected (m, {n}) with 1 ≤ m < {n} (one row per constraint J(q) q̇ = 0); "
            "for a single constraint pass a 1×n row, e.g. sympy.Matrix([[cos(theta), sin(theta), 0]])"
        )
    if B.shape[0] != n or B.shape[1] < 1:
        raise ShapeError(f"input_matrix has shape {B.shape}, expected ({n}, r) with r ≥ 1 (one column per input)")
    R_user = None
    if null_space is not None:
        R_user = _matrix("null_space", null_space, f"({n} × {n - m})")
        if R_user.shape != (n, n - m):
            raise ShapeError(f"null_space has shape {R_user.shape}, expected ({n}, {n - m}): one column per independent velocity")
    return T, V, J, B, R_user


def _check_free_symbols(qs, dqs, params, unk, *, T, V, J, B, R) -> None:
    """Refuse symbols without a value, velocities outside T, and unknowns in J, B or R (all problems at once)."""
    known = set(qs) | set(dqs) | set(params)
    config = set(qs) | set(params)
    problems = []
    for label, expr, allowed in (
        ("kinetic_energy", T, known),
        ("potential_energy", V, config),
        ("constraints", J, config),
        ("input_matrix", B, config),
        ("null_space", R, config),
    ):
        if expr is None:
            continue
        extra = _free(expr) - allowed
        if extra:
            vel = sorted(str(s) for s in extra & set(dqs))
            other = sorted(str(s) for s in extra - set(dqs))
            if other:
                problems.append(
                    f"{label} uses {other}, which have no value: add them to parameters={{symbol: value}} "
                    "(or to q/dq if they are coordinates)"
                )
            if vel:
                problems.append(f"{label} depends on the velocities {vel}; it must be a function of q (and parameters) only")
    for label, expr in (("constraints", J), ("input_matrix", B), ("null_space", R)):
        if expr is not None and _free(expr) & set(unk):
            problems.append(
                f"{label} depends on unknown parameters {sorted(str(s) for s in _free(expr) & set(unk))}; "
                "the adaptive law assumes known kinematics and actuation, so only inertial parameters may be unknown"
            )
    if problems:
        raise InputError("from_lagrangian: " + "; ".join(problems))


def _check_finite_at_values(values: dict, **exprs) -> None:
    """Refuse parameter values for which T, V, J, B or R is infinite or undefined (e.g. B = (…)/r with r = 0)."""
    import sympy

    names = {"T": "kinetic_energy", "V": "potential_energy", "J": "constraints", "B": "input_matrix", "R": "null_space"}
    subs = {s: sympy.Float(v) for s, v in values.items()}
    for label, e in exprs.items():
        if e is None:
            continue
        ev = e.xreplace(subs)
        if ev.has(*_NON_FINITE()):
            shown = ", ".join(f"{s} = {v:g}" for s, v in values.items())
            raise InputError(
                f"{names[label]} is not finite with the given parameter values ({shown}): {_short(ev)}; "
                "a value makes it divide by zero (e.g. a wheel radius r = 0); give physical values (r > 0)"
            )


def _input_names(input_names, r: int) -> tuple[str, ...]:
    """The names of τ: given (one per input) or ``tau_1 … tau_r``."""
    if input_names is None:
        return tuple(f"tau_{i + 1}" for i in range(r))
    if isinstance(input_names, (str, bytes)) or not isinstance(input_names, Iterable):
        raise InputError(f"input_names={input_names!r} must be a list of {r} strings (one name per input), or None")
    names = tuple(input_names)
    bad = [s for s in names if not isinstance(s, str)]
    if bad:
        raise InputError(f"input_names must be strings; got {bad[0]!r} ({type(bad[0]).__name__})")
    if len(names) != r:
        raise InputError(f"input_names has {len(names)} names for {r} inputs")
    return names


# ------------------------------------------------------- generation, class
def _make_model(qs, dqs, T, V, J, B, R_user, params, values, unk, name, input_names, units=()) -> LagrangianModel:
    """Load (or derive and generate) the kernels of the checked structure and instantiate its class."""
    import sympy

    Jm = sympy.ImmutableMatrix(J)
    Bm = sympy.ImmutableMatrix(B)
    Rm = None if R_user is None else sympy.ImmutableMatrix(R_user)
    key = codegen.canonical_key("lagrangian", KERNEL_SET_VERSION, tuple(qs), tuple(dqs), T, V, Jm, Bm, tuple(params), tuple(unk), Rm)

    def build() -> str:
        R = None if R_user is None else sympy.Matrix(R_user)
        sym = _derive(qs, dqs, T, V, sympy.Matrix(J), sympy.Matrix(B), params, unk, R, values)
        return _build_source(key, sym)

    module = codegen.load_kernels("lagrangian", key, build)
    meta = codegen.metadata(module)
    spec = {
        "q": tuple(qs),
        "dq": tuple(dqs),
        "kinetic_energy": T,
        "potential_energy": V,
        "constraints": Jm,
        "input_matrix": Bm,
        "parameters": tuple(params),
        "unknown": tuple(unk),
        "null_space": Rm,
        "name": name,
        "input_names": input_names,
    }
    defaults = {str(s): values[s] for s in params}
    cls = _model_class(key, module, meta, name, input_names, defaults, spec, units)
    return cls()
