"""The storage writes of nonholo tune (tune_record): finished trials through Optuna's public API, as its ask/tell writes them."""

from __future__ import annotations

import datetime
import math

import optuna
import pytest

from nonholo.studies.tune_record import finished_trial, store

S = optuna.trial.TrialState
D = optuna.distributions
DISTS = {"k1": D.FloatDistribution(0.02, 5.0, log=True), "T": D.FloatDistribution(0.1, 0.9, step=0.1)}
OUTCOMES = [  # (params, state, value, nonholo's record, system attributes)
    (
        {"k1": 0.5, "T": 0.1},
        S.COMPLETE,
        1.25,
        {"state": "complete", "constraints": {"peak_torque<=0.7": 0.5}},
        {"constraints:nonholo": 0.0},
    ),
    ({"k1": 1.5, "T": 0.2}, S.FAIL, None, {"state": "failed", "reason": "2 of 3"}, {}),
    ({"k1": 2.5, "T": 0.3}, S.COMPLETE, 3.5, {"state": "complete"}, {"constraints:nonholo": 0.25}),
]


def _study(url, name="s"):
    return optuna.create_study(study_name=name, storage=url, direction="minimize", load_if_exists=True)


def _by_ask_and_tell(study) -> None:
    """What Optuna's own ask/tell writes for the outcomes (one storage write per parameter and attribute)."""
    for _ in OUTCOMES:  # three failed trials ahead, as _by_store writes them
        study.tell(study.ask(DISTS), state=S.FAIL)
    for params, *_ in OUTCOMES:
        study.enqueue_trial(params)
    for _params, state, value, record, attrs in OUTCOMES:
        t = study.ask(DISTS)
        t.set_user_attr("worker", "host:1")
        t.set_user_attr("nonholo", record)
        if attrs:
            t.set_constraint("nonholo", attrs["constraints:nonholo"])
        study.tell(t, value, state=state)


def _by_store(study) -> None:
    for _ in OUTCOMES:  # the same three failed trials ahead, so both studies number alike
        store(study, [finished_trial({"k1": 1.0, "T": 0.5}, DISTS, S.FAIL, None, {}, {}, datetime.datetime.now())])
    trials = []
    for params, state, value, record, attrs in OUTCOMES:
        trials.append(finished_trial(params, DISTS, state, value, {"worker": "host:1", "nonholo": record}, attrs, datetime.datetime.now()))
    store(study, trials)


@pytest.mark.parametrize("kind", ["sqlite", "journal"])
def test_store_writes_what_ask_and_tell_write(tmp_path, kind):
    def url(name):
        if kind == "sqlite":
            return f"sqlite:///{tmp_path / name}.db"
        from optuna.storages.journal import JournalFileBackend

        return optuna.storages.JournalStorage(JournalFileBackend(str(tmp_path / f"{name}.log")))

    ours, theirs = url("ours"), url("theirs")
    _by_store(_study(ours))
    _by_ask_and_tell(_study(theirs))
    a = optuna.load_study(study_name="s", storage=ours).get_trials()[3:]
    b = optuna.load_study(study_name="s", storage=theirs).get_trials()[3:]
    assert len(a) == len(b) == 3
    for x, y in zip(a, b):
        assert (x.number, x.state, x.values, x.params, x.distributions) == (y.number, y.state, y.values, y.params, y.distributions)
        assert x.user_attrs == y.user_attrs
        assert x.system_attrs == {k: v for k, v in y.system_attrs.items() if k != "fixed_params"}  # but the enqueued parameters
        assert x.datetime_complete is not None and x.datetime_start <= x.datetime_complete
        assert abs((x.datetime_start - y.datetime_start).total_seconds()) < 60  # both local time, not UTC
    assert a[0].value == 1.25 and a[1].state == S.FAIL and a[1].value is None and math.isclose(a[2].value, 3.5, rel_tol=0, abs_tol=0)
    assert a[0].user_attrs["nonholo"]["constraints"] == {"peak_torque<=0.7": 0.5}
    assert not [t for t in optuna.load_study(study_name="s", storage=ours).get_trials() if t.state == S.RUNNING]


def test_optuna_refuses_another_distribution_and_writes_nothing(tmp_path):
    url = f"sqlite:///{tmp_path / 's.db'}"
    study = _study(url)
    store(study, [finished_trial({"k1": 0.5, "T": 0.1}, DISTS, S.COMPLETE, 1.0, {}, {}, datetime.datetime.now())])
    other = _study(url)  # another process
    bad = {"k1": D.CategoricalDistribution(["a", "b"]), "T": DISTS["T"]}
    with pytest.raises(ValueError, match="distribution"):  # Optuna's own check and message
        store(other, [finished_trial({"k1": "a", "T": 0.1}, bad, S.COMPLETE, 1.0, {}, {}, datetime.datetime.now())])
    trials = optuna.load_study(study_name="s", storage=url).get_trials()
    assert len(trials) == 1 and trials[0].value == 1.0  # the refused trial left nothing, not even a RUNNING row
    with pytest.raises(ValueError):  # a COMPLETE trial needs its value (Optuna's validation)
        store(study, [finished_trial({"k1": 0.5, "T": 0.1}, DISTS, S.COMPLETE, None, {}, {}, datetime.datetime.now())])
    assert len(optuna.load_study(study_name="s", storage=url).get_trials()) == 1


def test_a_study_counts_its_first_n_trials_in_storage_order(tmp_path):
    """Two workers that store their last batches at once may pass N: the study's first N counted trials are its N."""
    from nonholo.studies.tune_storage import counted, counted_trials, record_target

    url = f"sqlite:///{tmp_path / 's.db'}"
    study = _study(url)
    now = datetime.datetime.now()
    surplus = {"nonholo": {"state": "surplus", "counted": False}}
    failed = {"nonholo": {"state": "failed", "counted": True}}
    trials = [finished_trial({"k1": 0.5 + i, "T": 0.1}, DISTS, S.COMPLETE, float(i), {}, {}, now) for i in range(4)]
    trials[1:1] = [finished_trial({"k1": 0.1, "T": 0.1}, DISTS, S.FAIL, None, surplus, {}, now)]  # number 1: not counted
    trials[3:3] = [finished_trial({"k1": 0.2, "T": 0.1}, DISTS, S.FAIL, None, failed, {}, now)]  # number 3: counted
    store(study, trials)
    assert [t.number for t in counted_trials(study)] == [0, 2, 3, 4, 5]  # no target: every counted trial
    record_target(study, 3)
    assert [t.number for t in counted_trials(optuna.load_study(study_name="s", storage=url))] == [0, 2, 3]
    assert [t.number for t in counted(list(reversed(study.get_trials())), 4)] == [0, 2, 3, 4]
