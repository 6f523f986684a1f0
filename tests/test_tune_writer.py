"""Where nonholo tune's storage writes run: the forked writer process (tune_writer) and the engine gate (tune_record)."""

from __future__ import annotations

import datetime
import os
import signal
import subprocess
import sys
import textwrap
import time

import optuna
import pytest

from nonholo.studies.tune_record import Beside, Gate, Writer, finished_trial
from nonholo.studies.tune_storage import open_storage
from nonholo.studies.tune_writer import ProcessWriter, can_fork

S = optuna.trial.TrialState
D = optuna.distributions
DISTS = {"k1": D.FloatDistribution(0.02, 5.0, log=True), "T": D.FloatDistribution(0.1, 0.9, step=0.1)}

needs_fork = pytest.mark.skipif(not can_fork(), reason="the writer process is forked (Linux)")


def _trials(n: int, k1: float = 0.5, dists=DISTS) -> list:
    return [
        finished_trial({"k1": k1 + i * 0.01, "T": 0.1}, dists, S.COMPLETE, 1.0 + i, {"nonholo": {"i": i}}, {}, datetime.datetime.now())
        for i in range(n)
    ]


def _study(tmp_path):
    url = f"sqlite:///{tmp_path / 'study.db'}"
    return url, optuna.create_study(study_name="s", storage=open_storage(url), direction="minimize")


def _gone(pid: int, within: float = 10.0) -> bool:
    """The process ``pid`` has ended (or is a zombie) within ``within`` seconds."""
    end = time.time() + within
    while time.time() < end:
        try:
            with open(f"/proc/{pid}/status") as f:
                if any(line.startswith("State:") and "Z" in line.split()[1] for line in f):
                    return True
        except FileNotFoundError:
            return True
        time.sleep(0.05)
    return False


@needs_fork
def test_the_writer_process_stores_each_batch_and_ends(tmp_path):
    url, study = _study(tmp_path)
    w = ProcessWriter(url, study.study_name)
    pid = w._pid
    w.submit(_trials(3))
    w.submit(_trials(2, k1=1.0))  # waits for the first batch
    w.join()
    assert not w.busy
    stored = study.get_trials(deepcopy=False)
    assert [t.number for t in stored] == [0, 1, 2, 3, 4]
    assert [t.state for t in stored] == [S.COMPLETE] * 5
    assert [t.value for t in stored] == [1.0, 2.0, 3.0, 1.0, 2.0]
    assert [t.user_attrs["nonholo"]["i"] for t in stored] == [0, 1, 2, 0, 1]
    assert stored[3].params["k1"] == pytest.approx(1.0, abs=1e-12)
    w.close()
    assert _gone(pid, within=1.0)
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)  # reaped by close()


@needs_fork
def test_the_writer_process_raises_the_storage_error_in_the_loop(tmp_path):
    url, study = _study(tmp_path)
    w = ProcessWriter(url, study.study_name)
    try:
        w.submit(_trials(1))
        w.join()
        other = {"k1": D.CategoricalDistribution(["a", "b"]), "T": DISTS["T"]}
        bad = [finished_trial({"k1": "a", "T": 0.1}, other, S.COMPLETE, 1.0, {}, {}, datetime.datetime.now())]
        w.submit(bad)
        with pytest.raises(ValueError, match=r"k1|distribution|compatib"):
            w.join()
        w.submit(_trials(1, k1=2.0))  # the child goes on after an error
        w.join()
    finally:
        w.close()
    assert len(study.get_trials(deepcopy=False)) == 2


@needs_fork
def test_the_writer_process_dies_with_the_loop(tmp_path):
    """A trial loop killed with SIGKILL leaves no writer behind to write into a resumed study."""
    url, _ = _study(tmp_path)
    script = textwrap.dedent(
        f"""
        import sys, time
        from nonholo.studies.tune_writer import ProcessWriter
        w = ProcessWriter({url!r}, "s")
        print(w._pid, flush=True)
        time.sleep(60)
        """
    )
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        child = int(p.stdout.readline())
        assert not _gone(child, within=0.2)
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=10)
        assert _gone(child), "the writer process outlived the loop"
    finally:
        p.kill()
        p.stdout.close()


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
