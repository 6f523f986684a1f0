"""The text of a generated module: the loop kernels reached from the entry points, with the binding removed.

For one :class:`~nonholo.loop.structure.LoopStructure` the module

* imports the stages' kernels (model, transforms, reference, λ_d, force
  sensor) and the loop's helper functions by module and name and wraps them
  with ``numba.njit`` (LLVM inlines them into their callers; inlining them in
  numba's IR instead doubles the compile time and is not faster);
* fixes the sizes, the packed-parameter offsets and the integrators'
  tableaux (taken from scipy) as module constants — the binding ``k`` of the
  Python path, made of globals;
* contains the loop kernels of :mod:`nonholo.loop` with the binding removed
  (:mod:`nonholo.compiled.inline`): entry points become
  ``@njit(cache=True)`` functions, kernels that return a value become
  functions, the others are inlined at their call sites (numba's compile time
  grows with the code it types and lowers, about linearly: splitting the law
  or the plant into functions of their own saves under 1 %, inlining the
  stage kernels costs 7 % more, so only copies are worth avoiding), except a
  :func:`~nonholo.loop.markers.shared` kernel called from an integrator: that
  is one function ``<name>__strict`` without fastmath, the integrators' flags,
  so IEEE arithmetic keeps the results of the inlined text bit for bit
  (``observe``, four call sites per integrator: 8 % of the first compiled
  run's numba work); branches the structure never takes (``if FC:``,
  ``if R == 2:``) are removed;
* binds the blocks' kernels (:mod:`nonholo.blocks`) in their namespaces and
  generates, per hook a block uses, a dispatcher whose only text is the calls
  of those kernels.

That glue is the only generated text; every line of control, plant,
sampled-loop, recorder and integrator code is the one the Python path runs.
"""

from __future__ import annotations

import ast
import builtins
import types
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..loop import closed_loop, integrate, plant, realtime, recorder, sampled, stack
from ..loop.binding import erk_constants, loop_constants
from ..loop.hooks import HOOKS, hook_arguments, hook_function
from ..loop.markers import PARALLEL, SHARED, emit_kind
from ..loop.structure import LoopStructure, python_kernel
from . import inline, intrinsics

__all__ = [
    "GENERATOR_VERSION",
    "FASTMATH",
    "METHODS",
    "ENTRIES",
    "METHOD_ENTRIES",
    "REALTIME_ENTRIES",
    "generate_source",
    "module_source",
    "realtime_source",
]

#: Bump when the generated code changes in a way the source hashes miss.
GENERATOR_VERSION = 3

#: fastmath flags of the closed loop: no ``nnan``/``ninf`` (the finiteness checks must survive), none on error control.
FASTMATH = ("nsz", "arcp", "contract", "reassoc")

#: Explicit Runge–Kutta methods of the compiled integrators (scipy's tableaux).
METHODS = ("RK45", "DOP853", "RK23")

#: The entry points of the compiled core, by generated name.
ENTRIES = {
    "rhs": closed_loop.rhs,
    "output_row": recorder.output_row,
    "outputs_many": recorder.outputs_many,
    "held_input_row": recorder.held_input_row,
    "held_outputs_many": recorder.held_outputs_many,
    "rhs_many": closed_loop.rhs_many,
    "rhs_repeat": closed_loop.rhs_repeat,
    "plant_accel": plant.plant_accel,
    "realtime_update": realtime.realtime_update,
    "realtime_update_electric": realtime.realtime_update_electric,
    "control_law": realtime.control_law,
    "zoh": sampled.zoh,
    "zoh_many": sampled.zoh_many,
}

#: The entry points of the real-time face (what :func:`realtime_source` generates; the C export translates them).
REALTIME_ENTRIES = {"realtime_update": realtime.realtime_update, "realtime_update_electric": realtime.realtime_update_electric}

#: Entry points made once per integration method (``integrate_RK45``, ``batch_RK45``, …).
METHOD_ENTRIES = {"integrate": integrate.integrate, "batch": integrate.integrate_many}


# ------------------------------------------------------------ collecting
@dataclass
class _Emit:
    """Everything one generated module contains besides the constants."""

    defs: list = field(default_factory=list)  # (generated name, ast.FunctionDef, decorator source)
    helpers: dict = field(default_factory=dict)  # generated name -> plain function (njit inline)
    seen: dict = field(default_factory=dict)  # (id(fn), method) -> generated name
    attrs: set = field(default_factory=set)  # binding attributes read (after renaming)
    consts: dict = field(default_factory=dict)  # module-level numeric constants the kernels read
    parsed: dict = field(default_factory=dict)  # id(fn) -> (definition, its global names, its binding attributes)

    def parse(self, fn) -> tuple:
        """``fn``'s parsed definition, the globals it reads and its ``k.NAME`` attributes, parsed once per module.

        A kernel reached from several entries or integration methods is bound several times (each binding copies
        the definition, :func:`~nonholo.compiled.inline.bind_source`), but its source is read and parsed once.
        """
        hit = self.parsed.get(id(fn))
        if hit is None:
            node = inline.kernel_tree(fn)
            hit = self.parsed[id(fn)] = (node, sorted(inline.global_names(node)), inline.binding_attributes(node), fn)
        return hit[:3]


def _method_dependent(fn) -> bool:
    return fn.__module__ == integrate.__name__


def _generated_name(fn, method: str | None, alias: str | None = None) -> str:
    base = alias or fn.__name__
    return f"{base}_{method}" if method is not None and alias else (f"{base}__{method}" if method else base)


#: A shared kernel (:func:`~nonholo.loop.markers.shared`) as a function of the integrators: their flags, no wrappers.
STRICT_FUNCTION = "@njit(error_model='numpy', no_cpython_wrapper=True, no_cfunc_wrapper=True)"


def _decorator(fn, node, method, strict: bool = False) -> str | None:
    kind = emit_kind(fn)
    fm = "" if method else ", fastmath=FASTMATH"
    if strict:
        return STRICT_FUNCTION
    if kind == SHARED:
        return "@macro"
    if kind == PARALLEL:
        return f"@njit(error_model='numpy', cache=CACHE, parallel=True{fm})"
    if kind is not None or inline.returns_value(node):
        return f"@njit(error_model='numpy', cache=CACHE{fm})"
    return "@macro"


def _resolve_global(fn, name: str, method, out: _Emit, ns=None) -> str | None:
    """The generated name a global of a loop kernel maps to (None: keep the name).

    ``ns`` is the block (:class:`~nonholo.loop.structure.BlockSpec`) whose kernel this is: its own loop kernels
    and plain helper functions are generated under its namespace (``<block>__<name>``), so two blocks never clash.
    """
    obj = fn.__globals__.get(name, getattr(builtins, name, None))
    if obj is None:
        raise InputError(f"loop kernel {fn.__qualname__} uses {name!r}, which is not defined in {fn.__module__}")
    if obj is stack.stack_empty or name in ("math", "np", "prange") or hasattr(builtins, name):
        return None
    if isinstance(obj, (bool, int, float)) and not callable(obj):
        prev = out.consts.setdefault(name, obj)
        if prev != obj:
            raise InputError(f"two loop constants are named {name!r} with different values ({prev!r}, {obj!r})")
        return None
    in_loop = getattr(python_kernel(obj), "__module__", "").startswith("nonholo.loop")
    if inline.is_loop_kernel(python_kernel(obj)):
        # a shared kernel called from an integrator (compiled without fastmath) is one function there
        strict = method is not None and emit_kind(python_kernel(obj)) == SHARED and not _method_dependent(obj)
        m = method if _method_dependent(obj) else None
        return _collect(python_kernel(obj), m, out, ns=None if in_loop else ns, strict=strict)
    if callable(obj) and in_loop:
        prev = out.helpers.setdefault(name, obj)
        if prev is not obj:
            raise InputError(f"two loop helpers are named {name!r}: {prev.__module__} and {obj.__module__}")
        return None
    if ns is not None and isinstance(python_kernel(obj), types.FunctionType):
        out.helpers[f"{ns.name}__{name}"] = python_kernel(obj)
        return f"{ns.name}__{name}"
    raise InputError(
        f"loop kernel {fn.__qualname__} uses {name!r} ({type(obj).__name__}); loop kernels may use math, "
        "np, stack_empty, loop helpers and other loop kernels only"
    )


def _collect(fn, method: str | None, out: _Emit, alias: str | None = None, ns=None, strict: bool = False) -> str:
    """Add the bound definition of loop kernel ``fn`` (and of what it calls) to ``out``; returns its name.

    ``ns``: the block whose kernel ``fn`` is; its local binding names (``k.O_bias``) become the namespaced
    ones (``torque_bias__O_bias``) and the definition is named ``<block>__<function>``.
    ``strict``: a shared kernel as a function of the integrators (``<function>__strict``, compiled without fastmath).
    """
    key = (id(fn), method, None if ns is None else ns.name, strict)  # an entry collected under its alias keeps that one name
    if key in out.seen:
        return out.seen[key]
    name = _generated_name(fn, method, alias) if ns is None else f"{ns.name}__{fn.__name__}"
    name = f"{name}__strict" if strict else name
    out.seen[key] = name
    node, names, attributes = out.parse(fn)
    calls = {}
    for g in names:
        target = _resolve_global(fn, g, method, out, ns)
        if target is not None:
            calls[g] = target
    local = {} if ns is None else ns.local_names()
    attrs = {a: (f"{a}__{method}" if method and a.startswith("ERK_") else local.get(a, a)) for a in attributes}
    out.attrs.update(attrs.values())
    out.defs.append((name, inline.bind_source(node, name, attrs, calls), _decorator(fn, node, method, strict)))
    return name


def _hook_definitions(blocks, out: _Emit) -> tuple[list, list[str]]:
    """The generated dispatcher of every hook a block uses (its only text: the calls of the blocks' kernels, in order),
    and ``hk_<hook> = _absent`` lines for the others (never called: the loop tests ``H_<HOOK>`` first)."""
    calls: dict = {}
    for spec in blocks:
        for hook, fn in spec.kernels:
            calls.setdefault(hook, []).append(_collect(python_kernel(fn), None, out, ns=spec))
    defs, lines = [], []
    for hook in HOOKS:
        args, name = hook_arguments(hook), hook_function(hook)
        if hook not in calls:
            lines.append(f"{name} = _absent")
            continue
        text = f"@macro\ndef {name}({', '.join(args)}):\n" + "".join(f"    {g}({', '.join(args)})\n" for g in calls[hook])
        defs.append(ast.parse(text).body[0])
    return defs, lines


# ------------------------------------------------------------ generation
def _literal(v) -> str:
    if isinstance(v, np.ndarray):
        return f"np.array({v.tolist()!r}, dtype=np.float64)"
    if isinstance(v, (bool, np.bool_)):
        return repr(bool(v))
    if isinstance(v, (int, np.integer)):
        return repr(int(v))
    return repr(float(v))


def _header(label: str, key: str, persistent: bool) -> list[str]:
    return [
        '"""nonholo compiled simulation core — generated by nonholo.compiled.codegen, do not edit.',
        "",
        f"Structure: {label}",
        f"Key: {key}",
        '"""',
        "import math",
        "from importlib import import_module as _import_module",
        "",
        "import numpy as np",
        "from numba import njit, prange",
        "",
        f"from {intrinsics.__name__} import stack_empty",
        "",
        f"CACHE = {bool(persistent)}",
        "FASTMATH = {" + ", ".join(repr(x) for x in sorted(FASTMATH)) + "}",
        "_KJIT = dict(fastmath=FASTMATH, error_model='numpy', no_cpython_wrapper=True, no_cfunc_wrapper=True)",
        "",
        "",
        "def _resolve(module, qualname):",
        "    obj = _import_module(module)",
        "    for part in qualname.split('.'):",
        "        obj = getattr(obj, part)",
        "    return getattr(obj, 'py_func', obj)",
        "",
        "",
        "@njit(**_KJIT)",
        "def _absent(*args):  # a role this structure does not use",
        "    pass",
        "",
    ]


def _kernel_lines(kernels, persistent: bool) -> list[str]:
    lines, unique = ["# stage kernels, imported by module and name"], {}
    for role, fn in kernels:
        if fn is None:
            lines.append(f"{role} = _absent")
            continue
        fn = python_kernel(fn)
        if id(fn) not in unique:
            unique[id(fn)] = f"_k{len(unique)}"
            src = f"_resolve({fn.__module__!r}, {fn.__qualname__!r})" if persistent else f"_KERNELS[{role!r}]"
            lines.append(f"{unique[id(fn)]} = njit(**_KJIT)({src})")
        lines.append(f"{role} = {unique[id(fn)]}")
    return lines


def generate_source(st: LoopStructure, key: str, persistent: bool) -> str:
    """The text of the generated module for ``st``."""
    constants = loop_constants(st)
    for method in METHODS:
        constants.update({f"{n}__{method}": v for n, v in erk_constants(method).items()})
    return module_source(
        ENTRIES,
        constants,
        st.kernels,
        label=st.label,
        key=key,
        persistent=persistent,
        method_entries=METHOD_ENTRIES,
        methods=METHODS,
        blocks=st.blocks,
    )


def realtime_source(st: LoopStructure) -> str:
    """The generated module of ``st`` reduced to the real-time face: :data:`REALTIME_ENTRIES` and what they call.

    The text is made as :func:`generate_source` makes the compiled core's (the same binding removal, inlining and
    folding), so the C export (:mod:`nonholo.export`) translates the update numba compiles.
    """
    return module_source(
        REALTIME_ENTRIES, loop_constants(st), st.kernels, label=st.label, key="realtime", persistent=True, blocks=st.blocks
    )


def module_source(
    entries: dict,
    constants: dict,
    kernels,
    *,
    label: str,
    key: str,
    persistent: bool,
    method_entries=None,
    methods=(),
    blocks=(),
    probes: bool = False,
) -> str:
    """The text of a generated module: the loop kernels reached from ``entries`` with their binding removed.

    Parameters
    ----------
    entries : dict
        Generated name → loop kernel (a function whose first parameter is the binding ``k``).
    constants : dict
        The binding's sizes, flags and offsets (``k.NAME`` → ``NAME``); the tests that only read them are folded.
    kernels : iterable of (str, callable or None)
        The stage kernels by bound name (``k.pl_mass_matrix`` …), imported by module and name when
        ``persistent``, else read from the module's ``_KERNELS`` dictionary.
    method_entries, methods
        Entry points made once per integration method (their ``ERK_*`` names bound to ``NAME__method``).
    blocks : tuple of BlockSpec
        The active blocks: their kernels, bound in their namespaces, and a dispatcher per hook (``hk_<hook>``).
    probes : bool
        Add an entry ``probe__<hook>`` that calls each dispatcher (:func:`check_block_kernels` compiles them).
    """
    out = _Emit()
    for name, fn in entries.items():
        _collect(fn, None, out, alias=None if name == fn.__name__ else name)
    for method in methods:
        for alias, fn in (method_entries or {}).items():
            _collect(fn, method, out, alias=alias)
    hook_defs, hook_lines = _hook_definitions(blocks, out)
    kernels = tuple(kernels)
    kernel_names = {role for role, _ in kernels} | {hook_function(h) for h in HOOKS}
    missing = sorted(a for a in out.attrs if a not in constants and a not in kernel_names)
    if missing:
        raise InputError(f"the loop kernels read binding names that no structure defines: {missing}")
    lines = _header(label, key, persistent) + _kernel_lines(kernels, persistent) + ["# hooks without a block"] + hook_lines
    lines.append("# loop helpers, imported by module and name")
    for name, fn in sorted(out.helpers.items()):
        lines.append(f"{name} = njit(**_KJIT)(_resolve({fn.__module__!r}, {fn.__qualname__!r}))")
    lines.append("# constants of the loop modules")
    lines += [f"{name} = {_literal(value)}" for name, value in sorted(out.consts.items())]
    lines.append("# the binding: sizes, flags, offsets and tableaux")
    lines += [f"{name} = {_literal(constants[name])}" for name in sorted(constants) if name in out.attrs]
    tree = ast.parse("\n".join(lines))
    for _name, node, deco in out.defs:  # prune each definition first: less to inline
        node.decorator_list = [ast.parse(deco[1:], mode="eval").body]
        tree.body.append(inline.fold_constants(node, constants))
    tree.body.extend(hook_defs)
    if probes:
        for hook in {h for b in blocks for h, _ in b.kernels}:
            args = ", ".join(hook_arguments(hook))
            text = f"@njit(error_model='numpy', cache=False)\ndef probe__{hook}({args}):\n    {hook_function(hook)}({args})\n"
            tree.body.append(ast.parse(text).body[0])
    tree = inline.fold_constants(inline.expand_macros(tree), constants)
    return ast.unparse(tree) + "\n"  # unparse needs no line numbers: no fix_missing_locations pass over the module
