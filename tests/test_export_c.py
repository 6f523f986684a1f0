"""The controller exported to C99 (nonholo.export, docs/export_c.md): it compiles warning-free, it computes the torques
of the Python real-time face, its error codes leave the state unchanged, and a construct outside the subset is named."""

from __future__ import annotations

import math
import subprocess
import warnings

import numpy as np
import pytest
from c_export_support import CC, FLAGS, CController, c_driver, closed_loop

import nonholo
from nonholo.errors import ForceNotControllableWarning, InputError
from nonholo.export import export_c

pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc or gcc) on this machine; .ci/run installs gcc")

LIMITS = """
name = "limits"
[model]
family = "paper"
[conditions]
control_rate = 1000.0
torque_limit = 0.3
torque_rate_limit = 5.0
"""


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        yield


def python_driver(rt):
    return lambda t, q, dq: rt.update(t, q, dq)


def agree_with_python_face(case, tmp_path, conditions=None):
    """20 s at 1 kHz: the C torques against the Python face's (RealTimeController), sample by sample."""
    export_c(case.controller, tmp_path / "c", conditions=conditions, certificate=case.synthesis, name=case.name)
    ctrl = CController(tmp_path / "c")
    r = case.controller.model.n_inputs
    rt = nonholo.RealTimeController(case.controller, conditions=conditions)
    q, worst, peak, taus = closed_loop(case, [c_driver(ctrl, r), python_driver(rt)])
    assert worst[0] <= 1e-12 * max(1.0, peak), f"C and Python faces differ by {worst[0]:.3g} (peak |τ| {peak:.3g})"
    np.testing.assert_allclose(ctrl.estimates(case.controller.model.n_params), rt.estimates, rtol=0, atol=1e-12)
    return q, taus


def test_paper_case_agrees_with_the_python_face(tmp_path):
    case = nonholo.paper_case()
    q, _ = agree_with_python_face(case, tmp_path)
    qd = case.controller.reference.sample(20.0).q
    assert math.hypot(*(q[:2] - qd[:2])) < 0.05  # and it tracks


def test_car_agrees_with_the_python_face(tmp_path):
    agree_with_python_face(nonholo.car_case(), tmp_path)


def test_limited_scenario_agrees_with_the_python_face(tmp_path):
    from nonholo.scenarios import loads_scenario

    case = loads_scenario(LIMITS, name="limits").case
    _, taus = agree_with_python_face(case, tmp_path, conditions=case.conditions)
    assert np.isclose(np.abs(taus).max(), 0.3, rtol=0, atol=1e-12)  # the torque limit acts
    steps = np.abs(np.diff(taus, axis=0)).max()
    assert np.isclose(steps, 5.0e-3, rtol=1e-9)  # and the rate limit acts: 5 N·m/s over 1 ms


def test_float_build_tracks_within_twice_the_double_error(tmp_path):
    case = nonholo.paper_case()
    errors = {}
    for precision in ("double", "float"):
        export_c(case.controller, tmp_path / precision, precision=precision, prefix="robot")
        ctrl = CController(tmp_path / precision, prefix="robot", precision=precision)
        q, _, _, _ = closed_loop(case, [c_driver(ctrl, 2)])
        qd = case.controller.reference.sample(20.0).q
        errors[precision] = math.hypot(*(q[:2] - qd[:2]))
    assert errors["float"] <= 2.0 * errors["double"], errors
    assert "float" in (tmp_path / "float" / "nonholo_controller.h").read_text().split("typedef ")[1]


def test_header_names_the_contract(tmp_path):
    case = nonholo.paper_case()
    out = export_c(case.controller, tmp_path, certificate=case.synthesis, name="paper", prefix="robot")
    h = out.header.read_text()
    for text in (
        "#define ROBOT_NQ 3",
        "#define ROBOT_NU 2",
        "#define ROBOT_NBETA 2",
        "size_t robot_state_size(void);",
        "int robot_init(void *state);",
        "int robot_update(void *state, double t, const robot_real *q, const robot_real *dq, robot_real *tau);",
        "void robot_estimates(const void *state, robot_real *beta_hat);",
        "Scenario: paper",
        f"nonholo {nonholo.__version__}",
        out.source_hash,
        "Certificate of K (LMI (18), nonholo.synthesis): admissible=True",
    ):
        assert text in h, text
    c = out.source.read_text()
    assert "#include <math.h>" in c and c.count("#include <") == 1  # only math.h (the header adds stddef.h for size_t)
    for banned in ("malloc", "printf", "stdio", "free("):
        assert banned not in c
    assert f"/* O_K = {case.controller.loop()[0].layout.cfg['K'][0]} (2) */" in c  # every offset named
    assert "stack" in out.readme.read_text() and out.stack_bytes > 0 and out.state_bytes == 8 * 8


@pytest.fixture(scope="module")
def paper_c(tmp_path_factory):
    folder = tmp_path_factory.mktemp("paper_c")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        export_c(nonholo.paper_case().controller, folder)
    return folder


def fresh(folder):
    ctrl = CController(folder)
    s = nonholo.paper_case().controller.reference.sample(0.0)
    assert ctrl.update(0.0, s.q, s.dq, 2)[0] == 0
    return ctrl, s


@pytest.mark.parametrize(
    ("code", "t", "bad"),
    [(1, 0.01, "q"), (2, 0.01, "dq"), (3, 0.0, None), (3, -1.0, None), (5, 0.01, "huge")],
)
def test_error_codes_leave_the_state_unchanged(paper_c, code, t, bad):
    ctrl, s = fresh(paper_c)
    q, dq = s.q.copy(), s.dq.copy()
    if bad == "q":
        q[1] = math.nan
    elif bad == "dq":
        dq[2] = math.inf
    elif bad == "huge":
        q[:2] = 1e300  # finite, but the law overflows: its output is not finite
    before = ctrl.state.copy()
    got, tau = ctrl.update(t, q, dq, 2)
    assert got == code
    np.testing.assert_array_equal(ctrl.state, before)
    np.testing.assert_array_equal(tau, 7.0)  # the outputs are not written
    assert ctrl.update(0.01, s.q, s.dq, 2)[0] == 0  # and the controller goes on


def test_null_pointer_and_wrong_drive_codes(paper_c, tmp_path):
    ctrl = CController(paper_c)
    assert ctrl.f["init"](None) == 6
    z = np.zeros(3)
    assert ctrl.f["update"](ctrl.state.ctypes.data, 0.0, ctrl._p(z), None, ctrl._p(z)) == 6
    el = nonholo.paper_case(drive="electric")
    export_c(el.controller, tmp_path / "el")
    ectrl = CController(tmp_path / "el", electric=True)
    before = ectrl.state.copy()
    assert ectrl.update(0.0, z, z, 2)[0] == 7  # nh_update of an electric drive
    assert ectrl.update(0.0, z, z, 2, current=[math.nan, 0.0])[0] == 4
    np.testing.assert_array_equal(ectrl.state, before)


def test_electric_drive_agrees_with_the_python_face(tmp_path):
    case = nonholo.paper_case(drive="electric")
    export_c(case.controller, tmp_path)
    ctrl = CController(tmp_path, electric=True)
    rt = case.controller.real_time()
    worst = 0.0
    for i in range(400):
        t = i * 1e-3
        s = case.controller.reference.sample(t)
        q, dq, cur = s.q + 0.02 * np.sin(3 * t), s.dq * 1.05, np.array([0.1 * np.cos(t), -0.2])
        code, v = ctrl.update(t, q, dq, 2, current=cur)
        assert code == 0
        worst = max(worst, float(np.abs(v - rt.update(t, q, dq, current=cur)).max()))
    assert worst <= 1e-12


def test_bad_options_are_refused(tmp_path):
    ctrl = nonholo.paper_case().controller
    with pytest.raises(InputError, match="precision='quad'"):
        export_c(ctrl, tmp_path, precision="quad")
    with pytest.raises(InputError, match="prefix"):
        export_c(ctrl, tmp_path, prefix="1x")
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="is an existing file"):
        export_c(ctrl, tmp_path / "file")
    assert not (tmp_path / "nonholo_controller.c").exists()


def test_c_loop_example_builds_runs_and_tracks(tmp_path):
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "c_loop"
    export_c(nonholo.paper_case().controller, tmp_path)
    exe = tmp_path / "c_loop"
    sources = [str(example / "main.c"), str(tmp_path / "nonholo_controller.c")]
    done = subprocess.run([CC, *FLAGS, f"-I{tmp_path}", "-o", str(exe), *sources, "-lm"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    err = float(run.stdout.split("final position error")[1].split()[0])
    assert 0.0 < err < 2e-3, run.stdout  # the example gives 1.0135e-3 m (docs/export_c.md)


def test_cli_export_c(tmp_path, capsys):
    from nonholo.cli.main import main

    assert main(["export-c", "realistic", "--out", str(tmp_path / "a"), "--precision", "float", "--prefix", "robot"]) == 0
    h = (tmp_path / "a" / "nonholo_controller.h").read_text()
    assert "typedef float robot_real;" in h and "#define ROBOT_SAMPLE_PERIOD 0.01f" in h
    assert "Left to the robot" in h and "delay = 0.005 s" in h and "torque_limit = (0.8,)" in h
    CController(tmp_path / "a", prefix="robot", precision="float")  # and it compiles
    capsys.readouterr()
    (tmp_path / "file").write_text("x")
    bad = [
        (["--out", str(tmp_path / "file")], "is an existing file"),
        (["--out", str(tmp_path / "b"), "--precision", "quad"], "invalid choice: 'quad'"),
        (["--out", str(tmp_path / "b"), "--prefix", "9x"], "not a C identifier prefix"),
    ]
    for extra, text in bad:
        assert main(["export-c", "paper", *extra]) == 2
        err = capsys.readouterr().err
        assert text in err and err.count("\n") == 1, err
    scenario = tmp_path / "blk.toml"
    scenario.write_text('name = "blk"\nmodel.family = "paper"\n[[blocks]]\nentry_point = "test_export_c_subset:ListBias"\nbias = 0.1\n')
    assert main(["export-c", str(scenario), "--out", str(tmp_path / "c"), "--allow-code"]) == 2
    err = capsys.readouterr().err
    assert "blk: cannot export block 'list_bias'" in err and "List" in err and err.count("\n") == 1, err


def test_user_controller_block_is_exported_and_agrees_with_the_python_kernel(tmp_path):
    """A user block at the control hook (examples/custom_block.py's MyKanayama) is translated with the loop."""
    import importlib.util
    import sys
    from pathlib import Path

    from nonholo.controllers.realtime_face import new_realtime_state
    from nonholo.loop import realtime
    from nonholo.loop.assemble import loop_structure, pack_parameters
    from nonholo.loop.binding import PythonBinding
    from nonholo.sensors import ForceSensor

    if "custom_block" not in sys.modules:  # one module object per process (the conftest fixture example shares it)
        spec = importlib.util.spec_from_file_location("custom_block", Path(__file__).resolve().parents[1] / "examples" / "custom_block.py")
        sys.modules["custom_block"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules["custom_block"])
    case = sys.modules["custom_block"].my_kanayama_case()
    ctl = case.controller
    export_c(ctl, tmp_path, blocks=case.blocks)
    assert "my_kanayama" in (tmp_path / "nonholo_controller.c").read_text()  # the block's kernel is in the C
    ctrl = CController(tmp_path)
    st = loop_structure(ctl.model, ctl, ForceSensor(), None, case.blocks)
    k, cfg = PythonBinding.of(st), pack_parameters(st, ctl.model, ctl, ForceSensor(), 0.0, None, None, case.blocks)
    state, worst, plain = new_realtime_state(k, ctl), 0.0, ctl.real_time()
    differs = 0.0
    for i in range(300):
        t = i * 1e-3
        s = ctl.reference.sample(t)
        q, dq = s.q + 0.05 * np.sin(t), s.dq
        code, tau = ctrl.update(t, q, dq, 2)
        assert code == 0
        ref, lam_c = np.zeros(2), np.zeros(1)
        assert realtime.realtime_update(k, t, q, dq, np.zeros(1), False, state, cfg, ref, lam_c) == 0
        worst = max(worst, float(np.abs(tau - ref).max()))
        differs = max(differs, float(np.abs(tau - plain.update(t, q, dq)).max()))
    assert worst <= 1e-12
    assert differs > 1e-3  # the block changes the law: it was not left out


@pytest.mark.parametrize("scenario", ["identification", "drift", "robustness", "payload", "realistic", "car-lane-change", "full"])
def test_every_shipped_scenario_exports_and_agrees(scenario, tmp_path):
    """Composite adaptation, safeguards, payload, the realistic conditions (their controller side), the car's lane
    change and the force loop of the fully actuated robot: 300 samples against the Python face."""
    from nonholo.export import controller_conditions
    from nonholo.scenarios import find_scenario, load_scenario

    case = nonholo.paper_case(actuation="full") if scenario == "full" else load_scenario(find_scenario(scenario)).case
    conditions = controller_conditions(case.conditions)
    export_c(case.controller, tmp_path, conditions=conditions)
    ctrl, rt = CController(tmp_path), nonholo.RealTimeController(case.controller, conditions=conditions)
    r, worst, peak = case.controller.model.n_inputs, 0.0, 0.0
    for i in range(300):
        t = i * 1e-2
        s = case.controller.reference.sample(t)
        q, dq = s.q + 0.03 * np.sin(t + np.arange(s.q.size)), s.dq * 1.02
        code, tau = ctrl.update(t, q, dq, r)
        assert code == 0
        ref = rt.update(t, q, dq)
        worst, peak = max(worst, float(np.abs(tau - ref).max())), max(peak, float(np.abs(ref).max()))
    assert peak > 1e-3 and worst <= 1e-12 * max(1.0, peak)


def test_force_loop_update_takes_the_measured_force(tmp_path):
    """The fully actuated robot's force loop: nh_update_force(…, λ_meas, τ) against the Python face given λ."""
    case = nonholo.paper_case(actuation="full")
    out = export_c(case.controller, tmp_path)
    assert "#define NH_FORCE_LOOP 1" in out.header.read_text() and "nh_update_force" in out.header.read_text()
    ctrl, rt = CController(tmp_path), case.controller.real_time()
    worst, moved = 0.0, 0.0
    for i in range(300):
        t = i * 1e-2
        s = case.controller.reference.sample(t)
        q, dq, lam = s.q + 0.03 * np.sin(t + np.arange(3)), s.dq * 1.02, np.array([9.0 + np.cos(t)])
        code, tau = ctrl.update(t, q, dq, 3, lam=lam)
        assert code == 0
        ref = rt.update(t, q, dq, lam=lam)
        worst = max(worst, float(np.abs(tau - ref).max()))
        moved = max(moved, float(np.abs(ref - case.controller.real_time().update(t, q, dq)).max()))
    assert worst <= 1e-12 * max(1.0, float(np.abs(ref).max()))
    assert moved > 1e-3  # the measured force changes the torques: it is not ignored
    assert "int nh_update_force(" not in export_c(nonholo.paper_case().controller, tmp_path / "w").header.read_text()
