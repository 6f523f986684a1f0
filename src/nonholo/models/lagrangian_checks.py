"""The checks of :func:`~nonholo.models.lagrangian.from_lagrangian`'s input: symbols, expressions, values, units.

Each refuses ill-posed input with an :class:`~nonholo.errors.InputError` or :class:`~nonholo.errors.ShapeError` naming
what is wrong and what is expected.
"""

from __future__ import annotations

import keyword
import math
import re
from collections.abc import Iterable, Mapping

import numpy as np

from ..errors import InputError, ShapeError
from ..units import guess_unit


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
