"""``--require-convergence`` (issue 25, item 7): exit 3 when a completed run, or any run of a sweep, study or
comparison, did not converge; exit 0 when it did; the outputs are written either way."""

from __future__ import annotations

import json

import pytest

from nonholo.cli.convergence import EXIT_NOT_CONVERGED, batch_not_converged, case_not_converged, compare_not_converged
from nonholo.cli.main import build_parser, main

pytest.importorskip("pyarrow", reason="the sweep and study commands need the extra nonholo[cluster]")

SWEEP = """
name = "tiny"
[simulation]
t_final = {t_final}
rtol = 1e-6
atol = 1e-9
[sweep]
samples = 3
seed = 5
envelope_runs = 0
[sweep.vary]
"plant.m" = {{ uniform = [0.8, 1.2], relative = true }}
"""


def test_every_command_that_runs_takes_the_option():
    parser = build_parser()
    for argv in (
        ["paper", "--out", "x"],
        ["car", "--out", "x"],
        ["run", "paper", "--out", "x"],
        ["sweep", "s.toml", "--out", "x"],
        ["study", "--out", "x"],
        ["compare", "paper", "--out", "x"],
    ):
        assert parser.parse_args([*argv, "--require-convergence"]).require_convergence is True, argv
        assert parser.parse_args(argv).require_convergence is False, argv
    assert EXIT_NOT_CONVERGED == 3


def test_the_reasons_name_what_did_not_converge():
    m = {"converged": False, "tracking_status": "not_converged", "tracking_threshold": 0.02, "convergence_window": 5.0}
    assert "over the final 5 s" in case_not_converged({**m, "final_position_error": 0.18})
    assert case_not_converged({**m, "converged": True}) is None
    assert batch_not_converged({"n_runs": 4, "n_converged": 4}) is None
    assert "1 of 4 runs" in batch_not_converged({"n_runs": 4, "n_converged": 3, "n_not_converged": 1, "n_failed": 0})
    assert batch_not_converged({"n_runs": 0, "n_converged": 0}) is not None  # nothing ran: nothing converged
    rows = [{"controller": "paper", "converged": True}, {"controller": "fukao", "converged": False}]
    assert compare_not_converged(rows) == "did not converge: fukao"
    robust = [{"controller": "paper", "converged_share": 0.75}]
    assert "paper (25 %" in compare_not_converged(rows[:1], robust)
    assert compare_not_converged(rows[:1]) is None


def test_run_exits_3_when_not_converged_and_0_without_the_option(tmp_path, capsys):
    short = ["run", "paper", "--t-final", "2", "--backend", "compiled", "--quiet"]
    assert main([*short, "--out", str(tmp_path / "a")]) == 0
    capsys.readouterr()
    assert main([*short, "--out", str(tmp_path / "b"), "--require-convergence"]) == EXIT_NOT_CONVERGED
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("nonholo run: not converged (--require-convergence)") and "0.02 m" in err[0]
    metrics = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert metrics["converged"] is False and (tmp_path / "b" / "report.html").is_file()  # outputs written all the same


def test_paper_exits_0_with_the_option_when_converged(tmp_path):
    assert main(["paper", "--out", str(tmp_path), "--backend", "compiled", "--require-convergence", "--quiet"]) == 0
    assert json.loads((tmp_path / "metrics.json").read_text())["converged"] is True


def test_paper_and_car_exit_3_when_not_converged(tmp_path, capsys):
    assert main(["paper", "--out", str(tmp_path / "p"), "--t-final", "2", "--backend", "compiled", "--require-convergence", "--quiet"]) == 3
    assert main(["car", "--out", str(tmp_path / "c"), "--t-final", "1", "--require-convergence", "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "nonholo paper: not converged" in err and "nonholo car: not converged" in err


def test_sweep_exits_3_when_any_run_did_not_converge(tmp_path, capsys):
    short, long = tmp_path / "short.toml", tmp_path / "long.toml"
    short.write_text(SWEEP.format(t_final=1.0))
    long.write_text(SWEEP.format(t_final=20.0))
    common = ["--quiet", "--no-figures", "--require-convergence"]
    assert main(["sweep", str(short), "--out", str(tmp_path / "s"), *common]) == 3
    assert "of 3 runs did not converge" in capsys.readouterr().err
    assert main(["sweep", str(long), "--out", str(tmp_path / "l"), *common]) == 0
    assert json.loads((tmp_path / "l" / "summary.json").read_text())["n_converged"] == 3


def test_study_and_compare_exit_3_when_a_run_did_not_converge(tmp_path, capsys):
    assert main(["study", "--out", str(tmp_path / "st"), "--runs", "3", "--t-final", "1", "--require-convergence", "--quiet"]) == 3
    assert main(["study", "--out", str(tmp_path / "st2"), "--runs", "3", "--t-final", "1", "--quiet"]) == 0
    rc = main(
        ["compare", "paper", "--out", str(tmp_path / "k"), "--t-final", "2", "--controllers", "paper", "--require-convergence", "--quiet"]
    )
    assert rc == 3
    err = capsys.readouterr().err
    assert "nonholo study: not converged" in err and "nonholo compare: not converged" in err and "paper" in err
