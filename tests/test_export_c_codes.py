"""The exported C's codes and limits of representation (docs/export_c.md): a singular transform and a non-finite t
are reported by all three faces, the float build's time resolution is the documented one, a prefix the names cannot
take is refused, constants beyond the float range are written as such, and the header is pedantic C and C++."""

from __future__ import annotations

import math
import re
import subprocess
import warnings

import numpy as np
import pytest
from c_export_support import CC, FLAGS, CController

import nonholo
from nonholo.conditions import Conditions
from nonholo.errors import ForceNotControllableWarning, InputError
from nonholo.export import export_c
from nonholo.export.c_readme import float_time_horizon

pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc or gcc) on this machine; .ci/run installs gcc")


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        yield


@pytest.fixture(scope="module")
def car_c(tmp_path_factory):
    folder = tmp_path_factory.mktemp("car_c")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        export_c(nonholo.car_case().controller, folder)
    return folder


def singular_points():
    """The car's (q, dq) at θ = π/2 (tan θ) and at φ = π/2 (tan φ): R2 loses rank."""
    s = nonholo.car_case().controller.reference.sample(0.0)
    out = []
    for i in (2, 3):
        q = s.q.copy()
        q[i] = math.pi / 2
        out.append((q, s.dq.copy()))
    return out


@pytest.mark.parametrize("which", [0, 1], ids=["theta", "phi"])
def test_singular_transform_is_reported_by_every_face(car_c, which):
    from nonholo.compiled.realtime import CompiledRealTimeController

    case = nonholo.car_case()
    q, dq = singular_points()[which]
    s = case.controller.reference.sample(0.0)
    for face in (case.controller.real_time(), CompiledRealTimeController(case.controller)):
        with pytest.raises(InputError, match=r"the chained transform is singular at q \(R2 loses rank, Assumption 3\)"):
            face.update(0.0, q, dq)
        assert np.isfinite(face.update(0.0, s.q, s.dq)).all()  # the state was untouched: t = 0 is still the first call
    ctrl = CController(car_c)
    before = ctrl.state.copy()
    code, tau = ctrl.update(0.0, q, dq, 2)
    assert code == 5  # NH_ERR_SINGULAR
    np.testing.assert_array_equal(ctrl.state, before)
    np.testing.assert_array_equal(tau, 7.0)
    near = q.copy()
    near[2 + which] = math.pi / 2 - 0.05  # regular nearby: not flagged
    assert ctrl.update(0.0, near, dq, 2)[0] == 0


@pytest.mark.parametrize("t", [math.nan, math.inf, -math.inf])
def test_non_finite_time_is_the_time_code(car_c, t):
    s = nonholo.car_case().controller.reference.sample(0.0)
    ctrl = CController(car_c)
    before = ctrl.state.copy()
    assert ctrl.update(t, s.q, s.dq, 2)[0] == 3  # NH_ERR_TIME, also on the first call
    np.testing.assert_array_equal(ctrl.state, before)
    with pytest.raises(InputError, match="t is not finite or does not increase"):
        nonholo.car_case().controller.real_time().update(t, s.q, s.dq)


def test_float_time_resolution_is_the_documented_one(tmp_path):
    """t is a double in every build; the float state collides 1 ms samples from 2^14 s = 16384 s, as the README says."""
    case = nonholo.paper_case()
    assert float_time_horizon(1e-3) == 16384.0 and float_time_horizon(0.01) == 131072.0
    codes = {}
    for precision in ("double", "float"):
        export_c(case.controller, tmp_path / precision, precision=precision, conditions=Conditions(control_rate=1000.0))
        ctrl = CController(tmp_path / precision, precision=precision)
        s = case.controller.reference.sample(0.0)
        codes[precision] = {t0: [ctrl.update(t0 + i * 1e-3, s.q, s.dq, 2)[0] for i in range(20)] for t0 in (1000.0, 16000.0, 20000.0)}
    assert all(c == 0 for runs in codes["double"].values() for c in runs), codes["double"]
    assert set(codes["float"][1000.0]) == {0} and set(codes["float"][16000.0]) == {0}  # below the horizon
    assert 3 in codes["float"][20000.0]  # beyond it samples collide: NH_ERR_TIME
    readme = (tmp_path / "float" / "README.md").read_text()
    assert "from t = 16384 s samples 0.001 s apart can round to the same float" in " ".join(readme.split())
    assert "int nh_update(void *state, double t," in (tmp_path / "float" / "nonholo_controller.h").read_text()


def test_prefix_that_collides_with_the_internal_names_is_refused(tmp_path, capsys):
    from nonholo.cli.main import main

    ctrl = nonholo.paper_case().controller
    for bad in ("nh_", "a__b", "x_"):
        with pytest.raises(InputError, match="not a C identifier prefix"):
            export_c(ctrl, tmp_path / "api", prefix=bad)
        assert main(["export-c", "paper", "--out", str(tmp_path / "cli"), "--prefix", bad]) == 2
        err = capsys.readouterr().err
        assert "not a C identifier prefix" in err and err.count("\n") == 1, err
    assert not (tmp_path / "api").exists() and not (tmp_path / "cli").exists()  # nothing created
    export_c(ctrl, tmp_path / "ok", prefix="nh_x")
    CController(tmp_path / "ok", prefix="nh_x")


def test_refused_cli_export_leaves_no_folder_it_created(tmp_path, capsys):
    from nonholo.cli.main import main

    scenario = tmp_path / "blk.toml"
    scenario.write_text('name = "blk"\nmodel.family = "paper"\n[[blocks]]\nentry_point = "test_export_c_subset:ListBias"\nbias = 0.1\n')
    assert main(["export-c", str(scenario), "--out", str(tmp_path / "new" / "c"), "--allow-code"]) == 2
    assert "cannot export block" in capsys.readouterr().err
    assert not (tmp_path / "new" / "c").exists()


def test_help_shows_each_default_once(capsys):
    from nonholo.cli.main import main

    assert main(["export-c", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert text.count("(default: nh)") == 1 and "(default nh)" not in text


def test_float_constants_beyond_the_float_range(tmp_path):
    case = nonholo.paper_case()
    cond = Conditions(control_rate=1000.0, torque_limit=1e39, torque_rate_limit=1e39)
    out = export_c(case.controller, tmp_path, precision="float", conditions=cond)
    c = out.source.read_text()
    assert not re.search(r"e\+39f|e-50f", c)
    assert "INFINITY" in c
    from nonholo.export.c_types import PRECISIONS

    f = PRECISIONS["float"].literal
    assert (f(1e39), f(-1e39), f(1e-50), f(3.0e38), f(1e-40)) == ("INFINITY", "(-INFINITY)", "0.0f", "3e+38f", "1e-40f")
    ctrl = CController(tmp_path, precision="float")  # compiles at -Werror
    s = case.controller.reference.sample(0.0)
    assert ctrl.update(0.0, s.q, s.dq, 2)[0] == 0


def test_pedantic_c_and_cplusplus(tmp_path):
    export_c(nonholo.paper_case(actuation="full").controller, tmp_path, prefix="robot", precision="float")
    done = subprocess.run(
        [CC, *FLAGS, "-pedantic", "-c", "-o", str(tmp_path / "x.o"), str(tmp_path / "nonholo_controller.c")], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    cxx = tmp_path / "user.cpp"
    cxx.write_text('#include "nonholo_controller.h"\nint main() { static robot_state s; return robot_init(&s); }\n')
    gxx = subprocess.run(["sh", "-c", "command -v g++ || command -v c++"], capture_output=True, text=True).stdout.strip()
    if gxx:
        link = subprocess.run(
            [gxx, f"-I{tmp_path}", "-o", str(tmp_path / "user"), str(cxx), str(tmp_path / "x.o"), "-lm"], capture_output=True, text=True
        )
        assert link.returncode == 0, link.stderr  # extern "C": the C++ program links against the C object
    assert 'extern "C" {' in (tmp_path / "nonholo_controller.h").read_text()
