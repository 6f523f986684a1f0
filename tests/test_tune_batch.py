"""nonholo tune's speed path (issue 22): several trials in one batch, and the sampler's in-memory mirror of the study."""

from __future__ import annotations

import warnings

import numpy as np
import optuna
import pytest

from nonholo.scenarios import find_scenario, load_scenario
from nonholo.studies.tune import tune
from nonholo.studies.tune_batch import evaluate_many
from nonholo.studies.tune_eval import LmiCache, TrialContext, evaluate, make_draws, parse_constraint
from nonholo.studies.tune_loop import TRIALS_PER_BATCH, Mirror


def _scenario(tmp_path, t_final: float = 5.0):
    text = find_scenario("paper").read_text().replace("t_final = 20.0", f"t_final = {t_final}")
    path = tmp_path / "paper.toml"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_scenario(path)


def test_trials_in_one_batch_give_each_trials_own_numbers(tmp_path):
    """Three trials side by side in one engine call (one with an infeasible LMI) equal three single evaluations."""
    sc = _scenario(tmp_path)
    ctx = TrialContext(
        sc.case,
        "paper",
        {},
        "max_decay",
        LmiCache(),
        make_draws(sc.case, 4, seed=2),
        "iae",
        None,
        (parse_constraint("peak_torque<=0.7"),),
        sc.solver,
    )
    trials = [{"k1": 0.4, "damping_1": 5.0}, {"k1": 0.05, "T": 0.5}, {"k1": 1.2, "adaptation_2": 100.0}, {"T": 0.9999}]
    many = evaluate_many(ctx, trials)
    for values, got in zip(trials, many, strict=True):
        one = evaluate(ctx, values)
        assert got.state == one.state and got.reason == one.reason
        if one.state == "failed":
            continue
        assert got.value == one.value  # each run is computed alone: to the last bit
        assert got.constraints == one.constraints and got.nominal == one.nominal and got.gains == one.gains
    assert many[0].value != many[2].value  # the trials really ran with their own gains
    assert [o.state for o in many].count("failed") >= 1  # T = 0.9999 leaves Assumption 1's grid: the LMI's reason kept


def test_the_mirror_copies_finished_trials_once_and_the_study_keeps_every_trial(tmp_path):
    sc = _scenario(tmp_path)
    n = 2 * TRIALS_PER_BATCH + 1  # two full batches and one short one
    r = tune(sc, tmp_path / "out", trials=n, draws=3, seed=1, write=False)
    study = optuna.load_study(study_name=r.study_name, storage=r.storage)
    trials = study.get_trials()
    assert len(trials) == n == r.counts["trials"]
    assert [t.number for t in trials] == list(range(n))
    for t in trials:
        assert set(t.params) >= {"k1", "T"} and t.user_attrs["worker"] and t.user_attrs["nonholo"]["counted"]
        if t.state == optuna.trial.TrialState.COMPLETE:
            assert t.system_attrs["constraints:nonholo"] >= 0 and np.isfinite(t.value)
    mirror = Mirror(optuna.samplers.RandomSampler(seed=0))
    mirror.sync(trials)
    mirror.sync(trials)  # a second sync adds nothing
    done = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE]
    copied = mirror.study.get_trials()
    assert len(copied) == len(done)
    for a, b in zip(copied, done, strict=True):
        assert a.params == b.params and a.value == b.value and a.system_attrs == b.system_attrs
    engine = np.array([t.user_attrs["nonholo"]["engine_s"] for t in trials])
    assert (engine >= 0).all() and r.stats["engine_time_s"] == pytest.approx(float(engine.sum()), rel=1e-9)
