"""A run that failed before its first record keeps and reports what it had: a result with zero rows, whose metrics,
files and summary are written without a traceback (the brief: a failed run keeps and reports what it had)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import nonholo
from nonholo.simulation.executor import PythonExecutor
from nonholo.simulation.options import SolverOptions
from nonholo.simulation.records import build_result
from nonholo.status import RunStatus


@pytest.fixture(scope="module")
def empty():
    case = nonholo.paper_case()
    ex = PythonExecutor(case, nonholo.ForceSensor())
    stats = {"backend": "python", "nfev": 1}
    return build_result(
        case,
        ex,
        np.zeros(0),
        np.zeros(0),
        None,
        RunStatus.NONFINITE,
        "the controller failed at the first sample",
        stats,
        t_final=1.0,
        solver=SolverOptions(),
        sampling=None,
        force_sensor=nonholo.ForceSensor(),
    )


def test_a_result_with_no_records_has_zero_rows_of_every_width(empty):
    n = nonholo.paper_case().plant.n_coords
    assert empty.t.shape == (0,) and empty.q.shape == (0, n) and empty.tau.shape[0] == 0
    assert empty.status == RunStatus.NONFINITE


def test_its_metrics_report_the_failure_and_no_number_for_what_was_not_recorded(empty):
    m = empty.metrics()
    assert m["status"] == str(RunStatus.NONFINITE) and m["converged"] is False and m["tracking_status"] == "diverged"
    assert m["message"] == "the controller failed at the first sample"
    for key in ("final_position_error", "final_heading_error", "peak_torque", "V_final", "lambda_final", "t_final"):
        assert m[key] is None, key
    json.dumps(m, allow_nan=False)  # metrics.json: no NaN, no error


def test_it_is_saved_loaded_and_written_as_csv_with_its_status(empty, tmp_path):
    back = nonholo.load_result(empty.save(tmp_path / "run.npz"))
    assert back.status == RunStatus.NONFINITE and back.t.shape == (0,)
    assert back.metrics()["final_position_error"] is None
    csv = empty.to_csv(tmp_path / "series.csv")
    header = csv.read_text().splitlines()
    assert len(header) == 1 and header[0].startswith("t,")  # the columns, no row
