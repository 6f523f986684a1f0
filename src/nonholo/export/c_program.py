"""The generated real-time update and every function it calls, as one set of C functions.

The root is a function of the generated module (:func:`nonholo.compiled.emit.realtime_source`: the real-time update
with the binding removed and the kernels that return nothing inlined, the text numba compiles).  Its globals are that
module's: numbers (the structure's sizes, flags and offsets), its other functions, and the stage kernels and loop
helpers it imports by module and name; a Python function's globals are its module's.  Each function is translated
once per combination of argument types (array shapes included), as numba specialises it; only what the root
reaches is written.
"""

from __future__ import annotations

import ast
import builtins
import importlib
import inspect
import math
import textwrap
import types
from dataclasses import dataclass, field

from ..errors import ExportError
from ..loop.stack import stack_empty
from ..loop.structure import python_kernel
from .c_expr import Unsupported
from .c_stmt import FunctionTranslator
from .c_types import REAL, Arr, Tup, c_name, join

__all__ = ["Source", "Spec", "Program", "generated_functions", "python_source", "check_syntax", "SUBSET"]

#: The supported subset, in one phrase (every refusal names it).
SUBSET = (
    "numbers, arrays from stack_empty and the arguments, for-range / while / if, math.* functions, abs/min/max, "
    "calls of other kernels and returns of numbers or tuples"
)

_STATEMENTS = (ast.Assign, ast.AugAssign, ast.For, ast.While, ast.If, ast.Break, ast.Continue, ast.Pass, ast.Return, ast.Expr)
_EXPRESSIONS = (
    ast.Constant, ast.Name, ast.Attribute, ast.Subscript, ast.Slice, ast.Tuple, ast.BinOp, ast.UnaryOp, ast.BoolOp,
    ast.Compare, ast.IfExp, ast.Call, ast.expr_context, ast.operator, ast.unaryop, ast.boolop, ast.cmpop, ast.arguments,
    ast.arg,
)  # fmt: skip


@dataclass
class Source:
    """A function to translate: its definition, how its globals resolve and how a message names it."""

    name: str
    node: ast.FunctionDef
    resolve: object  # name -> (kind, value): "const", "func" (a Source), "absent", "math", "stack", "missing", other
    label: str
    line0: int = 0
    file: str | None = None

    def where(self, node) -> str:
        line = getattr(node, "lineno", None)
        place = f"{self.file}:{line + self.line0}" if self.file and line else (f"line {line}" if line else "")
        text = ast.unparse(node).splitlines()[0] if isinstance(node, (ast.stmt, ast.expr)) else ""
        text = text if len(text) <= 90 else text[:87] + "..."
        return f"{self.label}{', ' + place if place else ''}{f': `{text}`' if text else ''}"


@dataclass
class Spec:
    """One C function: a Source for one combination of argument types."""

    cname: str
    params: tuple = ()
    ret: object = None
    written: frozenset = frozenset()
    lines: list = field(default_factory=list)
    callees: set = field(default_factory=set)
    prototype: str = ""
    frame: int = 0  # bytes of its local variables
    enums: dict = field(default_factory=dict)  # int and bool constants it reads
    reals: dict = field(default_factory=dict)  # real constants it reads
    helpers: set = field(default_factory=set)  # helper functions (nonholo.export.c_expr.HELPERS) it calls


def check_syntax(source: Source) -> None:
    """Refuse a construct outside the subset before translating (names the kernel and the line)."""
    for node in ast.walk(source.node):
        if node is source.node:
            continue
        bad = None
        if isinstance(node, ast.stmt) and not isinstance(node, _STATEMENTS):
            bad = f"the statement {type(node).__name__} is outside the C subset"
        elif isinstance(node, ast.expr) and not isinstance(node, _EXPRESSIONS):
            bad = f"{type(node).__name__} is outside the C subset"
        elif isinstance(node, (ast.For, ast.While)) and node.orelse:
            bad = "a loop's else is outside the C subset"
        elif isinstance(node, ast.Call) and node.keywords:
            bad = "keyword arguments are outside the C subset"
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and not _is_docstring(source.node, node):
            bad = "strings are outside the C subset"
        if bad:
            raise ExportError(f"cannot export {source.where(node)}: {bad}; the C export supports {SUBSET}; rewrite it in that subset")


def _is_docstring(fn: ast.FunctionDef, node) -> bool:
    return any(isinstance(s, ast.Expr) and s.value is node for s in fn.body)


# ------------------------------------------------------------ resolution
_SOURCES: dict = {}


def python_source(fn, label: str | None = None) -> Source:
    """The :class:`Source` of a Python function (its text from ``inspect``, its globals its module's)."""
    fn = python_kernel(fn)
    if id(fn) in _SOURCES and _SOURCES[id(fn)][0] is fn:
        return _SOURCES[id(fn)][1]
    try:
        lines, start = inspect.getsourcelines(fn)
        node = ast.parse(textwrap.dedent("".join(lines))).body[0]
        file = inspect.getsourcefile(fn)
    except (OSError, TypeError, SyntaxError, IndexError):
        raise ExportError(
            f"cannot export {label or fn.__qualname__}: its source is not available (defined in a notebook cell or by exec?); "
            "define it in a module file"
        ) from None
    if not isinstance(node, ast.FunctionDef):
        raise ExportError(f"cannot export {label or fn.__qualname__}: it is not a plain function")
    node.decorator_list = []
    name = f"{fn.__module__}.{fn.__qualname__}"
    src = Source(fn.__name__, node, _python_resolver(fn), label or f"kernel {name}", start - 1, file)
    _SOURCES[id(fn)] = (fn, src)
    return src


def _python_resolver(fn):
    g = fn.__globals__

    def resolve(name: str):
        if name not in g and not hasattr(builtins, name):
            return "missing", None
        obj = g.get(name, getattr(builtins, name, None))
        if obj is math:
            return "math", None
        if obj is stack_empty or name == "stack_empty":
            return "stack", None
        if isinstance(obj, (bool, int, float)):
            return "const", obj
        inner = python_kernel(obj)
        if isinstance(inner, types.FunctionType):
            return "func", python_source(inner)
        return type(obj).__name__, obj

    return resolve


def _resolve_call(value):
    """``njit(**_KJIT)(_resolve('module', 'qualname'))`` → the function it names, else None."""
    if not (isinstance(value, ast.Call) and len(value.args) == 1 and isinstance(value.args[0], ast.Call)):
        return None
    inner = value.args[0]
    if not (isinstance(inner.func, ast.Name) and inner.func.id == "_resolve" and len(inner.args) == 2):
        return None
    module, qualname = (a.value for a in inner.args)
    obj = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return python_kernel(getattr(obj, "py_func", obj))


def generated_functions(text: str, label: str) -> dict:
    """The functions of a generated module's ``text`` as :class:`Source` objects, by name."""
    tree = ast.parse(text)
    names: dict = {"_absent": ("absent", None)}
    defs: dict = {}

    def resolve(name: str):
        kind, value = names.get(name, ("missing", None))
        while kind == "alias":  # role = _k3, _k3 = njit(...)(_resolve(module, qualname)): the role names it
            kind, value = names.get(value, ("missing", None))
        if kind == "def":
            return "func", defs[name]
        if kind == "pyfunc":
            return "func", python_source(value, f"kernel {name} ({value.__module__}.{value.__qualname__})")
        if name in ("math", "stack_empty") and kind == "missing":
            return ("math" if name == "math" else "stack"), None
        return kind, value

    for st in tree.body:
        if isinstance(st, ast.FunctionDef) and st.name not in ("_resolve", "_absent"):
            st.decorator_list = []
            names[st.name] = ("def", st)
            defs[st.name] = Source(st.name, st, resolve, f"{label} (function {st.name})")
        elif isinstance(st, ast.Assign) and len(st.targets) == 1 and isinstance(st.targets[0], ast.Name):
            name, value = st.targets[0].id, st.value
            if isinstance(value, ast.Constant) and isinstance(value.value, (bool, int, float)):
                names[name] = ("const", value.value)
            elif isinstance(value, ast.Name):
                names[name] = ("alias", value.id)
            elif (fn := _resolve_call(value)) is not None:
                names[name] = ("pyfunc", fn)
    return defs


def _spelled(t) -> str:
    return "x".join(map(str, t.shape)) if isinstance(t, Arr) else {REAL: "real"}.get(t, t)


# ------------------------------------------------------------ specialisation
class Program:
    """The C functions made so far, by (function, argument types)."""

    def __init__(self, prec) -> None:
        self.prec = prec
        self.specs: dict = {}
        self.busy: set = set()
        self.count = 0
        self.sources: dict = {}  # id -> Source, every function translated

    def specialize(self, source: Source, argtypes: tuple, node=None) -> Spec:
        """The C function of ``source`` for ``argtypes`` (translated on first use)."""
        key = (id(source), argtypes)
        if key in self.specs:
            return self.specs[key]
        if key in self.busy:
            raise ExportError(f"cannot export {source.where(node)}: recursion is outside the C subset")
        self.busy.add(key)
        self.sources[id(source)] = source
        check_syntax(source)
        self.count += 1
        cname = f"nh__{c_name(source.name).strip('_')}_{self.count}"
        tr = FunctionTranslator(self, source, argtypes, cname)
        try:
            tr.infer()
            tr.returns, tr.helpers, tr.enums, tr.reals = [], set(), {}, {}  # what the C uses, not what inference tried
            body = tr.block(source.node.body, emit=True)
            spec = self._finish(tr, body)
        except Unsupported as exc:
            raise ExportError(
                f"cannot export {source.where(exc.node or source.node)}: {exc.why}; the C export supports {SUBSET}; "
                "rewrite the kernel in that subset"
            ) from None
        except (TypeError, ValueError, KeyError, AttributeError, IndexError) as exc:  # a construct the checks missed
            raise ExportError(
                f"cannot export {source.where(source.node)}: its translation failed ({type(exc).__name__}: {exc}); the C "
                f"export supports {SUBSET}; rewrite the kernel in that subset, or report the kernel if it is in it"
            ) from None
        finally:
            self.busy.discard(key)
        self.specs[key] = spec
        return spec

    def _finish(self, tr: FunctionTranslator, body: list) -> Spec:
        rets = [r for r in tr.returns if r is not None]
        if rets and len(rets) != len(tr.returns):
            raise Unsupported(tr.source.node, "some returns give a value and some do not")
        ret = None
        for r in rets:
            if isinstance(r, Tup) != isinstance(ret, Tup) and ret is not None:
                raise Unsupported(tr.source.node, "returns of one value and of several values are mixed")
            ret = Tup(tuple(join(a, b) for a, b in zip(ret.items, r.items))) if isinstance(ret, Tup) else join(ret, r)
        params = []
        for name, t in tr.params.items():
            if isinstance(t, Arr):
                params.append(f"{'' if name in tr.written else 'const '}{tr.prec.ctype} *{c_name(name)}")
            else:
                params.append(f"{tr.ctype(t)} {c_name(name)}")
        if isinstance(ret, Tup):
            params += [f"{tr.ctype(t)} *nh__r{i}" for i, t in enumerate(ret.items)]
        rtype = "void" if ret is None or isinstance(ret, Tup) else tr.ctype(ret)
        proto = f"static {rtype} {tr.cname}({', '.join(params) or 'void'})"
        decls, voids = [], [f"(void){c_name(n)};" for n in tr.params]
        real = self.prec.bytes
        frame = sum(real * t.size if isinstance(t, Arr) else (real if t == REAL else 4) for t in tr.env.values())
        for name, t in sorted(tr.env.items()):
            if isinstance(t, Arr):
                decls.append(f"{tr.prec.ctype} {c_name(name)}[{max(t.size, 1)}];")
            else:
                decls.append(f"{tr.ctype(t)} {c_name(name)} = 0;")
            voids.append(f"(void){c_name(name)};")
        names = [a.arg for a in tr.source.node.args.args]
        written = frozenset(i for i, n in enumerate(names) if n in tr.written)
        label = tr.source.label.replace("*/", "* /")
        lines = [f"/* {label}, for arguments ({', '.join(map(_spelled, tr.params.values()))}) */", proto, "{"]
        lines += [*tr.indent(decls + voids + body), "}"]
        return Spec(tr.cname, tuple(params), ret, written, lines, set(tr.callees), proto + ";", frame, tr.enums, tr.reals, tr.helpers)

    def stack_bytes(self, root: Spec) -> int:
        """Bytes of locals on the deepest call chain from ``root`` (an upper bound: the compiler inlines and reuses)."""
        by_name = {s.cname: s for s in self.specs.values()}
        return root.frame + max((self.stack_bytes(by_name[c]) for c in root.callees), default=0)

    def reachable(self, root: Spec) -> list[Spec]:
        """The functions ``root`` calls (transitively) and itself, callees first."""
        by_name = {s.cname: s for s in self.specs.values()}
        order, seen = [], set()

        def visit(s: Spec) -> None:
            if s.cname in seen:
                return
            seen.add(s.cname)
            for c in sorted(s.callees):
                visit(by_name[c])
            order.append(s)

        visit(root)
        return order
