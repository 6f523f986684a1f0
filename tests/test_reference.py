"""References: the paper's circle in chained form, Assumption 1, constraint (2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from nonholo import AssumptionError, CircleReference, InputError, TrajectoryReference, UnicycleChainedTransform, WheeledRobot
from nonholo.reference import check_assumption1, constraint_residual

TR = UnicycleChainedTransform()


def test_paper_circle_in_chained_form():
    ref = CircleReference(TR)
    for t in np.linspace(0, 20, 41):
        s = ref.sample(t)
        assert_allclose(s.q, [2 * math.cos(t), 2 * math.sin(t), t], atol=1e-14)
        assert_allclose(s.x, [t, 0.0, 2.0], atol=1e-12)
        assert_allclose(s.u, [1.0, 0.0], atol=1e-12)
        assert_allclose(s.du, [0.0, 0.0], atol=1e-12)
    assert constraint_residual(ref, WheeledRobot(), 20.0) < 1e-14


def test_reference_input_rate_matches_finite_difference():
    ref = CircleReference(TR, radius=1.5, angular_rate=0.7, center=(0.4, -1.0), phase=0.3)
    h = 1e-6
    for t in (0.0, 1.1, 4.2):
        du_fd = (ref.sample(t + h).u - ref.sample(t - h).u) / (2 * h)
        assert_allclose(ref.sample(t).du, du_fd, atol=1e-7)
        # and x_d obeys the chained form with u_d
        dx_fd = (ref.sample(t + h).x - ref.sample(t - h).x) / (2 * h)
        s = ref.sample(t)
        assert_allclose(dx_fd, TR.chained_vector_fields(s.x) @ s.u, atol=1e-7)


def test_assumption1_bounds():
    a = check_assumption1(CircleReference(TR), 20.0)
    assert a.D == pytest.approx(1.0, abs=1e-12)
    assert a.T == pytest.approx(0.5, abs=1e-12)
    b = check_assumption1(CircleReference(TR), 20.0, T=0.3)
    assert b.T == 0.3
    with pytest.raises(AssumptionError, match="need"):
        check_assumption1(CircleReference(TR), 20.0, T=1.0)


def test_reference_whose_u1d_crosses_zero_is_refused():
    # θ_d = sin t: the turning rate cos t changes sign
    ref = TrajectoryReference(
        TR,
        lambda t: (0.0, 0.0, math.sin(t)),
        lambda t: (0.0, 0.0, math.cos(t)),
        lambda t: (0.0, 0.0, -math.sin(t)),
    )
    with pytest.raises(AssumptionError, match=r"crosses zero"):
        check_assumption1(ref, 10.0)
    # on [0, 1] the rate stays in [cos 1, 1]: admissible
    a = check_assumption1(ref, 1.0)
    assert a.T < abs(a.D)


def test_reference_violating_the_constraint_is_detected():
    sideways = TrajectoryReference(TR, lambda t: (t, 0.0, 0.0), lambda t: (1.0, 0.0, 0.0), lambda t: (0.0, 0.0, 0.0))
    assert constraint_residual(sideways, WheeledRobot(), 1.0) == pytest.approx(1.0)


def test_circle_arguments_validated():
    with pytest.raises(InputError, match="radius"):
        CircleReference(TR, radius=-1.0)
    with pytest.raises(InputError, match="finite"):
        CircleReference(TR, angular_rate=float("nan"))


def test_assumption1_and_constraint_checks_use_an_overridden_chained_or_sample():
    """The checks read u_d and q_d, q̇_d without x_d and u̇_d only for the stock TrajectoryReference methods; a
    subclass's own ``chained`` / ``sample`` is what they check."""
    import dataclasses

    class Flipped(CircleReference):  # u1d crosses zero at t = 10 s
        def chained(self, t):
            x, u, du = super().chained(t)
            return x, np.array([u[0] * (10.0 - t), u[1]]), du

    class Sliding(CircleReference):  # q̇_d gets a lateral component: J(q_d) q̇_d = 0.25
        def sample(self, t):
            s = super().sample(t)
            th = s.q[2]
            return dataclasses.replace(s, dq=s.dq + 0.25 * np.array([math.cos(th), math.sin(th), 0.0]))

    assert check_assumption1(CircleReference(TR), 20.0).u1d_min == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(AssumptionError, match="crosses zero"):
        check_assumption1(Flipped(TR), 20.0)
    assert constraint_residual(Sliding(TR), WheeledRobot(), 20.0) == pytest.approx(0.25, rel=1e-12)
