"""The storage writes of ``nonholo tune``: a batch's finished trials added to the study through Optuna's public API.

The sampler asks on an in-memory mirror (:mod:`nonholo.studies.tune_loop`); once a batch has run, each of its trials
is written finished (COMPLETE or FAIL, its parameters, value, nonholo's record, the sampler's system attributes and
its start and end times) with ``study.add_trials``: Optuna's storage creates each from its template in one
transaction (RDB storages: SQLite, PostgreSQL, MySQL) or one journal entry, numbers it, and checks each parameter's
distribution against the study's.  So a trial is in the storage finished or not at all: a killed process loses the
batch it was running and leaves no RUNNING trial behind.  ``optuna.load_study`` reads an ordinary study.

Optuna's storage spends about 25–30 ms on each trial (on ``DIR/study.db``: each parameter and attribute its own
queries within the trial's transaction), so :class:`Writer` stores a batch in a thread while the next batch runs
in the batch engine, which releases the GIL.
"""

from __future__ import annotations

import datetime
import threading

from .tune_storage import _optuna

__all__ = ["finished_trial", "store", "Writer"]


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


class Writer:
    """Stores batches of finished trials in a background thread, one batch at a time.

    A process killed while a batch is being written loses the trials of it not yet written; on Ctrl-C (or any
    error) :meth:`join` waits for the write to end, so the evaluated batch is kept.
    """

    def __init__(self, study):
        self.study = study
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None

    @property
    def busy(self) -> bool:
        """A batch is being written."""
        return self._thread is not None and self._thread.is_alive()

    def submit(self, trials) -> None:
        """Store ``trials`` (:func:`store`) in the background, once the batch before is stored."""
        self.join()

        def run():
            try:
                store(self.study, trials)
            except BaseException as exc:  # raised in the caller's thread by join()
                self._error = exc

        self._thread = threading.Thread(target=run, name="nonholo-tune-store", daemon=True)
        self._thread.start()

    def join(self, raise_error: bool = True) -> None:
        """Wait until the batch being written is stored; raise its error (``raise_error``)."""
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        err, self._error = self._error, None
        if err is not None and raise_error:
            raise err
