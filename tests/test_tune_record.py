"""The batched storage writes of nonholo tune (tune_record): the rows Optuna itself writes, Optuna's checks kept."""

from __future__ import annotations

import datetime
import math

import optuna
import pytest

from nonholo.studies.tune_record import Closing, OptunaRecord, RdbRecord, record_of

S = optuna.trial.TrialState
D = optuna.distributions


def _templates(n: int, dists=None):
    dists = dists or {"k1": D.FloatDistribution(0.02, 5.0, log=True), "T": D.FloatDistribution(0.1, 0.9, step=0.1)}
    out = []
    for i in range(n):
        params = {k: (0.1 + 0.1 * i if k == "T" else 0.5 + i) for k in dists}
        out.append(
            optuna.trial.FrozenTrial(
                number=-1,
                state=S.RUNNING,
                value=None,
                datetime_start=datetime.datetime.now(),
                datetime_complete=None,
                params=params,
                distributions=dict(dists),
                user_attrs={"worker": f"host:{100 + i}"},
                system_attrs={"tpe:x": [i, 1.5]},
                intermediate_values={},
                trial_id=-1,
            )
        )
    return out


def _closings(ids):
    records = [
        {"state": "complete", "constraints": {"peak_torque<=0.7": 0.5}},
        {"state": "failed", "reason": "2 of 3"},
        {"state": "complete"},
    ]
    values = [1.25, None, math.inf]
    states = [S.COMPLETE, S.FAIL, S.COMPLETE]
    return [
        Closing(i, r, {"constraints": [0.0]} if j != 1 else {}, s, v) for j, (i, r, s, v) in enumerate(zip(ids, records, states, values))
    ]


def _study(path, name="s"):
    return optuna.create_study(study_name=name, storage=f"sqlite:///{path}", direction="minimize", load_if_exists=True)


def test_rdb_record_writes_the_trials_optuna_writes(tmp_path):
    fast, slow = _study(tmp_path / "fast.db"), _study(tmp_path / "slow.db")
    rf, rs = record_of(fast), OptunaRecord(slow._storage, slow._study_id)
    assert isinstance(rf, RdbRecord)
    for rec, study in ((rf, fast), (rs, slow)):
        study.enqueue_trial({"k1": 1.0, "T": 0.5})  # a WAITING trial ahead: the new trials are numbered after it
        first = rec.reserve(_templates(2))
        second = rec.reserve(_templates(1))
        assert [n for _, n in first + second] == [1, 2, 3]
        rec.close(_closings([i for i, _ in first + second]))
    a = optuna.load_study(study_name="s", storage=f"sqlite:///{tmp_path / 'fast.db'}").get_trials()
    b = optuna.load_study(study_name="s", storage=f"sqlite:///{tmp_path / 'slow.db'}").get_trials()
    assert len(a) == len(b) == 4
    for x, y in zip(a, b):
        assert (x.number, x.state, x.values, x.params, x.distributions) == (y.number, y.state, y.values, y.params, y.distributions)
        assert (x.user_attrs, x.system_attrs) == (y.user_attrs, y.system_attrs)
        if x.number:
            assert abs((x.datetime_start - y.datetime_start).total_seconds()) < 60  # both local time, not UTC
            assert x.datetime_complete is not None and x.datetime_complete >= x.datetime_start
    assert a[1].value == 1.25 and a[2].state == S.FAIL and a[3].value == math.inf
    assert a[1].user_attrs["nonholo"]["constraints"] == {"peak_torque<=0.7": 0.5}
    assert a[1].system_attrs == {"tpe:x": [0, 1.5], "constraints": [0.0]}


def test_rdb_record_refuses_a_finished_trial_and_another_distribution(tmp_path):
    study = _study(tmp_path / "s.db")
    rec = record_of(study)
    ids = [i for i, _ in rec.reserve(_templates(3))]
    rec.close(_closings(ids))
    with pytest.raises(optuna.exceptions.UpdateFinishedTrialError):
        rec.close(_closings(ids)[:1])
    assert study.trials[0].user_attrs["nonholo"]["state"] == "complete"  # the refused close changed nothing
    other = record_of(_study(tmp_path / "s.db"))  # another process: checks the study's first record of k1
    with pytest.raises(ValueError, match="different distribution"):  # Optuna's own check and message
        other.reserve(_templates(1, {"k1": D.CategoricalDistribution(["a", "b"]), "T": D.FloatDistribution(0.1, 0.9, step=0.1)}))
    assert len(study.get_trials()) == 3  # the refused reservation wrote nothing


def test_a_journal_storage_goes_through_optunas_api(tmp_path):
    from optuna.storages.journal import JournalFileBackend

    st = optuna.storages.JournalStorage(JournalFileBackend(str(tmp_path / "j.log")))
    study = optuna.create_study(study_name="s", storage=st)
    rec = record_of(study)
    assert isinstance(rec, OptunaRecord)
    ids = [i for i, _ in rec.reserve(_templates(3))]
    rec.close(_closings(ids))
    t = study.get_trials()
    assert [x.state for x in t] == [S.COMPLETE, S.FAIL, S.COMPLETE] and t[0].value == 1.25
