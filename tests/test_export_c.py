"""The controller exported to C99 (nonholo.export, docs/export_c.md): it compiles warning-free, it computes the torques
of the Python real-time face, its error codes leave the state unchanged, and a construct outside the subset is named."""

from __future__ import annotations

import math
import subprocess
import warnings
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest
from c_export_support import CC, FLAGS, CController, c_driver, closed_loop

import nonholo
from nonholo.blocks import Block
from nonholo.errors import ExportError, ForceNotControllableWarning, InputError
from nonholo.export import export_c
from nonholo.loop.stack import stack_empty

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
        "int robot_update(void *state, robot_real t, const robot_real *q, const robot_real *dq, robot_real *tau);",
        "void robot_estimates(const void *state, robot_real *beta_hat);",
        "Scenario: paper",
        f"nonholo {nonholo.__version__}",
        out.source_hash,
        "LMI (19) certificate: admissible=True",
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


def test_construct_outside_the_subset_is_named(tmp_path):
    from nonholo.export.c_program import Program, python_source
    from nonholo.export.c_types import PRECISIONS, REAL, Arr

    def kernel_with_a_list(q, p, out):
        values = [q[0], q[1]]
        out[0] = values[0]

    with pytest.raises(ExportError) as exc:
        Program(PRECISIONS["double"]).specialize(python_source(kernel_with_a_list), (Arr((3,)), Arr((1,)), Arr((3,))))
    msg = str(exc.value)
    assert "kernel_with_a_list" in msg and "test_export_c.py:" in msg and "[q[0], q[1]]" in msg and "List" in msg
    assert "\n" not in msg

    def kernel_with_a_float_index(q, p, out):
        out[0] = q[0.5 * p[0]]

    with pytest.raises(ExportError, match=r"an array index must be an int"):
        Program(PRECISIONS["double"]).specialize(python_source(kernel_with_a_float_index), (Arr((3,)), Arr((1,)), Arr((3,))))

    def kernel_reading_its_loop_variable_after_the_loop(q, p, out):
        for i in range(3):
            out[i] = q[i]
        out[0] = i  # Python keeps the last i; the C loop's variable ends with its loop

    with pytest.raises(ExportError, match=r"`out\[0\] = i`: i is read where it has no value yet"):
        Program(PRECISIONS["double"]).specialize(
            python_source(kernel_reading_its_loop_variable_after_the_loop), (Arr((3,)), Arr((1,)), Arr((3,)))
        )
    assert REAL == "real"


def list_bias_actuate(k, t, q, dq, Bp, cfg, extra):
    for j in range(k.R):
        extra[j] += sum([cfg[k.O_bias + j]])  # a list: outside the C subset


@dataclass(frozen=True)
class ListBias(Block):
    """A block whose kernel builds a list (outside the C subset)."""

    bias: float = 0.1
    name: ClassVar[str] = "list_bias"
    kernels: ClassVar[dict] = {"actuate": list_bias_actuate}
    units: ClassVar[dict] = {"bias": "N·m"}

    def active(self, sizes):
        return True

    def parameters(self, sizes):
        return {"bias": np.full(sizes.r, self.bias)}


def test_block_outside_the_subset_is_refused_naming_the_block(tmp_path):
    case = nonholo.paper_case(blocks=[ListBias()])
    with pytest.raises(ExportError, match=r"block 'list_bias': kernel list_bias_actuate at hook 'actuate', .*test_export_c.py:\d+.*List"):
        export_c(case.controller, tmp_path, blocks=case.blocks)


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
    assert 0.0 < err < 0.05, run.stdout


def test_python_only_stage_is_refused(tmp_path):
    c = nonholo.paper_case().controller
    ctrl = nonholo.CascadedAdaptiveController(
        c.model, c.transform, c.reference, c.gains, c.initial_estimates, force_reference=lambda t: np.array([10.0])
    )
    with pytest.raises(ExportError, match=r"cannot export this controller to C: λ_d is a Python function") as exc:
        ctrl.export_c(tmp_path)
    assert "\n" not in str(exc.value)
    assert not (tmp_path / "nonholo_controller.c").exists()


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
    scenario.write_text('name = "blk"\nmodel.family = "paper"\n[[blocks]]\nentry_point = "test_export_c:ListBias"\nbias = 0.1\n')
    assert main(["export-c", str(scenario), "--out", str(tmp_path / "c"), "--allow-code"]) == 2
    err = capsys.readouterr().err
    assert "blk: cannot export block 'list_bias'" in err and "List" in err and err.count("\n") == 1, err


def test_user_controller_block_is_exported_and_agrees_with_the_python_kernel(tmp_path):
    """A user block at the control hook (examples/custom_block.py's MyKanayama) is translated with the loop."""
    import importlib.util
    import sys
    from pathlib import Path

    from nonholo.controllers.cascaded import new_realtime_state
    from nonholo.loop import realtime
    from nonholo.loop.assemble import loop_structure, pack_parameters
    from nonholo.loop.structure import PythonBinding
    from nonholo.sensors import ForceSensor

    if "custom_block" not in sys.modules:  # one module object per process (tests/test_block_entry_points.py shares it)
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


def _fill_row(row, a):
    for j in range(row.shape[0]):
        row[j] = a * j


def _two(a, b):
    return a + b, a - b


def semantics_kernel(x, out):
    """Python semantics the translation must keep: int floor division and modulo, max/min, true division, tuple
    swaps, negative constant indices, while/break/continue, views, slices, and/or/not, tuple returns."""
    a, b, n = x[0], x[1], int(x[2])
    out[0] = n // 3
    out[1] = n % 3
    out[2] = max(a, b, 0.5)
    out[3] = min(a, b)
    out[4] = 7 / 2 if n < 0 else 1 / 4
    out[5] = a**2 + abs(b) + abs(n)
    s, c = math.sin(a), math.cos(a)
    s, c = c, s
    out[6] = s - 2.0 * c
    out[7] = x[-1]
    i, acc = 0, 0
    while True:
        i += 1
        if i > 5:
            break
        if i == 2:
            continue
        acc += i
    out[8] = acc
    out[9] = math.atan2(a, b) + math.hypot(a, b) + math.pi
    v = stack_empty((2, 3))
    v[:, :] = 1.5
    _fill_row(v[1], a)
    out[10] = v[1, 2] + v[0, 0] + v.shape[1]
    out[11] = 1.0 if (a > 0 and b > 0) or not (n != -7) else -1.0
    q0, q1 = _two(a, b)
    out[12] = q0 * q1 + float(n) / 2


def test_translation_keeps_python_semantics(tmp_path):
    import ctypes

    from nonholo.export.c_files import translation_unit
    from nonholo.export.c_program import Program, python_source
    from nonholo.export.c_types import PRECISIONS, Arr

    program = Program(PRECISIONS["double"])
    root = program.specialize(python_source(semantics_kernel), (Arr((4,)), Arr((13,))))
    text = "#include <math.h>\ntypedef double nh__real;\n" + translation_unit(program, root)
    text += f"\nvoid entry(const double *x, double *out) {{ {root.cname}(x, out); }}\n"
    (tmp_path / "k.c").write_text(text)
    lib = tmp_path / "k.so"
    done = subprocess.run([CC, *FLAGS, "-fPIC", "-shared", "-o", str(lib), str(tmp_path / "k.c"), "-lm"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    entry = ctypes.CDLL(str(lib)).entry
    for x in ([0.3, -1.2, -7.0, 2.5], [-2.0, 0.7, 8.0, -1.0], [1.1, 2.2, -1.0, 0.0], [0.0, 0.0, 0.0, 3.0]):
        x = np.array(x)
        want, got = np.zeros(13), np.full(13, np.nan)
        semantics_kernel(x, want)
        entry(x.ctypes.data_as(ctypes.c_void_p), got.ctypes.data_as(ctypes.c_void_p))
        np.testing.assert_array_equal(got, want)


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
