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
import hashlib
import importlib
import json
import logging
import marshal
import os
import sys
import threading
import types
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError, NonholoWarning
from ..files import UnsafeFileError, import_generated, write_once
from ..files import cache_dir as package_cache_dir
from ..loop import closed_loop, integrate, plant, realtime, stack
from ..loop.assemble import python_only_reasons
from ..loop.markers import PARALLEL, emit_kind
from ..loop.structure import LoopStructure, erk_constants, loop_constants, python_kernel
from . import inline, intrinsics

__all__ = [
    "GENERATOR_VERSION",
    "METHODS",
    "CompilationCacheWarning",
    "LoadedCore",
    "cache_dir",
    "generate_source",
    "load_core",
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

_LOOP_MODULES = (
    "nonholo.loop.linalg",
    "nonholo.loop.law",
    "nonholo.loop.laws",
    "nonholo.loop.kanayama",
    "nonholo.loop.conditions",
    "nonholo.loop.electric",
    "nonholo.loop.identification",
    "nonholo.loop.plant",
    "nonholo.loop.closed_loop",
    "nonholo.loop.realtime",
    "nonholo.loop.integrate",
    "nonholo.loop.metrics",
    "nonholo.loop.stack",
    "nonholo.loop.structure",
    "nonholo.loop.markers",
)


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


def _resolve_global(fn, name: str, method, out: _Emit) -> str | None:
    """The generated name a global of a loop kernel maps to (None: keep the name)."""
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
    if inline.is_loop_kernel(obj):
        return _collect(obj, method if _method_dependent(obj) else None, out)
    if callable(obj) and getattr(obj, "__module__", "").startswith("nonholo.loop"):
        prev = out.helpers.setdefault(name, obj)
        if prev is not obj:
            raise InputError(f"two loop helpers are named {name!r}: {prev.__module__} and {obj.__module__}")
        return None
    raise InputError(
        f"loop kernel {fn.__qualname__} uses {name!r} ({type(obj).__name__}); loop kernels may use math, "
        "np, stack_empty, loop helpers and other loop kernels only"
    )


def _collect(fn, method: str | None, out: _Emit, alias: str | None = None) -> str:
    """Add the bound definition of loop kernel ``fn`` (and of what it calls) to ``out``; returns its name."""
    key = (id(fn), method)  # an entry collected under its alias keeps that one name
    if key in out.seen:
        return out.seen[key]
    name = _generated_name(fn, method, alias)
    out.seen[key] = name
    node = inline.kernel_tree(fn)
    calls = {}
    for g in sorted(inline.global_names(node)):
        target = _resolve_global(fn, g, method, out)
        if target is not None:
            calls[g] = target
    attrs = {a: (f"{a}__{method}" if method and a.startswith("ERK_") else a) for a in inline.binding_attributes(node)}
    out.attrs.update(attrs.values())
    out.defs.append((name, inline.bind_source(node, name, attrs, calls), _decorator(fn, node, method)))
    return name


# ------------------------------------------------------------ generation
def _literal(v) -> str:
    if isinstance(v, np.ndarray):
        return f"np.array({v.tolist()!r}, dtype=np.float64)"
    if isinstance(v, (bool, np.bool_)):
        return repr(bool(v))
    if isinstance(v, (int, np.integer)):
        return repr(int(v))
    return repr(float(v))


def _header(st: LoopStructure, key: str, persistent: bool) -> list[str]:
    return [
        '"""nonholo compiled simulation core — generated by nonholo.compiled.codegen, do not edit.',
        "",
        f"Structure: {st.label}",
        f"Key: {key}",
        '"""',
        "import math",
        "from importlib import import_module as _import_module",
        "",
        "import numpy as np",
        "from numba import njit, prange",
        "",
        "from nonholo.compiled.intrinsics import stack_empty",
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


def _kernel_lines(st: LoopStructure, persistent: bool) -> list[str]:
    lines, unique = ["# stage kernels, imported by module and name"], {}
    for role, fn in st.kernels:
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
    out = _Emit()
    for name, fn in ENTRIES.items():
        _collect(fn, None, out, alias=None if name == fn.__name__ else name)
    for method in METHODS:
        for alias, fn in METHOD_ENTRIES.items():
            _collect(fn, method, out, alias=alias)
    constants = loop_constants(st)
    for method in METHODS:
        constants.update({f"{n}__{method}": v for n, v in erk_constants(method).items()})
    kernel_names = {role for role, _ in st.kernels}
    missing = sorted(a for a in out.attrs if a not in constants and a not in kernel_names)
    if missing:
        raise InputError(f"the loop kernels read binding names that no structure defines: {missing}")
    lines = _header(st, key, persistent) + _kernel_lines(st, persistent)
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
    tree = inline.fold_constants(inline.expand_macros(tree), constants)
    return ast.unparse(ast.fix_missing_locations(tree)) + "\n"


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


def _module_digest(modname: str) -> str | None:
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
    if _module_digest(mod) is None:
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
        out.append(["module", path[0], path[1], _module_digest(path[0])])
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
            d = _module_digest(obj.__name__)
            out.append(["dep-module", obj.__name__, d])
    return out


def _loop_digest() -> str:
    h = hashlib.sha256()
    for modname in (*_LOOP_MODULES, inline.__name__, __name__, intrinsics.__name__):
        h.update((_module_digest(modname) or modname).encode())
    return h.hexdigest()


def structure_key(st: LoopStructure) -> tuple[str, bool]:
    """(hash key, persistent) of a structure; persistent is False when a stage kernel is not importable by name."""
    import numba

    real = [(role, python_kernel(f)) for role, f in st.kernels if f is not None]
    persistent = all(import_path(f) is not None for _, f in real)
    payload = {
        "generator": GENERATOR_VERSION,
        "loop": _loop_digest(),
        "numba": numba.__version__,
        "numpy": np.__version__,
        "python": list(sys.version_info[:2]),
        "sizes": [st.n, st.m, st.r, st.p],
        "force_loop": st.force_loop,
        "ref_chained": st.ref_chained,
        "conditions": st.conditions,
        "safeguards": st.safeguards,
        "law": st.law,
        "electric": st.electric,
        "known_terms": st.known_terms,
        "composite": st.composite,
        "lengths": [list(x) for x in st.lengths],
        "kernels": [[role, _function_fingerprint(f, set())] for role, f in real],
        "fastmath": list(FASTMATH),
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
