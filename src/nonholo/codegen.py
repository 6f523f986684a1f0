"""Numeric code generation from sympy expressions, with an on-disk module cache.

Symbolic derivations (:func:`nonholo.from_lagrangian`,
:class:`nonholo.transforms.SymbolicChainedTransform`,
:class:`nonholo.reference.ChainedReference`) are turned ONCE into plain
Python source: one allocation-free function per quantity, in the kernel
protocol of :class:`~nonholo.models.ModelKernels` (``f(*inputs, p, out)``
overwrites every entry of ``out`` and returns nothing).  The bodies are
common-subexpression-eliminated (``sympy.cse``) and use only scalar
arithmetic and :mod:`math`, so numba can compile the very same functions.

The source is written once, atomically (:func:`nonholo.files.write_once`),
to the cache folder :func:`nonholo.files.cache_dir` and imported from that
real file (numba's on-disk cache needs a file) by
:func:`nonholo.files.import_generated`, which refuses a file that is not the
user's own or that others can write to (it is then regenerated):

* ``$NONHOLO_CACHE_DIR/<kind>/<key>.py`` if the variable is set,
* else ``~/.cache/nonholo/<kind>/<key>.py``,
* else (not writable) a per-user folder in the system temporary directory,
  with a :class:`~nonholo.NonholoWarning`.

``key`` is the SHA-256 of a canonical ``srepr`` of everything the source
depends on (plus the generator and sympy versions).  Loaded modules are also
kept in-process, so a second identical request costs one hash.
"""

from __future__ import annotations

import hashlib
import json
import re
import sys
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from .errors import InputError
from .files import cache_dir, dumps_json, import_generated, write_once

__all__ = [
    "KernelSpec",
    "cache_dir",
    "canonical_key",
    "load_kernels",
    "generate_source",
    "metadata",
    "clear_memory_cache",
    "GENERATOR_VERSION",
]

#: Bumped whenever the generated source changes meaning; part of every key.
GENERATOR_VERSION = "1"

_MEMORY: dict[str, ModuleType] = {}
_LOCK = threading.Lock()


@dataclass(frozen=True)
class KernelSpec:
    """One generated kernel ``name(*inputs, p, out)``.

    Attributes
    ----------
    name : str
        Function name (a Python identifier).
    inputs : sequence of (str, sequence of sympy.Symbol or sympy.Symbol)
        Argument name and the symbols it carries: a sequence means an array
        argument whose entry ``i`` is the i-th symbol; a single symbol means a
        scalar argument.  The parameter vector ``p`` is appended
        automatically (see :func:`generate_source`).
    expr : sympy.Matrix
        Values written into ``out``; a column (k × 1) with ``vector=True``
        writes ``out[i]``, otherwise ``out[i, j]``.
    vector : bool
        Whether ``out`` is 1-D.
    """

    name: str
    inputs: tuple
    expr: Any
    vector: bool = False


def canonical_key(*parts: Any) -> str:
    """SHA-256 hex digest of ``srepr`` of ``parts`` with the generator and sympy versions."""
    import sympy

    text = sympy.srepr((GENERATOR_VERSION, sympy.__version__, *parts))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def clear_memory_cache() -> None:
    """Forget the in-process modules (the files on disk are kept)."""
    with _LOCK:
        _MEMORY.clear()


# ------------------------------------------------------------------ printing
_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _printer():
    from sympy.printing.pycode import PythonCodePrinter

    return PythonCodePrinter({"fully_qualified_modules": True, "strict": True, "standard": "python3"})


def _kernel_source(spec: KernelSpec, params: Sequence, printer) -> str:
    import sympy

    if not _IDENT.match(spec.name):
        raise InputError(f"kernel name {spec.name!r} is not a Python identifier")
    subs: dict = {}
    inputs = [*spec.inputs, ("p", tuple(params))]
    arg_names = [arg for arg, _ in inputs]
    for arg, syms in inputs:
        if isinstance(syms, sympy.Basic):  # scalar argument
            subs[syms] = sympy.Symbol(f"{arg}_")
        else:
            for i, s in enumerate(syms):
                subs[s] = sympy.Symbol(f"{arg}_{i}")
    expr = sympy.Matrix(spec.expr)
    rows, cols = expr.shape
    flat = [expr[i, j] for i in range(rows) for j in range(cols)]
    flat = [sympy.sympify(e).xreplace(subs) for e in flat]
    allowed = set(subs.values())
    stray = set().union(*(e.free_symbols for e in flat)) - allowed if flat else set()
    if stray:
        raise InputError(
            f"kernel {spec.name}: symbols {sorted(map(str, stray))} are neither inputs nor parameters; "
            "declare every symbol as a coordinate, velocity or parameter"
        )
    replacements, reduced = sympy.cse(flat, symbols=sympy.numbered_symbols("_c"), optimizations="basic")
    used = set()
    for _, e in replacements:
        used |= e.free_symbols
    for e in reduced:
        used |= e.free_symbols
    lines = [f"def {spec.name}({', '.join(arg_names)}, out):"]
    for arg, syms in inputs:
        if isinstance(syms, sympy.Basic):
            new = subs[syms]
            if new in used:
                lines.append(f"    {new} = {arg}")
        else:
            for i, s in enumerate(syms):
                new = subs[s]
                if new in used:
                    lines.append(f"    {new} = {arg}[{i}]")

    def code(e) -> str:
        try:
            text = printer.doprint(e)
        except Exception as exc:  # sympy raises PrintMethodNotImplementedError (a NotImplementedError)
            raise InputError(
                f"kernel {spec.name}: {e} cannot be written with the math module ({exc}); "
                "use elementary functions (sin, cos, tan, atan, atan2, exp, log, sqrt, tanh, powers)"
            ) from None
        if "sympy" in text or "numpy" in text or "mpmath" in text:
            raise InputError(f"kernel {spec.name}: {e} needs {text.split('.')[0]}; only math functions can be compiled")
        return text

    for sym, e in replacements:
        lines.append(f"    {sym} = {code(e)}")
    zero = [e == 0 for e in reduced]
    if sum(zero) > 2:
        lines.append("    out[:] = 0.0" if spec.vector else "    out[:, :] = 0.0")
        skip_zero = True
    else:
        skip_zero = False
    for k, e in enumerate(reduced):
        if zero[k] and skip_zero:
            continue
        i, j = divmod(k, cols)
        target = f"out[{i}]" if spec.vector else f"out[{i}, {j}]"
        value = "0.0" if zero[k] else code(e)
        if e.is_Number and not zero[k]:
            value = repr(float(e))
        lines.append(f"    {target} = {value}")
    if len(lines) == 1:
        lines.append("    pass")
    return "\n".join(lines)


def generate_source(key: str, specs: Sequence[KernelSpec], params: Sequence, metadata: dict, extra: str = "") -> str:
    """Python source of a module holding the kernels of ``specs``.

    Every kernel takes ``p`` (the parameter vector, entry i = ``params[i]``)
    before ``out``.  ``metadata`` (JSON-serialisable) is stored as
    ``METADATA``; ``extra`` is appended verbatim (module-level constants).
    """
    printer = _printer()
    head = [
        '"""Generated by nonholo.codegen — do not edit (regenerated when missing).',
        "",
        f"key: {key}",
        '"""',
        "",
        "import math",
        "",
        f"KEY = {key!r}",
        f"METADATA = {dumps_json(metadata, indent=None, sort_keys=True)!r}",
        "",
    ]
    body = [_kernel_source(spec, params, printer) + "\n" for spec in specs]
    return "\n".join(head) + "\n\n" + "\n\n".join(body) + ("\n" + extra + "\n" if extra else "")


def _import(path: Path, key: str) -> ModuleType | None:
    """The module in ``path`` if it is ours (safe file) and of ``key``; None means regenerate it."""
    modname = f"nonholo_generated_{key[:24]}"
    try:
        module = import_generated(path, modname)
    except Exception:  # missing, unsafe, stale or foreign file: regenerate
        return None
    if getattr(module, "KEY", None) != key:
        sys.modules.pop(modname, None)
        return None
    return module


def load_kernels(kind: str, key: str, build) -> ModuleType:
    """The generated module of ``key``: from memory, from the disk cache, or built.

    Parameters
    ----------
    kind : str
        Cache sub-folder ("lagrangian", "transforms", "references").
    key : str
        :func:`canonical_key` of the inputs.
    build : callable () -> str
        Produces the module source (the expensive symbolic work); called only
        on a cache miss.

    Returns
    -------
    module
        With ``KEY``, ``METADATA`` and the kernel functions.
    """
    with _LOCK:
        mod = _MEMORY.get(key)
    if mod is not None:
        return mod
    folder = cache_dir(kind)
    path = folder / f"{key}.py"
    mod = _import(path, key)
    if mod is None:
        source = build()
        write_once(path, source)
        mod = _import(path, key)
        if mod is None:  # pragma: no cover - the file we just wrote does not import
            raise RuntimeError(f"generated module {path} could not be imported")
    with _LOCK:
        _MEMORY[key] = mod
    return mod


def metadata(module: ModuleType) -> dict:
    """The METADATA dictionary of a generated module."""
    return json.loads(module.METADATA)
