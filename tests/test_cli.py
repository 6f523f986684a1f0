"""The command line and what it relies on: files and metrics, batch verdicts, chunked batches, mistakes, progress."""

from __future__ import annotations

import csv
import io
import json
import math
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest

import nonholo
from nonholo import InputError, RunStatus
from nonholo.cli import main as cli
from nonholo.cli.main import main
from nonholo.compiled.batch import NO_VERDICT, BatchInterrupted, perturb, run_batch
from nonholo.status import TRACKING_THRESHOLD, TrackingVerdict, tracking_verdict

REQUIRED_METRICS = [
    "K",
    "P",
    "T",
    "D",
    "hinf_norm",
    "t_final",
    "final_position_error",
    "final_heading_error",
    "final_chained_error",
    "settling_time",
    "estimates",
    "peak_torque",
    "lambda_final",
    "lambda_desired",
    "force_controllable",
]


def quiet_case(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return nonholo.paper_case(**kw)


@pytest.fixture(scope="module")
def wheels():
    return quiet_case()


@pytest.fixture(scope="module")
def paper_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    rc = main(["paper", "--out", str(out), "--quiet"])
    assert rc == 0
    return out


def test_paper_command_writes_figures_csv_metrics(paper_out, capsys):
    metrics = json.loads((paper_out / "metrics.json").read_text())
    for key in REQUIRED_METRICS:
        assert key in metrics, key
    assert metrics["t_final"] == 20.0
    assert metrics["force_controllable"] is False
    assert metrics["final_position_error"] < 0.01
    assert metrics["lambda_desired"] == 10.0
    assert metrics["paper_gain_check"]["admissible"] is True
    pngs = sorted(p.name for p in paper_out.glob("*.png"))
    for stem in (
        "fig02_tracking_errors",
        "fig03_05_chained_states",
        "fig06_07_estimates",
        "fig08_path",
        "fig09_configuration",
        "fig10_force",
    ):
        assert f"{stem}.png" in pngs
        assert (paper_out / f"{stem}.png").stat().st_size > 10_000
    header = (paper_out / "timeseries.csv").read_text().splitlines()[0].split(",")
    for col in ("t", "x", "y", "theta", "lambda", "lambda_desired", "V", "m_hat", "I0_hat"):
        assert col in header
    assert "cannot be reached" in (paper_out / "summary.txt").read_text()
    assert not list(paper_out.glob(".*"))  # no temporary files (nor the write probe of --out) left behind


def test_paper_command_reports_bad_input(tmp_path, capsys):
    rc = main(["paper", "--out", str(tmp_path), "--t-final", "-3", "--quiet"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--t-final" in err and "'-3'" in err and "> 0" in err and len(err.strip().splitlines()) == 1


def test_console_script_lists_models():
    out = subprocess.run([sys.executable, "-m", "nonholo", "models"], capture_output=True, text=True, check=True).stdout
    assert "wheeled" in out and "wheeled-full" in out
    for name in nonholo.cases.BUILTIN_MODELS:
        assert name in out


def test_paper_full_actuation_writes_force_study(tmp_path):
    rc = main(["paper", "--out", str(tmp_path), "--actuation", "full", "--force-gain", "3", "--t-final", "6", "--quiet"])
    assert rc == 0
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["force_controllable"] is True
    assert m["force_gain"] == [[3.0]]
    assert abs(m["lambda_error_final"] - m["lambda_error_predicted"]) < 1e-2 * m["lambda_error_predicted"]
    sweep = m["force_gain_sweep"]
    assert 0.0 in sweep["force_gain"] and 3.0 in sweep["force_gain"]
    assert max(sweep["relative_deviation"]) < 1e-2
    assert (tmp_path / "force_error_vs_gain.png").stat().st_size > 10_000
    rows = (tmp_path / "force_gain_sweep.csv").read_text().splitlines()
    assert rows[0].startswith("force_gain,") and len(rows) == len(sweep["force_gain"]) + 1
    assert "cannot be reached" not in (tmp_path / "summary.txt").read_text()


def test_paper_command_compiled_backend_agrees(tmp_path, paper_out):
    rc = main(["paper", "--out", str(tmp_path), "--backend", "compiled", "--quiet"])
    assert rc == 0
    fast = json.loads((tmp_path / "metrics.json").read_text())
    ref = json.loads((paper_out / "metrics.json").read_text())
    for key in ("final_position_error", "final_heading_error", "lambda_final"):
        assert abs(fast[key] - ref[key]) < 1e-6 + 1e-3 * abs(ref[key]), key
    assert fast["provenance"]["versions"]["nonholo"] == ref["provenance"]["versions"]["nonholo"]


# ================================================================== the study
@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    rc = main(["study", "--out", str(out), "--runs", "48", "--t-final", "5", "--seed", "7", "--quiet"])
    assert rc == 0
    return out


def test_study_command_runs_a_batch(study, tmp_path):
    summary = json.loads((study / "batch_summary.json").read_text())
    assert summary["status"] == "complete" and summary["partial"] is False
    assert summary["n_runs"] == 48 and summary["n_failed"] == 0 and summary["n_finished"] == 48
    assert summary["perturbation"]["seed"] == 7
    rows = list(csv.DictReader(io.StringIO((study / "batch_runs.csv").read_text())))
    assert len(rows) == 48
    # runs differ (perturbed) yet all track roughly: the error shrinks from ~1 m to well below it in 5 s
    errs = [float(r["final_position_error"]) for r in rows]
    assert len(set(errs)) == 48 and max(errs) < 0.5
    assert (study / "batch_histograms.png").stat().st_size > 10_000
    # the study's old name of the sweep's one histogram figure (not a second drawing of the same data)
    assert (study / "batch_histograms.png").read_bytes() == (study / "fig_histograms.png").read_bytes()
    assert main(["study", "--out", str(tmp_path), "--runs", "0"]) == 2


def test_study_counts_failed_and_not_converged_apart_and_rows_carry_every_input(study, capsys):
    summary = json.loads((study / "batch_summary.json").read_text())
    thr = summary["tracking_threshold"]
    assert thr == TRACKING_THRESHOLD
    rows = list(csv.DictReader(io.StringIO((study / "batch_runs.csv").read_text())))
    for col in ("status", "verdict", "message", "m_true", "I0_true", "r_true", "L_true", "x0", "y0", "theta0", "m_hat0", "I0_hat0"):
        assert col in rows[0], col
    # in 5 s some runs are still above 2 cm: counted as not converged, never as plain success
    not_conv = [r for r in rows if r["verdict"] == "not_converged"]
    assert summary["n_not_converged"] == len(not_conv) > 0
    assert summary["n_converged"] + summary["n_not_converged"] + summary["n_failed"] == 48
    for r in rows:
        pe = float(r["final_position_error"])
        settle, t_final = float(r["settling_time"]), summary["perturbation"]["t_final"]
        assert r["verdict"] == tracking_verdict(RunStatus(r["status"]), pe, thr, settling_time=settle, t_final=t_final).value
        if r["verdict"] != "converged":
            assert "threshold" in r["message"] and r["message"] != RunStatus.SUCCESS.summary
    # the perturbed inputs differ per run (they are the run's, not the nominal case's)
    assert len({r["m_true"] for r in rows}) == 48 and len({r["x0"] for r in rows}) == 48
    # the worst runs are named, with how to rerun one
    worst = summary["worst_runs"]
    errs = [float(r["final_position_error"]) for r in rows]
    assert abs(worst[0]["final_position_error"] - max(errs)) < 1e-9 * max(errs)
    assert str(rows[int(np.argmax(errs))]["run"]) == str(worst[0]["run"])
    assert "rerun_study_run" in worst[0]["rerun"] and str(worst[0]["run"]) in worst[0]["rerun"]


def test_a_study_run_rebuilds_and_reruns_alone(study):
    from nonholo.studies.robustness import rerun_study_run, study_run_case

    rows = {r["run"]: r for r in csv.DictReader(io.StringIO((study / "batch_runs.csv").read_text()))}
    worst = json.loads((study / "batch_summary.json").read_text())["worst_runs"][0]["run"]
    case, options = study_run_case(study, worst)
    assert options["t_final"] == 5.0 and options["solver"].rtol == 1e-6
    assert case.plant.params.m == float(rows[str(worst)]["m_true"])
    res = rerun_study_run(study, worst)
    row = rows[str(worst)]
    assert abs(res.metrics()["final_position_error"] - float(row["final_position_error"])) < 1e-9
    assert res.stats["nfev"] == int(row["nfev"])
    with pytest.raises(InputError, match="not in"):
        study_run_case(study, 10_000)


def test_study_summary_text_names_counts_worst_runs_and_rerun(tmp_path, capsys):
    rc = main(["study", "--out", str(tmp_path), "--runs", "16", "--t-final", "4", "--quiet"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "not converged" in out and "failed" in out and "worst runs" in out
    assert "python -c" in out and "rerun_study_run" in out


# ================================================================== batch verdicts, chunks, interrupts
def test_batch_verdicts_threshold_and_summary_counts(wheels):
    solver = nonholo.SolverOptions(rtol=1e-7, atol=1e-9)
    kw = perturb(wheels, 12, seed=3, q0=0.4)
    states = kw["initial_states"].copy()
    states[4, 0] = 5e6  # beyond the divergence bound: an integrator failure
    b = run_batch(wheels, t_final=4.0, solver=solver, initial_states=states)
    assert b.tracking_threshold == TRACKING_THRESHOLD and b.verdict.dtype.kind == "i"
    for i in range(b.n_runs):
        st, pe, settle = RunStatus.from_code(int(b.status[i])), float(b.metrics["final_position_error"][i]), b.metrics["settling_time"][i]
        expected = tracking_verdict(st, pe, settling_time=float(settle), t_final=4.0)
        assert b.verdict[i] == expected.code and b.verdict_of(i) is expected
    assert b.verdict[4] == TrackingVerdict.DIVERGED.code and b.n_failed == 1
    assert b.n_not_converged > 0  # 4 s is too short for some runs
    assert b.n_converged + b.n_not_converged + b.n_failed == b.n_runs
    for i in np.nonzero(b.verdict == TrackingVerdict.NOT_CONVERGED.code)[0]:
        assert b.success[i] and b.messages[i] != RunStatus.SUCCESS.summary and "did not track" in b.messages[i]
    s = b.summary()
    assert (s["n_failed"], s["n_not_converged"], s["n_converged"]) == (1, b.n_not_converged, b.n_converged)
    assert s["tracking_threshold"] == TRACKING_THRESHOLD and s["partial"] is False
    assert b.worst(1)[0] == 4  # the failed run first
    # a looser threshold moves runs from not converged to converged, nothing else changes
    loose = run_batch(wheels, t_final=4.0, solver=solver, initial_states=states, tracking_threshold=10.0)
    assert loose.n_not_converged == 0 and loose.n_failed == 1 and np.array_equal(loose.final_state, b.final_state, equal_nan=True)
    with pytest.raises(InputError, match="tracking_threshold"):
        run_batch(wheels, t_final=1.0, n_runs=1, tracking_threshold=-1.0)
    pd = pytest.importorskip("pandas")
    assert isinstance(b.to_pandas(), pd.DataFrame) and "verdict" in b.to_pandas().columns


def test_chunked_batch_equals_unchunked_and_reports_progress(wheels):
    solver = nonholo.SolverOptions(rtol=1e-7, atol=1e-9)
    kw = perturb(wheels, 23, seed=5, q0=0.3, plant_parameters=0.2, initial_estimates=0.2)
    calls = []
    whole = run_batch(wheels, t_final=3.0, solver=solver, chunk=23, **kw)
    small = run_batch(wheels, t_final=3.0, solver=solver, chunk=4, progress=lambda d, n: calls.append((d, n)), **kw)
    auto = run_batch(wheels, t_final=3.0, solver=solver, **kw)
    assert calls == [(min(4 * k, 23), 23) for k in range(1, 7)]
    assert whole.stats["chunks"] == 1 and small.stats["chunks"] == 6
    for other in (small, auto):
        assert np.array_equal(other.status, whole.status)
        assert np.array_equal(other.final_state, whole.final_state)
        for key, v in whole.metrics.items():
            assert np.array_equal(np.asarray(other.metrics[key]), np.asarray(v), equal_nan=True), key
        assert other.messages == whole.messages
    with pytest.raises(InputError, match="chunk"):
        run_batch(wheels, t_final=1.0, n_runs=2, chunk=0)
    with pytest.raises(InputError, match="progress"):
        run_batch(wheels, t_final=1.0, n_runs=2, progress=3)


def test_interrupted_batch_keeps_finished_runs(wheels):
    solver = nonholo.SolverOptions(rtol=1e-7, atol=1e-9)
    kw = perturb(wheels, 10, seed=2, q0=0.3)
    full = run_batch(wheels, t_final=2.0, solver=solver, **kw)

    def stop_after_two_chunks(done, total):
        if done >= 6:
            raise KeyboardInterrupt

    with pytest.raises(BatchInterrupted) as info:
        run_batch(wheels, t_final=2.0, solver=solver, chunk=3, progress=stop_after_two_chunks, **kw)
    assert isinstance(info.value, KeyboardInterrupt)
    part = info.value.result
    assert part.partial and part.n_finished == 6 and part.n_interrupted == 4 and part.n_runs == 10
    assert np.all(part.status[6:] == RunStatus.INTERRUPTED.code) and np.all(part.verdict[6:] == NO_VERDICT)
    assert np.array_equal(part.final_state[:6], full.final_state[:6]) and np.all(np.isnan(part.final_state[6:]))
    assert part.messages[:6] == full.messages[:6] and part.messages[7].startswith(RunStatus.INTERRUPTED.summary)
    assert part.n_failed == 0  # unfinished runs are not failures
    s = part.summary()
    assert s["partial"] is True and s["n_interrupted"] == 4 and s["n_finished"] == 6 and s["failures"] == {}
    assert s["n_converged"] + s["n_not_converged"] == 6


def test_perturbations_that_zero_a_true_parameter_are_refused(wheels):
    with pytest.raises(InputError, match=r"plant_parameters.*0 or inf"):
        perturb(wheels, 50, seed=0, plant_parameters=1000.0)
    with pytest.raises(InputError, match="initial_estimates"):
        perturb(wheels, 50, seed=0, initial_estimates=1e4)
    ok = perturb(wheels, 50, seed=0, plant_parameters=3.0)["plant_parameters"]
    assert np.all(ok > 0) and np.all(np.isfinite(ok))


# ================================================================== mistakes: one line, exit 2, before anything runs
MISTAKES = [
    (["paper", "--t-final", "nan"], "--t-final", "'nan'"),
    (["paper", "--t-final", "inf"], "--t-final", "'inf'"),
    (["paper", "--t-final", "0"], "--t-final", "'0'"),
    (["paper", "--t-final", "-3"], "--t-final", "'-3'"),
    (["paper", "--t-final", "1e13"], "--t-final", "memory"),
    (["car", "--t-final", "1e13"], "--t-final", "memory"),
    (["paper", "--gain", "1,2,3"], "--gain", "'1,2,3'"),
    (["paper", "--rtol", "-1e-6"], "--rtol", "'-1e-6'"),
    (["paper", "--model", "nope"], "--model", "'nope'"),
    (["paper", "--model", "car", "--t-final", "1"], "model", "'car'"),
    (["paper", "--model", "wheeled", "--actuation", "full", "--t-final", "1"], "actuation", "'full'"),
    (["study", "--seed", "-1"], "--seed", "'-1'"),
    (["study", "--runs", "0"], "--runs", "'0'"),
    (["study", "--runs", "-5"], "--runs", "'-5'"),
    (["study", "--runs", "1000000000000"], "--runs", "memory"),
    (["study", "--parameter-std", "-0.1"], "--parameter-std", "'-0.1'"),
    (["study", "--estimate-std", "nan"], "--estimate-std", "'nan'"),
    (["study", "--q0-std", "0.1,-0.2,0.1"], "--q0-std", "'0.1,-0.2,0.1'"),
    (["study", "--q0-std", "0.1,0.2"], "--q0-std", "'0.1,0.2'"),
    (["study", "--parameter-std", "1000"], "parameter_std", "0 or inf"),
]


@pytest.mark.parametrize("argv, option, value", MISTAKES, ids=[" ".join(m[0]) for m in MISTAKES])
def test_mistakes_are_one_line_with_exit_2(argv, option, value, tmp_path, capsys):
    out = tmp_path / "out"
    rc = main([argv[0], "--out", str(out), *argv[1:], *(["--quiet"] if argv[0] != "models" else [])])
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.splitlines() if ln.strip() and not ln.startswith("  compiling")]
    assert rc == 2, cap.err
    assert len(lines) == 1, cap.err
    assert option in lines[0] and value in lines[0], lines[0]
    assert "Traceback" not in cap.err and cap.out == ""
    assert not (out / "metrics.json").exists() and not (out / "batch_runs.csv").exists()


@pytest.mark.parametrize("kind", ["file", "under-file", "empty", "unwritable"])
def test_bad_out_folders_are_refused(kind, tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("x")
    if kind == "file":
        out, what = str(f), "existing file"
    elif kind == "under-file":
        out, what = str(f / "sub" / "dir"), "lies under the file"
    elif kind == "empty":
        out, what = "", "empty"
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        out, what = str(ro / "out"), "cannot write"
        probe = ro / "probe"
        try:
            probe.mkdir()  # root may write anyway: use a place nobody can create folders in
            probe.rmdir()
            out = "/proc/nonholo-cannot-exist/out"
        except OSError:
            pass
    for command in ("paper", "car", "study"):
        rc = main([command, "--out", out, "--quiet"])
        err = capsys.readouterr().err
        assert rc == 2 and "--out" in err and what in err and len(err.strip().splitlines()) == 1, err
    assert f.read_text() == "x"


def test_no_traceback_from_the_console_script(tmp_path, capsys):
    """One mistake through a real ``python -m nonholo`` process (the console script's wiring and exit code), the
    others through the same ``main`` in this process (``python -m nonholo`` is ``sys.exit(main())``)."""
    f = tmp_path / "file"
    f.write_text("")
    r = subprocess.run([sys.executable, "-m", "nonholo", "paper", "--out", str(f)], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    for argv in (["study", "--out", str(tmp_path), "--seed", "-2"], ["bogus"], ["paper"]):
        rc = main(argv)
        err = capsys.readouterr().err
        assert rc == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def test_negative_numbers_as_option_values(tmp_path, capsys):
    rc = main(["paper", "--out", str(tmp_path), "--gain", "-1.1388,-1.5583", "--t-final", "1", "--quiet"])
    assert rc == 0, capsys.readouterr().err
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert np.allclose(np.ravel(m["K"]), [-1.1388, -1.5583]) and m["gain_source"] == "user"
    assert cli._join_negative_values(["--gain", "-1,-2", "--t-final", "-1e3", "--quiet", "-h"]) == [
        "--gain=-1,-2",
        "--t-final=-1e3",
        "--quiet",
        "-h",
    ]


def test_version_and_help_show_defaults(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"nonholo {nonholo.__version__}"
    for command in ("paper", "car", "study"):
        assert main([command, "--help"]) == 0
        text = capsys.readouterr().out
        assert "(default: 20.0)" in " ".join(text.split())
        # every option's help (up to the next option) names its default
        blocks = re.split(r"\n  (?=-)", text.split("options:")[1])[1:]
        assert len(blocks) >= 4
        for block in blocks:
            if block.startswith(("-h", "--out ")):
                continue
            assert "default" in block, (command, block)


def test_model_names_are_accepted(tmp_path, capsys):
    c = quiet_case(model="wheeled-offset")
    assert c.plant.name == "wheeled-offset" and len(c.controller.initial_estimates) == 3
    assert quiet_case(model="wheeled-full").controller.force_controllable
    assert nonholo.car_case(model="car").plant.name == "car"
    rc = main(["paper", "--out", str(tmp_path), "--model", "wheeled-lagrangian", "--t-final", "1", "--quiet"])
    assert rc == 0, capsys.readouterr().err
    assert json.loads((tmp_path / "metrics.json").read_text())["provenance"]  # ran and wrote
    with pytest.raises(InputError, match="does not fit paper_case"):
        quiet_case(model="car")
    with pytest.raises(InputError, match="not a built-in model"):
        quiet_case(model="wheeledd")


@pytest.mark.parametrize(
    "build, key, value",
    [
        ("paper", "m", "0.5"),
        ("paper", "k1", [1]),
        ("paper", "q0", "3,0,0.5"),
        ("paper", "interconnection", "yes"),
        ("paper", "model", 3),
        ("car", "k1", [1]),
        ("car", "speed", None),
        ("car", "T", "0.5"),
    ],
)
def test_wrong_types_name_the_parameter(build, key, value):
    fn = quiet_case if build == "paper" else nonholo.car_case
    with pytest.raises(InputError, match=rf"\b{key}\b") as info:
        fn(**{key: value})
    assert type(value).__name__ in str(info.value)


# ================================================================== progress and interrupts in-process
class _Stream(io.StringIO):
    def __init__(self, tty: bool):
        super().__init__()
        self._tty = tty

    def isatty(self):
        return self._tty


def test_progress_is_live_on_a_terminal_and_few_lines_in_a_log():
    log = _Stream(False)
    p = cli._Progress("simulating", stream=log)
    for k in range(2001):
        p.time(20.0 * k / 2000, 20.0)
    p.time(20.0, 20.0)  # a backend's last report repeats the end
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue() and 9 <= len(lines) <= 12 and lines[-1].endswith("20.00 / 20 s")
    log = _Stream(False)
    p = cli._Progress("running", stream=log)
    for done in range(1, 100_001, 250):
        p.runs(done, 100_000)
    p.runs(100_000, 100_000)
    lines = log.getvalue().splitlines()
    assert 9 <= len(lines) <= 12 and "100,000 / 100,000 runs" in lines[-1]
    tty = _Stream(True)
    p = cli._Progress("simulating", stream=tty)
    p.time(1.0, 20.0)
    p.end_line()
    assert tty.getvalue().startswith("\r  simulating") and tty.getvalue().endswith("\n")
    quiet = _Stream(False)
    cli._Progress("x", quiet=True, stream=quiet).time(1.0, 2.0)
    assert quiet.getvalue() == ""


def test_ctrl_c_in_paper_writes_interrupted_metrics(tmp_path, monkeypatch, capsys):
    import nonholo.studies.paper as paper_study

    def interrupted(out, *, progress, **kw):
        progress.callback(3.5, 20.0)
        raise KeyboardInterrupt

    monkeypatch.setattr(paper_study, "reproduce_paper", interrupted)
    rc = main(["paper", "--out", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 130 and len(err.strip().splitlines()) == 1 and "interrupted" in err and "Traceback" not in err
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["status"] == "interrupted" and m["t_reached"] == 3.5 and math.isclose(m["t_final"], 20.0)

    def before(out, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(paper_study, "reproduce_paper", before)
    other = tmp_path / "other"
    assert main(["paper", "--out", str(other), "--quiet"]) == 130
    assert "before the simulation started" in capsys.readouterr().err and not (other / "metrics.json").exists()


def test_ctrl_c_in_study_keeps_the_finished_runs(tmp_path, monkeypatch, capsys):
    calls = []

    def progress_then_stop(done, total):
        calls.append(done)
        if len(calls) == 2:
            raise KeyboardInterrupt

    orig = cli._Progress.runs
    monkeypatch.setattr(cli._Progress, "runs", lambda self, d, n: (orig(self, d, n), progress_then_stop(d, n)))
    rc = main(["study", "--out", str(tmp_path), "--runs", "5000", "--t-final", "2"])
    err = capsys.readouterr().err
    assert rc == 130 and "Traceback" not in err and "interrupted after" in err
    summary = json.loads((tmp_path / "batch_summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["partial"] is True and summary["n_finished"] == calls[-1]
    rows = (tmp_path / "batch_runs.csv").read_text().splitlines()
    assert len(rows) == calls[-1] + 1 < 5001
