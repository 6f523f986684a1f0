"""Generation, on-disk caching and loading of the compiled simulation core.

For one :class:`~nonholo.loop.structure.LoopStructure` the generator writes a
small module that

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
  functions, the others are inlined at their call sites; branches the
  structure never takes (``if FC:``, ``if R == 2:``) are removed.

That glue is the only generated text; every line of control, plant,
sampled-loop, recorder and integrator code is the one the Python path runs.

The module is written once, atomically, to the cache folder
(``$NONHOLO_CACHE_DIR/compiled`` or ``~/.cache/nonholo/compiled``) under a
name keyed by a hash of everything it depends on (the loop sources, the
generator, numba's version, the sizes, the stage kernels' modules and
sources); being immutable, numba's own on-disk cache next to it stays valid
and a second process loads machine code instead of compiling it.  Parameter
values are not part of the key: they travel in one float64 vector.
"""

from __future__ import annotations

import ast
import builtins
import dataclasses
import hashlib
import importlib
import json
import logging
import marshal
import os
import re
import sys
import threading
import types
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import BlockError, InputError, NonholoWarning
from ..files import UnsafeFileError, import_generated, write_once
from ..files import cache_dir as package_cache_dir
from ..loop import closed_loop, integrate, plant, realtime, stack
from ..loop.assemble import python_only_reasons
from ..loop.hooks import HOOKS, hook_arguments, hook_function
from ..loop.markers import PARALLEL, emit_kind
from ..loop.structure import LoopStructure, erk_constants, loop_constants, python_kernel
from . import inline, intrinsics

__all__ = [
    "GENERATOR_VERSION",
    "METHODS",
    "CompilationCacheWarning",
    "LoadedCore",
    "cache_dir",
    "check_block_kernels",
    "generate_source",
    "load_core",
    "module_digest",
    "module_source",
    "loop_modules",
    "structure_key",
]

LOG = logging.getLogger("nonholo.compiled")

#: Range of the cold-compile time of one structure on a 2-core machine, s (benchmarks/bench_simulation.py: cold_compile_s).
COLD_COMPILE_ESTIMATE_S = (8, 12)

#: Bump when the generated code changes in a way the source hashes miss.
GENERATOR_VERSION = 3

#: fastmath flags of the closed loop: no ``nnan``/``ninf`` (the finiteness checks must survive), none on error control.
FASTMATH = ("nsz", "arcp", "contract", "reassoc")

#: Explicit Runge–Kutta methods of the compiled integrators (scipy's tableaux).
METHODS = ("RK45", "DOP853", "RK23")

#: The entry points of the compiled core, by generated name.
ENTRIES = {
    "rhs": closed_loop.rhs,
    "output_row": closed_loop.output_row,
    "outputs_many": closed_loop.outputs_many,
    "held_input_row": closed_loop.held_input_row,
    "held_outputs_many": closed_loop.held_outputs_many,
    "rhs_many": closed_loop.rhs_many,
    "rhs_repeat": closed_loop.rhs_repeat,
    "plant_accel": plant.plant_accel,
    "realtime_update": realtime.realtime_update,
    "realtime_update_electric": realtime.realtime_update_electric,
    "control_law": realtime.control_law,
    "zoh": realtime.zoh,
    "zoh_many": realtime.zoh_many,
}

#: Entry points made once per integration method (``integrate_RK45``, ``batch_RK45``, …).
METHOD_ENTRIES = {"integrate": integrate.integrate, "batch": integrate.integrate_many}


class CompilationCacheWarning(NonholoWarning):
    """The compiled core could not use its on-disk cache (it still runs, compiled in memory)."""


def cache_dir() -> Path:
    """Folder of the generated modules (numba's cache goes to its ``__pycache__``)."""
    return package_cache_dir("compiled")


# ------------------------------------------------------------ collecting
@dataclass
class _Emit:
    """Everything one generated module contains besides the constants."""

    defs: list = field(default_factory=list)  # (generated name, ast.FunctionDef, decorator source)
    helpers: dict = field(default_factory=dict)  # generated name -> plain function (njit inline)
    seen: dict = field(default_factory=dict)  # (id(fn), method) -> generated name
    attrs: set = field(default_factory=set)  # binding attributes read (after renaming)
    consts: dict = field(default_factory=dict)  # module-level numeric constants the kernels read


def _method_dependent(fn) -> bool:
    return fn.__module__ == integrate.__name__


def _generated_name(fn, method: str | None, alias: str | None = None) -> str:
    base = alias or fn.__name__
    return f"{base}_{method}" if method is not None and alias else (f"{base}__{method}" if method else base)


def _decorator(fn, node, method) -> str | None:
    kind = emit_kind(fn)
    fm = "" if method else ", fastmath=FASTMATH"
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
        return _collect(python_kernel(obj), method if _method_dependent(obj) else None, out, ns=None if in_loop else ns)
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


def _collect(fn, method: str | None, out: _Emit, alias: str | None = None, ns=None) -> str:
    """Add the bound definition of loop kernel ``fn`` (and of what it calls) to ``out``; returns its name.

    ``ns``: the block whose kernel ``fn`` is; its local binding names (``k.O_bias``) become the namespaced
    ones (``torque_bias__O_bias``) and the definition is named ``<block>__<function>``.
    """
    key = (id(fn), method, None if ns is None else ns.name)  # an entry collected under its alias keeps that one name
    if key in out.seen:
        return out.seen[key]
    name = _generated_name(fn, method, alias) if ns is None else f"{ns.name}__{fn.__name__}"
    out.seen[key] = name
    node = inline.kernel_tree(fn)
    calls = {}
    for g in sorted(inline.global_names(node)):
        target = _resolve_global(fn, g, method, out, ns)
        if target is not None:
            calls[g] = target
    local = {} if ns is None else ns.local_names()
    attrs = {a: (f"{a}__{method}" if method and a.startswith("ERK_") else local.get(a, a)) for a in inline.binding_attributes(node)}
    out.attrs.update(attrs.values())
    out.defs.append((name, inline.bind_source(node, name, attrs, calls), _decorator(fn, node, method)))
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
    return ast.unparse(ast.fix_missing_locations(tree)) + "\n"


def _hook_signature(hook: str) -> tuple:
    from numba.core import types as nt

    kinds = {0: nt.float64, 1: nt.float64[::1], 2: nt.float64[:, ::1]}
    return tuple(kinds[ndim] for _, ndim in HOOKS[hook])


def check_block_kernels(st: LoopStructure) -> None:
    """Compile each kernel of a block from outside the package alone, so that one numba cannot compile is named.

    Raises
    ------
    BlockError
        Naming the block, the kernel and its hook, with the first lines of numba's message and the fix.
    """
    from numba.core.errors import NumbaError

    constants = loop_constants(st)
    for spec in st.blocks:
        for hook, fn in spec.kernels:
            fn = python_kernel(fn)
            if fn.__module__.startswith("nonholo."):
                continue
            what = f"block {spec.name!r}: kernel {fn.__qualname__} at hook {hook!r}"
            one = dataclasses.replace(spec, kernels=((hook, fn),))
            try:
                src = module_source({}, constants, st.kernels, label=what, key="probe", persistent=False, blocks=(one,), probes=True)
                module = types.ModuleType(f"nonholo_probe_{spec.name}")
                module.__dict__["_KERNELS"] = {role: python_kernel(f) for role, f in st.kernels if f is not None}
                exec(compile(src, f"<nonholo-probe-{spec.name}>", "exec"), module.__dict__)
                module.__dict__[f"probe__{hook}"].compile(_hook_signature(hook))
            except (InputError, SyntaxError) as exc:
                raise BlockError(f"{what} cannot be compiled: {exc}") from None
            except NumbaError as exc:
                text = re.sub(r"\x1b\[[0-9;]*m", "", str(exc))  # numba colours its messages for terminals
                lines = [ln.strip() for ln in text.splitlines() if ln.strip()][:3]
                raise BlockError(
                    f"{what} cannot be compiled by numba: {' / '.join(lines)}; write it in the subset numba compiles "
                    "(math, numpy arrays and loops, stack_empty for scratch; no Python objects), or run it with "
                    "backend='scipy', execution='python'"
                ) from None


# ------------------------------------------------------------ hashing
_DIGESTS: dict = {}


def _file_digest(path: str) -> str:
    st = os.stat(path)
    k = (path, st.st_mtime_ns, st.st_size)
    d = _DIGESTS.get(k)
    if d is None:
        with open(path, "rb") as fh:
            d = hashlib.sha256(fh.read()).hexdigest()
        _DIGESTS[k] = d
    return d


def module_digest(modname: str) -> str | None:
    mod = sys.modules.get(modname)
    if mod is None:
        try:
            mod = importlib.import_module(modname)
        except Exception:
            return None
    path = getattr(mod, "__file__", None)
    if not path or not os.path.exists(path):
        return None
    return _file_digest(path)


def import_path(func) -> tuple[str, str] | None:
    """``(module, qualname)`` by which ``func`` can be imported again, or None."""
    mod = getattr(func, "__module__", None)
    qn = getattr(func, "__qualname__", None)
    if not mod or not qn or mod == "__main__" or "<" in qn:
        return None
    try:
        obj = importlib.import_module(mod)
        for part in qn.split("."):
            obj = getattr(obj, part)
    except Exception:
        return None
    if getattr(obj, "py_func", obj) is not func:
        return None
    if module_digest(mod) is None:
        return None
    return mod, qn


def _function_fingerprint(func, seen: set, depth: int = 0) -> list:
    """What the compiled code of ``func`` depends on: its module source and the functions it calls."""
    func = getattr(func, "py_func", func)
    if id(func) in seen or depth > 4:
        return []
    seen.add(id(func))
    path = import_path(func)
    out: list = []
    if path is not None:
        out.append(["module", path[0], path[1], module_digest(path[0])])
    else:
        code = getattr(func, "__code__", None)
        try:
            blob = marshal.dumps(code)
        except Exception:
            blob = repr(code).encode()
        out.append(["code", getattr(func, "__qualname__", "?"), id(func), hashlib.sha256(blob).hexdigest()])
    g = getattr(func, "__globals__", {})
    code = getattr(func, "__code__", None)
    for name in getattr(code, "co_names", ()):
        obj = g.get(name)
        target = getattr(obj, "py_func", obj)
        if isinstance(target, types.FunctionType):
            out.extend(_function_fingerprint(target, seen, depth + 1))
        elif isinstance(obj, types.ModuleType) and not obj.__name__.startswith(("math", "numpy", "numba", "cmath")):
            d = module_digest(obj.__name__)
            out.append(["dep-module", obj.__name__, d])
    return out


def _code_names(code) -> set[str]:
    """Global names a code object and the code objects nested in it (comprehensions) read."""
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _code_names(const)
    return names


def _reached() -> tuple[tuple[str, ...], tuple]:
    """(modules, numeric constants) the generated module is made of: see :func:`loop_modules`."""
    mods, consts = {__name__}, {}
    for value in list(globals().values()):
        mod = value.__name__ if isinstance(value, types.ModuleType) else getattr(value, "__module__", None)
        if isinstance(mod, str) and mod.startswith("nonholo.") and not isinstance(value, (bool, int, float, str)):
            mods.add(mod)
    seen: set = set()
    todo = [python_kernel(f) for f in (*ENTRIES.values(), *METHOD_ENTRIES.values())]
    while todo:
        fn = todo.pop()
        if id(fn) in seen:
            continue
        seen.add(id(fn))
        mods.add(fn.__module__)
        g = fn.__globals__
        for name in _code_names(fn.__code__):
            obj = g.get(name)
            target = python_kernel(obj) if callable(obj) else None
            if isinstance(target, types.FunctionType) and target.__module__.startswith("nonholo."):
                todo.append(target)
            elif isinstance(obj, (bool, int, float)):
                consts[f"{fn.__module__}.{name}"] = repr(obj)  # an imported constant's value, wherever it is defined
    return tuple(sorted(mods)), tuple(sorted(consts.items()))


def loop_modules() -> tuple[str, ...]:
    """The modules whose source the generated module is made of, found by walking the entry points' calls.

    From every entry point (:data:`ENTRIES`, :data:`METHOD_ENTRIES`) the globals each loop kernel reads are
    followed as the generator follows them (loop kernels and loop helpers); the result is the set of their
    modules, plus the generator's own modules (this one and the ``nonholo`` modules it reads).  No list is
    kept by hand: a new loop module is in the key as soon as a loop kernel calls into it.
    """
    return _reached()[0]


_REACHED: list = []


def _loop_digest() -> str:
    """SHA-256 over the sources of :func:`loop_modules` and the constants the kernels read.

    The walk is done once per process; the file digests follow edits (they are keyed by mtime and size).
    """
    if not _REACHED:
        _REACHED.append(_reached())
    mods, consts = _REACHED[0]
    h = hashlib.sha256(repr(consts).encode())
    for modname in mods:
        h.update(modname.encode())
        h.update((module_digest(modname) or "?").encode())
    return h.hexdigest()


def structure_key(st: LoopStructure) -> tuple[str, bool]:
    """(hash key, persistent) of a structure; persistent is False when a stage kernel is not importable by name."""
    import numba

    real = [(role, python_kernel(f)) for role, f in st.kernels if f is not None]
    block_kernels = [python_kernel(f) for b in st.blocks for _, f in b.kernels]
    persistent = all(import_path(f) is not None for f in [f for _, f in real] + block_kernels)
    payload = {
        "generator": GENERATOR_VERSION,
        "loop": _loop_digest(),
        "numba": numba.__version__,
        "numpy": np.__version__,
        "python": list(sys.version_info[:2]),
        # every size, flag and offset the generated module holds: derived from the structure, no list of flags
        "binding": sorted(loop_constants(st).items()),
        "tableaux": {m: {n: np.asarray(v).tolist() for n, v in erk_constants(m).items()} for m in METHODS},
        "kernels": [[role, _function_fingerprint(f, set())] for role, f in real],
        # each block's declaration (its class's module source) and its kernels (their sources and what they call)
        "blocks": [
            [b.name, list(b.source), module_digest(b.source[0]), [list(x) for x in b.parameters]]
            + [[h, _function_fingerprint(f, set())] for h, f in b.kernels]
            for b in st.blocks
        ],
        "fastmath": list(FASTMATH),
        "hooks": {h: list(hook_arguments(h)) for h in HOOKS},
    }
    key = hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:32]
    return key, persistent


# ------------------------------------------------------------ loading
@dataclass
class LoadedCore:
    """A loaded generated module.

    Attributes
    ----------
    module : module
        The generated module (its functions are numba dispatchers).
    key : str
        Hash key of the structure.
    path : Path or None
        The module file (None when compiled in memory).
    persistent : bool
        Whether numba's on-disk cache is used.
    structure : LoopStructure
    """

    module: types.ModuleType
    key: str
    path: Path | None
    persistent: bool
    structure: LoopStructure
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)


_LOADED: dict[str, LoadedCore] = {}
_LOAD_LOCK = threading.Lock()


_DIGEST_LINE = "# nonholo source digest: "


def _with_digest(src: str) -> str:
    """The module text with a last line holding the SHA-256 of the text before it."""
    return f"{src}{_DIGEST_LINE}{hashlib.sha256(src.encode()).hexdigest()}\n"


def _intact(path: Path) -> bool:
    """Whether ``path`` holds a whole generated module (its digest line matches the text above it).

    The key in the file name already fixes what the text is (it hashes the loop's and the generator's own
    sources), so an intact file need not be generated again: that saves the generator's second or so in every
    new process.  A truncated or edited file fails the check and is generated anew.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return False
    body, sep, digest = text.rstrip("\n").rpartition("\n" + _DIGEST_LINE)
    return bool(sep) and hashlib.sha256((body + "\n").encode()).hexdigest() == digest


def _load_from_disk(st: LoopStructure, key: str, modname: str):
    """Write (once) and import the module; None when the cache folder cannot be used."""
    path = cache_dir() / f"{modname}.py"
    try:
        if _intact(path) and os.access(path.parent, os.W_OK):
            try:
                return import_generated(path, modname), path
            except UnsafeFileError:
                pass  # someone else's file, or group-writable: write_once replaces it below
        write_once(path, _with_digest(generate_source(st, key, True)))
        if not os.access(path.parent, os.W_OK):
            raise OSError(f"{path.parent} is not writable")
        return import_generated(path, modname), path
    except (OSError, UnsafeFileError) as exc:
        warnings.warn(
            f"cannot use the compiled-core cache {path.parent} ({exc}); compiling in memory without the on-disk cache "
            "(set NONHOLO_CACHE_DIR to a writable folder of your own)",
            CompilationCacheWarning,
            stacklevel=4,
        )
        return None


def _load_in_memory(st: LoopStructure, key: str, modname: str) -> types.ModuleType:
    warnings.warn(
        f"some kernels of {st.label} cannot be imported by name (defined in __main__, in a function, or a lambda), so "
        "the compiled core is built in memory and not cached on disk; move them to a module to make a second process "
        "start fast",
        CompilationCacheWarning,
        stacklevel=4,
    )
    module = types.ModuleType(modname)
    module.__dict__["_KERNELS"] = {role: python_kernel(f) for role, f in st.kernels if f is not None}
    exec(compile(generate_source(st, key, False), f"<nonholo-compiled-{key}>", "exec"), module.__dict__)
    return module


def load_core(st: LoopStructure) -> LoadedCore:
    """Generate (if needed), write and import the module of ``st``; memoised per process.

    Raises
    ------
    InputError
        If a stage has Python-only kernels (the reasons are named).
    """
    reasons = python_only_reasons(st)
    if reasons:
        raise InputError(
            "the compiled backend cannot run this case: " + "; ".join(reasons) + "; use backend='scipy' with execution='python'"
        )
    key, persistent = structure_key(st)
    with _LOAD_LOCK:
        hit = _LOADED.get(key)
        if hit is not None:
            return hit
        modname = f"nonholo_core_{key}"
        if not (persistent and any((cache_dir() / "__pycache__").glob(f"{modname}*.nbi"))):
            check_block_kernels(st)  # a user's kernel numba cannot compile is named before the long compile
            LOG.warning(
                "compiling the closed loop of %s: first use of this model structure, about %d–%d s on 2 cores (cached in %s afterwards)",
                st.label,
                *COLD_COMPILE_ESTIMATE_S,
                cache_dir(),
            )
        loaded = _load_from_disk(st, key, modname) if persistent else None
        if loaded is None:
            module, path, persistent = _load_in_memory(st, key, modname), None, False
        else:
            module, path = loaded
        core = LoadedCore(module=module, key=key, path=path, persistent=persistent, structure=st)
        _LOADED[key] = core
        return core
