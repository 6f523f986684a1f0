"""Where nonholo tune's storage writes and the outputs' imports run: beside the batch engine (tune_record's Gate)."""

from __future__ import annotations

import datetime
import time

import optuna

from nonholo.studies.tune_record import Beside, Gate, Writer, finished_trial
from nonholo.studies.tune_storage import open_storage

S = optuna.trial.TrialState
D = optuna.distributions
DISTS = {"k1": D.FloatDistribution(0.02, 5.0, log=True), "T": D.FloatDistribution(0.1, 0.9, step=0.1)}


def _trials(n: int, k1: float = 0.5, dists=DISTS) -> list:
    return [
        finished_trial({"k1": k1 + i * 0.01, "T": 0.1}, dists, S.COMPLETE, 1.0 + i, {"nonholo": {"i": i}}, {}, datetime.datetime.now())
        for i in range(n)
    ]


def _study(tmp_path):
    url = f"sqlite:///{tmp_path / 'study.db'}"
    return url, optuna.create_study(study_name="s", storage=open_storage(url), direction="minimize")


def test_the_gated_writer_stores_only_while_the_engine_runs_or_when_joined(tmp_path):
    _url, study = _study(tmp_path)
    gate = Gate()
    w = Writer(study, gate)
    w.submit(_trials(2))
    time.sleep(0.3)
    assert study.get_trials(deepcopy=False) == [] and w.busy  # waiting for the gate
    with gate.engine():
        end = time.time() + 10
        while w.busy and time.time() < end:
            time.sleep(0.01)
    assert len(study.get_trials(deepcopy=False)) == 2
    w.submit(_trials(3, k1=1.0))
    w.join()  # without the gate
    assert len(study.get_trials(deepcopy=False)) == 5


def test_beside_runs_its_steps_in_order_and_keeps_the_error():
    gate, done = Gate(), []

    def fail():
        raise RuntimeError("step 2")

    job = Beside([lambda: done.append(1), fail, lambda: done.append(3)], gate)
    time.sleep(0.1)
    assert done == []
    err = job.join()
    assert done == [1] and isinstance(err, RuntimeError) and str(err) == "step 2"


def test_the_batch_opens_the_gate_around_the_engine_call_only(tmp_path, monkeypatch):
    """evaluate_many enters its ``engine`` context once, around run_batch and nothing else."""
    import contextlib
    import warnings

    import nonholo.studies.tune_batch as tb
    from nonholo.scenarios import find_scenario, load_scenario
    from nonholo.studies.tune_eval import LmiCache, TrialContext, make_draws, parse_constraint

    text = find_scenario("paper").read_text().replace("t_final = 20.0", "t_final = 2.0")
    (tmp_path / "paper.toml").write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sc = load_scenario(tmp_path / "paper.toml")
    ctx = TrialContext(
        sc.case,
        "paper",
        {},
        "max_decay",
        LmiCache(),
        make_draws(sc.case, 2, seed=1),
        "iae",
        None,
        (parse_constraint("peak_torque<=0.7"),),
        sc.solver,
    )
    events, inside = [], {"now": False}
    real = tb.run_batch

    def run_batch(*a, **k):
        events.append(("engine", inside["now"]))
        return real(*a, **k)

    @contextlib.contextmanager
    def engine():
        inside["now"] = True
        events.append("open")
        try:
            yield
        finally:
            inside["now"] = False
            events.append("close")

    monkeypatch.setattr(tb, "run_batch", run_batch)
    out = tb.evaluate_many(ctx, [{"k1": 0.4}, {"k1": 0.8}], engine)
    assert events == ["open", ("engine", True), "close"]
    assert [o.state for o in out] != ["failed", "failed"]
    events.clear()
    tb.evaluate_many(ctx, [{"T": 0.9999}], engine)  # no engine call (its LMI is refused): the gate stays shut
    assert events == []
