"""Units declared by models and transforms (for figures, tables and metrics)."""

from __future__ import annotations

import warnings

import pytest
import sympy as sp

import nonholo
from nonholo.errors import InputError
from nonholo.units import guess_unit, rate_unit


def test_the_paper_robot_and_the_car_declare_their_units():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        paper = nonholo.paper_case()
    assert paper.plant.units == {"q": ("m", "m", "rad"), "tau": ("N·m", "N·m"), "beta": ("kg", "kg·m²")}
    assert paper.transform.chained_units == ("rad", "m", "m")
    car = nonholo.car_case()
    assert car.transform.chained_units == ("m", "1/m", "1", "m")  # x1 = x, x2 a curvature, x3 = tan θ, x4 = y
    assert car.plant.units["tau"] == ("N", "N·m") and car.plant.units["beta"] == ("kg", "kg·m", "kg·m²", "kg·m²")


def test_from_lagrangian_takes_given_units_and_reads_the_others_from_the_names():
    x, y, th, dx, dy, dth, m, J = sp.symbols("x y theta dx dy dtheta m J")
    kw = dict(
        q=[x, y, th],
        dq=[dx, dy, dth],
        kinetic_energy=(m * (dx**2 + dy**2) + J * dth**2) / 2,
        constraints=sp.Matrix([[sp.sin(th), -sp.cos(th), 0]]),
        input_matrix=sp.Matrix([[sp.cos(th), 0], [sp.sin(th), 0], [0, 1]]),
        parameters={m: 2.0, J: 0.3},
        unknown=[m, J],
        input_names=("f_forward", "tau_turn"),
        name="units-test",
    )
    model = nonholo.from_lagrangian(**kw, units={"x": "ft"})
    assert model.units == {"q": ("ft", "m", "rad"), "tau": ("N", "N·m"), "beta": ("kg", "kg·m²")}
    assert model.replace(m=3.0).units == model.units  # variants keep them
    with pytest.raises(InputError, match="not a coordinate, input or parameter"):
        nonholo.from_lagrangian(**kw, units={"speed": "m/s"})


def test_physical_parameter_units_are_declared_once_and_reach_the_subtitle_and_the_report():
    """A known parameter's unit given to from_lagrangian (a gear ratio g_r, whose name says nothing) is the
    model's; the paper robot's dataclass declares its own; both reach the provenance the figures and reports read."""
    from nonholo.plotting.style import case_subtitle

    x, y, th, dx, dy, dth, m, J, g = sp.symbols("x y theta dx dy dtheta m J g_r")
    model = nonholo.from_lagrangian(
        q=[x, y, th],
        dq=[dx, dy, dth],
        kinetic_energy=(m * (dx**2 + dy**2) + J * dth**2) / 2,
        constraints=sp.Matrix([[sp.sin(th), -sp.cos(th), 0]]),
        input_matrix=g * sp.Matrix([[sp.cos(th), 0], [sp.sin(th), 0], [0, 1]]),
        parameters={m: 2.0, J: 0.3, g: 4.0},
        unknown=[m, J],
        name="gear-test",
        units={"g_r": "1", "J": "kg·m²"},
    )
    assert model.physical_units == {"m": "kg", "J": "kg·m²", "g_r": "1"}
    assert guess_unit("g_r", "beta") == ""  # so the "1" can only come from the declaration
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        paper = nonholo.paper_case()
    assert paper.plant.physical_units == {"m": "kg", "I0": "kg·m²", "r": "m", "L": "m"}
    res = nonholo.simulate(paper, 0.5, backend="compiled")
    assert res.provenance["plant_parameter_units"] == paper.plant.physical_units
    # the subtitle and the report take the declared unit (a made-up one shows they do not guess it)
    import dataclasses

    from nonholo.report.case import case_overview_sections

    declared = {**res.provenance["plant_parameter_units"], "r": "furlong"}
    odd = dataclasses.replace(res, provenance={**res.provenance, "plant_parameter_units": declared})
    assert "furlong" in case_subtitle(odd) and "furlong" not in case_subtitle(res)
    metrics = {**odd.metrics(), "provenance": odd.provenance, "units": odd.metric_units()}
    assert "furlong" in repr(case_overview_sections(metrics))


def test_guess_rules():
    assert [guess_unit(n, "q") for n in ("x", "theta", "phi_2")] == ["m", "rad", "rad"]
    assert [guess_unit(n, "beta") for n in ("m", "I_c", "m_a", "ell", "k")] == ["kg", "kg·m²", "kg·m", "m", ""]
    assert [guess_unit(n, "tau") for n in ("tau_1", "f_drive", "u")] == ["N·m", "N", ""]
    assert rate_unit("m") == "m/s" and rate_unit("") == "1/s" and rate_unit("1/m") == "(1/m)/s"
