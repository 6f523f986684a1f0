"""What an export holds (docs/export_c.md): ``case.export_c`` writes what the case runs (as the CLI does), the
controller alone says so, and the files' comment lists the constants of the exported law only."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from c_export_support import CC, CController

from nonholo.errors import ForceNotControllableWarning

pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc or gcc) on this machine; .ci/run installs gcc")

LIMITS = 'name = "paper"\n[model]\nfamily = "paper"\n[conditions]\ncontrol_rate = 1000.0\ntorque_limit = 0.3\ntorque_rate_limit = 5.0\n'


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        yield


def custom_block_case():
    import importlib.util

    if "custom_block" not in sys.modules:  # one module object per process (tests/test_block_entry_points.py shares it)
        spec = importlib.util.spec_from_file_location("custom_block", Path(__file__).resolve().parents[1] / "examples" / "custom_block.py")
        sys.modules["custom_block"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules["custom_block"])
    return sys.modules["custom_block"].my_kanayama_case()


def test_case_export_holds_the_blocks_and_the_conditions(tmp_path):
    case = custom_block_case()
    case.export_c(tmp_path / "case")
    assert "my_kanayama" in (tmp_path / "case" / "nonholo_controller.c").read_text()  # the user law is in the C
    case.controller.export_c(tmp_path / "alone")
    alone = (tmp_path / "alone" / "nonholo_controller.h").read_text()
    assert "my_kanayama" not in (tmp_path / "alone" / "nonholo_controller.c").read_text()
    for text in (alone, (tmp_path / "alone" / "README.md").read_text()):
        assert "the controller alone" in text and "case.export_c(DIR)" in text


def test_case_export_is_what_the_cli_writes(tmp_path, capsys):
    from nonholo.cli.main import main
    from nonholo.scenarios import loads_scenario

    scenario = tmp_path / "limits.toml"
    scenario.write_text(LIMITS)
    case = loads_scenario(LIMITS, name="paper").case  # case.name == "paper", the scenario's name
    out = case.export_c(tmp_path / "api", precision="float")
    assert main(["export-c", str(scenario), "--out", str(tmp_path / "cli"), "--precision", "float"]) == 0
    capsys.readouterr()
    for name in ("nonholo_controller.h", "nonholo_controller.c", "README.md"):
        assert (tmp_path / "api" / name).read_text() == (tmp_path / "cli" / name).read_text(), name
    h = out.header.read_text()
    assert "torque_limit = (0.3,)" in h and "#define NH_SAMPLE_PERIOD 0.001f" in h and "Scenario: paper" in h
    assert "admissible=True" in h
    ctrl = CController(tmp_path / "api", precision="float")
    s = case.controller.reference.sample(0.0)
    code, tau = ctrl.update(0.0, s.q + 0.5, s.dq, 2)
    assert code == 0 and np.abs(tau).max() <= 0.3 + 1e-7  # the torque limit acts in the C
