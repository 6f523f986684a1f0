"""nonholo tune of an electric drive (issue 22, item 2): the current loop's K_i and T_f from the scenario's [drive]
table, searched, written back into tuned.toml, and reproduced by nonholo run."""

from __future__ import annotations

import json
import tomllib
import warnings

import numpy as np
import pytest

from nonholo.cli.main import main
from nonholo.controllers.current import reference_gain_bound
from nonholo.controllers.tuning import tuned_controller, tuning_space
from nonholo.errors import InputError
from nonholo.scenarios import find_scenario, load_scenario

_TUNE = (
    '[tune]\nparameters = ["current_gain", "filter_time_constant"]\n'
    "[tune.bounds]\ncurrent_gain = [2.5, 10.0]\nfilter_time_constant = [5e-4, 2e-3]\n"  # T_f past 2 ms: the draws do not converge in 10 s
)


def _electric(tmp_path, drive: str = "", tune: str = _TUNE):
    text = find_scenario("paper").read_text().replace("t_final = 20.0", "t_final = 10.0").replace('name = "paper"', 'name = "elec"', 1)
    path = tmp_path / "elec.toml"
    path.write_text(f'{text}\n[drive]\nkind = "electric"\n{drive}\n{tune}')
    return path


def _load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_scenario(path)


def test_the_drive_table_sets_the_current_loop_and_its_space(tmp_path):
    sc = _load(_electric(tmp_path, "current_gain = 7.5\ncurrent_filter = 0.0015\nvoltage_limit = 24.0\n"))
    loop = sc.case.controller.current_loop
    assert loop.gains(2).tolist() == [7.5, 7.5] and loop.filter_time(2) == 0.0015 and loop.voltage_limit == (24.0,)
    space = {p.name: p for p in tuning_space(sc.case.controller, sc.case.assumption)}
    assert space["current_gain"].low == pytest.approx(0.75, rel=1e-12) and space["current_gain"].high == pytest.approx(75.0, rel=1e-12)
    assert space["filter_time_constant"].low == pytest.approx(1.5e-4, rel=1e-12)
    tuned = tuned_controller(sc.case.controller, {"current_gain": 9.0, "filter_time_constant": 1e-3})
    assert tuned.current_loop.gains(2).tolist() == [9.0, 9.0] and tuned.current_loop.filter_time(2) == 1e-3
    c = sc.case.controller
    bound = reference_gain_bound(c.model, c.transform, c.reference, c.gains.damping, loop)
    with pytest.raises(InputError, match="not above"):  # under the bound of docs/electric.md §4: refused, the trial fails
        tuned_controller(c, {"current_gain": 0.99 * bound})


def test_a_torque_drive_with_current_options_is_refused(tmp_path, capsys):
    path = _electric(tmp_path, "current_gain = 7.5\n", tune="")
    path.write_text(path.read_text().replace('kind = "electric"', 'kind = "torque"'))
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "drive.kind" in err and '[drive].kind = "electric"' in err and "Traceback" not in err


def test_tuning_an_electric_scenario_changes_the_current_loop_and_tuned_toml_reruns(tmp_path):
    path = _electric(tmp_path)
    sc = _load(path)
    loop = sc.case.controller.current_loop
    out = tmp_path / "out"
    assert main(["tune", str(path), "--out", str(out), "--trials", "6", "--draws", "3", "--seed", "1", "--quiet"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    best = m["best_params"]
    assert set(best) == {"current_gain", "filter_time_constant"}
    assert best["current_gain"] != pytest.approx(float(loop.gains(2)[0]), rel=1e-6)
    assert best["filter_time_constant"] != pytest.approx(loop.filter_time(2), rel=1e-6)
    doc = tomllib.loads((out / "tuned.toml").read_text())
    assert doc["drive"] == {"kind": "electric", "current_gain": best["current_gain"], "current_filter": best["filter_time_constant"]}
    assert main(["run", str(out / "tuned.toml"), "--out", str(tmp_path / "rerun"), "--quiet"]) == 0
    run = json.loads((tmp_path / "rerun" / "metrics.json").read_text())
    for key in ("iae", "peak_torque", "control_energy", "final_position_error"):
        np.testing.assert_allclose(run[key], m["best"]["nominal_run"][key], rtol=1e-9, atol=0)
        np.testing.assert_allclose(run[key], m["best"]["nominal"][key], rtol=1e-6)  # the batch's nominal draw, same run
    rerun = _load(out / "tuned.toml").case.controller.current_loop
    assert rerun.gains(2)[0] == best["current_gain"] and rerun.filter_time(2) == best["filter_time_constant"]
