"""One kernel function, specialised for the types of its arguments, as a C function.

The translation runs twice over the body: a type inference (repeated until no variable's type changes: a variable
first given an int and later a float is a real) and the writing of the C.  Variables are declared at the top of the
function (Python's scope is the function's), arrays from ``stack_empty`` as fixed-size local arrays.
"""

from __future__ import annotations

import ast
from collections.abc import Mapping

from .c_expr import ExprTranslator, Pending, Unsupported
from .c_types import BOOL, INT, REAL, Arr, Tup, c_name, describe, join

__all__ = ["FunctionTranslator"]

_AUG = {ast.Add: "+=", ast.Sub: "-=", ast.Mult: "*="}


class _Consts(Mapping):
    """The function's globals that are numbers, as seen from its body (a local of the same name hides one)."""

    def __init__(self, tr) -> None:
        self.tr = tr

    def __getitem__(self, name):
        if name in self.tr.env or name in self.tr.params:
            raise KeyError(name)
        kind, value = self.tr.source.resolve(name)
        if kind != "const":
            raise KeyError(name)
        return value

    def __iter__(self):
        return iter(())

    def __len__(self) -> int:
        return 0

    def __contains__(self, name) -> bool:
        try:
            self[name]
        except KeyError:
            return False
        return True


class FunctionTranslator(ExprTranslator):
    """Translate ``source`` (a :class:`~nonholo.export.c_program.Source`) for the argument types ``argtypes``."""

    def __init__(self, program, source, argtypes: tuple, cname: str) -> None:
        self.program, self.source, self.prec, self.cname = program, source, program.prec, cname
        names = [a.arg for a in source.node.args.args]
        if len(names) != len(argtypes):
            raise Unsupported(source.node, f"{source.name} takes {len(names)} arguments, {len(argtypes)} given")
        self.params = dict(zip(names, argtypes))
        self.assigned = {n.id for n in ast.walk(source.node) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
        self.env: dict = {}
        self.consts = _Consts(self)
        self.helpers: set = set()
        self.callees: set = set()
        self.enums: dict = {}
        self.reals: dict = {}
        self.written: set = set()
        self.returns = []
        self.tmp = 0
        self.inferring = True

    # ---------------------------------------------------------------- globals and calls
    def glob(self, node, name: str):
        kind, value = self.source.resolve(name)
        if kind == "missing":
            raise Unsupported(node, f"{name!r} is not defined")
        return kind, value

    def const_name(self, name: str, value):
        if isinstance(value, (bool, int)):
            self.enums[name] = int(value)
            return c_name(name), (BOOL if isinstance(value, bool) else INT)
        self.reals[name] = float(value)
        return c_name(name), REAL

    def call(self, node):
        """A call of another kernel: (C call text, result type); array arguments pass as pointers."""
        cname, codes, ret = self.call_parts(node)
        return f"{cname}({', '.join(codes)})", ret

    def call_parts(self, node):
        """(C name, argument texts, result type) of a call of another kernel."""
        name = node.func.id
        kind, target = self.glob(node, name)
        if kind == "absent":
            raise Unsupported(node, f"{name} is a stage this controller does not have, called where the structure needs it")
        if kind != "func":
            raise Unsupported(node, f"{name!r} is not a function the C export can translate ({kind})")
        args = [self.expr(a) for a in node.args]
        spec = self.program.specialize(target, tuple(t for _, t in args), node)
        if not self.inferring:
            self.callees.add(spec.cname)
            for i, a in enumerate(node.args):
                if i in spec.written:
                    self.mark_written(a)
        return spec.cname, [c for c, _ in args], spec.ret

    def mark_written(self, node) -> None:
        while isinstance(node, ast.Subscript):
            node = node.value
        if isinstance(node, ast.Name) and node.id in self.params:
            self.written.add(node.id)

    # ---------------------------------------------------------------- inference
    def infer(self) -> None:
        """Give every local variable its type (repeat until stable)."""
        for _ in range(12):
            before = dict(self.env)
            self.block(self.source.node.body, emit=False)
            if before == self.env:
                break
        unknown = sorted(n for n, t in self.env.items() if t is None)
        if unknown:
            raise Unsupported(self.source.node, f"the type of {unknown} is never known (used before it is assigned?)")

    def bind(self, node, name: str, t) -> None:
        """``name`` is assigned a value of type ``t``: a local's type joins it, an argument keeps its own."""
        if name in self.params:
            if self.params[name] != t and not (self.params[name] in (INT, REAL) and t in (INT, REAL, BOOL)):
                raise Unsupported(node, f"the argument {name} is given a {describe(t)}")
            if self.params[name] == INT and t == REAL:
                raise Unsupported(node, f"the int argument {name} is given a float (make it a new variable)")
            return
        try:
            self.env[name] = join(self.env.get(name), t)
        except TypeError as exc:
            raise Unsupported(node, f"{name}: {exc}") from None

    # ---------------------------------------------------------------- statements
    def block(self, body, emit: bool) -> list[str]:
        self.inferring = not emit
        out = []
        for st in body:
            try:
                out += self.stmt(st)
            except Pending as exc:
                if emit:
                    raise Unsupported(
                        st, f"{exc.args[0]} is read where it has no value yet (before it is assigned, or a loop's variable after its loop)"
                    ) from None
            except Unsupported as exc:
                exc.node = exc.node if getattr(exc.node, "lineno", None) else st
                raise
        return out

    def stmt(self, st) -> list[str]:
        method = getattr(self, "s_" + type(st).__name__, None)
        if method is None:
            raise Unsupported(st, f"the statement {type(st).__name__} is outside the C subset")
        return method(st)

    def s_Pass(self, st):
        return []

    def s_Break(self, st):
        return ["break;"]

    def s_Continue(self, st):
        return ["continue;"]

    def s_Expr(self, st):
        if isinstance(st.value, ast.Constant) and isinstance(st.value.value, str):
            return []  # a docstring
        if not isinstance(st.value, ast.Call):
            raise Unsupported(st, "an expression statement must be a call")
        if isinstance(st.value.func, ast.Name) and self.glob(st.value, st.value.func.id)[0] == "absent":
            return []  # a hook or stage the structure does not have: the Python path calls a no-op
        code, _ = self.call(st.value) if isinstance(st.value.func, ast.Name) else self.expr(st.value)
        return [code + ";"]

    def s_Return(self, st):
        if st.value is None:
            self.returns.append(None)
            return ["return;"]
        values = st.value.elts if isinstance(st.value, ast.Tuple) else None
        if values is None:
            code, t = self.expr(st.value)
            self.scalar(st.value, t, "returning an array")
            self.returns.append(t)
            return [f"return {code};"]
        typed = [self.expr(v) for v in values]
        for v, (_, t) in zip(values, typed):
            self.scalar(v, t, "returning an array")
        self.returns.append(Tup(tuple(t for _, t in typed)))
        return [f"*nh__r{i} = {c};" for i, (c, _) in enumerate(typed)] + ["return;"]

    def s_If(self, st):
        v = self.constant(st.test)
        if v is not None:
            return self.block(st.body if v else st.orelse, not self.inferring)
        test = self.condition(st.test)
        emit = not self.inferring
        out = [f"if ({test}) {{", *self.indent(self.block(st.body, emit))]
        if st.orelse:
            out += ["} else {", *self.indent(self.block(st.orelse, emit))]
        return [*out, "}"]

    def s_While(self, st):
        if st.orelse:
            raise Unsupported(st, "while … else is outside the C subset")
        test = self.condition(st.test)
        return [f"while ({test}) {{", *self.indent(self.block(st.body, not self.inferring)), "}"]

    def s_For(self, st):
        it = st.iter
        if st.orelse or not isinstance(st.target, ast.Name):
            raise Unsupported(st, "only `for name in range(…)` without else is in the C subset")
        if not (
            isinstance(it, ast.Call) and isinstance(it.func, ast.Name) and it.func.id in ("range", "prange") and 1 <= len(it.args) <= 3
        ):
            raise Unsupported(st, "only loops over range(…) are in the C subset")
        args = [self.expr(a) for a in it.args]
        if any(t not in (INT, BOOL) for _, t in args):
            raise Unsupported(st, "range() takes ints")
        lo, hi = ("0", args[0][0]) if len(args) == 1 else (args[0][0], args[1][0])
        step = 1 if len(args) < 3 else self.constant(it.args[2])
        if not isinstance(step, int) or step == 0:
            raise Unsupported(st, "range() needs a constant, non-zero step in the C subset")
        name, missing = st.target.id, object()
        if name in self.params:
            raise Unsupported(st, f"the loop variable {name} is an argument")
        saved = self.env.get(name, missing)  # the loop's own int (C99 declares it in the for): a name may be reused
        self.env[name] = INT
        var = c_name(name)
        body = self.indent(self.block(st.body, not self.inferring))
        if self.env[name] != INT:
            raise Unsupported(st, f"the loop variable {name} is given a float inside its loop")
        if saved is missing:
            del self.env[name]
        else:
            self.env[name] = saved
        end = hi
        out = []
        if self.constant(it.args[-2 if len(args) == 3 else -1 if len(args) < 3 else 1]) is None:
            end = self.fresh("end")
            out.append(f"const int {end} = {hi};")
        inc = f"{var}++" if step == 1 else (f"{var}--" if step == -1 else f"{var} += {step}")
        head = f"for (int {var} = {lo}; {var} {'<' if step > 0 else '>'} {end}; {inc}) {{"
        return ["{", *self.indent([*out, head, *body, "}"]), "}"] if out else [head, *body, "}"]

    def s_AugAssign(self, st):
        value, tv = self.expr(st.value)
        target, tt = self.target(st.target, tv)
        if type(st.op) in _AUG and (tt == REAL or tv != REAL):
            return [f"{target} {_AUG[type(st.op)]} {value};"]
        if isinstance(st.op, ast.Div) and tt == REAL:
            return [f"{target} /= {self.real(value, tv)};"]
        raise Unsupported(st, f"the update {type(st.op).__name__}= of a {describe(tt)} by a {describe(tv)} is outside the C subset")

    def s_Assign(self, st):
        out = []
        for tgt in st.targets:
            out += self.assign(st, tgt, st.value)
        return out

    def assign(self, st, tgt, value) -> list[str]:
        if isinstance(value, ast.Call) and isinstance(value.func, ast.Name) and value.func.id == "stack_empty":
            return self.stack_array(st, tgt, value)
        if isinstance(tgt, ast.Tuple):
            return self.tuple_assign(st, tgt, value)
        if isinstance(tgt, ast.Subscript) and self.is_slice(tgt):
            return self.fill(st, tgt, value)
        code, t = self.expr(value)
        if isinstance(t, Arr):
            raise Unsupported(st, "an array can only be made by stack_empty (no aliasing of arrays in the C subset)")
        target, tt = self.target(tgt, t)
        return [f"{target} = {self.real(code, t) if tt == REAL else code};"]

    def target(self, tgt, t):
        """(C text, type) of an assignment's target of a value of type ``t``."""
        if isinstance(tgt, ast.Name):
            self.bind(tgt, tgt.id, t)
            tt = self.params.get(tgt.id, self.env.get(tgt.id))
            return c_name(tgt.id), tt
        if isinstance(tgt, ast.Subscript):
            code, tt = self.expr(tgt)
            if isinstance(tt, Arr):
                raise Unsupported(tgt, "assigning to a view needs a scalar value")
            self.mark_written(tgt)
            return code, REAL
        raise Unsupported(tgt, f"assigning to {type(tgt).__name__} is outside the C subset")

    def stack_array(self, st, tgt, value):
        shape = value.args[0].elts if len(value.args) == 1 and isinstance(value.args[0], ast.Tuple) else value.args
        dims = tuple(self.constant(d) for d in shape)
        if not isinstance(tgt, ast.Name) or not dims or not all(isinstance(d, int) and d >= 0 for d in dims):
            raise Unsupported(st, "stack_empty needs a constant shape (sizes of the structure) and a name to bind")
        if isinstance(self.env.get(tgt.id), Arr) and self.env[tgt.id].shape != dims:
            raise Unsupported(st, f"{tgt.id} is made with two shapes, {self.env[tgt.id].shape} and {dims}")
        self.bind(tgt, tgt.id, Arr(dims))
        return []

    def tuple_assign(self, st, tgt, value) -> list[str]:
        if any(isinstance(e, ast.Starred) for e in tgt.elts):
            raise Unsupported(st, "starred assignment is outside the C subset")
        if isinstance(value, ast.Tuple):
            if len(value.elts) != len(tgt.elts):
                raise Unsupported(st, "unpacking needs as many values as names")
            typed = [self.expr(v) for v in value.elts]
        elif isinstance(value, ast.Call) and isinstance(value.func, ast.Name):
            cname, codes, t = self.call_parts(value)
            if not isinstance(t, Tup) or len(t.items) != len(tgt.elts):
                raise Unsupported(st, f"{value.func.id}(…) does not return {len(tgt.elts)} values")
            typed = [(None, x) for x in t.items]
        else:
            raise Unsupported(st, "unpacking is only of a tuple of values or of a call returning one")
        names = [self.fresh("t") for _ in typed]
        decl = [f"{self.ctype(t)} {n}{'' if c is None else ' = ' + c};" for n, (c, t) in zip(names, typed)]
        if typed[0][0] is None:
            decl.append(f"{cname}({', '.join([*codes, *(f'&{n}' for n in names)])});")
        sets = []
        for n, e, (_, t) in zip(names, tgt.elts, typed):
            target, tt = self.target(e, t)
            sets.append(f"{target} = {self.real(n, t) if tt == REAL else n};")
        return ["{", *self.indent(decl + sets), "}"]

    def is_slice(self, tgt) -> bool:
        idx = tgt.slice.elts if isinstance(tgt.slice, ast.Tuple) else [tgt.slice]
        return any(isinstance(i, ast.Slice) for i in idx) or (
            isinstance(self.expr(tgt.value)[1], Arr) and len(idx) < len(self.expr(tgt.value)[1].shape)
        )

    def fill(self, st, tgt, value) -> list[str]:
        code, t = self.expr(value)
        if t not in (INT, REAL, BOOL):
            raise Unsupported(st, "a slice can only be set to one number in the C subset (write the loop)")
        ptr, view = self.expr(tgt)
        self.mark_written(tgt)
        i = self.fresh("i")
        return ["{", f"    int {i};", f"    for ({i} = 0; {i} < {view.size}; {i}++) {ptr}[{i}] = {self.real(code, t)};", "}"]

    # ---------------------------------------------------------------- text
    def fresh(self, what: str) -> str:
        self.tmp += 1
        return f"nh__{what}{self.tmp}"

    def ctype(self, t) -> str:
        return self.prec.ctype if t == REAL else "int"

    @staticmethod
    def indent(lines) -> list[str]:
        return ["    " + ln for ln in lines]
