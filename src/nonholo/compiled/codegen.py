"""Generation, on-disk caching and loading of the compiled simulation core.

The generated text is :mod:`nonholo.compiled.emit`'s and the key :mod:`nonholo.compiled.cachekey`'s; this
module writes, checks and imports the files, and names a block's kernel numba cannot compile.

What the generated module contains (the stages' kernels wrapped with ``numba.njit``, the binding's
constants, the loop kernels with the binding removed) is described in :mod:`nonholo.compiled.emit`.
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

import dataclasses
import hashlib
import logging
import os
import re
import threading
import types
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import BlockError, InputError, NonholoWarning
from ..files import UnsafeFileError, import_generated, write_once
from ..files import cache_dir as package_cache_dir
from ..loop.assemble import python_only_reasons
from ..loop.binding import loop_constants
from ..loop.hooks import HOOKS
from ..loop.structure import LoopStructure, python_kernel
from .cachekey import import_path, loop_modules, module_digest, structure_key
from .emit import ENTRIES, FASTMATH, GENERATOR_VERSION, METHOD_ENTRIES, METHODS, generate_source, module_source

__all__ = [
    "GENERATOR_VERSION",
    "METHODS",
    "ENTRIES",
    "METHOD_ENTRIES",
    "FASTMATH",
    "CompilationCacheWarning",
    "LoadedCore",
    "cache_dir",
    "check_block_kernels",
    "generate_source",
    "import_path",
    "load_core",
    "module_digest",
    "module_source",
    "loop_modules",
    "structure_key",
]

LOG = logging.getLogger("nonholo.compiled")

#: Range of the cold-compile time of one structure on a 2-core machine, s (benchmarks/bench_simulation.py: cold_compile_s;
#: 12.1–16.6 s measured on a quiet 2-core EPYC VM, 2026-12-24, where an earlier tree took 12.1–13.0 s).
COLD_COMPILE_ESTIMATE_S = (10, 16)


class CompilationCacheWarning(NonholoWarning):
    """The compiled core could not use its on-disk cache (it still runs, compiled in memory)."""


def cache_dir() -> Path:
    """Folder of the generated modules (numba's cache goes to its ``__pycache__``)."""
    return package_cache_dir("compiled")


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
