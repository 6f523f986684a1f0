"""The cache key of a compiled core: a hash of everything its generated module and machine code depend on.

The sources of every module the generated code is made of (:func:`loop_modules`, found by walking the
entry points' calls: no list is kept by hand), the stage kernels' and the blocks' sources (and what they
call), every constant of the binding (sizes, flags, offsets: derived from the structure, no list of flags),
the integrators' tableaux (scipy's files that hold them), the hooks' signatures and the versions of the generator, numba, numpy and Python.
Parameter values are not part of the key: they travel in one float64 vector.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import marshal
import os
import sys
import types
from pathlib import Path

import numpy as np

from ..loop.binding import erk_constants, loop_constants
from ..loop.hooks import HOOKS, hook_arguments
from ..loop.structure import LoopStructure, python_kernel
from . import emit
from .emit import ENTRIES, FASTMATH, GENERATOR_VERSION, METHOD_ENTRIES, METHODS

__all__ = ["import_path", "loop_modules", "module_digest", "structure_key"]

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
    mods, consts = {__name__, emit.__name__}, {}
    for value in list(vars(emit).values()):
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
    modules, plus the generator's own modules (:mod:`~nonholo.compiled.emit`, this one and the ``nonholo``
    modules the generator reads).  No list is
    kept by hand: a new loop module is in the key as soon as a loop kernel calls into it.
    """
    return _reached()[0]


_REACHED: list = []

#: The files of scipy's that hold the tableaux :func:`~nonholo.loop.binding.erk_constants` reads (under scipy/).
TABLEAU_FILES = ("integrate/_ivp/rk.py", "integrate/_ivp/dop853_coefficients.py")


def _tableaux() -> list:
    """What the integrators' tableaux depend on: scipy's version and the digests of the files they are written in.

    The tableaux themselves come from ``scipy.integrate`` (:func:`~nonholo.loop.binding.erk_constants`), whose
    import costs a new process about 0.3 s; the key is computed in every process, so it hashes their source files
    instead (found without importing ``scipy.integrate``), and the values only where those files are not there.
    """
    import scipy

    root = Path(scipy.__file__).parent
    files = [root / name for name in TABLEAU_FILES]
    if all(f.is_file() for f in files):
        return [scipy.__version__, *(_file_digest(str(f)) for f in files)]
    return [scipy.__version__, {m: {n: np.asarray(v).tolist() for n, v in erk_constants(m).items()} for m in METHODS}]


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
        "tableaux": _tableaux(),
        "kernels": [[role, _function_fingerprint(f, set())] for role, f in real],
        # each block's declaration (its class's module source) and its kernels (their sources and what they call)
        "blocks": [
            [b.name, list(b.source), module_digest(b.source[0])]
            + [[list(x) for x in table] for table in (b.parameters, b.states, b.realtime_states, b.records, b.workspace)]
            + [[h, _function_fingerprint(f, set())] for h, f in b.kernels]
            for b in st.blocks
        ],
        "fastmath": list(FASTMATH),
        "hooks": {h: list(hook_arguments(h)) for h in HOOKS},
        "entries": sorted([name, fn.__module__, fn.__qualname__] for name, fn in {**ENTRIES, **METHOD_ENTRIES}.items()),
    }
    key = hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:32]
    return key, persistent
