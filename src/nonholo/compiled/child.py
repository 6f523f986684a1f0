"""Compiling parts of a generated core in a child process, into numba's disk cache.

numba compiles one function at a time per process (it holds a global lock), so
on a machine with two cores a cold start that needs two independent parts (the
integrator and the recorder, say) can have a second process compile one of
them while the first compiles the other; the first then reads it from the disk
cache.  The child gets the module's path and the functions' numba signatures
(the types of the arguments the parent would call them with) on its standard
input, compiles them and exits; if it fails, nothing is lost: the parent
compiles what is not in the cache itself.

Run as ``python -m nonholo.compiled.child`` (by :func:`compile_in_child` only).

Processes that need the same cold parts at once (test workers, a user's
parallel jobs) take turns through :func:`compile_lock`: the first compiles, the
others wait and then read its work from the disk cache instead of compiling the
same code again on the same cores.
"""

from __future__ import annotations

import contextlib
import logging
import os
import pickle
import subprocess
import sys
import time
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - not on POSIX: no lock, each process compiles for itself
    fcntl = None

__all__ = ["in_disk_cache", "spare_core", "compile_in_child", "compile_lock", "ChildCompile", "main"]

LOG = logging.getLogger("nonholo.compiled")

#: How long the parent waits for a child before compiling the rest itself, s.
CHILD_TIMEOUT_S = 600.0

#: How long a process waits for another compiling the same core before compiling it itself, s.
LOCK_TIMEOUT_S = 600.0


def spare_core() -> bool:
    """Whether this process may use a second core (a child compiling on the only core would only slow it down)."""
    try:
        return len(os.sched_getaffinity(0)) >= 2
    except AttributeError:  # pragma: no cover - not on Linux
        return (os.cpu_count() or 1) >= 2


def in_disk_cache(dispatcher) -> bool:
    """Whether numba's disk cache holds an index of the compiled function ``dispatcher`` (of a generated core)."""
    folder = getattr(getattr(dispatcher, "stats", None), "cache_path", None)
    func = getattr(dispatcher, "py_func", None)
    module, name = getattr(func, "__module__", None), getattr(func, "__qualname__", None)
    return bool(folder and module and name) and any(Path(folder).glob(f"{module}.{name}-*.nbi"))


class ChildCompile:
    """A running child compilation; :meth:`wait` returns True when it finished without error."""

    def __init__(self, process: subprocess.Popen | None):
        self.process = process

    def wait(self, timeout: float = CHILD_TIMEOUT_S) -> bool:
        if self.process is None:
            return False
        try:
            return self.process.wait(timeout=timeout) == 0
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
            return False


@contextlib.contextmanager
def compile_lock(path: Path | None, timeout: float = LOCK_TIMEOUT_S):
    """Hold the compile lock of the generated module ``path`` (a ``.lock`` file beside it) while the block runs.

    Yields True when this process holds the lock and False when it could not be taken (no ``path``, no POSIX
    locks, an unwritable folder, or ``timeout`` s spent waiting for a process that may hang): the block then
    compiles without it, as every process did before, so a lock can delay a compilation but never stop one.
    """
    handle = _open_lock(path)
    if handle is None:
        yield False
        return
    with handle:
        held = _acquire(handle, path, timeout)
        try:
            yield held
        finally:
            if held:
                fcntl.flock(handle, fcntl.LOCK_UN)


def _open_lock(path: Path | None):
    if path is None or fcntl is None:
        return None
    try:
        return open(path.with_suffix(".lock"), "a")
    except OSError:
        return None


def _acquire(handle, path: Path, timeout: float) -> bool:
    """Take the lock, waiting (and saying so once) while another process compiles; False after ``timeout`` s."""
    deadline, said = time.monotonic() + timeout, False
    while True:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            if time.monotonic() > deadline:
                LOG.warning("gave up waiting for the process compiling %s; compiling it here too", path.name)
                return False
            if not said:
                LOG.info("another process is compiling %s; waiting to read it from the cache", path.name)
                said = True
            time.sleep(0.05)
        except OSError:
            return False


def compile_in_child(core, calls) -> ChildCompile:
    """Start compiling ``calls`` ((function name, arguments) pairs) of the loaded ``core`` in a child process.

    Parameters
    ----------
    core : nonholo.compiled.codegen.LoadedCore
        A core with an on-disk module (``core.path``).
    calls : sequence of (str, tuple)
        Function names of the module and example arguments (only their numba types are sent).

    Returns
    -------
    ChildCompile
        Its :meth:`~ChildCompile.wait` blocks until the child is done; a child that could not start waits for nothing.
    """
    from numba import typeof

    if core.path is None or not calls:
        return ChildCompile(None)
    job = {
        "path": str(core.path),
        "module": core.module.__name__,
        "calls": [(name, tuple(typeof(a) for a in args)) for name, args in calls],
    }
    try:
        proc = subprocess.Popen(
            [sys.executable, "-m", "nonholo.compiled.child"],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            # no colours in the messages of the overloads numba tries and rejects while typing (colorama's set-up
            # for each of them is about 3 % of a compilation); the child's messages go nowhere
            env={**os.environ, "NUMBA_NUM_THREADS": "1", "NUMBA_DISABLE_ERROR_MESSAGE_HIGHLIGHTING": "1"},
        )
        proc.stdin.write(pickle.dumps(job))
        proc.stdin.close()
    except (OSError, pickle.PicklingError):
        return ChildCompile(None)
    return ChildCompile(proc)


def main() -> int:
    """The child: read the job from standard input, import the module, compile each signature."""
    from ..files import import_generated

    job = pickle.loads(sys.stdin.buffer.read())
    module = import_generated(job["path"], job["module"])
    for name, signature in job["calls"]:
        getattr(module, name).compile(signature)
    return 0


if __name__ == "__main__":  # pragma: no cover - run in a child process
    sys.exit(main())
