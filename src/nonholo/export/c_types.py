"""Types, constants and spellings of the C the exporter writes.

The kernels' values are of three scalar kinds — ``int`` (sizes, indices, codes), ``real`` (every float; ``double`` or
``float`` by the chosen precision) and ``bool`` (written as C ``int``) — and of arrays of reals with a shape known when
the C is written (the kernels' arrays are C-contiguous ``float64`` arrays; in C they are flat ``nh_real`` arrays indexed
row-major).  A tuple type is only the result of a function returning several values.
"""

from __future__ import annotations

import ast
import math
import operator
from dataclasses import dataclass

__all__ = [
    "INT",
    "REAL",
    "BOOL",
    "Arr",
    "Tup",
    "join",
    "Precision",
    "PRECISIONS",
    "FLT_MAX",
    "FLT_TRUE_MIN",
    "const_value",
    "C_RESERVED",
    "c_name",
]

INT = "int"
REAL = "real"
BOOL = "bool"


@dataclass(frozen=True)
class Arr:
    """An array of reals of a fixed ``shape`` (row-major, flat in C)."""

    shape: tuple

    @property
    def size(self) -> int:
        """Number of elements."""
        return math.prod(self.shape)

    def strides(self) -> tuple:
        """Elements between neighbours along each axis."""
        out, step = [], 1
        for n in reversed(self.shape):
            out.append(step)
            step *= n
        return tuple(reversed(out))


@dataclass(frozen=True)
class Tup:
    """The result of a function returning several scalars."""

    items: tuple


def join(a, b):
    """The type of a variable assigned values of types ``a`` and ``b`` (None: not known yet)."""
    if a is None or a == b:
        return b
    if b is None:
        return a
    scalars = {INT, REAL, BOOL}
    if a in scalars and b in scalars:
        return REAL if REAL in (a, b) else INT
    raise TypeError(f"a value of type {describe(b)} where {describe(a)} was assigned before")


def describe(t) -> str:
    """A type in words, for messages."""
    if isinstance(t, Arr):
        return f"array of shape {t.shape}"
    if isinstance(t, Tup):
        return f"tuple of {len(t.items)}"
    return {INT: "int", REAL: "float", BOOL: "bool", None: "nothing"}.get(t, str(t))


#: C99 keywords and the names of math.h a kernel's local variable must not shadow (renamed with a trailing ``_``).
C_RESERVED = frozenset(
    """auto break case char const continue default do double else enum extern float for goto if inline int long register
    restrict return short signed sizeof static struct switch typedef union unsigned void volatile while _Bool _Complex
    _Imaginary sin cos tan asin acos atan atan2 sinh cosh tanh exp log log10 log1p expm1 sqrt pow fabs floor ceil fmod
    hypot copysign isfinite isnan isinf INFINITY NAN fmax fmin sinf cosf tanf asinf acosf atanf atan2f sinhf coshf tanhf
    expf logf log10f log1pf expm1f sqrtf powf fabsf floorf ceilf fmodf hypotf copysignf cbrt cbrtf main nh_real
    y0 y1 yn j0 j1 jn gamma erf erfc""".split()
)


def c_name(name: str) -> str:
    """A kernel's variable name as a C identifier (a reserved one gets a trailing ``_``)."""
    return name + "_" if name in C_RESERVED or name.startswith("nh__") else name


#: math.<name> → C function (double spelling; the float one adds ``f``); the second item: number of arguments.
MATH_FUNCTIONS = {
    "sin": 1, "cos": 1, "tan": 1, "asin": 1, "acos": 1, "atan": 1, "atan2": 2, "sinh": 1, "cosh": 1, "tanh": 1,
    "exp": 1, "log": 1, "log10": 1, "log1p": 1, "expm1": 1, "sqrt": 1, "fabs": 1, "floor": 1, "ceil": 1,
    "hypot": 2, "copysign": 2, "fmod": 2, "pow": 2,
}  # fmt: skip
#: math predicates (type-generic macros of math.h, a bool result).
MATH_PREDICATES = {"isfinite": "isfinite", "isnan": "isnan", "isinf": "isinf"}
#: math / numpy constants.
MATH_CONSTANTS = {"pi": math.pi, "e": math.e, "tau": math.tau, "inf": math.inf, "nan": math.nan}


#: The largest finite float and the smallest positive (subnormal) float.
FLT_MAX = 3.4028234663852886e38
FLT_TRUE_MIN = 1.401298464324817e-45


@dataclass(frozen=True)
class Precision:
    """How reals are spelled: ``double`` or ``float`` (literals with ``f``, ``sinf`` …)."""

    name: str

    @property
    def ctype(self) -> str:
        """The C type of a real in the generated functions (``nh__real``, a typedef of double or float)."""
        return "nh__real"

    @property
    def bytes(self) -> int:
        """Bytes of one real (``sizeof(nh_real)``)."""
        return 8 if self.name == "double" else 4

    def function(self, name: str) -> str:
        """The math.h function of ``math.<name>`` in this precision."""
        return name if self.name == "double" else name + "f"

    def literal(self, value: float) -> str:
        """A real literal (round-tripping the float64; a float build rounds it to float)."""
        v = float(value)
        if math.isinf(v):
            return "INFINITY" if v > 0 else "(-INFINITY)"
        if math.isnan(v):
            return "NAN"
        if self.name == "float" and abs(v) > FLT_MAX:  # no 1e+39f: the float's value is an infinity
            return "INFINITY" if v > 0 else "(-INFINITY)"
        if self.name == "float" and 0.0 < abs(v) < FLT_TRUE_MIN / 2:  # no 1e-50f: it rounds to zero
            return "0.0f"
        text = repr(v)
        if "e" not in text and "." not in text:
            text += ".0"
        text = text if self.name == "double" else text + "f"
        return f"({text})" if v < 0 else text


PRECISIONS = {"double": Precision("double"), "float": Precision("float")}

_BIN = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.FloorDiv: operator.floordiv,
    ast.Mod: operator.mod, ast.Div: operator.truediv, ast.Pow: operator.pow,
}  # fmt: skip
_CMP = {
    ast.Eq: operator.eq, ast.NotEq: operator.ne, ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt,
    ast.GtE: operator.ge,
}  # fmt: skip


class NotConstant(Exception):
    """The expression's value is not known when the C is written."""


def const_value(node, consts: dict):
    """The value of ``node`` if it only reads literals and the names of ``consts`` (else :class:`NotConstant`)."""
    if isinstance(node, ast.Constant) and isinstance(node.value, (bool, int, float)):
        return node.value
    if isinstance(node, ast.Name) and node.id in consts:
        return consts[node.id]
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd, ast.Not)):
        v = const_value(node.operand, consts)
        return -v if isinstance(node.op, ast.USub) else (v if isinstance(node.op, ast.UAdd) else not v)
    if isinstance(node, ast.BinOp) and type(node.op) in _BIN:
        try:
            return _BIN[type(node.op)](const_value(node.left, consts), const_value(node.right, consts))
        except ArithmeticError:
            raise NotConstant from None
    if isinstance(node, ast.BoolOp):
        return _const_boolop(node, consts)
    if isinstance(node, ast.Compare) and len(node.ops) == 1 and type(node.ops[0]) in _CMP:
        return _CMP[type(node.ops[0])](const_value(node.left, consts), const_value(node.comparators[0], consts))
    raise NotConstant


def _const_boolop(node: ast.BoolOp, consts: dict):
    """``a and b`` is False when one operand is a known False (``or``: True when one is True), whatever the others."""
    decisive = isinstance(node.op, ast.Or)
    known = True
    for v in node.values:
        try:
            if bool(const_value(v, consts)) == decisive:
                return decisive
        except NotConstant:
            known = False
    if not known:
        raise NotConstant
    return not decisive
