"""The storage writes of ``nonholo tune`` in a child process: a batch's finished trials stored beside the trial loop.

Optuna's ``Study.add_trials`` spends 15–30 ms of CPU on each trial in SQLAlchemy's Python
(:mod:`nonholo.studies.tune_record`).  In a thread of the trial loop's process those writes hold the GIL: beside the
sampler and the trials' controllers they halve that Python's speed, and beside the batch engine they take a core
from it.  In a child process they run on the core the trial loop's Python leaves idle while it asks the next batch.

:class:`ProcessWriter` forks the child (Linux; it copies the imported Optuna and SQLAlchemy, so it starts in
milliseconds) before the loop starts its threads.  The child opens its own connection to the storage (the URL the
study was opened with), stores each batch it receives with :func:`~nonholo.studies.tune_record.store` and answers
with ``None`` or the error.  It ignores Ctrl-C (the loop decides: the batch being written is kept) and is killed with
the loop's process (``PR_SET_PDEATHSIG``): a killed study loses the batch being written, as with the thread, and no
child is left writing into a resumed study.
"""

from __future__ import annotations

import os
import signal
import sys
import warnings

from ..errors import NonholoError
from .tune_record import store

__all__ = ["ProcessWriter", "can_fork"]


def can_fork() -> bool:
    """Whether :class:`ProcessWriter` can run here (Linux: ``os.fork`` and ``prctl``)."""
    return sys.platform.startswith("linux") and hasattr(os, "fork")


def _die_with(parent: int) -> None:
    """Have the kernel kill this process when ``parent`` dies (``prctl(PR_SET_PDEATHSIG, SIGKILL)``)."""
    import ctypes

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)  # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # it died before the request
        os._exit(0)


def _child(conn, url: str, study_name: str, parent: int) -> None:
    """The child's loop: store each batch received, answer ``None`` or the error; end at ``None`` or end of file."""
    code = 0
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        _die_with(parent)
        study = None
        while True:
            try:
                trials = conn.recv()
            except (EOFError, OSError):
                break
            if trials is None:
                break
            try:
                if study is None:
                    from .tune_storage import _optuna, open_storage

                    study = _optuna().load_study(study_name=study_name, storage=open_storage(url))
                store(study, trials)
                reply = None
            except BaseException as exc:
                reply = exc
            try:
                conn.send(reply)
            except Exception:  # an error that does not pickle: its text
                conn.send(NonholoError(f"storing the trials failed: {reply!r}"))
    except BaseException:
        code = 1
    finally:
        os._exit(code)


class ProcessWriter:
    """Stores batches of finished trials in a forked child process, one batch at a time (see the module).

    The same methods as :class:`~nonholo.studies.tune_record.Writer`, and :meth:`close`, which waits for the child.
    """

    def __init__(self, url: str, study_name: str):
        import multiprocessing

        parent_end, child_end = multiprocessing.Pipe()
        parent = os.getpid()
        with warnings.catch_warnings():  # Python >= 3.12 warns of fork in a process with threads: the child runs no thread's code
            warnings.simplefilter("ignore", DeprecationWarning)
            pid = os.fork()
        if pid == 0:
            parent_end.close()
            _child(child_end, url, study_name, parent)
        child_end.close()
        self._conn, self._pid, self._pending = parent_end, pid, False

    @property
    def busy(self) -> bool:
        """A batch was sent and its answer has not arrived."""
        return self._pending and not self._conn.poll()

    def submit(self, trials) -> None:
        """Send ``trials`` to the child to store, once the batch before is stored."""
        self.join()
        self._conn.send(list(trials))
        self._pending = True

    def join(self, raise_error: bool = True) -> None:
        """Wait until the batch sent is stored; raise its error (``raise_error``)."""
        if not self._pending:
            return
        self._pending = False
        try:
            err = self._conn.recv()
        except (EOFError, OSError):
            err = NonholoError("the storage writer process of nonholo tune stopped; resume the study with --resume")
        if err is not None and raise_error:
            raise err

    def close(self) -> None:
        """End the child once it has stored what it was sent, and wait for it."""
        if self._pid is None:
            return
        try:
            self._conn.send(None)
        except (OSError, ValueError):
            pass
        self._conn.close()
        try:
            os.waitpid(self._pid, 0)
        except ChildProcessError:
            pass
        self._pid = None
