"""``nonholo compare SCENARIO --tune N`` with --mismatch, --quantile and --workers (issue 22, item 6)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from nonholo.cli.main import main
from nonholo.compiled import run_batch
from nonholo.scenarios import find_scenario, load_scenario
from nonholo.studies.compare_tune import run_compare_tuned
from nonholo.studies.tune import _setup, counted_trials, open_storage, trial_attrs
from nonholo.studies.tune_eval import make_draws, trial_case


def _file(tmp_path, t_final: float = 20.0):
    text = find_scenario("paper").read_text().replace("t_final = 20.0", f"t_final = {t_final}")
    path = tmp_path / "paper.toml"
    path.write_text(text)
    return path


def _load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_scenario(path)


def _metrics(out, controller):
    return json.loads((out / "tune" / controller / "metrics.json").read_text())


def test_mismatch_tunes_on_the_mismatch_draws_and_runs_them_with_the_tuned_gains(tmp_path):
    sc = _load(_file(tmp_path))
    out = tmp_path / "cmp"
    report = run_compare_tuned(sc, out, trials=4, controllers=["fierro-lewis"], constraints=("peak_torque<=5",), mismatch=3, seed=2)
    m = _metrics(out, "fierro-lewis")
    assert m["draws"]["count"] == 3 and m["draws"]["seed"] == 2 and m["draws"]["source"] == "mismatch"
    (row,) = report.robustness
    assert row["controller"] == "fierro-lewis" and row["runs"] == 3 and (out / "comparison_robustness.csv").is_file()
    assert "mismatch study (3 draws, seed 2)" in report.summary and "tuned gains" in report.summary
    # the rows are the study's draws run with the study's best gains (an untuned run would differ)
    draws = make_draws(sc.case, 3, 2)
    ctx, *_ = _setup(sc, "fierro-lewis", "iae", None, ("peak_torque<=5",), 3, 2, None)
    params = m["best_params"] or {}
    case, _ = trial_case(ctx, params)
    b = run_batch(case, plant_parameters=draws.plant_parameters[1:], q0=draws.q0[1:])
    np.testing.assert_allclose(row["_errors"], b.metrics["final_position_error"], rtol=1e-12, atol=0)
    assert row["converged_share"] == pytest.approx(float(b.converged.mean()), abs=0)
    if params:
        untuned = run_batch(ctx.case, plant_parameters=draws.plant_parameters[1:], q0=draws.q0[1:])
        assert not np.allclose(row["_errors"], untuned.metrics["final_position_error"], rtol=1e-6)


def test_quantile_and_workers_reach_every_study(tmp_path):
    sc = _load(_file(tmp_path, t_final=10.0))
    out = tmp_path / "cmp"
    report = run_compare_tuned(sc, out, trials=8, controllers=["kanayama-ct"], quantile=0.5, draws=3, workers=2)
    m = _metrics(out, "kanayama-ct")
    assert m["quantile"] == 0.5 and m["counts"]["trials"] == 8
    assert "0.5-quantile of iae over 3 draws" in report.comparison.rule
    import optuna

    study = optuna.load_study(study_name=m["study_name"], storage=open_storage(m["storage"]))
    trials = counted_trials(study)
    assert len(trials) == 8 and len({t.number for t in trials}) == 8
    # both processes of --workers 2 evaluated and stored trials (a last batch stored after the N is surplus)
    assert len({trial_attrs(t)["worker"] for t in study.get_trials()}) == 2


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--tune", "2", "--mismatch", "4", "--draws", "8"], "give --mismatch 4 alone"),
        (["--quantile", "0.5"], "--quantile sets the tuning of --tune N"),
        (["--workers", "2"], "--workers sets the tuning of --tune N"),
        (["--draws", "8", "--mismatch", "2"], "--draws sets the tuning of --tune N"),
        (["--tune", "2", "--quantile", "1.5"], "not in [0, 1]"),
    ],
)
def test_combinations_that_make_no_sense_are_refused_in_one_line(tmp_path, capsys, args, needle):
    path = _file(tmp_path, t_final=5.0)
    assert main(["compare", str(path), "--out", str(tmp_path / "o"), "--quiet", "--controllers", "paper", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "o" / "tune").exists()


def test_a_sweep_scenario_with_mismatch_is_refused(tmp_path, capsys):
    argv = ["compare", "robustness", "--out", str(tmp_path / "o"), "--quiet", "--controllers", "paper", "--tune", "2", "--mismatch", "3"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "has a [sweep]" in err and "drop --mismatch" in err and len(err.splitlines()) == 1, err
