"""Sweeps on a Dask distributed cluster: chunks as tasks, the case compiled once per worker process.

The client side (:func:`run_chunks_on_dask`) connects to an existing scheduler (``tcp://`` or ``tls://``,
with a :class:`distributed.security.Security` built from a TOML file), submits one task per chunk with the
chunk's drawn inputs (drawn in the client, so the table does not depend on where a chunk ran), keeps a
bounded number of tasks in flight, and hands each result to the caller as it lands.  On a worker,
:func:`run_chunk_task` loads the resolved scenario from its text once per process (the LMI solved once),
compiles it (the compiled core is read from the worker's cache, ``NONHOLO_CACHE_DIR`` or
``~/.cache/nonholo``) and keeps it for the next chunks.

``dask[distributed]`` is the optional extra ``nonholo[cluster]`` (pyarrow, which writes the tables, is a
dependency of nonholo and listed in the extra too); :func:`require` names the extra when a module is missing.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import inspect
import threading
import time
import tomllib
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path

from ..errors import ForceNotControllableWarning, InputError, MissingExtraError

__all__ = [
    "MissingExtraError",
    "require",
    "load_security",
    "connect",
    "warm_task",
    "warm_file",
    "run_chunk_task",
    "run_chunk_local",
    "ChildRunner",
    "child_loop",
    "run_chunks_on_dask",
    "EXTRA",
    "SECURITY_KEYS",
]

#: The optional extra that holds the cluster and table dependencies.
EXTRA = "nonholo[cluster]"

#: Keys of a security file that name files (resolved against the file's folder).
_FILE_KEYS = (
    "tls_ca_file",
    "tls_client_cert",
    "tls_client_key",
    "tls_scheduler_cert",
    "tls_scheduler_key",
    "tls_worker_cert",
    "tls_worker_key",
)
#: The keys a security file takes (keyword arguments of distributed.security.Security).
SECURITY_KEYS = (*_FILE_KEYS, "require_encryption", "tls_min_version", "tls_ciphers")


def require(module: str, what: str = "sweeps"):
    """Import ``module`` or raise :class:`MissingExtraError` naming the extra and how to install it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtraError(
            f"{what} need the optional extra {EXTRA} ({module} is missing: {exc}); install it with: python -m pip install '{EXTRA}'"
        ) from None


# ------------------------------------------------------------------ security
def load_security(path):
    """A :class:`distributed.security.Security` from a TOML file of its keyword arguments (:data:`SECURITY_KEYS`).

    Example::

        tls_ca_file = "ca.pem"            # relative paths: from the file's folder
        tls_client_cert = "client.pem"
        tls_client_key = "client-key.pem"
        require_encryption = true
    """
    security = require("distributed.security", "a Dask cluster").Security
    file = Path(path).expanduser()
    try:
        doc = tomllib.loads(file.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"security file {file}: cannot read it as TOML: {exc}") from None
    params = inspect.signature(security).parameters
    takes_any = any(p.kind is p.VAR_KEYWORD for p in params.values())
    valid = [k for k in SECURITY_KEYS if takes_any or k in params]
    unknown = sorted(set(doc) - set(valid))
    if unknown:
        raise InputError(f"security file {file}: unknown key(s) {unknown}; valid: {', '.join(valid)}")
    options = {}
    for key, value in doc.items():
        if key in _FILE_KEYS:
            p = Path(str(value)).expanduser()
            p = p if p.is_absolute() else file.parent / p
            if not p.is_file():
                raise InputError(f"security file {file}: {key} = {str(value)!r}: no such file {p}")
            value = str(p)
        options[key] = value
    return security(**options)


# ------------------------------------------------------------------ worker side
_RUNNERS: dict = {}
_RUNNERS_LOCK = threading.Lock()


def _runner(text: str, name: str, folder: str, allow_code: bool):
    """The ChunkRunner of a resolved scenario text, built once per worker process."""
    key = hashlib.sha256(f"{allow_code}\0{folder}\0{text}".encode()).hexdigest()
    with _RUNNERS_LOCK:
        runner = _RUNNERS.get(key)
        if runner is None:
            from ..scenarios import loads_scenario
            from .sweep_runs import ChunkRunner

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ForceNotControllableWarning)
                scenario = loads_scenario(text, name=name, folder=folder, allow_code=allow_code)
            runner = _RUNNERS[key] = ChunkRunner(scenario)
        return runner


def _worker_threads() -> int | None:
    """The worker's thread count (numba threads for a chunk), or None outside a worker."""
    import numba

    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):
        return None
    n = getattr(getattr(worker, "state", None), "nthreads", None) or getattr(worker, "nthreads", None)
    return max(1, min(int(n), numba.config.NUMBA_NUM_THREADS)) if n else None


def warm_file(path: str, name: str, folder: str, allow_code: str) -> None:
    """Compile a sweep's batch kernel into the disk cache (run in a child process by ChunkRunner.warm)."""
    text = Path(path).read_text(encoding="utf-8")
    _runner(text, name, folder, allow_code == "1").warm(child_first=False)


def warm_task(text: str, name: str, folder: str, allow_code: bool) -> float:
    """A Dask task: load the scenario and the compiled core on this worker (once per process); the seconds it took."""
    import time

    t0 = time.perf_counter()
    _runner(text, name, folder, allow_code).warm()
    return time.perf_counter() - t0


def run_chunk_local(text: str, name: str, folder: str, allow_code: bool, draws: dict, threads: int | None) -> dict:
    """The outcomes of one chunk in a local child process (see :class:`ChildRunner`)."""
    return _runner(text, name, folder, allow_code).run(draws, threads=threads)


class ChildRunner:
    """Runs a sweep's chunks in a child Python process, whose batch kernel is read from the disk cache.

    Used when the calling process compiled a kernel of the core itself (a process that compiles a kernel can
    differ from one that reads it from the cache in the last bit): the table is then the one every other
    process gives.  The child is a plain ``python -c`` (no multiprocessing: the caller's main module is not
    imported again), kept for the next sweeps of this process; requests and results are pickled over its
    stdin and stdout.
    """

    _proc = None  # the child, shared by the sweeps of this process

    def __init__(self, payload: tuple[str, str, str, bool], threads: int | None):
        self.payload, self.threads, self.last_threads = payload, threads, threads

    @classmethod
    def _child(cls):
        import atexit
        import subprocess
        import sys

        if cls._proc is None or cls._proc.poll() is not None:
            code = "from nonholo.studies.cluster import child_loop; child_loop()"
            cls._proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE)
            atexit.register(cls.stop)
        return cls._proc

    @classmethod
    def stop(cls) -> None:
        """End the child (it is started again when needed)."""
        proc, cls._proc = cls._proc, None
        if proc is None:
            return
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        for stream in (proc.stdin, proc.stdout):
            with contextlib.suppress(OSError):
                stream.close()

    def run(self, draws: dict) -> dict:
        import pickle

        proc = self._child()
        try:
            pickle.dump((self.payload, draws, self.threads), proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            proc.stdin.flush()
            kind, value = pickle.load(proc.stdout)
        except (OSError, EOFError, pickle.UnpicklingError) as exc:
            self.stop()
            raise RuntimeError(f"the child process that runs the chunks stopped ({type(exc).__name__}: {exc})") from None
        except BaseException:  # Ctrl-C while the child works: its state is unknown
            self.stop()
            raise
        if kind == "interrupted":
            self.stop()
            raise KeyboardInterrupt
        if kind == "error":
            raise RuntimeError(f"a chunk failed in the child process: {value}")
        return value

    def close(self) -> None:
        """Nothing to do: the child stays for the next sweep (:meth:`stop` ends it)."""


def child_loop() -> None:
    """The child of :class:`ChildRunner`: run the pickled chunks from stdin, pickle their outcomes to stdout."""
    import os
    import pickle
    import sys

    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything printed goes to stderr, not into the results
    source = sys.stdin.buffer
    while True:
        try:
            payload, draws, threads = pickle.load(source)
        except EOFError:
            return
        try:
            reply = ("ok", run_chunk_local(*payload, draws, threads))
        except KeyboardInterrupt:
            reply = ("interrupted", None)
        except Exception as exc:
            reply = ("error", f"{type(exc).__name__}: {exc}")
        pickle.dump(reply, out, protocol=pickle.HIGHEST_PROTOCOL)
        out.flush()
        if reply[0] == "interrupted":
            return


def run_chunk_task(text: str, name: str, folder: str, allow_code: bool, index: int, draws: dict) -> tuple[int, dict]:
    """A Dask task: the outcomes of one chunk (plain numpy arrays and the messages) and its index."""
    return index, _runner(text, name, folder, allow_code).run(draws, threads=_worker_threads())


# ------------------------------------------------------------------ client side
def connect(address: str, security=None):
    """A :class:`distributed.Client` of the scheduler at ``address`` (an InputError naming it if it cannot connect)."""
    distributed = require("distributed", "a Dask cluster")
    try:
        return distributed.Client(address, security=security, timeout="30s", set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise InputError(f"cannot connect to the Dask scheduler at {address!r}: {type(exc).__name__}: {exc}") from None


def run_chunks_on_dask(
    address: str,
    security,
    payload: tuple[str, str, str, bool],
    jobs: Iterable[tuple[int, dict]],
    on_result: Callable[[int, dict], None],
) -> dict:
    """Run ``jobs`` (chunk index, drawn inputs) as tasks on the cluster at ``address``; ``on_result(index, outcomes)`` as each lands.

    At most twice the cluster's threads tasks are in flight, so the client's memory does not grow with the
    number of chunks.  Returns the cluster's description (workers, threads).

    Raises
    ------
    InputError
        If the scheduler cannot be reached.
    RuntimeError
        If a task fails on a worker (the chunks finished before are kept by the caller).
    """
    distributed = require("distributed", "a Dask cluster")
    jobs = iter(jobs)
    with connect(address, security) as client:
        nthreads = client.nthreads()
        if not nthreads:
            raise InputError(f"the Dask scheduler at {address} has no workers; start some (docs/sweeps.md) and run again")
        window = max(2, 2 * sum(nthreads.values()))
        t0 = time.perf_counter()
        warm = [client.submit(warm_task, *payload, workers=[w], allow_other_workers=False, pure=False) for w in nthreads]
        try:
            client.gather(warm)
        except Exception as exc:
            raise RuntimeError(f"a Dask worker of {address} could not load the scenario: {type(exc).__name__}: {exc}") from None
        warmup = time.perf_counter() - t0
        pending = distributed.as_completed(loop=client.loop)

        def submit() -> bool:
            job = next(jobs, None)
            if job is None:
                return False
            pending.add(client.submit(run_chunk_task, *payload, job[0], job[1], pure=False))
            return True

        for _ in range(window):
            if not submit():
                break
        try:
            for future in pending:
                try:
                    index, outcome = future.result()
                except Exception as exc:
                    raise RuntimeError(f"a chunk failed on the Dask cluster at {address}: {type(exc).__name__}: {exc}") from None
                on_result(index, outcome)
                submit()
        except BaseException:
            client.cancel(list(pending.futures), force=True)
            raise
        return {"scheduler": address, "workers": len(nthreads), "threads": int(sum(nthreads.values())), "warmup_s": warmup}
