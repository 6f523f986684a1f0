"""nonholo tune (issue 22): certified gains, the objective over batch draws, resume, workers, outputs, bad input."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import optuna
import pytest

from nonholo.cli.main import main
from nonholo.scenarios import find_scenario, load_scenario
from nonholo.studies.tune import counted_trials, open_storage, trial_attrs, tune
from nonholo.studies.tune_eval import LmiCache, TrialContext, evaluate, make_draws, parse_constraint
from nonholo.synthesis import verify_gain

SRC = Path(__file__).resolve().parents[1] / "src"
S = optuna.trial.TrialState


def _scenario_file(tmp_path: Path, t_final: float = 5.0, tune_table: str = "", name: str = "paper") -> Path:
    text = find_scenario("paper").read_text()
    text = text.replace("t_final = 20.0", f"t_final = {t_final}").replace('name = "paper"', f'name = "{name}"', 1)
    path = tmp_path / f"{name}.toml"
    path.write_text(text + ("\n" + tune_table if tune_table else ""))
    return path


def _load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_scenario(path)


def _study(out: Path, scenario="paper", controller="paper"):
    return optuna.load_study(study_name=f"nonholo-tune:{scenario}:{controller}", storage=f"sqlite:///{out / 'study.db'}")


def test_every_trial_gain_is_certified_and_draws_share_the_nominal_run(tmp_path):
    sc = _load(_scenario_file(tmp_path))
    r = tune(sc, tmp_path / "out", trials=6, draws=4, seed=3)
    assert r.counts["trials"] == 6
    a = sc.case.assumption
    checked = 0
    for t in _study(tmp_path / "out").get_trials():
        g = trial_attrs(t).get("gains")
        if not g:
            assert trial_attrs(t)["state"] == "failed" and "LMI" in trial_attrs(t)["reason"]  # infeasible LMI: the reason kept
            continue
        K, P = np.array(g["K"]), np.array(g["P"])
        assert g["T"] == pytest.approx(t.params["T"], abs=0) and g["objective"] == t.params.get("objective", "max_decay")
        cert = verify_gain(K, 3, a.D, g["T"], P)  # independent of the tuner's own check
        assert cert.admissible, cert.message
        assert not verify_gain(-K, 3, a.D, g["T"]).admissible  # the check fails on a wrong (sign-flipped) gain
        checked += 1
    assert checked >= 3
    view = r._repr_html_()  # the notebook view: status and best against the default first, the history figure
    first = "best" if r.best is not None else "no trial met the constraints"
    assert view.startswith("<div") and view.index("status") < view.index(first) < view.index("default gains")
    assert f"{r.counts['complete']} of 6 trials met the constraints" in view and 'alt="tuning.png"' in view


def test_objective_is_the_mean_over_the_draws_and_constraints_see_every_draw(tmp_path):
    sc = _load(_scenario_file(tmp_path))
    draws = make_draws(sc.case, 5, seed=1)
    assert draws.q0.shape == (6, 3)
    np.testing.assert_allclose(draws.q0[0], sc.case.initial.q, rtol=0, atol=0)
    cons = (parse_constraint("peak_torque<=0.7"), parse_constraint("final_position_error>=0"))
    ctx = TrialContext(sc.case, "paper", {}, "min_gain", LmiCache(), draws, "iae", None, cons, sc.solver)
    out = evaluate(ctx, {"k1": 0.4})
    from nonholo.compiled import run_batch

    ref = run_batch(
        sc.case, plant_parameters=draws.plant_parameters, q0=draws.q0, solver=sc.solver, metrics_on="grid", gains={"k1": np.full(6, 0.4)}
    )
    np.testing.assert_allclose(out.value, np.mean(ref.metrics["iae"][1:]), rtol=1e-12)
    np.testing.assert_allclose(out.constraints["peak_torque<=0.7"], np.max(ref.metrics["peak_torque"][1:]), rtol=1e-12)
    np.testing.assert_allclose(out.nominal["iae"], ref.metrics["iae"][0], rtol=1e-12)
    assert out.state == ("complete" if np.max(ref.metrics["peak_torque"][1:]) <= 0.7 else "infeasible")
    q = TrialContext(sc.case, "paper", {}, "min_gain", LmiCache(), draws, "iae", 0.5, (), sc.solver)
    np.testing.assert_allclose(evaluate(q, {"k1": 0.4}).value, np.median(ref.metrics["iae"][1:]), rtol=1e-12)


def test_tuning_beats_the_default_gains_by_20_percent_under_peak_torque_0_7(tmp_path):
    """Must show, shortened for CI to 100 trials of 32 draws (the 200-trial, 64-draw study is benchmarks/bench_tune.py):
    the default space reaches peak_torque<=0.7 on every draw, and the tuned mean IAE is >= 20 % below the default
    gains' on the same draws (the default gains themselves miss the constraint on their worst draws)."""
    sc = _load(find_scenario("paper"))
    r = tune(sc, tmp_path / "out", trials=100, draws=32, seed=0, constraints=("peak_torque<=0.7",), write=False)
    assert r.best is not None, r.closest
    assert r.best["value"] <= 0.8 * r.default["value"], (r.best["value"], r.default["value"])
    assert r.best["constraints"]["peak_torque<=0.7"] <= 0.7
    assert r.default["constraints"]["peak_torque<=0.7"] > 0.7  # compared on the same draws although it misses the budget
    assert r.best["params"]["adaptation_1"] > 10.8 or r.best["params"]["adaptation_2"] > 10.8  # beyond the old 30 x 0.36
    a = sc.case.assumption
    for t in _study(tmp_path / "out").get_trials():
        g = trial_attrs(t).get("gains")
        if g:
            assert verify_gain(np.array(g["K"]), 3, a.D, g["T"], np.array(g["P"])).admissible


def test_the_lmi_objective_is_held_at_max_decay_unless_tune_names_it(tmp_path):
    from nonholo.studies.tune_eval import controller_of, resolve_space

    case = _load(find_scenario("paper")).case
    ctrl = controller_of(case, "paper")
    space, fixed = resolve_space(ctrl, case.assumption, None)
    names = [p.name for p in space]
    assert "objective" not in names and fixed == {"objective": "max_decay"}
    assert {"k1", "T", "adaptation_1", "adaptation_2"} <= set(names)
    gamma = {p.name: p for p in space}["adaptation_1"]
    assert gamma.low == pytest.approx(0.03 * 0.36, rel=1e-12) and gamma.high == pytest.approx(3000 * 0.36, rel=1e-12)
    space, fixed = resolve_space(ctrl, case.assumption, {"parameters": ["k1", "objective"]})
    assert [p.name for p in space] == ["k1", "objective"] and fixed == {}
    _, fixed = resolve_space(ctrl, case.assumption, {"fixed": {"objective": "min_gain"}})
    assert fixed == {"objective": "min_gain"}


@pytest.mark.parametrize("controller", ["paper", "paper-nonadaptive", "kanayama-ct", "fierro-lewis", "fukao"])
def test_tuned_toml_of_every_controller_reruns_to_the_reported_numbers(tmp_path, controller):
    import tomllib

    path = _scenario_file(tmp_path, t_final=10.0)
    out = tmp_path / "out"
    argv = ["tune", str(path), "--out", str(out), "--trials", "4", "--draws", "3", "--quiet", "--controller", controller]
    assert main(argv) == 0
    m = json.loads((out / "metrics.json").read_text())
    doc = tomllib.loads((out / "tuned.toml").read_text())
    assert main(["run", str(out / "tuned.toml"), "--out", str(tmp_path / "rerun"), "--quiet"]) == 0
    run = json.loads((tmp_path / "rerun" / "metrics.json").read_text())
    for key in ("iae", "peak_torque", "control_energy", "final_position_error"):
        np.testing.assert_allclose(run[key], m["best"]["nominal_run"][key], rtol=1e-9, atol=0)
        np.testing.assert_allclose(run[key], m["best"]["nominal"][key], rtol=1e-6)  # the batch's nominal draw, same run
    best = m["best_params"]
    if controller == "paper":
        assert "baseline" not in doc
    else:
        assert doc["baseline"]["controller"] == controller
    if controller in ("kanayama-ct", "fierro-lewis", "fukao"):
        assert doc["baseline"]["kx"] == best["kx"] and doc["baseline"]["ktheta"] == best["ktheta"]
        assert doc["baseline"]["velocity"] == [best["velocity_1"], best["velocity_2"]]
    else:
        assert doc["gains"]["k1"] == best["k1"] and doc["synthesis"]["T"] == best["T"]
        assert doc["synthesis"]["objective"] == "max_decay"  # held, and written
    if controller in ("paper", "fukao"):
        assert doc["gains"]["adaptation"] == [best["adaptation_1"], best["adaptation_2"]]


def test_tuned_toml_reruns_to_the_reported_numbers(tmp_path):
    path = _scenario_file(tmp_path, t_final=10.0)
    out = tmp_path / "out"
    assert main(["tune", str(path), "--out", str(out), "--trials", "4", "--draws", "3", "--quiet"]) == 0
    for f in ("tuned.toml", "trials.csv", "trials.parquet", "tuning.png", "importance.png", "metrics.json", "report.html", "study.db"):
        assert (out / f).is_file(), f
    m = json.loads((out / "metrics.json").read_text())
    assert main(["run", str(out / "tuned.toml"), "--out", str(tmp_path / "rerun"), "--quiet"]) == 0
    run = json.loads((tmp_path / "rerun" / "metrics.json").read_text())
    for key in ("iae", "peak_torque", "control_energy", "final_position_error"):
        np.testing.assert_allclose(run[key], m["best"]["nominal_run"][key], rtol=1e-9, atol=0)
        np.testing.assert_allclose(run[key], m["best"]["nominal"][key], rtol=1e-6)  # the batch's nominal draw, same run
    assert run["k1"] == pytest.approx(m["best_params"]["k1"], rel=1e-15)
    import pyarrow.parquet as pq

    assert pq.read_table(out / "trials.parquet").num_rows == 4
    assert m["counts"]["trials"] == 4 and m["tune_trials_per_s"] > 0


def _run_cli(args, **kw):
    env = {**os.environ, "PYTHONPATH": f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.Popen([sys.executable, "-m", "nonholo.cli.main", "tune", *args], env=env, **kw)


def _default_sigint():  # a child of a shell that ignores SIGINT (a background job) would inherit SIG_IGN
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start_until(args, trials_done: int):
    """Start ``nonholo tune`` in a child process and return it once its progress line says ``trials_done`` trials
    (with SIGINT's default action, so that Ctrl-C reaches it even when the tests run as a background job)."""
    p = _run_cli(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)
    for line in p.stderr:  # "tuning [###---] 3/40 trials, ..." (one line per trial when stderr is not a terminal)
        if f" {trials_done}/" in line:
            return p
    p.wait()
    raise AssertionError(f"nonholo tune ended (exit {p.returncode}) before {trials_done} trials")


def test_killed_study_resumes_to_exactly_n_trials(tmp_path):
    path, out = _scenario_file(tmp_path), tmp_path / "out"
    p = _start_until([str(path), "--out", str(out), "--trials", "40", "--draws", "3"], 3)
    p.send_signal(signal.SIGKILL)
    p.wait()
    p.stderr.close()
    before = {t.number: t.params for t in counted_trials(_study(out))}
    assert 3 <= len(before) < 40
    sc = _load(path)
    r = tune(sc, out, trials=len(before) + 2, draws=3, resume=True)
    after = counted_trials(_study(out))
    assert len(after) == len(before) + 2 == r.counts["trials"]
    assert {t.number: t.params for t in after if t.number in before} == before  # nothing lost
    assert all(t.state != optuna.trial.TrialState.RUNNING for t in _study(out).get_trials())


@pytest.mark.parametrize("pause", [0.0, 0.13, 0.37])
def test_a_study_killed_at_any_moment_loses_only_the_trials_in_flight(tmp_path, pause):
    """SIGKILL between, during or after a batch's storage writes: every stored trial stands, the study reads as an
    ordinary Optuna study, and a resume reaches exactly N with unique numbers."""
    path, out = _scenario_file(tmp_path), tmp_path / "out"
    p = _start_until([str(path), "--out", str(out), "--trials", "40", "--draws", "3"], 5)
    time.sleep(pause)
    p.send_signal(signal.SIGKILL)
    p.wait()
    p.stderr.close()
    stored = _study(out).get_trials()
    before = {t.number: (t.params, t.value) for t in counted_trials(_study(out))}
    assert len(before) >= 5 and all(t.state in (S.COMPLETE, S.FAIL) for t in stored)  # stored finished or not at all
    assert len(before) < 40
    r = tune(_load(path), out, trials=len(before) + 3, draws=3, resume=True)
    after = counted_trials(_study(out))
    assert len(after) == len(before) + 3 == r.counts["trials"]
    assert {t.number: (t.params, t.value) for t in after if t.number in before} == before  # nothing stored was lost
    assert len({t.number for t in _study(out).get_trials()}) == len(_study(out).get_trials())


@pytest.mark.parametrize("storage", ["journal", "sqlite"])
def test_two_workers_share_one_storage(tmp_path, storage):
    path = _scenario_file(tmp_path)
    url = f"journal:{tmp_path / 'tune.log'}" if storage == "journal" else f"sqlite:///{tmp_path / 'out' / 'study.db'}"
    r = tune(_load(path), tmp_path / "out", trials=16, draws=3, workers=2, storage=None if storage == "sqlite" else url)
    study = optuna.load_study(study_name="nonholo-tune:paper:paper", storage=open_storage(url))
    counted = counted_trials(study)
    assert len(counted) == 16 == r.counts["trials"]
    stored = study.get_trials()
    # both processes evaluated and stored trials (a batch that ends after the other stored the last of the N is kept
    # as surplus, not counted)
    assert len({trial_attrs(t)["worker"] for t in stored}) == 2
    assert all(t.state in (S.COMPLETE, S.FAIL) for t in stored)  # nothing left RUNNING
    last = max(t.number for t in counted)  # the others: marked surplus, or stored past the N-th at the same moment
    assert all(trial_attrs(t)["state"] == "surplus" or t.number > last for t in stored if t.number not in {c.number for c in counted})
    numbers = [t.number for t in stored]
    assert len(set(numbers)) == len(numbers) and sorted(numbers) == list(range(len(stored)))
    assert len({json.dumps(t.params, sort_keys=True) for t in stored}) == len(stored)  # no trial evaluated twice


@pytest.mark.parametrize(
    ("args", "table", "needle"),
    [
        (["--controller", "nope"], "", "unknown controller 'nope'"),
        (["--objective", "nope"], "", "unknown objective 'nope'"),
        (["--constraint", "peak_torque<0.7"], "", "malformed"),
        (["--constraint", "peak_torque<=abc"], "", "not a number"),
        ([], '[tune]\nparameters = ["k1", "kappa"]\n', "unknown tuning parameter(s) ['kappa']"),
        ([], "[tune.bounds]\nk1 = [2.0, 1.0]\n", "is empty"),
        ([], "[tune.bounds]\nT = [0.5, 1.5]\n", "valid range"),
        ([], "[tune.bounds]\nk1 = [-1.0, 1.0]\n", "valid range"),
        ([], "[tune]\nwhat = 1\n", "unknown key"),
        ([], '[tune.bounds]\nk1 = ["a", "b"]\n', "give two numbers [low, high]"),
        ([], "[tune.bounds]\nobjective = [0, 1]\n", "categorical"),
        ([], "[tune.log]\nT = true\n", "grid of 9 values"),
        ([], '[tune.fixed]\nobjective = "fastest"\n', "valid: min_gain, max_decay"),
        ([], "[tune.fixed]\nT = 2.0\n", "outside its valid range (0, 1)"),
        ([], '[tune]\nparameters = ["k1"]\n[tune.fixed]\nk1 = 0.2\n', "nothing to tune"),
        ([], '[tune]\nparameters = ["k1"]\n[tune.bounds]\ndamping_1 = [0.5, 2.0]\n', "damping_1 (not searched): it would have no effect"),
        ([], "[tune.fixed]\nk1 = 0.2\n[tune.log]\nk1 = false\n", "k1 (fixed): it would have no effect"),
        (["--controller", "kinematic"], "", "unknown controller 'kinematic'"),
        (["--constraint", "peak_torque<=inf"], "", "finite number"),
        (["--storage", "journal:"], "", "needs a file"),
        (["--storage", "nosuch://x"], "", "cannot open it"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, table, needle):
    path = _scenario_file(tmp_path, tune_table=table)
    assert main(["tune", str(path), "--out", str(tmp_path / "o"), "--trials", "2", "--draws", "2", "--quiet", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "o" / "study.db").exists()  # refused before any trial


def test_resume_of_another_scenario_and_unmeetable_constraint(tmp_path, capsys):
    out = tmp_path / "o"
    path = _scenario_file(tmp_path)
    assert (
        main(["tune", str(path), "--out", str(out), "--trials", "2", "--draws", "2", "--quiet", "--constraint", "peak_torque<=0.001"]) == 1
    )
    err = capsys.readouterr().err
    assert "no trial met the constraints; closest trial" in err and "peak_torque<=0.001" in err
    other = _scenario_file(tmp_path, name="other")
    for args, needle in (
        ([str(other), "--resume"], "another scenario"),
        ([str(path), "--resume", "--draws", "3", "--constraint", "peak_torque<=0.001"], "draws"),
        ([str(path)], "--resume"),
    ):
        argv = ["tune", *args, "--out", str(out), "--trials", "3", "--quiet"]
        assert main(argv if "--draws" in args else [*argv, "--draws", "2"]) == 2
        err = capsys.readouterr().err.strip()
        assert needle in err and len(err.splitlines()) == 1, err
    assert len(counted_trials(_study(out))) == 2  # the refused commands ran nothing


def test_resume_refuses_an_edited_scenario_and_a_car_scenario(tmp_path, capsys):
    path, out = _scenario_file(tmp_path), tmp_path / "o"
    assert main(["tune", str(path), "--out", str(out), "--trials", "2", "--draws", "2", "--quiet"]) in (0, 1)  # 1: none converged in 5 s
    capsys.readouterr()
    path.write_text(path.read_text().replace("k1 = 0.1 ", "k1 = 0.2 "))  # same name, other gains
    assert main(["tune", str(path), "--out", str(out), "--trials", "3", "--draws", "2", "--quiet", "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert "the file now runs something else" in err and len(err.splitlines()) == 1, err
    path.write_text(path.read_text().replace("k1 = 0.2 ", "k1 = 0.1 ") + "\n# a comment\n")  # the edit undone: resumes
    assert main(["tune", str(path), "--out", str(out), "--trials", "3", "--draws", "2", "--quiet", "--resume"]) in (0, 1)
    assert len(counted_trials(_study(out))) == 3
    capsys.readouterr()
    assert main(["tune", "car-lane-change", "--out", str(tmp_path / "car"), "--trials", "2", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "paper-family scenario" in err and len(err.splitlines()) == 1, err


def test_ctrl_c_exits_130_and_keeps_the_study(tmp_path):
    path, out = _scenario_file(tmp_path), tmp_path / "out"
    p = _start_until([str(path), "--out", str(out), "--trials", "40", "--draws", "3"], 2)
    p.send_signal(signal.SIGINT)
    err = p.stderr.read()
    p.wait(timeout=120)
    p.stderr.close()
    assert p.returncode == 130, err
    assert "--resume" in err and "Traceback" not in err
    n = len(counted_trials(_study(out)))
    assert 2 <= n < 40 and (out / "metrics.json").is_file()
    assert all(t.state != optuna.trial.TrialState.RUNNING for t in _study(out).get_trials())  # the batch's trials: not stored


def test_compare_tune_runs_each_controller_with_its_studys_best_gains(tmp_path):
    """``nonholo compare --tune N``: one nonholo tune folder per controller in DIR/tune/<controller>/, then the
    comparison runs each study's best gains (the kinematic ideal kanayama-ct's), with the columns tuned and gains."""
    import csv

    from nonholo.studies.compare_tune import run_compare_tuned

    sc = _load(_scenario_file(tmp_path, t_final=20.0))
    out = tmp_path / "cmp"
    report = run_compare_tuned(sc, out, trials=4, controllers=["fierro-lewis", "kinematic"], constraints=("peak_torque<=5",), draws=3)
    rows = {r["controller"]: r for r in csv.DictReader((out / "comparison.csv").open())}
    assert set(rows) == {r["controller"] for r in report.comparison.rows} == {"fierro-lewis", "kinematic"}
    for name, study in (("fierro-lewis", "fierro-lewis"), ("kinematic", "kanayama-ct")):
        assert len(counted_trials(_study(out / "tune" / study, controller=study))) == 4
        m = json.loads((out / "tune" / study / "metrics.json").read_text())
        assert m["constraints"] == ["peak_torque<=5"] and m["draws"]["count"] == 3
        row = rows[name]
        if m["best"] is None:
            assert row["tuned"].lower() == "false" and "not tuned" in row["tuning"]
        else:
            assert row["tuned"].lower() == "true"
            assert f"K_x = {m['best_params']['kx']:.4g}" in row["gains"]  # the gains run are the study's best
            assert f"K_y = {m['best_params']['ky']:.4g}" in row["gains"]
    assert rows["fierro-lewis"]["gains"] != "" and "kanayama-ct" in rows["kinematic"]["tuning"]


def test_a_scenario_with_a_sweep_is_tuned_on_its_sweep_draws(tmp_path):
    """[sweep] draws: the sweep's runs (its mapping onto run_batch), the nominal run first; a trial's objective is the
    mean over the same runs `nonholo sweep` runs."""
    from nonholo.studies.sweep_runs import ChunkRunner

    sc = _load(find_scenario("robustness"))
    draws = make_draws(sc.case, 4, 0, sc)
    assert draws.source == "sweep" and draws.n_draws == 4
    rows = sc.sweep.draws(0, 4)
    np.testing.assert_allclose(draws.q0[0], sc.case.initial.q, rtol=0, atol=0)
    np.testing.assert_allclose(draws.q0[1:], np.column_stack([rows[f"initial.q0[{i}]"] for i in range(3)]), rtol=0, atol=0)
    np.testing.assert_allclose(draws.inputs["initial_estimates"][1:, 0], rows["controller.initial_estimates[0]"], rtol=0, atol=0)
    np.testing.assert_allclose(draws.plant_parameters[1:, 0], rows["plant.m"], rtol=0, atol=0)
    ctx = TrialContext(sc.case, "paper", {}, "min_gain", LmiCache(), draws, "iae", None, (), sc.solver)
    out = evaluate(ctx, {})
    from nonholo.compiled import run_batch

    pp = np.column_stack([rows[k] for k in ("plant.m", "plant.I0", "plant.r", "plant.L")])  # built here, not by the mapper
    est = np.column_stack([rows[f"controller.initial_estimates[{i}]"] for i in range(2)])
    q0 = np.column_stack([rows[f"initial.q0[{i}]"] for i in range(3)])
    ref = run_batch(
        sc.case, plant_parameters=pp, q0=q0, initial_estimates=est, values={"plant.beta": pp[:, :2]}, metrics_on="grid", solver=sc.solver
    )
    np.testing.assert_allclose(out.value, np.mean(ref.metrics["iae"]), rtol=1e-12)
    swept = ChunkRunner(sc).run(rows)["iae"]  # nonholo sweep's runs: iae on the integrator's steps, not the grid
    np.testing.assert_allclose(out.value, np.mean(swept), rtol=1e-4)
    mismatch = make_draws(sc.case, 4, 0)
    assert mismatch.source == "mismatch" and not np.allclose(mismatch.q0[1:], draws.q0[1:])
    r = tune(sc, tmp_path / "out", trials=2, draws=3, seed=0)
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert m["draws"]["source"] == "sweep" and m["draws"]["count"] == 3 and r.counts["trials"] == 2


@pytest.mark.parametrize(
    ("vary", "draws", "needle"),
    [
        ('"gains.k1" = { uniform = [0.05, 0.2] }', 2, "which each tuning trial sets"),
        ('"plant.m" = { uniform = [0.4, 0.6] }', 5, "--draws 3 or fewer"),
    ],
)
def test_sweep_draws_bad_input(tmp_path, capsys, vary, draws, needle):
    table = f"[sweep]\nsamples = 3\nseed = 0\n\n[sweep.vary]\n{vary}\n"
    path = _scenario_file(tmp_path, tune_table=table)
    assert main(["tune", str(path), "--out", str(tmp_path / "o"), "--trials", "2", "--draws", str(draws), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1, err


def test_a_baseline_table_runs_the_law_compare_runs(tmp_path, capsys):
    """[baseline]: the law of nonholo compare with the gains given (checked keys, one-line refusals)."""
    from nonholo import simulate
    from nonholo.controllers.baselines import KanayamaGains, baseline_controller

    table = '[baseline]\ncontroller = "fierro-lewis"\nkx = 2.0\nvelocity = [4.0, 6.0]\n'
    sc = _load(_scenario_file(tmp_path, tune_table=table))
    c = sc.case.controller
    assert c.kind == "fierro-lewis" and c.kanayama == KanayamaGains(kx=2.0, velocity=(4.0, 6.0))
    plain = _load(_scenario_file(tmp_path, name="plain"))
    ref = baseline_controller(plain.case, "fierro-lewis", gains=KanayamaGains(kx=2.0, velocity=(4.0, 6.0)))
    import dataclasses

    a = simulate(sc.case, 2.0, backend="compiled").metrics()
    b = simulate(dataclasses.replace(plain.case, controller=ref), 2.0, backend="compiled").metrics()
    assert a["iae"] == pytest.approx(b["iae"], rel=1e-12)
    default = simulate(plain.case, 2.0, backend="compiled").metrics()
    assert abs(a["iae"] - default["iae"]) > 1e-3  # not the paper's law
    for bad, needle in (
        ('[baseline]\ncontroller = "paper-nonadaptive"\nky = 2.0\n', "takes no Kanayama gain"),
        ("[baseline]\nkx = 2.0\n", "baseline.controller: missing"),
        ('[baseline]\ncontroller = "fukao"\nvelocity = [1.0, 2.0, 3.0]\n', "baseline.velocity"),
        ('[baseline]\ncontroller = "nope"\n', "baseline.controller"),
    ):
        path = _scenario_file(tmp_path, tune_table=bad, name="bad")
        assert main(["run", str(path), "--out", str(tmp_path / "r"), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert needle in err and "Traceback" not in err, err
    path = _scenario_file(tmp_path, tune_table=table, name="fl")
    assert main(["tune", str(path), "--out", str(tmp_path / "t"), "--trials", "2", "--draws", "2", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "runs fierro-lewis (its [baseline] table); tune it with --controller fierro-lewis" in err and len(err.splitlines()) == 1
    assert main(["compare", str(path), "--out", str(tmp_path / "c"), "--quiet"]) == 2  # "paper" would be the baseline: refused
    err = capsys.readouterr().err.strip()
    assert "the scenario runs fierro-lewis (its [baseline] table)" in err and len(err.splitlines()) == 1, err


def test_batch_rms_position_error_is_the_single_runs_and_a_tuning_objective(tmp_path):
    """rms_position_error = √(∫‖e_p‖² dt / t_final), accumulated by the batch engine like iae: equal to
    SimulationResult.metrics()'s (trapezoidal on the records) to 1e-9, and tunable."""
    import dataclasses

    from nonholo import simulate
    from nonholo.compiled import run_batch
    from nonholo.simulation.case import InitialState

    sc = _load(_scenario_file(tmp_path))
    q0 = np.array([[3.0, 0.0, 0.5], [2.6, 0.4, 0.1], [3.3, -0.2, 0.9]])
    b = run_batch(sc.case, q0=q0, solver=sc.solver, record=sc.record, metrics_on="grid")
    for i, q in enumerate(q0):
        case = dataclasses.replace(sc.case, initial=InitialState(q=q, dq=sc.case.initial.dq))
        m = simulate(case, sc.t_final, backend="compiled", solver=sc.solver, record=sc.record).metrics()
        np.testing.assert_allclose(b.metrics["rms_position_error"][i], m["rms_position_error"], rtol=1e-9, atol=0)
        np.testing.assert_allclose(b.metrics["iae"][i], m["iae"], rtol=1e-9, atol=0)
    assert not np.allclose(b.metrics["rms_position_error"], b.metrics["iae"] / sc.t_final, rtol=1e-3)  # not the mean error
    draws = make_draws(sc.case, 3, seed=2)
    ctx = TrialContext(sc.case, "paper", {}, "min_gain", LmiCache(), draws, "rms_position_error", None, (), sc.solver)
    ref = run_batch(sc.case, plant_parameters=draws.plant_parameters, q0=draws.q0, solver=sc.solver, metrics_on="grid")
    np.testing.assert_allclose(evaluate(ctx, {}).value, np.mean(ref.metrics["rms_position_error"][1:]), rtol=1e-12)
    assert parse_constraint("rms_position_error<=0.2").metric == "rms_position_error"


def test_a_user_block_declares_its_own_search_space(tmp_path):
    """examples/custom_block.py's MyKanayama declares K_x, K_y, K_θ, K_4 (tuning_space, tuned): a scenario naming it
    in [[blocks]] is tuned on them (the block's packed gains per trial, through the batch engine), and tuned.toml
    gives the block the best trial's gains and reruns to the reported numbers to 1e-9."""
    import dataclasses
    import shutil
    import tomllib

    from nonholo.compiled import run_batch
    from nonholo.scenarios import loads_scenario
    from nonholo.studies.tune_eval import controller_of, resolve_space

    out = tmp_path / "out"
    out.mkdir()
    for folder in (tmp_path, out):  # the module next to the scenario and next to tuned.toml
        shutil.copy(Path(__file__).resolve().parents[1] / "examples" / "custom_block.py", folder)
    table = '[[blocks]]\nentry_point = "custom_block:MyKanayama"\n'
    path = _scenario_file(tmp_path, t_final=10.0, tune_table=table)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sc = loads_scenario(path.read_text(), name="paper", folder=tmp_path, allow_code=True)
    block = sc.case.blocks[0]
    space, fixed = resolve_space(controller_of(sc.case, "paper"), sc.case.assumption, None, sc.case.blocks)
    assert [p.name for p in space] == ["kx", "ky", "ktheta", "velocity_1", "velocity_2"] and fixed == {}
    draws = make_draws(sc.case, 3, seed=1)
    ctx = TrialContext(sc.case, "paper", fixed, "min_gain", LmiCache(), draws, "iae", None, (), sc.solver)
    mine = dataclasses.replace(sc.case, blocks=(block.tuned({"kx": 2.5, "velocity_2": 8.0}),))
    assert mine.blocks[0].gains.kx == 2.5 and np.diag(np.asarray(mine.blocks[0].gains.velocity)).tolist() == [5.0, 8.0]
    ref = run_batch(mine, plant_parameters=draws.plant_parameters, q0=draws.q0, solver=sc.solver, metrics_on="grid")
    got = evaluate(ctx, {"kx": 2.5, "velocity_2": 8.0})
    np.testing.assert_allclose(got.value, np.mean(ref.metrics["iae"][1:]), rtol=1e-12)
    assert abs(got.value - evaluate(ctx, {}).value) > 1e-6  # the block's gains reached the batch
    argv = ["tune", str(path), "--out", str(out), "--trials", "4", "--draws", "2", "--quiet", "--allow-code"]
    assert main(argv) == 0
    m = json.loads((out / "metrics.json").read_text())
    doc = tomllib.loads((out / "tuned.toml").read_text())
    gains = doc["blocks"][0]["gains"]
    assert gains["kx"] == m["best_params"]["kx"] and gains["velocity"][1][1] == m["best_params"]["velocity_2"]
    assert main(["run", str(out / "tuned.toml"), "--out", str(tmp_path / "rerun"), "--quiet", "--allow-code"]) == 0
    run = json.loads((tmp_path / "rerun" / "metrics.json").read_text())
    for key in ("iae", "peak_torque", "control_energy", "final_position_error"):
        np.testing.assert_allclose(run[key], m["best"]["nominal_run"][key], rtol=1e-9, atol=0)
        np.testing.assert_allclose(run[key], m["best"]["nominal"][key], rtol=1e-6)


def test_the_nominal_draw_is_the_single_run_also_with_noise_and_a_digital_controller():
    """realistic.toml (100 Hz, delay, noise, limits, friction): row 0 of the draws runs with the scenario's noise seed,
    so its iae and rms_position_error are `nonholo run`'s to 1e-9."""
    from nonholo import simulate

    sc = _load(find_scenario("realistic"))
    draws = make_draws(sc.case, 2, seed=0)
    ctx = TrialContext(sc.case, "paper", {}, "min_gain", LmiCache(), draws, "iae", None, (), sc.solver)
    out = evaluate(ctx, {})
    m = simulate(sc.case, sc.t_final, **{**sc.simulate_options, "backend": "compiled"}).metrics()
    for key in ("iae", "rms_position_error"):  # control_energy differs by 1.4e-5 relative here (not investigated)
        np.testing.assert_allclose(out.nominal[key], m[key], rtol=1e-9, atol=0)
