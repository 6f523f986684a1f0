"""Refusals that say what to do (issue 25 item 6): empty scenario files, impossible [plant] values, the heading hint,
the horizon suggested for a sampled loop, and the CLI's one-line answers for animate and scenario-file values."""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest

import nonholo
from nonholo.cli.main import main
from nonholo.errors import InputError
from nonholo.scenarios import ScenarioError, load_scenario, loads_scenario
from nonholo.simulation.options import RecordOptions, ZeroOrderHold
from nonholo.simulation.scipy_backend import sampled_steps


def problems(text: str) -> list[str]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.NonholoWarning)
        with pytest.raises(ScenarioError) as info:
            loads_scenario(text)
    return [str(p) for p in info.value.problems]


# ------------------------------------------------------------------ empty scenario files
@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n"])
def test_an_empty_scenario_file_is_refused_saying_how_to_run_the_paper_case(tmp_path, text):
    path = tmp_path / "empty.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    (problem,) = info.value.problems
    assert str(problem).startswith(f"{path}: the file is empty (no key, no table)")
    assert 'name = "..."' in str(problem) and "nonholo run paper" in str(problem)


def test_the_cli_refuses_an_empty_scenario_before_any_work(tmp_path, capsys):
    path = tmp_path / "empty.toml"
    path.write_text("", encoding="utf-8")
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "the file is empty" in err and "Traceback" not in err
    assert not out.exists()  # refused before the output folder is made


# ------------------------------------------------------------------ [plant] values
def test_a_nonpositive_plant_mass_is_reported_at_plant_m_together_with_an_unknown_key():
    found = problems("[plant]\nm = -1\nmass = 2.0\n")
    assert len(found) == 2, found
    negative = next(p for p in found if ": plant.m = " in p)
    unknown = next(p for p in found if ": plant.mass = " in p)
    assert negative == "scenario.toml: plant.m = -1: must be positive for the model 'wheeled' (a mass, an inertia or a length, SI units)"
    assert "not a parameter of the model 'wheeled'" in unknown
    assert not any("model.parameters" in p for p in found)


@pytest.mark.parametrize("name", ["m", "I0", "r", "L"])
def test_every_wheeled_mass_inertia_and_length_must_be_positive(name):
    (found,) = problems(f"[plant]\n{name} = 0.0\n")
    assert found.startswith(f"scenario.toml: plant.{name} = 0.0: must be positive")


def test_a_negative_first_moment_of_the_offset_robot_is_not_called_nonpositive():
    """m·d (wheeled-offset's m_d) may have either sign: a small negative one builds."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.NonholoWarning)
        scenario = loads_scenario('[model]\nname = "wheeled-offset"\n[plant]\nm_d = -0.01\n')
    assert scenario.case.plant.params.m_d == -0.01


def test_a_payload_that_makes_a_mass_negative_points_at_the_payload():
    (found,) = problems("[conditions.payload]\ntime = 1.0\nadd = { m = -100.0 }\n")
    assert found.startswith("scenario.toml: conditions.payload.add.m: "), found
    assert "m=-99.5" in found and "model.parameters" not in found


# ------------------------------------------------------------------ the heading hint
class OtherHeadingRobot(nonholo.WheeledRobot):
    """The usual unicycle convention: it rolls along θ (ẋ sin θ − ẏ cos θ = 0)."""

    def constraint_matrix(self, q):
        return np.array([[math.sin(q[2]), -math.cos(q[2]), 0.0]])


def test_the_wrong_heading_hint_says_how_to_build_a_reference_that_fits(paper):
    from nonholo.reference.consistency import check_reference

    plant = OtherHeadingRobot(paper.plant.params)
    with pytest.raises(InputError) as info:
        check_reference(plant, paper.transform, paper.controller.reference, 1.0)
    text = str(info.value)
    assert "TrajectoryReference(transform, position, velocity, acceleration)" in text
    assert "θ_d = atan2(ẏ_d, ẋ_d)" in text
    assert "cannot fit a robot with another one" in text
    assert "e.g. CircleReference(transform)" not in text  # the old advice, which can never fit this robot


# ------------------------------------------------------------------ the horizon of a sampled loop
def _suggested(t_final: float, rate: float) -> list[float]:
    with pytest.raises(InputError) as info:
        sampled_steps(t_final, ZeroOrderHold(rate=rate), RecordOptions())
    return [float(v) for v in re.findall(r"t_final = ([0-9.e+-]+)", str(info.value).split("; use ")[1])]


@pytest.mark.parametrize(
    ("t_final", "rate"), [(0.003, 100.0), (0.1, 7.0), (0.1, 13.0), (20.1, 7.0), (0.1, 33.0), (1.0, 0.5), (20.003, 200.0), (3.14159, 1000.0)]
)
def test_the_suggested_horizons_are_positive_whole_periods_the_loop_accepts(t_final, rate):
    values = _suggested(t_final, rate)
    assert values and all(v > 0 for v in values), values  # never t_final = 0, which is refused
    for v in values:
        n, h, _ = sampled_steps(v, ZeroOrderHold(rate=rate), RecordOptions())  # accepted as written (no rounding in the text)
        assert n >= 1 and abs(n * h - v) <= 1e-12 * max(1.0, v)
        assert abs(v - t_final) < 1.0 / rate  # the nearest ones
    if t_final < 1.0 / rate:
        assert values == [1.0 / rate]


# ------------------------------------------------------------------ nonholo animate
@pytest.fixture(scope="module")
def saved_run(tmp_path_factory, paper_result):
    folder = tmp_path_factory.mktemp("run")
    paper_result.save(folder)
    return folder


def one_line_error(capsys, command: str) -> str:
    err = capsys.readouterr().err
    assert err.startswith(f"nonholo {command}: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err and "[Errno" not in err
    return err


@pytest.mark.parametrize(("option", "value", "shown"), [("--dpi", "100000", "dpi 100000"), ("--size", "10000", "size 10000 in")])
def test_animate_refuses_a_picture_over_the_pixel_budget_before_drawing(saved_run, tmp_path, capsys, option, value, shown):
    out = tmp_path / "a.gif"
    assert main(["animate", str(saved_run), "--out", str(out), option, value]) == 2
    err = one_line_error(capsys, "animate")
    assert shown in err and "pixels, more than the 3.32e+07 allowed (7680 × 4320, 8K)" in err
    assert "lower size or dpi so that size × dpi <= " in err
    assert not out.exists()


def test_the_pixel_budget_is_exactly_8k():
    from nonholo.plotting.animation import MAX_PICTURE_PIXELS, picture_pixels

    assert picture_pixels(5.0, 100, 1.0) == (496, 496)
    assert picture_pixels(57.6, 100, 1.0) == (5760, 5760)  # 5760² = 7680 · 4320: just within
    with pytest.raises(InputError, match=r"size × dpi <= 5760 px"):
        picture_pixels(57.76, 100, 1.0)
    assert MAX_PICTURE_PIXELS == 7680 * 4320


def test_animate_refuses_a_file_under_a_file_in_one_line(saved_run, tmp_path, capsys):
    blocker = tmp_path / "file.txt"
    blocker.write_text("x", encoding="utf-8")
    assert main(["animate", str(saved_run), "--out", str(blocker / "a.gif")]) == 2
    err = one_line_error(capsys, "animate")
    assert f"lies under the file {str(blocker)!r}" in err


def test_animate_reports_a_failed_write_without_a_bare_errno(saved_run, tmp_path, capsys, monkeypatch):
    import nonholo.plotting.animation as animation

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(animation, "animate_result", full_disk)
    out = tmp_path / "a.gif"
    assert main(["animate", str(saved_run), "--out", str(out)]) == 1
    err = one_line_error(capsys, "animate")
    assert f"cannot write the animation {str(out)!r} (No space left on device); nothing was written" in err


# ------------------------------------------------------------------ a scenario file's values are named as its keys
def test_a_scenario_horizon_too_long_is_reported_as_the_scenario_key(tmp_path, capsys):
    path = tmp_path / "long.toml"
    path.write_text("[simulation]\nt_final = 1e9\n", encoding="utf-8")
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = one_line_error(capsys, "run")
    assert err.startswith(f"nonholo run: error: {path}: simulation.t_final: 1e+09 s is too long")
    assert "argument --t-final" not in err and "use t_final <= " in err
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--t-final", "1e9", "--quiet"]) == 2
    err = one_line_error(capsys, "run")
    assert err.startswith("nonholo run: error: argument --t-final: 1e+09 s is too long") and "use --t-final <= " in err


def test_a_reference_declared_checked_skips_only_those_very_objects(paper):
    from nonholo.reference.consistency import check_reference, checked_reference

    plant = OtherHeadingRobot(paper.plant.params)
    ref = paper.controller.reference
    with checked_reference(plant, paper.transform, ref):
        check_reference(plant, paper.transform, ref, 1.0)  # declared: not sampled again
        with pytest.raises(InputError, match="J\\(q_d\\) q̇_d = 0"):
            check_reference(OtherHeadingRobot(paper.plant.params), paper.transform, ref, 1.0)  # another model: checked
    with pytest.raises(InputError, match="J\\(q_d\\) q̇_d = 0"):
        check_reference(plant, paper.transform, ref, 1.0)  # outside the block: checked
