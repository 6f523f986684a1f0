"""Expressions of the C subset: a kernel's expression node → (C text, type).

Every compound expression is parenthesised, so the C reads in Python's order of evaluation; ints and reals mix as
in Python (``/`` is always a real division, ``//`` and ``%`` of ints floor as in Python); ``max``/``min`` keep
Python's rule (the first of equal values; a NaN only when it comes first).
"""

from __future__ import annotations

import ast

from .c_types import BOOL, INT, MATH_CONSTANTS, MATH_FUNCTIONS, MATH_PREDICATES, REAL, Arr, NotConstant, Tup, c_name, const_value, join

__all__ = ["Unsupported", "Pending", "ExprTranslator", "HELPERS"]


class Unsupported(Exception):
    """A construct outside the subset: the node and why."""

    def __init__(self, node, why: str) -> None:
        super().__init__(why)
        self.node = node
        self.why = why


class Pending(Exception):
    """A name whose type is not known yet (the type inference runs again)."""


#: Helper functions the C may need, by name (written only when used).
HELPERS = {
    "nh__maxr": "static nh__real nh__maxr(nh__real a, nh__real b) { return b > a ? b : a; }",
    "nh__minr": "static nh__real nh__minr(nh__real a, nh__real b) { return b < a ? b : a; }",
    "nh__maxi": "static int nh__maxi(int a, int b) { return b > a ? b : a; }",
    "nh__mini": "static int nh__mini(int a, int b) { return b < a ? b : a; }",
    "nh__absi": "static int nh__absi(int a) { return a < 0 ? -a : a; }",
    "nh__floordiv": "static int nh__floordiv(int a, int b) { int q = a / b; return (a % b != 0 && ((a < 0) != (b < 0))) ? q - 1 : q; }",
    "nh__mod": "static int nh__mod(int a, int b) { int r = a % b; return (r != 0 && ((r < 0) != (b < 0))) ? r + b : r; }",
}

_OPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*"}
_CMPS = {ast.Eq: "==", ast.NotEq: "!=", ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">="}


class ExprTranslator:
    """The expression half of :class:`nonholo.export.c_stmt.FunctionTranslator` (``env``, ``consts``, ``program``)."""

    def real(self, code: str, t) -> str:
        """``code`` as a real (an int is converted, as Python does when it meets a float)."""
        return code if t == REAL else f"(({self.prec.ctype}){code})"

    def constant(self, node):
        """The value of ``node`` when it is known before run time (sizes, flags, offsets), else None."""
        try:
            return const_value(node, self.consts)
        except (NotConstant, TypeError):
            return None

    def literal(self, v):
        if isinstance(v, bool):
            return ("1" if v else "0"), BOOL
        if isinstance(v, int):
            return str(v), INT
        if isinstance(v, float):
            return self.prec.literal(v), REAL
        raise Unsupported(None, f"the constant {v!r} is not a number")

    def expr(self, node):
        """(C text, type) of an expression node."""
        method = getattr(self, "e_" + type(node).__name__, None)
        if method is None:
            raise Unsupported(node, f"{type(node).__name__} expressions are outside the C subset")
        return method(node)

    def e_Constant(self, node):
        if isinstance(node.value, (bool, int, float)):
            return self.literal(node.value)
        raise Unsupported(node, f"the constant {node.value!r} is not a number")

    def e_Name(self, node):
        name = node.id
        if name in self.env:
            t = self.env[name]
            if t is None:
                raise Pending(name)
            return c_name(name), t
        if name in self.params:
            return c_name(name), self.params[name]
        if name in self.assigned:  # a local (assigned somewhere in the function) whose type is not known here yet
            raise Pending(name)
        g = self.glob(node, name)
        if g[0] == "const":
            return self.const_name(name, g[1])
        raise Unsupported(node, f"{name!r} is not a number, a local variable or an array argument here")

    def e_Attribute(self, node):
        if isinstance(node.value, ast.Name) and node.value.id in ("math", "np", "numpy") and node.attr in MATH_CONSTANTS:
            return self.literal(MATH_CONSTANTS[node.attr])
        raise Unsupported(node, f"the attribute .{node.attr} is outside the C subset (math.pi, math.inf, arr.shape[i] are in it)")

    def e_UnaryOp(self, node):
        if isinstance(node.op, ast.Not):
            return f"(!{self.condition(node.operand)})", BOOL
        code, t = self.expr(node.operand)
        if isinstance(node.op, ast.USub):
            return f"(-{code})", INT if t == BOOL else t
        if isinstance(node.op, ast.UAdd):
            return code, t
        raise Unsupported(node, "the bitwise ~ is outside the C subset")

    def e_BinOp(self, node):
        (a, ta), (b, tb) = self.expr(node.left), self.expr(node.right)
        self.scalar(node.left, ta)
        self.scalar(node.right, tb)
        num = REAL if REAL in (ta, tb) else INT
        op = type(node.op)
        if op in _OPS:
            return f"({a} {_OPS[op]} {b})", num
        if op is ast.Div:
            return f"({self.real(a, ta)} / {self.real(b, tb)})", REAL
        if op is ast.Pow:
            return f"{self.prec.function('pow')}({self.real(a, ta)}, {self.real(b, tb)})", REAL
        if op in (ast.FloorDiv, ast.Mod) and num == INT:
            helper = "nh__floordiv" if op is ast.FloorDiv else "nh__mod"
            self.helpers.add(helper)
            return f"{helper}({a}, {b})", INT
        raise Unsupported(node, f"the operator {type(node.op).__name__} on {'floats' if num == REAL else 'ints'} is outside the C subset")

    def scalar(self, node, t, what: str = "arithmetic on a whole array") -> None:
        if t not in (INT, REAL, BOOL):
            raise Unsupported(node, f"{what} is outside the C subset (write the loop)")

    def condition(self, node) -> str:
        """The C text of a test (a number: an array's truth is refused, as numpy refuses it)."""
        code, t = self.expr(node)
        self.scalar(node, t, "the truth of an array")
        return code

    def e_BoolOp(self, node):
        v = self.constant(node)
        if v is not None:
            return self.literal(bool(v))
        op = " && " if isinstance(node.op, ast.And) else " || "
        parts = []
        for value in node.values:
            parts.append(self.condition(value))
        return "(" + op.join(parts) + ")", BOOL

    def e_Compare(self, node):
        v = self.constant(node)
        if v is not None:
            return self.literal(bool(v))
        left, tl = self.expr(node.left)
        parts = []
        for op, right in zip(node.ops, node.comparators):
            if type(op) not in _CMPS:
                raise Unsupported(node, f"the comparison {type(op).__name__} is outside the C subset")
            code, tr = self.expr(right)
            self.scalar(right, tl)
            self.scalar(right, tr)
            parts.append(f"({left} {_CMPS[type(op)]} {code})")
            left, tl = code, tr
        return (parts[0] if len(parts) == 1 else "(" + " && ".join(parts) + ")"), BOOL

    def e_IfExp(self, node):
        v = self.constant(node.test)
        if v is not None:
            return self.expr(node.body if v else node.orelse)
        test = self.condition(node.test)
        (a, ta), (b, tb) = self.expr(node.body), self.expr(node.orelse)
        t = join(ta, tb)
        if t == REAL:
            a, b = self.real(a, ta), self.real(b, tb)
        return f"({test} ? {a} : {b})", t

    def e_Subscript(self, node):
        if isinstance(node.value, ast.Attribute) and node.value.attr == "shape":
            _, t = self.expr(node.value.value)
            i = self.constant(node.slice)
            if not isinstance(t, Arr) or not isinstance(i, int) or not -len(t.shape) <= i < len(t.shape):
                raise Unsupported(node, "arr.shape[i] needs an array and a constant axis")
            return str(t.shape[i]), INT
        base, t = self.array(node.value)
        code, view = self.index(node, base, t)
        return code, (REAL if view is None else view)

    def array(self, node):
        code, t = self.expr(node)
        if not isinstance(t, Arr):
            raise Unsupported(node, "only arrays can be indexed")
        return code, t

    def index(self, node, base: str, t: Arr):
        """``base[...]``: (the element, None) or (a pointer to a contiguous view, its type)."""
        idx = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
        if len(idx) > len(t.shape):
            raise Unsupported(node, f"{len(idx)} indices into an array of shape {t.shape}")
        parts, strides = [], t.strides()
        for axis, ix in enumerate(idx):
            if isinstance(ix, ast.Slice):
                return self.view(node, base, t, parts, axis, ix, idx[axis + 1 :])
            parts.append(self.axis_index(ix, t.shape[axis], strides[axis]))
        flat = " + ".join(parts) if parts else "0"
        if len(idx) == len(t.shape):
            return f"{base}[{flat}]", None
        return f"(&{base}[{flat}])", Arr(t.shape[len(idx) :])

    def axis_index(self, ix, n: int, stride: int) -> str:
        v = self.constant(ix)
        if isinstance(v, int) and not isinstance(v, bool):
            v = v + n if v < 0 else v
            return str(v * stride)
        code, ti = self.expr(ix)
        if ti not in (INT, BOOL):
            raise Unsupported(ix, "an array index must be an int")
        return code if stride == 1 else f"({code}) * {stride}"

    def view(self, node, base, t: Arr, parts, axis, sl, rest):
        if rest and not all(isinstance(r, ast.Slice) and r.lower is r.upper is r.step is None for r in rest):
            raise Unsupported(node, "only contiguous views (leading indices, then one slice, then full slices) are in the C subset")
        n = t.shape[axis]
        lo = 0 if sl.lower is None else self.constant(sl.lower)
        hi = n if sl.upper is None else self.constant(sl.upper)
        if sl.step is not None or not isinstance(lo, int) or not isinstance(hi, int):
            raise Unsupported(node, "a slice needs constant bounds and no step in the C subset")
        lo, hi = (lo + n if lo < 0 else lo), (hi + n if hi < 0 else hi)
        lo, hi = max(0, min(lo, n)), max(0, min(hi, n))
        parts = [*parts, str(lo * t.strides()[axis])]
        return f"(&{base}[{' + '.join(parts)}])", Arr((hi - lo, *t.shape[axis + 1 :]))

    def e_Call(self, node):
        if node.keywords or any(isinstance(a, ast.Starred) for a in node.args):
            raise Unsupported(node, "keyword and starred arguments are outside the C subset")
        f = node.func
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.value.id == "math":
            return self.math_call(node, f.attr)
        if not isinstance(f, ast.Name):
            raise Unsupported(node, "only calls of functions by name and of math.* are in the C subset")
        if f.id in ("abs", "min", "max", "float", "int", "bool", "len") and f.id not in self.env:
            return self.builtin_call(node, f.id)
        code, t = self.call(node)
        if isinstance(t, Tup) or t is None:
            raise Unsupported(node, f"{f.id}(…) gives {'no value' if t is None else 'several values'} here")
        return code, t

    def math_call(self, node, name: str):
        args = [self.expr(a) for a in node.args]
        if name in MATH_PREDICATES and len(args) == 1:
            return f"{MATH_PREDICATES[name]}({self.real(*args[0])})", BOOL
        cname = {"abs": "fabs", "fabs": "fabs"}.get(name, name)
        if MATH_FUNCTIONS.get(cname) != len(args):
            raise Unsupported(node, f"math.{name} with {len(args)} arguments is outside the C subset")
        return f"{self.prec.function(cname)}({', '.join(self.real(c, t) for c, t in args)})", REAL

    def builtin_call(self, node, name: str):
        args = [self.expr(a) for a in node.args]
        if name == "len" and len(args) == 1 and isinstance(args[0][1], Arr):
            return str(args[0][1].shape[0]), INT
        for a, (_, t) in zip(node.args, args):
            self.scalar(a, t)
        if name in ("float", "int", "bool") and len(args) == 1:
            code, t = args[0]
            return {"float": (self.real(code, t), REAL), "int": (f"((int){code})", INT), "bool": (f"({code} != 0)", BOOL)}[name]
        if name == "abs" and len(args) == 1:
            code, t = args[0]
            if t == REAL:
                return f"{self.prec.function('fabs')}({code})", REAL
            self.helpers.add("nh__absi")
            return f"nh__absi({code})", INT
        if name in ("min", "max") and len(args) >= 2:
            t = REAL if any(ta == REAL for _, ta in args) else INT
            helper = f"nh__{name}{'r' if t == REAL else 'i'}"
            self.helpers.add(helper)
            code = self.real(*args[0]) if t == REAL else args[0][0]
            for c, ta in args[1:]:
                code = f"{helper}({code}, {self.real(c, ta) if t == REAL else c})"
            return code, t
        raise Unsupported(node, f"{name}() with these arguments is outside the C subset")
