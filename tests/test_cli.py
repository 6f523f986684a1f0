"""The command line: `nonholo paper` writes every promised file and metric."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from nonholo.cli.main import main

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
    assert not list(paper_out.glob(".*"))  # no temporary files left behind


def test_paper_command_reports_bad_input(tmp_path, capsys):
    rc = main(["paper", "--out", str(tmp_path), "--t-final", "-3", "--quiet"])
    assert rc == 2
    assert "t_final" in capsys.readouterr().err


def test_console_script_lists_models():
    out = subprocess.run([sys.executable, "-m", "nonholo", "models"], capture_output=True, text=True, check=True).stdout
    assert "wheeled" in out and "wheeled-full" in out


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


def test_study_command_runs_a_batch(tmp_path):
    rc = main(["study", "--out", str(tmp_path), "--runs", "48", "--t-final", "5", "--seed", "7"])
    assert rc == 0
    summary = json.loads((tmp_path / "batch_summary.json").read_text())
    assert summary["n_runs"] == 48 and summary["n_failed"] == 0
    assert summary["perturbation"]["seed"] == 7
    rows = (tmp_path / "batch_runs.csv").read_text().splitlines()
    assert len(rows) == 49 and rows[0].startswith("run,status,final_position_error")
    # runs differ (perturbed) yet all track: the error shrinks from ~1 m to well below it in 5 s
    errs = [float(r.split(",")[2]) for r in rows[1:]]
    assert len(set(errs)) == 48 and max(errs) < 0.5
    assert (tmp_path / "batch_histograms.png").stat().st_size > 10_000
    assert main(["study", "--out", str(tmp_path), "--runs", "0"]) == 2
