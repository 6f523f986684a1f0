"""The storage writes of a batch of ``nonholo tune`` trials: reserved in one transaction, closed in one.

Optuna's RDB storage makes every parameter, attribute and state change of a trial its own statement, each after
a query that re-reads the trial (and, for a parameter, the study's first record of it), and every trial its own
transaction: about 35 ms per trial on ``DIR/study.db``, as much as a third of the trial's engine time.  For an
RDB storage (SQLite, PostgreSQL, MySQL) :class:`RdbRecord` writes the same rows into Optuna's own tables
(its models, so the schema is the installed Optuna's) with a batch's trials in one transaction to create them
and one to close them; what Optuna checks is checked: the study row is locked while the trials are numbered (as
Optuna numbers them: the study's trials before each), a parameter's distribution is checked against the study's
first record of it (once per process and parameter: a study's space is fixed, ``--resume`` compares it), and a
trial is closed only while RUNNING.  Any other storage (Optuna's journal file) goes through Optuna's storage API,
one trial at a time (:class:`OptunaRecord`).  Either way, ``optuna.load_study`` reads an ordinary study.
"""

from __future__ import annotations

import datetime
import json
from dataclasses import dataclass

from .tune_storage import _optuna

__all__ = ["Closing", "record_of", "RdbRecord", "OptunaRecord"]


@dataclass(frozen=True)
class Closing:
    """A trial to close: its storage id, nonholo's record, the system attributes the sampler changed, the state
    (an Optuna TrialState, COMPLETE or FAIL) and the value (None unless COMPLETE)."""

    trial_id: int
    record: dict
    system_attrs: dict
    state: object
    value: float | None


def record_of(study):
    """The writer of ``study``'s storage: :class:`RdbRecord` for an RDB storage (Optuna wraps it in its cache),
    :class:`OptunaRecord` for any other."""
    from optuna.storages import RDBStorage
    from optuna.storages._cached_storage import _CachedStorage

    st = study._storage  # Optuna has no public face for writing a trial from a template
    backend = st._backend if isinstance(st, _CachedStorage) else st
    if isinstance(backend, RDBStorage):
        return RdbRecord(backend, study._study_id)
    return OptunaRecord(st, study._study_id)


class OptunaRecord:
    """Trials written through Optuna's storage API, one at a time (any storage)."""

    def __init__(self, storage, study_id: int):
        self.storage, self.study_id = storage, study_id

    def reserve(self, templates) -> list[tuple[int, int]]:
        """Create each template trial (RUNNING, its parameters and attributes): [(trial id, number)]."""
        out = []
        for t in templates:
            tid = self.storage.create_new_trial(self.study_id, template_trial=t)
            out.append((tid, self.storage.get_trial_number_from_id(tid)))
        return out

    def close(self, closings) -> None:
        """Store each trial's record, changed system attributes, state and value."""
        for c in closings:
            self.storage.set_trial_user_attr(c.trial_id, "nonholo", c.record)
            for k, v in c.system_attrs.items():
                self.storage.set_trial_system_attr(c.trial_id, k, v)
            self.storage.set_trial_state_values(c.trial_id, c.state, None if c.value is None else [c.value])


def _utc_now() -> datetime.datetime:
    """Now, as Optuna's RDB storage keeps its datetimes: naive UTC."""
    return datetime.datetime.now(datetime.UTC).replace(tzinfo=None)


class RdbRecord:
    """Trials written into an RDB storage's tables, a batch per transaction (see the module's text)."""

    def __init__(self, backend, study_id: int):
        from optuna.storages._rdb import models

        self.backend, self.study_id, self.m = backend, study_id, models
        self._checked: set[str] = set()  # parameters whose distribution was checked against the study's

    def _session(self):
        from optuna.storages._rdb.storage import _create_scoped_session

        return _create_scoped_session(self.backend.scoped_session)

    def _check_distributions(self, s, t) -> None:
        """A parameter's distribution against the study's first record of it (what Optuna checks on each write)."""
        from sqlalchemy import select

        d = _optuna().distributions
        P, T = self.m.TrialParamModel.__table__, self.m.TrialModel.__table__
        for name, dist in t.distributions.items():
            if name in self._checked:
                continue
            q = select(P.c.distribution_json).join(T, P.c.trial_id == T.c.trial_id)
            prev = s.execute(q.where(T.c.study_id == self.study_id, P.c.param_name == name).limit(1)).scalar()
            if prev is not None:
                d.check_distribution_compatibility(d.json_to_distribution(prev), dist)
            self._checked.add(name)

    def reserve(self, templates) -> list[tuple[int, int]]:
        """Create the template trials RUNNING, numbered, with their parameters and attributes, in one transaction:
        [(trial id, number)]."""
        from sqlalchemy import bindparam, func, insert, select, update

        m = self.m
        T = m.TrialModel.__table__
        d = _optuna().distributions
        with self._session() as s:
            m.StudyModel.find_or_raise_by_id(self.study_id, s, for_update=True)  # numbering is not atomic: lock, as Optuna
            for t in templates:
                self._check_distributions(s, t)
            now = _utc_now()
            ids = [
                s.execute(insert(T).values(study_id=self.study_id, number=None, state=t.state, datetime_start=now)).inserted_primary_key[0]
                for t in templates
            ]
            base = s.execute(select(func.count(T.c.trial_id)).where(T.c.study_id == self.study_id, T.c.trial_id < ids[0])).scalar()
            numbers = [base + i for i in range(len(ids))]
            s.execute(update(T).where(T.c.trial_id == bindparam("tid")).values(number=bindparam("n")), [
                {"tid": i, "n": n} for i, n in zip(ids, numbers, strict=True)
            ])  # fmt: skip
            params = [
                {"trial_id": i, "param_name": k, "param_value": t.distributions[k].to_internal_repr(v),
                 "distribution_json": d.distribution_to_json(t.distributions[k])}
                for i, t in zip(ids, templates, strict=True) for k, v in t.params.items()
            ]  # fmt: skip
            if params:
                s.execute(insert(m.TrialParamModel.__table__), params)
            self._attrs(s, m.TrialUserAttributeModel, [(i, t.user_attrs) for i, t in zip(ids, templates, strict=True)])
            self._attrs(s, m.TrialSystemAttributeModel, [(i, t.system_attrs) for i, t in zip(ids, templates, strict=True)])
        return list(zip(ids, numbers, strict=True))

    @staticmethod
    def _attrs(s, model, items) -> None:
        """Set (trial id, {key: value}) attributes: earlier values of the same keys replaced."""
        from sqlalchemy import and_, delete, insert, or_

        rows = [{"trial_id": i, "key": k, "value_json": json.dumps(v)} for i, attrs in items for k, v in attrs.items()]
        if not rows:
            return
        A = model.__table__
        s.execute(delete(A).where(or_(*(and_(A.c.trial_id == r["trial_id"], A.c.key == r["key"]) for r in rows))))
        s.execute(insert(A), rows)

    def close(self, closings) -> None:
        """Store the trials' records, changed system attributes, values and states in one transaction (each trial
        must still be RUNNING, as Optuna requires)."""
        from sqlalchemy import bindparam, delete, insert, select, update

        if not closings:
            return
        m = self.m
        T, V = m.TrialModel.__table__, m.TrialValueModel.__table__
        ids = [c.trial_id for c in closings]
        with self._session() as s:
            states = dict(s.execute(select(T.c.trial_id, T.c.state).where(T.c.trial_id.in_(ids)).with_for_update()).all())
            for i in ids:
                if i not in states:
                    raise KeyError(f"trial {i} is not in the storage")
                self.backend.check_trial_is_updatable(i, states[i])
            self._attrs(s, m.TrialUserAttributeModel, [(c.trial_id, {"nonholo": c.record}) for c in closings])
            self._attrs(s, m.TrialSystemAttributeModel, [(c.trial_id, c.system_attrs) for c in closings])
            valued = [c for c in closings if c.value is not None]
            if valued:
                s.execute(delete(V).where(V.c.trial_id.in_([c.trial_id for c in valued]), V.c.objective == 0))
                rows = []
                for c in valued:
                    v, kind = m.TrialValueModel.value_to_stored_repr(float(c.value))
                    rows.append({"trial_id": c.trial_id, "objective": 0, "value": v, "value_type": kind})
                s.execute(insert(V), rows)
            now = _utc_now()
            s.execute(update(T).where(T.c.trial_id == bindparam("tid")).values(state=bindparam("st"), datetime_complete=now), [
                {"tid": c.trial_id, "st": c.state} for c in closings
            ])  # fmt: skip
