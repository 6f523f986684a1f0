"""The storage writes of ``nonholo tune``: a batch's finished trials added to the study through Optuna's public API.

The sampler asks on an in-memory mirror (:mod:`nonholo.studies.tune_loop`); once a batch has run, each of its trials
is written finished (COMPLETE or FAIL, its parameters, value, nonholo's record, the sampler's system attributes and
its start and end times) with ``study.add_trials``: Optuna's storage creates each from its template in one
transaction (RDB storages: SQLite, PostgreSQL, MySQL) or one journal entry, numbers it, and checks each parameter's
distribution against the study's.  So a trial is in the storage finished or not at all: a killed process loses the
batch it was running and leaves no RUNNING trial behind.  ``optuna.load_study`` reads an ordinary study.

Optuna's storage spends about 15–30 ms of CPU on each trial (on ``DIR/study.db``: each parameter and attribute its
own queries within the trial's transaction, in SQLAlchemy's Python), so :class:`Writer` stores a batch in a thread
while the next batch runs in the batch engine, which releases the GIL.  The thread holds the GIL while it writes:
run beside the trial loop's own Python (the sampler, the trial's controller) it would halve that loop's speed, so it
writes only while the engine runs (:class:`Gate`), a trial at a time, and at once when the loop waits for it.
"""

from __future__ import annotations

import contextlib
import datetime
import threading

from .tune_storage import _optuna

__all__ = ["finished_trial", "store", "Writer", "Gate", "Beside"]


def finished_trial(params: dict, distributions: dict, state, value, user_attrs: dict, system_attrs: dict, started) -> object:
    """An Optuna ``FrozenTrial`` to add to a study: finished now (``state`` COMPLETE or FAIL; ``value`` None unless
    COMPLETE), started at ``started`` (a naive local datetime, as Optuna keeps them)."""
    trial = _optuna().trial
    return trial.FrozenTrial(
        number=-1,  # the storage numbers it
        state=state,
        value=value,
        datetime_start=started,
        datetime_complete=datetime.datetime.now(),
        params=dict(params),
        distributions=dict(distributions),
        user_attrs=dict(user_attrs),
        system_attrs=dict(system_attrs),
        intermediate_values={},
        trial_id=-1,
    )


def store(study, trials) -> None:
    """Add the finished ``trials`` to ``study`` (Optuna's ``Study.add_trials``: one transaction, or journal entry, per
    trial, each validated and numbered by the storage)."""
    study.add_trials(trials)


class Gate:
    """Open while the batch engine runs (:meth:`engine`): background work (:class:`Beside`) waits for it before each
    of its steps, so that its Python runs while the trial loop's thread is inside the engine, which releases the GIL.
    """

    def __init__(self):
        self._cv = threading.Condition()
        self._open = False

    @contextlib.contextmanager
    def engine(self):
        """Open the gate for the duration of the ``with`` block (the engine call)."""
        with self._cv:
            self._open = True
            self._cv.notify_all()
        try:
            yield
        finally:
            with self._cv:
                self._open = False

    def wait(self, hurry: threading.Event) -> None:
        """Return once the gate is open or ``hurry`` is set (then :meth:`wake` was called)."""
        with self._cv:
            self._cv.wait_for(lambda: self._open or hurry.is_set())

    def wake(self) -> None:
        """Make the waiters re-check their ``hurry``."""
        with self._cv:
            self._cv.notify_all()


class Beside:
    """Steps (callables) run one after the other in a daemon thread, each once ``gate`` is open (``None``: at once);
    :meth:`join` runs the rest without waiting for the gate.  An exception ends the steps and is kept for :meth:`join`.
    """

    def __init__(self, steps, gate: Gate | None = None, name: str = "nonholo-beside"):
        self._gate, self._hurry = gate, threading.Event()
        self.error: BaseException | None = None

        def run():
            try:
                for step in steps:
                    if self._gate is not None:
                        self._gate.wait(self._hurry)
                    step()
            except BaseException as exc:  # raised in the caller's thread by join()
                self.error = exc

        self._thread = threading.Thread(target=run, name=name, daemon=True)
        self._thread.start()

    @property
    def busy(self) -> bool:
        return self._thread.is_alive()

    def join(self) -> BaseException | None:
        """Run the remaining steps now, wait for them and return the error of a step (None if none failed)."""
        self._hurry.set()
        if self._gate is not None:
            self._gate.wake()
        self._thread.join()
        return self.error


class Writer:
    """Stores batches of finished trials in a background thread, one batch at a time, each trial while ``gate`` is
    open (the next batch's engine call; :class:`Gate`).

    A process killed while a batch is being written loses the trials of it not yet written; on Ctrl-C (or any
    error) :meth:`join` waits for the write to end, so the evaluated batch is kept.
    """

    def __init__(self, study, gate: Gate | None = None):
        self.study = study
        self._gate = gate
        self._job: Beside | None = None

    @property
    def busy(self) -> bool:
        """A batch is waiting to be written or being written."""
        return self._job is not None and self._job.busy

    def submit(self, trials) -> None:
        """Store ``trials`` (:func:`store`, one trial at a time) in the background, once the batch before is stored."""
        self.join()
        steps = [lambda t=t: store(self.study, [t]) for t in trials]
        self._job = Beside(steps, self._gate, name="nonholo-tune-store")

    def join(self, raise_error: bool = True) -> None:
        """Store what is left of the batch now, wait until it is stored; raise its error (``raise_error``)."""
        job, self._job = self._job, None
        err = job.join() if job is not None else None
        if err is not None and raise_error:
            raise err
