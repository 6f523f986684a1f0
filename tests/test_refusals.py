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
