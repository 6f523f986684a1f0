"""LMI (19) solutions kept on disk, re-verified independently before use.

Solving (19) with the ``min_gain`` objective takes about 25 SDPs (2–3 s).  A
new process that builds the same case asks the same question, so the
answer is kept in ``$NONHOLO_CACHE_DIR/lmi`` (default ``~/.cache/nonholo/lmi``)
under a key made of the problem's data (``n, D, T``, the objective and its
options), the versions of cvxpy and the solver, and the text of the
synthesis modules.  A stored solution is trusted only after
:func:`~nonholo.synthesis.certificate.verify_gain` (eigenvalues, the
Bruinsma–Steinbuch H∞ norm and the residual of (18) at the stored ``P``)
accepts it again; anything else — a missing, unreadable, altered or
rejected file — falls back to the solve, whose result replaces the file.

Set ``NONHOLO_LMI_CACHE=0`` to always solve.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..files import atomic_write_json, cache_dir
from .certificate import verify_gain
from .result import SynthesisResult
from .synthesize import synthesize_gain
from .validation import readonly_copy

__all__ = ["cached_synthesize_gain", "lmi_cache_enabled"]

#: Modules whose text decides the solution: a change to any of them is a new key.
_SOURCES = ("synthesize.py", "objectives.py", "lmi_problem.py", "error_system.py", "certificate.py", "result.py")
#: Fields stored as arrays (the rest of :class:`SynthesisResult`, but the certificate, as JSON values).
_ARRAYS = ("K", "P", "X", "W")
_FORMAT = 1


def lmi_cache_enabled() -> bool:
    """Whether solutions are read from and written to disk (``NONHOLO_LMI_CACHE`` is not ``0``/``off``/``no``)."""
    return os.environ.get("NONHOLO_LMI_CACHE", "1").strip().lower() not in ("0", "off", "no", "false")


def cached_synthesize_gain(n: int, D: float, T: float, *, objective: str = "min_gain") -> SynthesisResult:
    """:func:`synthesize_gain` ``(n, D, T, objective=objective)``, from the disk cache when it holds a verified answer.

    Parameters
    ----------
    n : int
        Chained-form dimension, ``>= 3``.
    D, T : float
        Nominal drift and uncertainty bound (Assumption 1).
    objective : str, default "min_gain"

    Returns
    -------
    SynthesisResult
        As :func:`synthesize_gain` returns it; ``cached`` is True when it was read from disk
        (its certificate is the one just recomputed, not the stored one).
    """
    if not lmi_cache_enabled():
        return synthesize_gain(n, D, T, objective=objective)
    path = _path(n, D, T, objective)
    hit = None if path is None else _load(path, n, D, T)
    if hit is not None:
        return hit
    result = synthesize_gain(n, D, T, objective=objective)
    if path is not None:
        _store(path, result)
    return result


def _key(n: int, D: float, T: float, objective: str) -> str:
    here = Path(__file__).parent
    h = hashlib.sha256()
    h.update(json.dumps([_FORMAT, int(n), repr(float(D)), repr(float(T)), objective, _versions()]).encode())
    for name in _SOURCES:
        h.update((here / name).read_bytes())
    return h.hexdigest()[:32]


@functools.cache
def _versions() -> tuple[str, ...]:
    """``dist==version`` of cvxpy, clarabel, numpy and scipy (numpy's and scipy's from the modules already imported), read
    once per process."""
    from importlib import metadata  # only here: importing it costs about 20 ms of every start

    import scipy

    out = []
    for dist in ("cvxpy", "clarabel"):
        try:
            out.append(f"{dist}=={metadata.version(dist)}")
        except metadata.PackageNotFoundError:
            out.append(f"{dist}==?")
    return (*out, f"numpy=={np.__version__}", f"scipy=={scipy.__version__}")  # JSON writes it as the list it was (the keys are unchanged)


def _path(n: int, D: float, T: float, objective: str) -> Path | None:
    try:
        return cache_dir("lmi") / f"{_key(n, D, T, objective)}.json"
    except (InputError, OSError):  # no writable cache folder: solve every time
        return None


def _load(path: Path, n: int, D: float, T: float) -> SynthesisResult | None:
    """The stored result if it reads back whole and :func:`verify_gain` accepts it at ``(n, D, T)``."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        arrays = {k: np.array(data.pop(k), dtype=float) for k in _ARRAYS}
        if data.pop("format") != _FORMAT:
            return None
        data["gain_norm_bound"] = float("nan") if data["gain_norm_bound"] is None else data["gain_norm_bound"]  # NaN is stored as null
        cert = verify_gain(arrays["K"], n, D, T, arrays["P"], decay_rate=data["decay_rate"])
        if not cert.admissible:
            return None
        result = SynthesisResult(**{k: readonly_copy(v) for k, v in arrays.items()}, certificate=cert, **data)
    except (OSError, ValueError, KeyError, TypeError, InputError):
        return None
    return replace(result, cached=True)


def _store(path: Path, result: SynthesisResult) -> None:
    fields = {k: getattr(result, k) for k in SynthesisResult.__dataclass_fields__ if k not in ("certificate", "cached")}
    data = {k: (np.asarray(v).tolist() if k in _ARRAYS else v) for k, v in fields.items()}
    data["format"] = _FORMAT
    try:
        atomic_write_json(path, data)
    except OSError:  # a full or read-only disk costs the next process a solve, nothing more
        pass
