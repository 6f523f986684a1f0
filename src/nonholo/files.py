"""Files written and read by nonholo: cache folder, atomic writes, generated modules, JSON.

One helper per job, used by the whole package:

* :func:`cache_dir` — the private folder of generated code of one kind;
* :func:`atomic_write` (and ``_text``, ``_bytes``, ``_json``) — write a
  temporary file in the destination folder, then :func:`os.replace` it, so a
  reader sees the old file or the new one, never half of one.  The file gets
  the permissions an ordinary ``open(path, "w")`` would give it
  (``0o666 & ~umask``, 0o644 under umask 022); the temporary file is removed
  on any exception, KeyboardInterrupt included;
* :func:`write_once` — generated code: atomic and exclusive, and a file that
  already holds the same text is not touched (its modification time is
  numba's cache stamp);
* :func:`import_generated` — import such a module from its file, only if the
  file belongs to the current user and nobody else can write to it; its code
  object is kept beside it (``.code``: the interpreter's magic number, the
  SHA-256 of the path and the source, the marshalled code), read only when it
  is as safe as the source and made from this very source at this path, so a
  new process does not compile a large generated module again;
* :func:`to_jsonable` / :func:`dumps_json` — the one conversion to JSON (from :mod:`nonholo.jsonable`).
  NaN and ±inf are written as ``null`` everywhere (JSON has no such numbers).

Only the standard library, numpy and :mod:`nonholo.errors` are used.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import importlib.util
import marshal
import os
import secrets
import stat
import sys
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

from .errors import NonholoError, NonholoWarning
from .jsonable import dumps_json, to_jsonable

__all__ = [
    "cache_dir",
    "atomic_write",
    "atomic_write_text",
    "atomic_write_bytes",
    "atomic_write_json",
    "write_once",
    "import_generated",
    "UnsafeFileError",
    "to_jsonable",
    "dumps_json",
]

#: Mode of the folders :func:`cache_dir` creates.
PRIVATE_DIR_MODE = 0o700
#: Requested mode of the files :func:`atomic_write` writes (the umask applies).
FILE_MODE = 0o666
#: Requested mode of generated code (the umask applies; never group/other-writable).
GENERATED_FILE_MODE = 0o644


class UnsafeFileError(NonholoError, PermissionError):
    """A generated module file that may have been written by someone else.

    Raised by :func:`import_generated` when the file is not owned by the
    current user or is writable by group or others; the caller should
    regenerate it (:func:`write_once` replaces such a file).
    """


# -------------------------------------------------------------- cache folder
def _uid():
    return os.getuid() if hasattr(os, "getuid") else None


def _make_private_dirs(path: Path) -> None:
    """Create ``path`` and its missing parents with mode 0o700 (existing folders are left alone)."""
    missing = []
    p = path
    while not p.exists():
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    for d in reversed(missing):
        try:
            os.mkdir(d, PRIVATE_DIR_MODE)
        except FileExistsError:  # created concurrently
            continue
        os.chmod(d, PRIVATE_DIR_MODE)  # the umask may have removed owner bits
    if not path.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, "not a folder", str(path))


def _is_private_dir(path: Path) -> bool:
    """Whether ``path`` is a real folder of the current user that others cannot write to."""
    try:
        st = os.lstat(path)
    except OSError:
        return False
    uid = _uid()
    return stat.S_ISDIR(st.st_mode) and (uid is None or st.st_uid == uid) and not st.st_mode & 0o022


def _fallback_root() -> Path:
    uid = _uid()
    root = Path(tempfile.gettempdir()) / f"nonholo-cache-{uid if uid is not None else 'user'}"
    try:
        _make_private_dirs(root)
    except OSError:
        pass
    if _is_private_dir(root):
        return root
    # someone else owns (or can write to) the shared name: use a fresh private folder
    return Path(tempfile.mkdtemp(prefix=f"{root.name}-"))


def cache_dir(kind: str) -> Path:
    """The folder for generated modules of ``kind``, created if needed.

    ``$NONHOLO_CACHE_DIR/<kind>`` if the variable is set, else
    ``~/.cache/nonholo/<kind>``.  Folders created here get mode 0o700.  When
    that location cannot be created or written, a per-user folder in the
    system temporary directory is used instead, with a
    :class:`~nonholo.NonholoWarning`.

    Parameters
    ----------
    kind : str
        Sub-folder name ("lagrangian", "compiled", ...).

    Returns
    -------
    Path
        An existing writable folder.
    """
    env = os.environ.get("NONHOLO_CACHE_DIR")
    base = Path(env).expanduser() if env else Path.home() / ".cache" / "nonholo"
    path = base / kind
    try:
        _make_private_dirs(path)
        if not os.access(path, os.W_OK):
            raise PermissionError(errno.EACCES, "not writable", str(path))
        return path
    except OSError as exc:
        fallback = _fallback_root() / kind
        _make_private_dirs(fallback)
        warnings.warn(
            f"cannot use the cache folder {path} ({exc}); generated code goes to {fallback} instead. "
            "Set NONHOLO_CACHE_DIR to a writable folder to choose the location",
            NonholoWarning,
            stacklevel=2,
        )
        return fallback


# ------------------------------------------------------------ atomic writes
def _create_temp(path: Path, mode: int, suffix: str) -> str:
    """Create an empty temporary file beside ``path`` with ``mode`` (the umask applies); return its name.

    Unlike :func:`tempfile.mkstemp` (always 0o600) the file gets the
    permissions an ordinary ``open`` would give it.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    for _ in range(100):
        tmp = str(path.parent / f".{path.name}.{secrets.token_hex(4)}{suffix}")
        try:
            fd = os.open(tmp, flags, mode)
        except FileExistsError:
            continue
        os.close(fd)
        return tmp
    raise FileExistsError(errno.EEXIST, "no free temporary file name", str(path.parent))  # pragma: no cover


def _remove_quietly(tmp: str) -> None:
    with contextlib.suppress(OSError):
        os.unlink(tmp)


def atomic_write(path: str | os.PathLike, writer: Callable[[str], None]) -> Path:
    """Call ``writer(tmp)`` on a temporary file beside ``path``, then move it onto ``path``.

    Parameters
    ----------
    path : path-like
        Destination; its folder is created if missing.  An existing file is
        replaced only once ``writer`` has returned.
    writer : callable (str) -> None
        Writes the whole content to the file named by its argument (an
        existing empty file with the suffix of ``path``, e.g.
        ``lambda tmp: fig.savefig(tmp, format="png")``).

    Returns
    -------
    Path
        ``path``.  The file has mode ``0o666 & ~umask``.  On any exception
        (KeyboardInterrupt included) the temporary file is removed and an
        existing ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _create_temp(path, FILE_MODE, path.suffix)
    try:
        writer(tmp)
        os.replace(tmp, path)
    except BaseException:
        _remove_quietly(tmp)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write`)."""

    def _write(tmp: str) -> None:
        with open(tmp, "w", encoding=encoding) as fh:
            fh.write(text)

    return atomic_write(path, _write)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`)."""

    def _write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            fh.write(data)

    return atomic_write(path, _write)


def atomic_write_json(path: str | os.PathLike, obj: Any, *, indent: int | None = 2) -> Path:
    """Write ``obj`` as JSON (:func:`dumps_json`, NaN/inf as null) to ``path`` atomically."""
    return atomic_write_text(path, dumps_json(obj, indent=indent) + "\n")


# --------------------------------------------------------- generated modules
def _owned_and_protected(st: os.stat_result) -> bool:
    uid = _uid()
    return stat.S_ISREG(st.st_mode) and (uid is None or st.st_uid == uid) and not st.st_mode & 0o022


def _holds(path: Path, text: str) -> bool:
    """Whether ``path`` is a safe file (see :func:`import_generated`) holding exactly ``text``."""
    try:
        with open(path, encoding="utf-8") as fh:
            return _owned_and_protected(os.fstat(fh.fileno())) and fh.read() == text
    except (OSError, UnicodeDecodeError):
        return False


def write_once(path: str | os.PathLike, text: str) -> bool:
    """Write generated code ``text`` to ``path`` atomically, unless the file already holds it.

    A file that already has exactly ``text`` (and is one :func:`import_generated`
    accepts) is not touched, so its modification time — numba's cache stamp —
    is kept.  Otherwise the text goes to a temporary file that is hard-linked
    to ``path`` (atomic and exclusive: a concurrent writer of the same text
    is harmless), or moved onto it when ``path`` holds something else or the
    file system has no hard links.  The file gets mode ``0o644 & ~umask``:
    never writable by group or others.

    Returns
    -------
    bool
        True if this call wrote the file, False if it was already there.
    """
    path = Path(path)
    if _holds(path, text):
        return False
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _create_temp(path, GENERATED_FILE_MODE, ".tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
        try:
            os.link(tmp, path)  # atomic and exclusive
        except FileExistsError:
            if not _holds(path, text):
                os.replace(tmp, path)
        except OSError:  # no hard links here
            os.replace(tmp, path)
    finally:
        _remove_quietly(tmp)
    return True


def _code_of(path: Path, source: bytes):
    """The code object of ``source`` (read from ``path``): from the safe ``.code`` file beside it made from this
    very source at this very path by this interpreter, else compiled (and that file written, when the folder allows).

    The path is hashed with the source: the code object records its file name, by which tracebacks and numba's
    ``cache=True`` locate the file, so a copied or moved cache folder compiles its modules again.
    """
    header = importlib.util.MAGIC_NUMBER + hashlib.sha256(os.fsencode(str(path)) + b"\0" + source).digest()
    code_path = path.with_suffix(".code")
    try:
        with open(code_path, "rb") as fh:
            safe = _owned_and_protected(os.fstat(fh.fileno()))
            data = fh.read() if safe else b""
        if data[: len(header)] == header:
            return marshal.loads(data[len(header) :])
    except (OSError, ValueError, EOFError, TypeError):
        pass  # missing, unreadable or damaged: compile below
    code = compile(source, str(path), "exec", dont_inherit=True)
    try:
        tmp = _create_temp(code_path, GENERATED_FILE_MODE, ".tmp")
        try:
            with open(tmp, "wb") as fh:
                fh.write(header + marshal.dumps(code))
            os.replace(tmp, code_path)
        finally:
            _remove_quietly(tmp)
    except OSError:
        pass  # a read-only folder: compile again next time
    return code


def import_generated(path: str | os.PathLike, module_name: str) -> ModuleType:
    """Import the generated module in ``path`` as ``module_name`` and register it in :data:`sys.modules`.

    The file must be a regular file owned by the current user and not
    writable by group or others; the source executed is the one read from
    the checked file: its code object comes from the ``.code`` file beside
    ``path`` only when that file is just as safe (owned by the current user,
    not writable by group or others) and records this interpreter's magic
    number and the SHA-256 of ``path`` and the source read; otherwise the source is
    compiled and the ``.code`` file (re)written atomically.

    Parameters
    ----------
    path : path-like
        The ``.py`` file (written by :func:`write_once`).
    module_name : str
        Name in :data:`sys.modules`; an earlier module of that name is
        replaced, or restored if the import fails.

    Returns
    -------
    module

    Raises
    ------
    UnsafeFileError
        If the file belongs to someone else or is group/other-writable: it is
        not executed; regenerate it (:func:`write_once` replaces it).
    FileNotFoundError
        If the file does not exist.
    Exception
        Whatever executing the module raises (it is then removed from
        :data:`sys.modules`).
    """
    path = Path(path)
    with open(path, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not _owned_and_protected(st):
            raise UnsafeFileError(
                f"refusing to import {path}: owned by uid {st.st_uid} with mode {stat.filemode(st.st_mode)}; a generated "
                "module must belong to the current user and not be writable by group or others. Delete it (it is "
                "regenerated) or check who else writes to the cache folder"
            )
        source = fh.read()
    spec = importlib.util.spec_from_file_location(module_name, path)
    if spec is None:  # pragma: no cover - a .py path always has a spec
        raise ImportError(f"cannot make an import spec for {path}")
    module = importlib.util.module_from_spec(spec)
    code = _code_of(path, source)
    previous = sys.modules.get(module_name)
    sys.modules[module_name] = module
    try:
        exec(code, module.__dict__)
    except BaseException:
        if previous is None:
            sys.modules.pop(module_name, None)
        else:
            sys.modules[module_name] = previous
        raise
    return module
