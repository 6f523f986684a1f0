"""Ctrl-C (SIGINT) stops `nonholo study` and `nonholo paper` within seconds, keeps what finished, exits 130, no traceback."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child process is POSIX")

#: Seconds allowed between SIGINT and the exit (the work in flight is at most a ~0.2 s chunk, then files are written).
STOP_WITHIN = 5.0


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    """The environment of the children: this process's compile cache (``NONHOLO_CACHE_DIR`` or the default, the one the
    rest of the suite warms), made warm for them by a small study so that SIGINT finds them running, not compiling.
    (A fresh cache here cost every run of the suite a cold compile of the study's structures: 34 CPU s.)"""
    env = dict(os.environ)
    warm = tmp_path_factory.mktemp("warm")
    r = subprocess.run(
        [sys.executable, "-m", "nonholo", "study", "--out", str(warm), "--runs", "8", "--t-final", "1", "--quiet"],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    return env


def _default_sigint():  # a child of a shell that ignores SIGINT (background job) would inherit SIG_IGN
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _interrupt_when(argv, env, started, timeout=120.0):
    """Run `python -m nonholo argv`, wait for a stderr line with ``started``, send SIGINT; (rc, seconds to stop, stderr)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "nonholo", *argv],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )
    lines: list[str] = []

    def read():
        for line in proc.stderr:
            lines.append(line)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    t0 = time.monotonic()
    try:
        while not any(started in ln for ln in list(lines)):
            assert proc.poll() is None, f"exited early ({proc.returncode}): {''.join(lines)}"
            assert time.monotonic() - t0 < timeout, f"no progress line within {timeout} s: {''.join(lines)}"
            time.sleep(0.02)
        time.sleep(0.3)  # well inside the run
        t_sig = time.monotonic()
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=30)
        stopped = time.monotonic() - t_sig
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(5)
    proc.stdout.close()
    return rc, stopped, "".join(lines)


def test_ctrl_c_stops_a_study_and_keeps_the_finished_runs(env, tmp_path):
    out = tmp_path / "study"
    rc, stopped, err = _interrupt_when(["study", "--out", str(out), "--runs", "200000"], env, "/ 200,000 runs")
    assert rc == 130, err
    assert stopped < STOP_WITHIN, stopped
    assert "Traceback" not in err, err
    assert "interrupted" in err.strip().splitlines()[-1]
    summary = json.loads((out / "batch_summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["partial"] is True
    assert 0 < summary["n_finished"] < 200_000 and summary["n_runs"] == 200_000
    rows = (out / "batch_runs.csv").read_text().splitlines()
    assert rows[0].startswith("run,status,verdict,")
    assert len(rows) - 1 == summary["n_finished"] < 200_000
    assert all(",interrupted," not in r for r in rows[1:])  # only finished runs are written


def test_ctrl_c_stops_a_paper_run_and_records_it(env, tmp_path):
    out = tmp_path / "paper"
    rc, stopped, err = _interrupt_when(["paper", "--out", str(out), "--t-final", "5000"], env, "simulating: t =")
    assert rc == 130, err
    assert stopped < STOP_WITHIN, stopped
    assert "Traceback" not in err, err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "interrupted" and 0 < metrics["t_reached"] < 5000
    # issue 25, item 5: the partial run is kept like a failed run's, marked interrupted
    import csv

    from nonholo.results import load_result

    assert metrics["tracking_status"] == "interrupted" and metrics["converged"] is False and metrics["partial"] is True
    rows = list(csv.DictReader((out / "timeseries.csv").open()))
    assert len(rows) > 1 and float(rows[-1]["t"]) == pytest.approx(metrics["t_reached"], abs=1e-9)
    saved = load_result(out)
    assert saved.status == "interrupted" and saved.t.size == len(rows) and saved.t[-1] == pytest.approx(metrics["t_reached"])
    report = (out / "report.html").read_text(encoding="utf-8")
    assert "status interrupted" in report and "INTERRUPTED" in (out / "summary.txt").read_text()
    assert "INTERRUPTED at t =" in err.strip().splitlines()[-1]


def test_ctrl_c_stops_a_comparison_and_keeps_the_finished_controllers(env, tmp_path):
    out = tmp_path / "compare"
    argv = ["compare", "paper", "--out", str(out), "--controllers", "paper,fukao,kanayama-ct", "--t-final", "200"]
    rc, stopped, err = _interrupt_when(argv, env, "comparing: 1 / 3")
    assert rc == 130, err
    assert stopped < STOP_WITHIN, stopped
    assert "Traceback" not in err, err
    assert "INTERRUPTED after 1 of 3 controllers (paper)" in err.strip().splitlines()[-1]
    rows = (out / "comparison.csv").read_text().splitlines()
    assert len(rows) == 2 and rows[1].startswith("paper,")
    assert "INTERRUPTED" in (out / "summary.txt").read_text()
