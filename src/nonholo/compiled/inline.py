"""Source-level binding of the loop kernels: what the generator does to the one text of each stage.

A loop kernel ``f(k, …)`` reads sizes, offsets and stage kernels from its
binding ``k``.  For the compiled core the generator takes the kernel's own
source (``inspect.getsource``) and

* drops the parameter ``k`` and the argument ``k`` of every call that passes it;
* turns every ``k.NAME`` into the module-level ``NAME`` of the generated
  module (a constant such as ``N`` or ``O_K1``, or a kernel such as
  ``pl_mass_matrix``), renaming where a method's tableau is bound
  (``ERK_A`` → ``ERK_A__RK45``);
* inlines kernels that return nothing at the call site (:func:`expand_macros`):
  numba then compiles a few large functions, much faster than nested
  ``inline="always"`` calls whose IR copies grow quadratically.

Nothing is copied by hand: the Python path runs the same function objects.
"""

from __future__ import annotations

import ast
import inspect
import itertools
import textwrap

__all__ = ["BINDING", "is_loop_kernel", "kernel_tree", "returns_value", "bind_source", "copy_tree", "expand_macros", "fold_constants"]

#: The name of the binding parameter of every loop kernel.
BINDING = "k"


def is_loop_kernel(fn) -> bool:
    """Whether ``fn`` is a loop kernel (a Python function whose first parameter is the binding ``k``)."""
    code = getattr(fn, "__code__", None)
    return code is not None and code.co_argcount >= 1 and code.co_varnames[0] == BINDING


def kernel_tree(fn) -> ast.FunctionDef:
    """The parsed definition of ``fn`` (decorators removed)."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    node = tree.body[0]
    if not isinstance(node, ast.FunctionDef):
        raise TypeError(f"{fn.__qualname__} is not a plain function")
    node.decorator_list = []
    return node


def copy_tree(node):
    """A deep copy of an AST (nodes, lists and their leaves): ``copy.deepcopy`` is ten times slower on syntax trees."""
    if isinstance(node, list):
        return [copy_tree(x) for x in node]
    if not isinstance(node, ast.AST) or isinstance(node, ast.expr_context):
        return node  # leaves (str, int, None) and the shared Load/Store/Del markers
    new = node.__class__.__new__(node.__class__)
    for name in node._fields:
        if hasattr(node, name):
            setattr(new, name, copy_tree(getattr(node, name)))
    for name in node._attributes:
        if hasattr(node, name):
            setattr(new, name, getattr(node, name))
    return new


def returns_value(node: ast.FunctionDef) -> bool:
    """Whether the definition contains a ``return`` (it is then compiled as a function, not inlined)."""
    return any(isinstance(n, ast.Return) for n in ast.walk(node))


def global_names(node: ast.FunctionDef) -> set[str]:
    """Names a definition loads that it does not bind itself (candidates for module-level lookup)."""
    bound = {a.arg for a in node.args.args}
    bound |= {n.id for n in ast.walk(node) if isinstance(n, ast.Name) and not isinstance(n.ctx, ast.Load)}
    loaded = {n.id for n in ast.walk(node) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}
    return loaded - bound


def binding_attributes(node: ast.FunctionDef) -> set[str]:
    """The ``k.NAME`` attributes a definition reads."""
    return {n.attr for n in ast.walk(node) if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id == BINDING}


class _Unbind(ast.NodeTransformer):
    def __init__(self, attrs: dict, calls: dict):
        self.attrs, self.calls = attrs, calls

    def visit_Attribute(self, node):
        if isinstance(node.value, ast.Name) and node.value.id == BINDING:
            return ast.copy_location(ast.Name(id=self.attrs.get(node.attr, node.attr), ctx=node.ctx), node)
        self.generic_visit(node)
        return node

    def visit_Call(self, node):
        if node.args and isinstance(node.args[0], ast.Name) and node.args[0].id == BINDING:
            node.args = node.args[1:]
        self.generic_visit(node)
        if isinstance(node.func, ast.Name) and node.func.id in self.calls:
            node.func = ast.copy_location(ast.Name(id=self.calls[node.func.id], ctx=ast.Load()), node.func)
        return node

    def visit_Name(self, node):
        if node.id == BINDING:
            raise SyntaxError("the binding k may only be read as k.NAME or passed as the first argument of a loop kernel")
        return node


def bind_source(node: ast.FunctionDef, name: str, attrs: dict, calls: dict) -> ast.FunctionDef:
    """The definition with the binding removed, renamed ``name``; ``attrs`` and ``calls`` rename bound names."""
    node = copy_tree(node)
    if not node.args.args or node.args.args[0].arg != BINDING:
        raise SyntaxError(f"{node.name}: a loop kernel takes the binding {BINDING!r} first")
    node.args.args = node.args.args[1:]
    node.name = name
    node = _Unbind(attrs, calls).visit(node)
    return ast.fix_missing_locations(node)


class _Renamer(ast.NodeTransformer):
    def __init__(self, mapping: dict, local: set, suffix: str):
        self.mapping, self.local, self.suffix = mapping, local, suffix

    def visit_Name(self, node):
        if node.id in self.mapping:
            if not isinstance(node.ctx, ast.Load):
                raise SyntaxError(f"macro parameter {node.id!r} is assigned to")
            return copy_tree(self.mapping[node.id])
        if node.id in self.local:
            node.id = node.id + self.suffix
        return node


def expand_macros(source: str | ast.Module) -> str | ast.Module:
    """Inline every ``@macro`` function of ``source`` at its call statements (AST level).

    A macro is a function whose calls are statements ``f(a, b, …)``: each call
    is replaced by the body with the parameters replaced by the argument
    expressions and the macro's own variables renamed apart.  Macros must not
    ``return`` nor assign to their parameters.  This flattens the closed loop
    into a few large functions, which numba compiles far faster than nested
    ``inline="always"`` calls (whose IR copies grow quadratically).
    A parsed module is expanded in place and returned; a text gives a text.
    """
    tree = ast.parse(source) if isinstance(source, str) else source
    macros: dict = {}
    kept = []
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and any(isinstance(d, ast.Name) and d.id == "macro" for d in node.decorator_list):
            macros[node.name] = node
        else:
            kept.append(node)
    counter = itertools.count()

    def expand(stmts):
        out = []
        for st in stmts:
            call = st.value if isinstance(st, ast.Expr) else None
            if isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and call.func.id in macros:
                out.extend(inline(macros[call.func.id], call))
                continue
            for fld in ("body", "orelse", "finalbody"):
                val = getattr(st, fld, None)
                if isinstance(val, list) and val and isinstance(val[0], ast.stmt):
                    setattr(st, fld, expand(val))
            out.append(st)
        return out

    def inline(macro, call):
        fn = copy_tree(macro)
        params = [a.arg for a in fn.args.args]
        if len(call.args) != len(params) or call.keywords:
            raise SyntaxError(f"macro {fn.name} takes {len(params)} positional arguments, got {len(call.args)}")
        body = fn.body
        if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
            body = body[1:]
        body = expand(body)
        for node in (n for st in body for n in ast.walk(st)):
            if isinstance(node, ast.Return):
                raise SyntaxError(f"macro {fn.name} must not return")
        local = {n.id for st in body for n in ast.walk(st) if isinstance(n, ast.Name) and not isinstance(n.ctx, ast.Load)}
        renamer = _Renamer(dict(zip(params, call.args)), local, f"_{fn.name.strip('_')}{next(counter)}")
        return [renamer.visit(st) for st in body] or [ast.Pass()]

    for node in kept:
        if isinstance(node, ast.FunctionDef):
            node.body = expand(node.body)
    tree.body = kept
    return ast.unparse(ast.fix_missing_locations(tree)) if isinstance(source, str) else tree


class _Fold(ast.NodeTransformer):
    """Replace ``if`` statements whose test involves only structure constants by the branch taken."""

    def __init__(self, constants: dict):
        self.constants = constants

    def _value(self, test):
        names = {n.id for n in ast.walk(test) if isinstance(n, ast.Name)}
        allowed = (
            ast.Expression,
            ast.BoolOp,
            ast.UnaryOp,
            ast.Compare,
            ast.Name,
            ast.Constant,
            ast.Load,
            ast.And,
            ast.Or,
            ast.Not,
            ast.Eq,
            ast.NotEq,
            ast.Lt,
            ast.LtE,
            ast.Gt,
            ast.GtE,
        )
        expr = ast.Expression(body=test)
        if not names <= set(self.constants) or not all(isinstance(n, allowed) for n in ast.walk(expr)):
            return None
        return bool(eval(compile(ast.fix_missing_locations(expr), "<fold>", "eval"), {"__builtins__": {}}, self.constants))

    def visit_If(self, node):
        self.generic_visit(node)
        value = self._value(node.test)
        if value is None:
            return node
        branch = node.body if value else node.orelse
        return branch or [ast.Pass()]


def fold_constants(source: str | ast.AST, constants: dict) -> str | ast.AST:
    """Prune the branches a structure never takes (``if FC:``, ``if R == 2:``, ``if ERK_DOP853__RK45:``).

    Only tests made of the given boolean and integer constants, literals,
    comparisons and ``not``/``and``/``or`` are folded; the code that remains
    is the code that runs, so numba compiles less.  A tree (a module or a
    definition) is folded in place and returned; a text gives a text.
    """
    scalars = {k: v for k, v in constants.items() if isinstance(v, (bool, int)) and not isinstance(v, float)}
    if not isinstance(source, str):
        return _Fold(scalars).visit(source)
    tree = _Fold(scalars).visit(ast.parse(source))
    return ast.unparse(ast.fix_missing_locations(tree))
