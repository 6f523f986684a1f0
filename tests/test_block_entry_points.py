"""Blocks named by a Python entry point (issue 21, item 3): scenario files' ``[[blocks]]`` and compared user controllers.

A scenario with ``[[blocks]] entry_point = "custom_block:TorqueBias"`` and ``bias = 0.05`` must run exactly as the
same scenario with the built-in constant input disturbance of 0.05 N·m (and differ from the undisturbed one, so
the block cannot have been ignored); ``nonholo compare --controllers paper,custom_block:MyKanayama --allow-code``
must give the user controller's row of a direct simulation of that block on the scenario's case.  Without
``--allow-code``, with a missing module or class, or with a class that is not a block, the refusal is clear (the
scenario's problem list naming ``blocks[i]``; for compare one line, exit 2) and nothing runs.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import nonholo
from nonholo.cli.main import main
from nonholo.scenarios import ScenarioError, find_scenario, load_scenario, loads_scenario
from nonholo.studies.compare import parse_controllers
from nonholo.studies.compare_blocks import user_case, user_controller_blocks

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TOL = 1e-9
HEAD = 'name = "blk"\nmodel.family = "paper"\n[simulation]\nt_final = 1.0\nbackend = "scipy"\n'
BIAS = HEAD + '[[blocks]]\nentry_point = "custom_block:TorqueBias"\nbias = 0.05\n'


@pytest.fixture(scope="module", autouse=True)
def _custom_block(example):
    """custom_block importable by name for every test (the scenario files name its blocks by entry point)."""
    return example


def _load(text: str, allow_code: bool = True):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return loads_scenario(text, folder=EXAMPLES, allow_code=allow_code)


def _final(scenario) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        r = nonholo.simulate(scenario.case, scenario.t_final, **scenario.simulate_options)
    assert r.status.ok, r.message
    return np.concatenate([r.q[-1], r.dq[-1], r.beta_hat[-1]])


def test_scenario_block_runs_as_the_builtin_disturbance(example):
    mine = _load(BIAS)
    assert mine.case.blocks == (example.TorqueBias(0.05),) and mine.provenance["blocks"] == ["custom_block:TorqueBias"]
    builtin = _load(HEAD + '[conditions.disturbance]\nkind = "constant"\namplitude = 0.05\n')
    plain = _load(HEAD)
    a, b, c = _final(mine), _final(builtin), _final(plain)
    np.testing.assert_allclose(a, b, rtol=0, atol=TOL)
    assert np.max(np.abs(a - c)) > 1e-4  # the bias acts: the comparison cannot pass with the block ignored


def test_resolved_scenario_keeps_its_blocks():
    s = _load(BIAS)
    text = s.to_toml()
    assert "--allow-code" in text.splitlines()[2] and 'entry_point = "custom_block:TorqueBias"' in text
    again = _load(text)
    assert again.case.blocks == s.case.blocks and again.resolved == s.resolved
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        assert s.rebuild().blocks == s.case.blocks  # a rebuilt case (force-gain studies) keeps the blocks


@pytest.mark.parametrize(
    ("blocks", "path", "needle"),
    [
        ('[[blocks]]\nentry_point = "custom_block:Nope"\n', "blocks[0]", "has no 'Nope'; its Block classes: MyKanayama, TorqueBias"),
        ('[[blocks]]\nentry_point = "no_such_module_xyz:A"\n', "blocks[0]", "cannot import the module 'no_such_module_xyz'"),
        ('[[blocks]]\nentry_point = "custom_block:bias_case"\n', "blocks[0]", "is a function, not a block"),
        ('[[blocks]]\nentry_point = "custom_block:TorqueBias"\nbiass = 1.0\n', "blocks[0]", "'biass' is not an option of TorqueBias"),
        ('[[blocks]]\nentry_point = "custom_block"\n', "blocks[0].entry_point", "not module:Class"),
        ("[[blocks]]\nbias = 1.0\n", "blocks[0].entry_point", "missing"),
        ("blocks = 3\n", "blocks", "expected an array of tables"),
    ],
)
def test_bad_scenario_blocks_are_named(blocks, path, needle):
    with pytest.raises(ScenarioError) as info:
        _load(blocks + HEAD if blocks.startswith("blocks =") else HEAD + blocks)  # a top-level key goes before the tables
    (problem,) = info.value.problems
    assert problem.path == path and needle in problem.message, str(info.value)


def test_scenario_blocks_need_allow_code():
    with pytest.raises(ScenarioError) as info:
        _load(BIAS, allow_code=False)
    (problem,) = info.value.problems
    assert problem.path == "blocks[0].entry_point" and "--allow-code" in problem.message


def test_cli_run_refuses_blocks_without_allow_code(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(BIAS)
    (tmp_path / "custom_block.py").write_text((EXAMPLES / "custom_block.py").read_text())
    rc = main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and "blocks[0].entry_point" in err and "--allow-code" in err and "Traceback" not in err


def test_parse_controllers_with_user_blocks(example):
    assert parse_controllers("paper,custom_block:MyKanayama", allow_code=True) == ("paper", "custom_block:MyKanayama")
    with pytest.raises(nonholo.InputError, match="--allow-code"):
        parse_controllers("paper,custom_block:MyKanayama")
    with pytest.raises(nonholo.InputError, match="unknown controller"):
        parse_controllers("paper,lqr", allow_code=True)
    blocks = user_controller_blocks(["paper", "custom_block:MyKanayama"], [EXAMPLES])
    assert blocks == {"custom_block:MyKanayama": example.MyKanayama()}
    with pytest.raises(nonholo.InputError, match="no kernel at the control hook"):
        user_controller_blocks(["custom_block:TorqueBias"], [EXAMPLES])


def test_compare_a_user_controller(example, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(EXAMPLES)  # the user's module is found in the current folder
    rc = main(
        [
            "compare",
            "paper",
            "--controllers",
            "paper,custom_block:MyKanayama",
            "--allow-code",
            "--t-final",
            "2",
            "--out",
            str(tmp_path),
            "--quiet",
        ]
    )
    assert rc == 0, capsys.readouterr().err
    rows = {r["controller"]: r for r in _csv(tmp_path / "comparison.csv")}
    assert set(rows) == {"paper", "custom_block:MyKanayama"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        scenario = load_scenario(find_scenario("paper"), overrides={"simulation.t_final": 2.0})
        direct = nonholo.simulate(user_case(scenario.case, example.MyKanayama()), 2.0, backend="compiled")
    got = float(rows["custom_block:MyKanayama"]["final_position_error"])
    assert abs(got - float(direct.metrics()["final_position_error"])) <= TOL * max(1.0, abs(got))
    assert abs(got - float(rows["paper"]["final_position_error"])) > 1e-6  # a different law: not the paper's row again


@pytest.mark.parametrize(
    ("controllers", "allow", "needle"),
    [
        ("paper,custom_block:MyKanayama", False, "--allow-code"),
        ("paper,custom_block:TorqueBias", True, "no kernel at the control hook"),
        ("paper,custom_blk_xyz:X", True, "cannot import the module 'custom_blk_xyz'"),
        ("paper,custom_block:Missing", True, "has no 'Missing'"),
        ("paper,custom_block:bias_case", True, "not a block"),
    ],
)
def test_compare_refuses_bad_user_controllers(controllers, allow, needle, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(EXAMPLES)
    out = tmp_path / "out"
    argv = ["compare", "paper", "--controllers", controllers, "--out", str(out), "--quiet", *(["--allow-code"] if allow else [])]
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert not out.exists()  # refused before anything ran or was written


def _csv(path: Path) -> list[dict]:
    import csv

    with path.open(encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def test_compare_controllers_takes_user_blocks_by_any_name(example):
    from nonholo.studies.compare import compare_controllers

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        case = load_scenario(find_scenario("paper"), overrides={"simulation.t_final": 1.0}).case
        res = compare_controllers(case, ["paper", "mine"], user={"mine": example.MyKanayama()})
        direct = nonholo.simulate(user_case(case, example.MyKanayama()), 1.0, backend="compiled")
    rows = {r["controller"]: r for r in res.rows}
    assert rows["mine"]["tuning"].startswith("its own options") and rows["mine"]["gains"].startswith("MyKanayama(")
    assert abs(rows["mine"]["final_position_error"] - direct.metrics()["final_position_error"]) <= TOL
    with pytest.raises(nonholo.InputError, match="unknown controller"):
        compare_controllers(case, ["paper", "theirs"], user={"mine": example.MyKanayama()})
