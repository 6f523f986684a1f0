"""Saving and loading results exactly; units in the CSV schema, the DataFrame and metrics.json."""

from __future__ import annotations

import dataclasses
import json
import sys
import warnings
import zipfile

import numpy as np
import pytest

import nonholo
from nonholo.errors import NonholoError, ResultFileError
from nonholo.results import RESULT_FILE, load_result, schema_path

T_FINAL = 2.0


@pytest.fixture(scope="module")
def paper_result():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        case = nonholo.paper_case(t_final=T_FINAL)
    return nonholo.simulate(case, T_FINAL)


@pytest.fixture(scope="module")
def car_result():
    return nonholo.simulate(nonholo.car_case(t_final=T_FINAL), T_FINAL)


def _assert_identical(a, b):
    assert type(a) is type(b)
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape, f.name
            assert x.tobytes() == y.tobytes(), f"{f.name} differs"  # bit for bit (NaN included)
        else:
            assert x == y, f"{f.name} differs"
            assert type(x) is type(y), f.name


@pytest.mark.parametrize("which", ["paper_result", "car_result"])
def test_save_load_round_trip_is_exact(which, request, tmp_path):
    result = request.getfixturevalue(which)
    path = result.save(tmp_path / "run.npz")
    back = load_result(path)
    _assert_identical(result, back)
    # what plots and animations need is there, with its units
    assert back.names["units"] == result.names["units"] and back.provenance["plant_parameters"] == result.provenance["plant_parameters"]
    assert (
        back.case_summary["K"] == result.case_summary["K"]
        and back.case_summary["true_parameters"] == result.case_summary["true_parameters"]
    )
    assert back.status is result.status and back.verdict is result.verdict
    # the loaded result behaves as the original
    assert json.dumps(back.metrics(), default=str) == json.dumps(result.metrics(), default=str)
    assert list(back.columns()) == list(result.columns())
    # a folder holding result.npz loads too
    (tmp_path / "out").mkdir()
    result.save(tmp_path / "out")
    assert (tmp_path / "out" / RESULT_FILE).is_file()
    _assert_identical(result, nonholo.load_result(tmp_path / "out"))


def test_tuples_nonfinite_numbers_and_arrays_in_metadata_survive(paper_result, tmp_path):
    odd = dataclasses.replace(
        paper_result,
        stats={**paper_result.stats, "nan": float("nan"), "inf": -np.inf, "pair": (1, "a"), "arr": np.arange(3.0), "nested": {"__x__": 1}},
    )
    back = load_result(odd.save(tmp_path / "odd.npz"))
    assert np.isnan(back.stats["nan"]) and back.stats["inf"] == -np.inf and back.stats["pair"] == (1, "a")
    assert back.stats["arr"].tobytes() == np.arange(3.0).tobytes() and back.stats["nested"] == {"__x__": 1}
    from pathlib import Path

    held = nonholo.Conditions(disturbance=nonholo.InputDisturbance(kind="sinusoid", amplitude=(0.1, 0.2), frequency=2.0))
    with_objects = dataclasses.replace(paper_result, provenance={**paper_result.provenance, "held": held, "file": Path("a/b.toml")})
    back = load_result(with_objects.save(tmp_path / "objects.npz"))
    assert back.provenance == with_objects.provenance and isinstance(back.provenance["held"], nonholo.Conditions)
    assert isinstance(back.provenance["file"], Path)
    odd_object = object()
    back = load_result(dataclasses.replace(paper_result, stats={"opaque": odd_object}).save(tmp_path / "opaque.npz"))
    assert back.stats == {"opaque": repr(odd_object)}  # what a file cannot hold is kept as its repr
    with pytest.raises(nonholo.InputError, match="not a SimulationResult"):
        nonholo.results.save_result({"t": 1}, tmp_path / "x.npz")


def test_absent_damaged_or_altered_files_raise_a_clear_error(paper_result, tmp_path):
    with pytest.raises(ResultFileError, match="no result file at"):
        load_result(tmp_path / "missing.npz")
    with pytest.raises(ResultFileError, match=r"folder without result\.npz"):
        load_result(tmp_path)
    path = paper_result.save(tmp_path / "run.npz")
    data = path.read_bytes()
    (tmp_path / "truncated.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(ResultFileError, match=r"not a zip archive .*: it is truncated or not a nonholo result"):
        load_result(tmp_path / "truncated.npz")
    np.savez(tmp_path / "plain.npz", t=np.zeros(3))
    with pytest.raises(ResultFileError, match="not a nonholo result"):
        load_result(tmp_path / "plain.npz")
    # an array replaced by another one of the same shape: caught by its checksum
    with np.load(path) as z:
        members = {k: z[k] for k in z.files}
    members["q"] = members["q"] + 1e-12
    np.savez(tmp_path / "altered.npz", **members)
    with pytest.raises(ResultFileError, match="array 'q' does not match its checksum"):
        load_result(tmp_path / "altered.npz")
    # the error is a package error and a ValueError
    assert issubclass(ResultFileError, NonholoError) and issubclass(ResultFileError, ValueError)
    assert zipfile.is_zipfile(path)


def test_a_file_that_is_not_a_result_says_so_and_what_to_give(paper_result, tmp_path, capsys):
    from nonholo.cli.main import EXIT_USAGE, main

    paper_result.save(tmp_path / RESULT_FILE)
    (tmp_path / "metrics.json").write_text('{"status": "success"}\n')
    for load in (load_result, nonholo.load_result):
        with pytest.raises(ResultFileError) as err:
            load(tmp_path / "metrics.json")
        text = str(err.value)
        assert "metrics.json is not a nonholo result file" in text and "allow_pickle" not in text  # not numpy's advice
        assert f"give {tmp_path / RESULT_FILE} or the folder {tmp_path}" in text  # the result beside it
    # with no result beside it: what a result file is
    (tmp_path / "other").mkdir()
    np.save(tmp_path / "other" / "array.npy", np.zeros(3))
    with pytest.raises(ResultFileError, match=r"array\.npy is not a nonholo result file .*give a result\.npz written by result\.save\(\)"):
        load_result(tmp_path / "other" / "array.npy")
    # nonholo animate DIR/metrics.json: a usage error in one line, with the same advice
    code = main(["animate", str(tmp_path / "metrics.json"), "--out", str(tmp_path / "a.gif")])
    err = capsys.readouterr().err
    assert code == EXIT_USAGE and "is not a nonholo result file" in err and "allow_pickle" not in err and str(tmp_path / RESULT_FILE) in err
    assert not (tmp_path / "a.gif").exists()


def test_to_pandas_without_pandas_names_the_extra(paper_result, monkeypatch):
    from nonholo.errors import InputError, MissingExtraError

    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now raises ImportError
    with pytest.raises(MissingExtraError, match=r"to_pandas\(\) needs pandas.*pip install 'nonholo\[pandas\]'") as err:
        paper_result.to_pandas()
    assert isinstance(err.value, ImportError) and isinstance(err.value, InputError)  # caught as either


def test_csv_schema_and_dataframe_carry_the_units(paper_result, car_result, tmp_path):
    pytest.importorskip("pandas")
    for result, chained in ((paper_result, ("rad", "m", "m")), (car_result, ("m", "1/m", "1", "m"))):
        csv = result.to_csv(tmp_path / "timeseries.csv")
        schema = json.loads(schema_path(csv).read_text())
        header = csv.read_text().splitlines()[0].split(",")
        assert list(schema["columns"]) == header  # one entry per column, in order
        units = {k: v["unit"] for k, v in schema["columns"].items()}
        assert [units[f"y{i + 1}"] for i in range(len(chained))] == list(chained)
        assert units["t"] == "s" and units["x"] == "m" and units["dx"] == "m/s" and units["theta"] == "rad" and units["dtheta"] == "rad/s"
        df = result.to_pandas()
        assert df.attrs["units"] == units and list(df.columns) == header
    car_units = car_result.to_pandas().attrs["units"]
    assert car_units["y1"] == "m" and car_units["y2"] == "1/m"  # car: x1 = x in m, x2 a curvature in 1/m
    assert car_units["f_drive"] == "N" and car_units["tau_steer"] == "N·m" and car_units["m_a_hat"] == "kg·m"
    paper_units = paper_result.to_pandas().attrs["units"]
    assert paper_units["y1"] == "rad" and paper_units["tau_right"] == "N·m" and paper_units["I0_hat"] == "kg·m²"
    assert paper_units["lambda"] == "N" and paper_units["constraint_residual"] == "m/s"


def test_metric_units_cover_the_metrics_with_units(paper_result, car_result):
    for result in (paper_result, car_result):
        units, metrics = result.metric_units(), result.metrics()
        assert set(units) - {"lambda_natural_final", "lambda_error_predicted", "t_reached"} <= set(metrics)
        assert units["final_position_error"] == "m" and units["settling_time"] == "s"
        assert units["estimates"] == list(result.names["units"]["beta"])
    assert car_result.metric_units()["peak_torque"] == ["N", "N·m"]
    assert paper_result.metric_units()["peak_torque"] == "N·m" and paper_result.metric_units()["lambda_final"] == "N"


def test_a_subclass_comes_back_as_itself(paper_result, tmp_path):
    from nonholo.plants.mujoco_result import MujocoResult  # importing it does not import mujoco

    n = paper_result.t.size
    base = {f.name: getattr(paper_result, f.name) for f in dataclasses.fields(paper_result)}
    extra = dict(
        lam_model=np.full((n, 1), -1.0),
        wheel_slip=np.zeros((n, 2)),
        wheel_normal=np.ones((n, 2)),
        wheel_traction=np.zeros((n, 2)),
        lift=np.linspace(0.0, 1e-6, n),
    )
    mj = MujocoResult(**base, **extra)
    back = load_result(mj.save(tmp_path / "mj.npz"))
    _assert_identical(mj, back)
    with np.load(tmp_path / "mj.npz") as z:
        meta = json.loads(z["__metadata__"].tobytes())
    assert meta["class"] == "nonholo.plants.mujoco_result:MujocoResult" and set(extra) <= set(meta["arrays"])
    # its own columns are in the CSV and, with their units, in the schema beside it
    csv = back.to_csv(tmp_path / "timeseries.csv")
    schema = json.loads(schema_path(csv).read_text())["columns"]
    assert list(schema) == csv.read_text().splitlines()[0].split(",")
    assert schema["slip_right"]["unit"] == "m/s" and schema["lambda_model"]["unit"] == "N" and schema["lift"]["unit"] == "m"
    assert back.metric_units()["max_wheel_slip"] == "m/s"
