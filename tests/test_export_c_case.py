"""What an export holds (docs/export_c.md): ``case.export_c`` writes what the case runs (as the CLI does), the
controller alone says so, and the files' comment lists the constants of the exported law only."""

from __future__ import annotations

import re
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from c_export_support import CC, CController

import nonholo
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

    if "custom_block" not in sys.modules:  # one module object per process (the conftest fixture example shares it)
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


def _numbers(line: str) -> np.ndarray:
    return np.array([float(x) for x in re.findall(r"-?\d+\.\d*(?:e[-+]?\d+)?", line.split("=", 1)[1])])


def test_header_constants_are_the_case_s(tmp_path):
    """The K, P, Γ and β̂(0) the comment states are the case's (to its 10 digits); a certificate of K is named."""
    case = nonholo.paper_case()
    h = case.export_c(tmp_path).header.read_text()
    lines = {ln.split(" = ")[0].strip(" *"): ln for ln in h.splitlines() if " = " in ln}
    g = case.controller.gains
    np.testing.assert_allclose(_numbers(lines["Certified gain K"].split(", k1")[0]), np.ravel(g.K), rtol=1e-9)
    np.testing.assert_allclose(_numbers(lines["P"]), np.ravel(g.P), rtol=1e-9)
    np.testing.assert_allclose(_numbers(lines["Adaptation gain Gamma"].split(" (")[0]), np.ravel(g.adaptation), rtol=1e-9)
    np.testing.assert_allclose(_numbers(lines["Initial estimates beta_hat(0)"].split(" (")[0]), case.controller.initial_estimates)
    assert "largest eigenvalue of the left side of (18) at P" in h
    assert (tmp_path / "README.md").read_text().startswith("# nonholo_controller: the adaptive controller in C99")


@pytest.mark.parametrize("baseline", ["kanayama-ct", "paper-nonadaptive"])
def test_baseline_header_states_the_exported_law(tmp_path, baseline):
    from nonholo.scenarios import loads_scenario

    case = loads_scenario(f'name = "b"\n[model]\nfamily = "paper"\n[baseline]\ncontroller = "{baseline}"\n', name="b").case
    h = case.export_c(tmp_path).header.read_text()
    readme = (tmp_path / "README.md").read_text()
    assert "Adaptation: none (beta_hat stays at beta_hat(0))" in h and "Gamma" not in h
    assert "the adaptive controller" not in readme.splitlines()[0]
    if baseline == "kanayama-ct":
        assert "Law: kanayama-ct" in h and "K_x = 1.0" in h
        assert "Certified gain K" not in h and "P = " not in h and "Certificate" not in h  # the law does not use them
    else:
        assert "Certified gain K" in h and "non-adaptive" in readme.splitlines()[0]


def test_safeguards_composite_force_and_current_loops_are_listed(tmp_path):
    from nonholo.scenarios import find_scenario, load_scenario

    drift = load_scenario(find_scenario("drift")).case.export_c(tmp_path / "d").header.read_text()
    assert "Projection bounds of beta_hat: lower [0.1  0.05], upper [2. 2.]" in drift and "Leakage sigma = 0.05" in drift
    ident = load_scenario(find_scenario("identification")).case.export_c(tmp_path / "i").header.read_text()
    assert "Composite adaptation: filter bandwidth 5.0 rad/s" in ident and "Projection" not in ident
    full = nonholo.paper_case(actuation="full").controller.export_c(tmp_path / "f")
    assert "Force loop: K_lambda = [[0.36]], lambda_d = ConstantForce(value=10.0)" in full.header.read_text()
    assert "NH_FORCE_LOOP = 1" in full.readme.read_text()
    assert "Force loop" not in nonholo.paper_case().controller.export_c(tmp_path / "p").header.read_text()
    el = nonholo.paper_case(drive="electric").controller.export_c(tmp_path / "e")
    assert "Current loop: current gain (3.403125000000001,)" in el.header.read_text() and "voltage limit (inf,) V" in el.header.read_text()
    for out in (full, el):
        assert len(out.readme.read_text().splitlines()) < 80
