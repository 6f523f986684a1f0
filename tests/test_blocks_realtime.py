"""A case's blocks in the real-time face (issue 21 item 3): ``case.real_time()`` runs them as the case's loop does."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

import nonholo
from nonholo.compiled import CompiledRealTimeController
from nonholo.conditions import Conditions
from nonholo.controllers.baselines import baseline_case
from nonholo.errors import InputError

TOL = 1e-9  # issue 21 item 4: the same law, to 1e-9


def _points(case, count=6, period=0.02):
    """Measured states off the reference (an offset that grows, a velocity that lags) at the control instants."""
    out = []
    for i in range(count):
        t = i * period
        s = case.controller.reference.sample(t)
        out.append((t, s.q + 0.02 * (1 + i) * np.array([1.0, -0.5, 0.3]), s.dq * (1.0 - 0.02 * i)))
    return out


def _inputs(face, points):
    return np.array([face.update(t, q, dq) for t, q, dq in points])


@pytest.fixture(scope="module")
def kanayama(example, paper):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return example.my_kanayama_case(), baseline_case(paper, "kanayama-ct")


def test_a_user_law_runs_in_the_python_face(kanayama):
    mine, builtin = kanayama
    pts = _points(builtin)
    want = _inputs(builtin.controller.real_time(), pts)
    assert_allclose(_inputs(mine.real_time(), pts), want, rtol=0, atol=TOL)
    # the controller alone does not know the case's law: its face runs the paper's, a different input
    assert np.abs(_inputs(mine.controller.real_time(), pts) - want).max() > 1e-3


def test_a_user_law_runs_in_the_compiled_face(kanayama):
    mine, builtin = kanayama
    pts = _points(builtin)
    want = _inputs(builtin.controller.real_time(), pts)
    assert_allclose(_inputs(CompiledRealTimeController(mine.real_time()), pts), want, rtol=0, atol=TOL)
    assert_allclose(_inputs(CompiledRealTimeController(mine), pts), want, rtol=0, atol=TOL)


def test_plant_side_blocks_and_conditions_are_the_robots_own(example, paper):
    """A block at the actuate hook acts on the plant: the face's inputs are the controller's alone."""
    pts = _points(paper)
    want = _inputs(paper.controller.real_time(), pts)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        bias = example.bias_case(0.05)
    assert_allclose(_inputs(bias.real_time(), pts), want, rtol=0, atol=0)
    noisy = dataclasses.replace(paper, conditions=Conditions(control_rate=100.0, noise_q_std=1e-3, delay=0.01, friction_viscous=1e-3))
    assert_allclose(_inputs(noisy.real_time(), pts), want, rtol=0, atol=0)  # the robot has them; the face applies none


def test_the_case_face_applies_the_controller_side_limits(paper):
    limited = dataclasses.replace(paper, conditions=Conditions(control_rate=100.0, torque_limit=0.02, noise_q_std=1e-3))
    pts = _points(paper)
    free = _inputs(paper.real_time(), pts)
    held = _inputs(limited.real_time(), pts)
    assert np.abs(free).max() > 0.02  # the limit binds on these points
    assert_allclose(held, np.clip(free, -0.02, 0.02), rtol=0, atol=1e-12)
    assert_allclose(_inputs(CompiledRealTimeController(limited.real_time()), pts), held, rtol=0, atol=1e-9)


def test_a_compiled_face_refuses_a_python_face_with_a_delay_line(paper):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        composite = nonholo.paper_case(composite=True)
    with pytest.raises(InputError, match="delay line"):
        CompiledRealTimeController(composite.controller.real_time(delay=0.02))
