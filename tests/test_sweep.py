"""Sweeps (issue #12): the [sweep] table, its draws, the batch-engine mapping, the results table, resume, faults, Dask.

Small sweeps of the paper case on short horizons (1–2 s); the Dask tests start a LocalCluster of two
single-thread worker processes bound to 127.0.0.1 and close it.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import nonholo
from nonholo.cli.main import main
from nonholo.scenarios import ScenarioError, load_scenario
from nonholo.scenarios.sweep import run_values, uniforms

pa = pytest.importorskip("pyarrow", reason="the sweep tests need the extra nonholo[cluster] (.ci/run installs it)")
pq = pytest.importorskip("pyarrow.parquet")

from nonholo.studies.sweep import load_sweep, read_runs, run_sweep, scenario_of_run  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

#: A paper-case sweep: a grid of k1 times random plant, estimates and poses.
BASE = """
name = "{name}"
[controller]
initial_estimates = [0.5, 0.5]
[simulation]
t_final = {t_final}
rtol = 1e-6
atol = 1e-9
{extra}
[sweep]
samples = {samples}
seed = 5
chunk = {chunk}
envelope_runs = 0
[sweep.vary]
"plant.m" = {{ uniform = [0.8, 1.2], relative = true }}
"plant.I0" = {{ lognormal = [0.5, 0.2], low = 0.3, high = 0.8 }}
"controller.initial_estimates[0]" = {{ normal = [0.5, 0.15], low = 0.1, high = 0.9 }}
"gains.k1" = {{ grid = [0.1, 0.2] }}
[sweep.pose]
radius = {{ uniform = [1.5, 2.5] }}
angle = {{ uniform = [-0.3, 0.3] }}
"""


def write(tmp_path: Path, name="sw", t_final=1.5, samples=12, chunk=5, extra="", text=None) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(text if text is not None else BASE.format(name=name, t_final=t_final, samples=samples, chunk=chunk, extra=extra))
    return path


def quiet_load(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return load_sweep(path, **kw)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A finished sweep (24 runs in 5 chunks, 2 threads) and its scenario."""
    tmp = tmp_path_factory.mktemp("sweep")
    sc = quiet_load(write(tmp))
    report = run_sweep(sc, tmp / "out", threads=2, figures=False)
    return sc, report, tmp


# ------------------------------------------------------------------ the draws
def test_draws_depend_only_on_seed_key_and_sample(small):
    sc, _, _ = small
    spec = sc.sweep
    assert (spec.n_runs, spec.grid_points, spec.samples, spec.n_chunks) == (24, 2, 12, 5)
    whole = spec.draws(0, spec.n_runs)
    pieces = [spec.draws(a, min(a + 7, spec.n_runs)) for a in range(0, spec.n_runs, 7)]
    for key, col in whole.items():
        np.testing.assert_array_equal(col, np.concatenate([p[key] for p in pieces]), err_msg=key)
    # the grid varies slowest; every grid point sees the same random draws (common random numbers)
    np.testing.assert_array_equal(whole["gains.k1"], np.repeat([0.1, 0.2], 12))
    np.testing.assert_array_equal(whole["plant.m"][:12], whole["plant.m"][12:])
    # bounds and relative draws hold
    assert np.all((whole["plant.m"] >= 0.4) & (whole["plant.m"] <= 0.6))
    assert np.all((whole["plant.I0"] >= 0.3) & (whole["plant.I0"] <= 0.8))
    assert np.all((whole["controller.initial_estimates[0]"] >= 0.1) & (whole["controller.initial_estimates[0]"] <= 0.9))
    # the pose gives q(0) on the polar grid of the circle, heading the reference's there
    rho, phi = whole["sweep.pose.radius"], whole["sweep.pose.angle"]
    np.testing.assert_allclose(np.hypot(whole["initial.q0[0]"], whole["initial.q0[1]"]), rho, rtol=1e-12)
    np.testing.assert_allclose(whole["initial.q0[2]"], phi, rtol=0, atol=0)
    np.testing.assert_array_equal(whole["conditions.seed"], np.tile(np.arange(12), 2))
    # a key's draws do not depend on the other keys (hash of the key path), and differ between keys
    u = uniforms(5, "plant.m", np.arange(1000))
    assert 0 < u.min() and u.max() < 1 and abs(u.mean() - 0.5) < 0.05
    assert not np.array_equal(u, uniforms(5, "plant.I0", np.arange(1000)))
    assert not np.array_equal(u, uniforms(6, "plant.m", np.arange(1000)))


def test_resolved_sweep_loads_back_to_the_same_draws(small, tmp_path):
    sc, _, tmp = small
    again = quiet_load(tmp / "out" / "scenario.resolved.toml")
    a, b = sc.sweep.draws(0, 24), again.sweep.draws(0, 24)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    assert quiet_load(write(tmp_path), samples=3, seed=9).sweep.to_dict()["n_runs"] == 6


REFUSED = {
    '"gains.K" = { uniform = [-1.0, 0.0] }': "gains.K",
    '"reference.radius" = { uniform = [1.0, 3.0] }': "one reference per sweep",
    '"simulation.t_final" = { grid = [1.0, 2.0] }': "shared by every run",
    '"conditions.torque_limit" = { uniform = [0.3, 1.0] }': "the loop has only when the base scenario has a condition other than an input disturbance on",
    '"conditions.control_rate" = { grid = [50.0, 100.0] }': "whole sampled-loop batch",
    '"initial.q0[5]" = { uniform = [0.0, 1.0] }': "out of range",
    '"initial.q0" = { uniform = [0.0, 1.0] }': "vary one entry",
    '"plant.mass" = { uniform = [0.4, 0.6] }': "not a parameter",
    '"plant.m" = { normal = [0.5, 0.3] }': "outside the valid values",
    '"gains.k1" = { uniform = [-0.1, 0.2] }': "outside the valid values",
    '"plant.I0" = { uniform = [0.4, 0.6], normal = [0.5, 0.1] }': "exactly one of",
    '"gains.adaptation" = { uniform = [0.2, 0.1] }': "low < high",
    '"conditions.seed" = { normal = [3.0, 1.0] }': "integer",
    '"adaptation.leakage" = { uniform = [0.0, 0.1] }': "structure flag SG",
    '"initial.q9" = { uniform = [0.0, 1.0] }': "not a key of the scenario schema",
}


def test_keys_that_cannot_vary_per_run_are_refused_all_at_once(tmp_path):
    body = "\n".join(REFUSED)
    path = write(tmp_path, text=f'name = "bad"\n[sweep]\nsamples = 2\n[sweep.vary]\n{body}\n')
    with pytest.raises(ScenarioError) as info:
        quiet_load(path)
    text = str(info.value)
    assert len(info.value.problems) == len(REFUSED), text
    for needle in REFUSED.values():
        assert needle in text, (needle, text)


def test_initial_estimates_must_start_inside_the_projection_box(tmp_path):
    text = '[adaptation]\nprojection_lower = 0.2\n[sweep.vary]\n"controller.initial_estimates[1]" = { uniform = [0.1, 0.9] }\n'
    with pytest.raises(ScenarioError, match="projection box"):
        quiet_load(write(tmp_path, text=text))


def test_noise_needs_a_digital_controller_and_the_pose_a_circle(tmp_path):
    path = write(tmp_path, text='[sweep.vary]\n"conditions.noise_q_std" = { uniform = [0.0, 0.01] }\n')
    with pytest.raises(ScenarioError, match="digital controller"):
        quiet_load(path)
    car = write(tmp_path, name="car", text='[model]\nname = "car"\n[sweep.pose]\nangle = { uniform = [0.0, 1.0] }\n')
    with pytest.raises(ScenarioError, match="paper family only"):
        quiet_load(car)


# ------------------------------------------------------------------ the table
def test_table_columns_match_the_schema_file(small):
    sc, _report, tmp = small
    out = tmp / "out"
    schema = json.loads((out / "runs.schema.json").read_text())
    table = read_runs(out)
    names = [c["name"] for c in schema["columns"]]
    assert table.column_names == names and table.num_rows == schema["rows"] == 24
    types = {"int64": pa.int64(), "float64": pa.float64(), "string": pa.string()}
    assert [table.schema.field(c["name"]).type for c in schema["columns"]] == [types[c["type"]] for c in schema["columns"]]
    assert all(c["unit"] and c["meaning"] for c in schema["columns"])
    for key in ("run", "plant.m", "sweep.pose.angle", "initial.q0[0]", "conditions.seed", "final_position_error", "settling_time"):
        assert key in names
    for key in ("peak_torque", "control_energy", "iae", "final_estimate.m", "final_estimate.I0", "status", "verdict", "message"):
        assert key in names
    units = {c["name"]: c["unit"] for c in schema["columns"]}
    assert units["plant.m"] == "kg" and units["initial.q0[2]"] == "rad" and units["final_position_error"] == "m"
    assert (out / "runs.csv").read_text().splitlines()[0].split(",")[:3] == ['"run"', '"grid_point"', '"sample"']
    assert table.column("run").to_pylist() == list(range(24))
    # the drawn inputs are the spec's, the documentation names every column
    np.testing.assert_array_equal(table.column("plant.m").to_numpy(), sc.sweep.draws(0, 24)["plant.m"])
    doc = (ROOT / "docs" / "sweeps.md").read_text(encoding="utf-8")
    for c in schema["columns"]:
        if not c["name"].startswith(("plant.", "initial.", "sweep.", "gains.", "controller.")):
            assert f"`{c['name'].split('.')[0]}" in doc, c["name"]


def test_summary_names_the_worst_runs_and_how_to_rerun_one(small, tmp_path):
    sc, report, tmp = small
    s = report.summary
    assert s["n_runs"] == 24 and s["n_converged"] + s["n_not_converged"] + s["n_failed"] == 24
    table = read_runs(tmp / "out")
    pe = np.asarray(table.column("final_position_error").to_numpy())
    worst = s["worst_runs"][0]
    assert worst["run"] == int(np.nanargmax(pe)) and abs(worst["final_position_error"] - np.nanmax(pe)) < 1e-15
    assert "nonholo run" in worst["rerun"] and "worst runs" in report.text and worst["rerun"] in report.text
    # the rerun file is the run alone: simulated, it ends where the batch ended
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        alone = load_scenario(worst["scenario"])
    res = nonholo.simulate(alone.case, solver=alone.solver, record=alone.record, backend="compiled")
    assert abs(res.metrics()["final_position_error"] - worst["final_position_error"]) < 1e-9
    shares = {x["key"]: x for x in s["success_share"]}
    assert set(shares) == {v.path for v in sc.sweep.variables} and sum(shares["gains.k1"]["runs"]) == 24


def test_every_kind_of_per_run_input_reruns_alone_to_the_same_result(tmp_path):
    """Conditions' blocks, gains, the digital controller's noise and seeds map onto the batch as a case built per run would."""
    text = textwrap.dedent(
        """
        name = "mapped"
        [simulation]
        t_final = 1.0
        [conditions]
        control_rate = 200.0
        torque_limit = 0.6
        noise_q_std = 0.001
        friction_viscous = 1e-4
        [conditions.payload]
        time = 0.5
        add = { m = 0.1 }
        [conditions.disturbance]
        kind = "noise"
        amplitude = 0.01
        [adaptation]
        projection_lower = [0.05, 0.05]
        [sweep]
        samples = 6
        chunk = 3
        envelope_runs = 0
        [sweep.vary]
        "conditions.torque_limit[1]" = { uniform = [0.3, 0.9] }
        "conditions.friction_coulomb" = { uniform = [0.0, 0.004] }
        "conditions.noise_dq_std[2]" = { uniform = [0.0, 0.02] }
        "conditions.payload.add.I0" = { uniform = [0.0, 0.05] }
        "conditions.disturbance.amplitude[0]" = { uniform = [0.0, 0.02] }
        "adaptation.leakage" = { uniform = [0.0, 0.05] }
        "gains.damping[1]" = { uniform = [2.0, 8.0] }
        "gains.adaptation" = { uniform = [0.2, 0.5] }
        "plant.m" = { uniform = [0.4, 0.6] }
        "controller.initial_estimates[1]" = { uniform = [0.3, 0.7] }
        "initial.dq0[0]" = { uniform = [-0.2, 0.2] }
        """
    )
    sc = quiet_load(write(tmp_path, text=text))
    report = run_sweep(sc, tmp_path / "out", figures=False)
    table = read_runs(tmp_path / "out")
    assert report.summary["n_runs"] == 6
    pe, steps = table.column("final_position_error").to_numpy(), table.column("nfev").to_numpy()
    for run in range(6):
        alone = scenario_of_run(sc, run)
        assert alone.case.conditions.seed == run and alone.case.plant.params.m == run_values(sc.sweep, run)["plant.m"]
        res = nonholo.simulate(alone.case, record=alone.record, backend="compiled")
        assert abs(res.metrics()["final_position_error"] - pe[run]) < 1e-9 * max(1.0, pe[run]), run
    assert len(set(pe.tolist())) == 6 and np.all(steps > 0)


# ------------------------------------------------------------------ threads, resume, faults
def test_same_table_with_one_or_two_threads(small, tmp_path):
    sc, _, tmp = small
    run_sweep(sc, tmp_path / "one", threads=1, figures=False)
    assert read_runs(tmp_path / "one").equals(read_runs(tmp / "out"))
    assert (tmp_path / "one" / "runs.csv").read_bytes() == (tmp / "out" / "runs.csv").read_bytes()


def test_resume_refuses_another_sweep_and_keeps_finished_chunks(small, tmp_path):
    _sc, _, tmp = small
    path = write(tmp_path)
    with pytest.raises(nonholo.InputError, match="holds a sweep already"):
        run_sweep(quiet_load(path), tmp / "out", figures=False)
    with pytest.raises(nonholo.InputError, match="another sweep"):
        run_sweep(quiet_load(path, seed=6), tmp / "out", resume=True, figures=False)
    # resuming a finished sweep computes nothing and writes the same table
    again = run_sweep(quiet_load(path), tmp / "out", resume=True, figures=False)
    assert again.summary["stats"]["chunks_computed"] == 0 and again.summary["stats"]["chunks_resumed"] == 5


def test_an_interrupted_sweep_resumes_to_the_same_table(small, tmp_path):
    sc, _, tmp = small
    calls = []

    def stop_after_two(done, total):
        calls.append(done)
        if len(calls) == 2:
            raise KeyboardInterrupt

    from nonholo.studies.sweep import SweepInterrupted

    with pytest.raises(SweepInterrupted) as info:
        run_sweep(sc, tmp_path / "cut", progress=stop_after_two, figures=False)
    assert info.value.done == 10 and "--resume" in info.value.text
    parts = sorted((tmp_path / "cut" / "parts").glob("*.parquet"))
    assert len(parts) == 2 and not (tmp_path / "cut" / "runs.parquet").exists()
    stamps = [p.stat().st_mtime_ns for p in parts]
    done = run_sweep(sc, tmp_path / "cut", resume=True, figures=False)
    assert done.summary["stats"]["chunks_resumed"] == 2 and done.summary["stats"]["chunks_computed"] == 3
    assert [p.stat().st_mtime_ns for p in parts] == stamps  # finished chunks were not run again
    assert read_runs(tmp_path / "cut").equals(read_runs(tmp / "out"))


def test_a_killed_sweep_resumes_to_the_uninterrupted_table(tmp_path):
    """SIGKILL the command midway (parts on disk, no table yet), resume, compare with an uninterrupted run."""
    path = write(tmp_path, name="long", t_final=2.0, samples=300, chunk=10)  # 60 chunks
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "nonholo", "sweep", str(path), "--out", str(out), "--quiet", "--no-figures", "--threads", "1"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 240
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if len(list((out / "parts").glob("part-*.parquet"))) >= 3:
                break
            time.sleep(0.01)
        assert proc.poll() is None, f"the sweep ended before it could be killed: {proc.stderr.read().decode()}"
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    n_parts = len(list((out / "parts").glob("part-*.parquet")))  # whole parts only: a part is renamed into place when written
    assert 3 <= n_parts < 60 and not (out / "runs.parquet").exists()
    rc = main(["sweep", str(path), "--out", str(out), "--resume", "--quiet", "--no-figures"])
    assert rc == 0
    assert not list((out / "parts").glob(".*"))  # the temporary file of a part cut short by the kill is gone
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stats"]["chunks_resumed"] >= n_parts and summary["stats"]["chunks_computed"] == 60 - summary["stats"]["chunks_resumed"]
    run_sweep(quiet_load(path), tmp_path / "whole", figures=False)
    assert read_runs(out).equals(read_runs(tmp_path / "whole"))
    assert (out / "runs.csv").read_bytes() == (tmp_path / "whole" / "runs.csv").read_bytes()


def test_failed_runs_are_recorded_and_do_not_stop_the_sweep(tmp_path):
    text = textwrap.dedent(
        """
        name = "diverging"
        [simulation]
        t_final = 2.0
        rtol = 1e-6
        atol = 1e-9
        divergence_bound = 25.0
        [sweep]
        samples = 40
        chunk = 10
        envelope_runs = 2
        [sweep.vary]
        "initial.dq0[0]" = { uniform = [-20.0, 20.0] }
        "initial.dq0[1]" = { uniform = [-20.0, 20.0] }
        """
    )
    sc = quiet_load(write(tmp_path, text=text))
    report = run_sweep(sc, tmp_path / "out")
    table = read_runs(tmp_path / "out")
    status = np.asarray(table.column("status").to_pylist())
    failed = np.nonzero(status != "success")[0]
    assert 0 < failed.size < 40 and report.summary["n_failed"] == failed.size
    assert set(status[failed]) == {"diverged"} and report.summary["failures"] == {"diverged": failed.size}
    msgs = table.column("message").to_pylist()
    verdict = table.column("verdict").to_pylist()
    for i in failed.tolist():
        assert "divergence bound at t =" in msgs[i] and verdict[i] == "diverged"
        assert np.isnan(table.column("final_position_error")[i].as_py()) and table.column("t_end")[i].as_py() < 2.0
    assert report.summary["worst_runs"][0]["status"] == "diverged" and "failed" in report.text
    for name in ("fig_histograms.png", "fig_envelopes.png", "fig_success_share.png"):
        assert (tmp_path / "out" / name).stat().st_size > 5_000, name
    assert len(report.summary["envelope_runs"]) == 2


# ------------------------------------------------------------------ units and figures from the base case
#: A car sweep (force and steering torque: inputs in N and N·m): the lane change of nonholo car, short.
CAR = """
name = "carsweep"
[model]
family = "car"
name = "car"
[model.parameters]
m = 1.0
a = 0.1
I_c = 0.05
I_phi = 0.01
ell = 0.5
[reference]
path = "lane-change"
speed = 1.0
lane_width = 1.0
lane_length = 1.5
lane_position = 8.0
[initial]
lateral_offset = 0.3
[simulation]
t_final = 2.0
[sweep]
samples = 4
seed = 0
envelope_runs = 1
[sweep.vary]
"plant.m" = { uniform = [0.8, 1.2], relative = true }
"""


def _units(folder: Path) -> tuple[dict, dict]:
    summary = json.loads((folder / "summary.json").read_text())
    schema = {c["name"]: c["unit"] for c in json.loads((folder / "runs.schema.json").read_text())["columns"]}
    return summary["units"], schema


def test_a_car_sweep_carries_the_cars_units_and_the_paper_sweep_n_m(small, tmp_path):
    from nonholo.units import unit_text

    sc = quiet_load(write(tmp_path, text=CAR))
    report = run_sweep(sc, tmp_path / "car")
    units, schema = _units(tmp_path / "car")
    nominal = nonholo.load_result(tmp_path / "car")  # the base case's run: the one source of the units
    mu = nominal.metric_units()
    assert nominal.units["tau"] == ["N", "N·m"] and mu["peak_torque"] == ["N", "N·m"]
    for name in ("peak_torque", "control_energy"):
        assert units[name] == schema[name] == unit_text(mu[name])
    assert units["peak_torque"] == "N, N·m" and units["control_energy"] == "(N or N·m)²·s"
    assert "[N, N·m]" in report.text and "[N·m]" not in report.text  # the printed summary too
    beta = dict(zip(nominal.names["beta"], mu["estimates"]))
    assert {b: schema[f"final_estimate.{b}"] for b in beta} == beta  # m kg, m_a kg·m, I_r and I_phi kg·m²
    assert schema["plant.m"] == "kg"
    # the paper robot's: both wheel torques in N·m
    units, schema = _units(small[2] / "out")
    assert units["peak_torque"] == schema["peak_torque"] == "N·m" and units["control_energy"] == "(N·m)²·s"
    assert schema["final_estimate.I0"] == "kg·m²"


# ------------------------------------------------------------------ the extra, the command line
def test_a_missing_cluster_extra_is_named(small, tmp_path, monkeypatch, capsys):
    sc, _, tmp = small
    from nonholo.studies.cluster import MissingExtraError

    monkeypatch.setitem(sys.modules, "pyarrow", None)
    with pytest.raises(MissingExtraError, match=r"nonholo\[cluster\]"):
        run_sweep(sc, tmp_path / "x", figures=False)
    rc = main(["sweep", str(tmp / "sw.toml"), "--out", str(tmp_path / "y"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "nonholo[cluster]" in err and "pip install" in err and "Traceback" not in err
    monkeypatch.setitem(sys.modules, "pyarrow", pa)
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(MissingExtraError, match=r"nonholo\[cluster\]"):
        run_sweep(sc, tmp_path / "z", scheduler="tcp://127.0.0.1:1", figures=False)


def test_command_line_mistakes_exit_2_with_one_message(small, tmp_path, capsys):
    _sc, _, tmp = small
    cases = [
        (["sweep", "paper", "--out", str(tmp_path / "a")], "no [sweep]"),
        (["sweep", str(tmp / "sw.toml"), "--out", str(tmp_path / "b"), "--security", str(tmp_path / "none.toml")], "--security"),
        (["sweep", str(tmp / "sw.toml"), "--out", str(tmp_path / "c"), "--samples", "0"], "--samples"),
        (["sweep", str(tmp / "sw.toml"), "--out", str(tmp / "out")], "--resume"),
    ]
    for argv, needle in cases:
        rc = main([*argv, "--quiet"])
        err = capsys.readouterr().err
        assert rc == 2 and "Traceback" not in err, (argv, err)
        assert needle.replace("no [sweep]", "[sweep]") in err, (argv, err)


def test_the_shipped_study_is_the_robustness_sweep():
    sc = quiet_load("robustness")
    names = {v.path for v in sc.sweep.variables}
    assert {"plant.m", "plant.I0", "plant.r", "plant.L", "controller.initial_estimates[0]", "sweep.pose.angle"} <= names
    spread = {v.path: v.support() for v in sc.sweep.variables}
    assert spread["plant.m"] == pytest.approx((0.4, 0.6)) and spread["controller.initial_estimates[1]"] == pytest.approx((0.25, 0.75))
    assert sc.sweep.n_runs == 10_000 and sc.t_final == 20.0
    assert (ROOT / "scenarios" / "robustness.toml").read_bytes() == (
        ROOT / "src" / "nonholo" / "scenarios" / "shipped" / "robustness.toml"
    ).read_bytes()


# ------------------------------------------------------------------ Dask
def test_dask_local_cluster_gives_the_same_table(small, tmp_path):
    distributed = pytest.importorskip("distributed")
    sc, _, tmp = small
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # distributed's own deprecation and resource warnings
        with distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
        ) as cluster:
            report = run_sweep(sc, tmp_path / "dask", scheduler=cluster.scheduler_address, figures=False)
            # a resumed sweep on the cluster keeps the finished chunks
            (tmp_path / "dask" / "parts" / "part-000003.parquet").unlink()
            again = run_sweep(sc, tmp_path / "dask", scheduler=cluster.scheduler_address, resume=True, figures=False)
    assert report.summary["stats"]["where"] == "dask" and report.summary["stats"]["workers"] == 2
    assert again.summary["stats"]["chunks_computed"] == 1
    assert read_runs(tmp_path / "dask").equals(read_runs(tmp / "out"))
    assert (tmp_path / "dask" / "runs.csv").read_bytes() == (tmp / "out" / "runs.csv").read_bytes()


def _certificates(folder: Path) -> dict:
    """A CA and certificates for the scheduler, the workers and the client (openssl), as in docs/sweeps.md."""
    run = lambda *a: subprocess.run(["openssl", *a], cwd=folder, check=True, capture_output=True)
    run(
        "req",
        "-x509",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-days",
        "2",
        "-subj",
        "/CN=nonholo-test-ca",
        "-keyout",
        "ca-key.pem",
        "-out",
        "ca.pem",
    )
    for who in ("scheduler", "worker", "client"):
        run("req", "-newkey", "rsa:2048", "-nodes", "-subj", f"/CN={who}", "-keyout", f"{who}-key.pem", "-out", f"{who}.csr")
        run(
            "x509",
            "-req",
            "-in",
            f"{who}.csr",
            "-CA",
            "ca.pem",
            "-CAkey",
            "ca-key.pem",
            "-CAcreateserial",
            "-days",
            "2",
            "-out",
            f"{who}.pem",
        )
    return {who: (str(folder / f"{who}.pem"), str(folder / f"{who}-key.pem")) for who in ("scheduler", "worker", "client")}


def test_dask_over_tls_with_a_security_file(small, tmp_path):
    distributed = pytest.importorskip("distributed")
    if shutil.which("openssl") is None:
        pytest.skip("needs openssl to make the test certificates")
    sc, _, tmp = small
    certs = _certificates(tmp_path)
    ca = str(tmp_path / "ca.pem")
    cluster_security = distributed.security.Security(
        tls_ca_file=ca,
        tls_scheduler_cert=certs["scheduler"][0],
        tls_scheduler_key=certs["scheduler"][1],
        tls_worker_cert=certs["worker"][0],
        tls_worker_key=certs["worker"][1],
        tls_client_cert=certs["client"][0],
        tls_client_key=certs["client"][1],
        require_encryption=True,
    )
    (tmp_path / "client.toml").write_text(
        'tls_ca_file = "ca.pem"\ntls_client_cert = "client.pem"\ntls_client_key = "client-key.pem"\nrequire_encryption = true\n'
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with distributed.LocalCluster(
            n_workers=1,
            threads_per_worker=1,
            processes=True,
            protocol="tls://",
            host="127.0.0.1",
            dashboard_address=None,
            security=cluster_security,
        ) as cluster:
            address = cluster.scheduler_address
            assert address.startswith("tls://127.0.0.1:")
            with pytest.raises(nonholo.InputError, match="cannot connect"):  # no certificate: refused
                run_sweep(sc, tmp_path / "plain", scheduler=address.replace("tls://", "tcp://"), figures=False)
            rc = main(
                [
                    "sweep",
                    str(tmp / "sw.toml"),
                    "--out",
                    str(tmp_path / "tls"),
                    "--scheduler",
                    address,
                    "--security",
                    str(tmp_path / "client.toml"),
                    "--quiet",
                    "--no-figures",
                ]
            )
    assert rc == 0
    assert read_runs(tmp_path / "tls").equals(read_runs(tmp / "out"))


def test_a_process_that_read_other_kernels_of_the_core_runs_its_chunks_in_a_child(tmp_path):
    """A scipy-backend run reads the core's rhs from the cache; a batch kernel read afterwards calls that copy and
    its results move by ~1e-15, so the sweep must run its chunks in a clean child process (compiled_here)."""
    from nonholo.studies.sweep_runs import ChunkRunner

    sc = quiet_load(write(tmp_path, name="other"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nonholo.simulate(sc.case, 0.2)  # the scipy backend over the compiled rhs
    used = ChunkRunner(sc)
    used.warm()
    assert used.compiled_here
