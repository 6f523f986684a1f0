"""The storage writes of ``nonholo tune``: a batch's finished trials added to the study through Optuna's public API.

The sampler asks on an in-memory mirror (:mod:`nonholo.studies.tune_loop`); once a batch has run, each of its trials
is written finished (COMPLETE or FAIL, its parameters, value, nonholo's record, the sampler's system attributes and
its start and end times) with ``study.add_trials``: Optuna's storage creates each from its template in one
transaction (RDB storages: SQLite, PostgreSQL, MySQL) or one journal entry, numbers it, and checks each parameter's
distribution against the study's.  So a trial is in the storage finished or not at all: a killed process loses the
batch it was running and leaves no RUNNING trial behind.  ``optuna.load_study`` reads an ordinary study.
"""

from __future__ import annotations

import datetime

from .tune_storage import _optuna

__all__ = ["finished_trial", "store"]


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
