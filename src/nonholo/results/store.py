"""Saving and loading a :class:`~nonholo.results.SimulationResult` exactly: one ``.npz`` file.

The format (``format = "nonholo-result"``, :data:`FORMAT_VERSION`)
-------------------------------------------------------------------
A zip archive as written by :func:`numpy.savez_compressed`, read back with
``allow_pickle=False`` (a result file never executes code):

* one member per array field of the result, named after the field (``t``,
  ``q``, ``dq``, …, and a subclass's own fields such as ``lam_model``), stored
  with its dtype and shape, so the arrays come back **bit for bit**;
* ``__metadata__``: UTF-8 JSON (a uint8 array) holding the class
  (``module:qualname``), the format version, the nonholo version that wrote it,
  the SHA-256 of every array member, and every other field (``status``,
  ``message``, ``stats``, ``provenance``, ``case_summary``, ``names``) in a
  tagged JSON that keeps what plain JSON loses: tuples
  (``{"__tuple__": [...]}``), NaN and ±inf (``{"__float__": "nan"}``), enums of
  :mod:`nonholo.status` (``{"__enum__": "RunStatus", "value": ...}``), paths,
  nonholo's dataclasses such as a case's ``Conditions`` (``{"__dataclass__":
  "module:qualname", "fields": {...}}``, rebuilt from their fields) and
  arrays inside a dict (a member ``__meta_array_<i>__``,
  ``{"__array__": i}``).  Loading therefore gives metadata equal (``==``) to
  what was saved.  Any other object (say a user's model object in a case's
  options) is kept as its ``repr`` (``{"__object__": "module:qualname", "repr": ...}``,
  loaded as that string), so that saving never stops a command.

Output folders hold the run as :data:`RESULT_FILE` (``result.npz``); :func:`load_result`
takes the file or such a folder.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import importlib
import json
import math
import zipfile
from pathlib import Path, PurePath

import numpy as np

from ..errors import InputError, ResultFileError
from ..status import RunStatus, TrackingVerdict
from .io import atomic_write

__all__ = ["RESULT_FILE", "FORMAT", "FORMAT_VERSION", "ResultFileError", "save_result", "load_result"]

#: File name of the saved result in every output folder that nonholo writes.
RESULT_FILE = "result.npz"
#: ``format`` entry of the metadata.
FORMAT = "nonholo-result"
#: Version of the file layout (raised on an incompatible change).
FORMAT_VERSION = 1

_META = "__metadata__"
_META_ARRAY = "__meta_array_{}__"
_ENUMS = {cls.__name__: cls for cls in (RunStatus, TrackingVerdict)}


# ------------------------------------------------------------------ encoding
def _encode(obj, arrays: list, where: str):
    """``obj`` as tagged JSON types (arrays appended to ``arrays``); ``where`` names it in errors."""
    if isinstance(obj, enum.Enum):
        if type(obj).__name__ in _ENUMS:
            return {"__enum__": type(obj).__name__, "value": obj.value}
        return _encode(obj.value, arrays, where)
    if obj is None or isinstance(obj, (str, bool)):
        return obj
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else {"__float__": repr(x)}
    if isinstance(obj, np.ndarray):
        arrays.append(obj)
        return {"__array__": len(arrays) - 1}
    if isinstance(obj, PurePath):
        return {"__path__": str(obj)}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        cls = type(obj)
        fields = {f.name: _encode(getattr(obj, f.name), arrays, f"{where}.{f.name}") for f in dataclasses.fields(obj) if f.init}
        return {"__dataclass__": f"{cls.__module__}:{cls.__qualname__}", "fields": fields}
    if isinstance(obj, tuple):
        return {"__tuple__": [_encode(v, arrays, f"{where}[{i}]") for i, v in enumerate(obj)]}
    if isinstance(obj, list):
        return [_encode(v, arrays, f"{where}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, dict):
        if all(isinstance(k, str) for k in obj) and not any(k.startswith("__") and k.endswith("__") for k in obj):
            return {k: _encode(v, arrays, f"{where}.{k}") for k, v in obj.items()}
        return {"__dict__": [[_encode(k, arrays, where), _encode(v, arrays, f"{where}.{k}")] for k, v in obj.items()]}
    cls = type(obj)
    return {"__object__": f"{cls.__module__}:{cls.__qualname__}", "repr": repr(obj)}  # not storable: kept as its repr


def _decode(obj, arrays: dict):
    if isinstance(obj, list):
        return [_decode(v, arrays) for v in obj]
    if not isinstance(obj, dict):
        return obj
    if "__tuple__" in obj:
        return tuple(_decode(v, arrays) for v in obj["__tuple__"])
    if "__float__" in obj:
        return float(obj["__float__"])
    if "__enum__" in obj:
        return _ENUMS[obj["__enum__"]](obj["value"])
    if "__array__" in obj:
        return arrays[_META_ARRAY.format(obj["__array__"])]
    if "__dict__" in obj:
        return {_decode(k, arrays): _decode(v, arrays) for k, v in obj["__dict__"]}
    if "__path__" in obj:
        return Path(obj["__path__"])
    if "__object__" in obj:
        return obj["repr"]
    if "__dataclass__" in obj:
        return _rebuild_dataclass(obj["__dataclass__"], {k: _decode(v, arrays) for k, v in obj["fields"].items()})
    return {k: _decode(v, arrays) for k, v in obj.items()}


def _rebuild_dataclass(name: str, fields: dict):
    """The nonholo dataclass ``module:qualname`` built from its fields; its fields as a dict when it cannot be (another package's
    class, or one whose fields changed), so that a result always loads."""
    module, _, qualname = name.partition(":")
    if module == "nonholo" or module.startswith("nonholo."):
        try:
            cls = importlib.import_module(module)
            for part in qualname.split("."):
                cls = getattr(cls, part)
            if dataclasses.is_dataclass(cls):
                return cls(**fields)
        except (ImportError, AttributeError, TypeError, ValueError):
            pass
    return fields


def _digest(a: np.ndarray) -> str:
    """SHA-256 of an array's dtype, shape and bytes."""
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


# ------------------------------------------------------------------ save
def save_result(result, path) -> Path:
    """Write ``result`` (a SimulationResult or a subclass) to ``path`` as one ``.npz`` file, atomically.

    Parameters
    ----------
    result : SimulationResult
        The result; every dataclass field is stored (arrays as members, the rest in the metadata).
    path : path-like
        Destination file; ``.npz`` is the expected suffix.  An existing folder gets :data:`RESULT_FILE` inside it.

    Returns
    -------
    Path
        The file written (mode ``0o666 & ~umask``).
    """
    from ..version import __version__

    path = Path(path)
    if path.is_dir():
        path = path / RESULT_FILE
    cls = type(result)
    from .simulation_result import SimulationResult

    if not isinstance(result, SimulationResult):
        raise InputError(f"save_result: {cls.__name__} is not a SimulationResult; pass the result of nonholo.simulate")
    members, fields, extra = {}, {}, []
    for f in dataclasses.fields(result):
        value = getattr(result, f.name)
        if isinstance(value, np.ndarray):
            members[f.name] = value
        else:
            fields[f.name] = _encode(value, extra, f.name)
    for i, a in enumerate(extra):
        members[_META_ARRAY.format(i)] = a
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "nonholo_version": __version__,
        "class": f"{cls.__module__}:{cls.__qualname__}",
        "arrays": {name: {"dtype": a.dtype.str, "shape": list(a.shape), "sha256": _digest(a)} for name, a in members.items()},
        "fields": fields,
    }
    for name, a in members.items():
        if a.dtype.hasobject:
            raise InputError(f"cannot save {name}: an array of Python objects; results hold numeric arrays")
    text = json.dumps(meta, allow_nan=False, ensure_ascii=False)
    members[_META] = np.frombuffer(text.encode("utf-8"), dtype=np.uint8)

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **members)

    return atomic_write(path, write)


# ------------------------------------------------------------------ load
def _resolve_path(path) -> Path:
    path = Path(path).expanduser()
    if path.is_dir():
        inner = path / RESULT_FILE
        if not inner.is_file():
            raise ResultFileError(
                f"{path} is a folder without {RESULT_FILE}; give a result file or an output folder written by "
                "nonholo paper/car/run/compare/study/sweep (or result.save(path))"
            )
        return inner
    if not path.is_file():
        raise ResultFileError(f"no result file at {path}; give the path of a {RESULT_FILE} written by result.save() or its output folder")
    return path


def _not_a_result(path: Path) -> ResultFileError:
    """The error for a file that is no zip archive (metrics.json, a CSV, a truncated copy): what to give instead."""
    if path.suffix.lower() == ".npz":
        what = "is not a zip archive (a result file is one): it is truncated or not a nonholo result"
    else:
        what = f"is not a nonholo result file (a {path.suffix or 'suffix-less'} file, not the .npz archive result.save() writes)"
    folder = path.parent / RESULT_FILE
    instead = (
        f"{folder} or the folder {path.parent}"
        if folder.is_file() and folder != path
        else f"a {RESULT_FILE} written by result.save() or its output folder"
    )
    return ResultFileError(f"{path} {what}; give {instead}")


def _read_members(path: Path) -> dict:
    if not zipfile.is_zipfile(path):  # numpy would try it as .npy, then as a pickle, and advise allow_pickle=True
        raise _not_a_result(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            return {name: data[name] for name in data.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError) as exc:
        raise ResultFileError(
            f"{path} is not a readable nonholo result file ({type(exc).__name__}: {exc}); it may be truncated or "
            "altered: write it again with result.save()"
        ) from None


def _read_metadata(path: Path, members: dict) -> dict:
    raw = members.pop(_META, None)
    if raw is None:
        raise ResultFileError(f"{path} has no {_META} entry: it is an .npz file but not a nonholo result (write it with result.save())")
    try:
        meta = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ResultFileError(f"{path}: the metadata are not valid JSON ({exc}); the file was altered: write it again") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ResultFileError(f"{path}: format {meta.get('format') if isinstance(meta, dict) else None!r}, expected {FORMAT!r}")
    if meta.get("format_version") != FORMAT_VERSION:
        raise ResultFileError(
            f"{path}: result format version {meta.get('format_version')!r}, this nonholo reads version {FORMAT_VERSION}; "
            f"load it with the nonholo that wrote it ({meta.get('nonholo_version')})"
        )
    return meta


def _check_arrays(path: Path, meta: dict, members: dict) -> None:
    declared = meta.get("arrays") or {}
    missing = sorted(set(declared) - set(members))
    unexpected = sorted(set(members) - set(declared))
    if missing or unexpected:
        raise ResultFileError(
            f"{path}: arrays missing {missing} / not declared {unexpected}; the file was altered: write it again with result.save()"
        )
    for name, spec in declared.items():
        a = members[name]
        if a.dtype.str != spec["dtype"] or list(a.shape) != spec["shape"] or _digest(a) != spec["sha256"]:
            raise ResultFileError(
                f"{path}: array {name!r} does not match its checksum (dtype {a.dtype.str}, shape {list(a.shape)}; saved "
                f"{spec['dtype']}, {spec['shape']}); the file was altered: write it again with result.save()"
            )


def _result_class(path: Path, name: str):
    """The SimulationResult (sub)class named ``module:qualname`` (only nonholo's own modules are imported)."""
    from .simulation_result import SimulationResult

    module, _, qualname = name.partition(":")

    def find(cls):
        if f"{cls.__module__}:{cls.__qualname__}" == name:
            return cls
        for sub in cls.__subclasses__():
            hit = find(sub)
            if hit is not None:
                return hit
        return None

    cls = find(SimulationResult)
    if cls is None and (module == "nonholo" or module.startswith("nonholo.")):
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise ResultFileError(f"{path}: its result class {name} cannot be imported ({exc}); install what it needs") from None
        cls = find(SimulationResult)
    if cls is None:
        raise ResultFileError(f"{path}: {qualname or name!r} is not a nonholo result class; load it where that class is defined")
    return cls


def load_result(path):
    """Read a result saved by :meth:`SimulationResult.save` (or an output folder's :data:`RESULT_FILE`).

    Parameters
    ----------
    path : path-like
        The ``.npz`` file, or a folder containing ``result.npz``.

    Returns
    -------
    SimulationResult
        Of the class that was saved, with every array bit for bit and every other field equal to the saved one.

    Raises
    ------
    ResultFileError
        The file or folder is missing, not a result file, of another format version, truncated or altered
        (every array is checked against its SHA-256).
    """
    path = _resolve_path(path)
    members = _read_members(path)
    meta = _read_metadata(path, members)
    _check_arrays(path, meta, members)
    cls = _result_class(path, str(meta.get("class", "")))
    try:
        values = {k: _decode(v, members) for k, v in meta["fields"].items()}
    except (KeyError, TypeError, ValueError) as exc:
        raise ResultFileError(f"{path}: the metadata fields cannot be read ({type(exc).__name__}: {exc}); the file was altered") from None
    names = {f.name for f in dataclasses.fields(cls)}
    arrays = {k: v for k, v in members.items() if k in names}
    unknown = sorted((set(values) | set(arrays)) - names)
    if unknown:
        raise ResultFileError(f"{path}: fields {unknown} are not fields of {cls.__name__}; load it with the nonholo that wrote it")
    try:
        return cls(**arrays, **values)
    except TypeError as exc:
        raise ResultFileError(f"{path}: cannot rebuild {cls.__name__} ({exc}); the file lacks a field") from None
