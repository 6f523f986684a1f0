"""Case checks before the run, and honest tracking verdicts (no silent wrong result)."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

import nonholo
from nonholo import AssumptionError, Case, InputError, ShapeError, TrajectoryReference
from nonholo.models import WheeledRobot
from nonholo.status import TRACKING_THRESHOLD, TrackingVerdict


def quiet(fn, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return fn(*args, **kw)


@pytest.fixture(scope="module")
def paper():
    return quiet(nonholo.paper_case)


def rebuild(case, **changes):
    """A hand-built Case from the parts of ``case`` (what a user writes)."""
    fields = {f.name: getattr(case, f.name) for f in dataclasses.fields(case) if f.init}
    fields.update(changes)
    return Case(**fields)


def controller_with(case, reference=None, model=None):
    c = case.controller
    return quiet(nonholo.CascadedAdaptiveController, model or c.model, c.transform, reference or c.reference, c.gains, c.initial_estimates)


def test_the_paper_case_passes_every_check(paper):
    assert rebuild(paper).name == "paper"


def test_straight_line_violating_assumption_1_is_refused_before_the_run(paper):
    """u1d = θ̇_d = 0 (a straight line): no D, T of Assumption 1 exist; the run used to end 'success' 0.46 m off."""
    tr = paper.transform
    line = TrajectoryReference(
        tr, lambda t: np.array([0.0, 0.5 * t, 0.0]), lambda t: np.array([0.0, 0.5, 0.0]), lambda t: np.zeros(3), name="line"
    )
    with pytest.raises(AssumptionError, match=r"case check 'Assumption 1 on \[0, 20\] s'.*u1d"):
        rebuild(paper, controller=controller_with(paper, reference=line))


class OtherHeadingRobot(WheeledRobot):
    """The same robot with the usual unicycle convention: it rolls along θ (ẋ sin θ − ẏ cos θ = 0)."""

    def constraint_matrix(self, q):
        return np.array([[math.sin(q[2]), -math.cos(q[2]), 0.0]])


def test_reference_violating_the_plants_constraint_is_refused(paper):
    """The paper's circle on a robot with another heading convention: q_d violates its J; it used to end 4.1 m off."""
    plant = OtherHeadingRobot(paper.plant.params)
    with pytest.raises(InputError, match=r"case check 'reference satisfies the constraint.*fails first at t = 0 s"):
        rebuild(paper, plant=plant)


def test_reference_built_with_another_transform_is_refused(paper):
    from nonholo.transforms import UnicycleChainedTransform

    class Shifted(UnicycleChainedTransform):
        def to_chained(self, q):
            return super().to_chained(q) + np.array([0.0, 0.1, 0.0])

    ref = nonholo.CircleReference(Shifted())
    with pytest.raises(InputError, match="x_d = Ψ"):
        rebuild(paper, controller=controller_with(paper, reference=ref))


def test_sizes_must_agree(paper):
    car = quiet(nonholo.car_case)
    with pytest.raises(ShapeError, match="initial state has 3 coordinates but the plant has n = 4"):
        rebuild(paper, plant=car.plant)
    with pytest.raises(ShapeError, match="case check 'sizes'"):
        rebuild(paper, plant=car.plant, initial=nonholo.InitialState.build(np.zeros(4), np.zeros(4), 4))


def test_a_longer_horizon_is_checked_again(paper):
    res = nonholo.simulate(paper, 1.0)
    assert res.status.ok
    with pytest.raises(InputError, match="t_final"):
        nonholo.simulate(paper, math.inf)


def test_a_run_that_does_not_track_is_not_plain_success(paper):
    """Integration reaches t_final but the error is still large: converged False, tracking_status not_converged."""
    res = nonholo.simulate(paper, 1.0)
    m = res.metrics()
    assert res.status.ok and m["final_position_error"] > TRACKING_THRESHOLD
    assert res.verdict is TrackingVerdict.NOT_CONVERGED and not res.converged
    assert m["converged"] is False and m["tracking_status"] == "not_converged"
    assert m["tracking_threshold"] == TRACKING_THRESHOLD
    assert "did not track" in res.message


def test_a_run_that_tracks_converges(paper):
    res = nonholo.simulate(paper, 20.0)
    m = res.metrics()
    assert m["converged"] is True and m["tracking_status"] == "converged" and res.converged
    assert "did not track" not in res.message


def test_a_failed_integration_is_diverged(paper):
    res = nonholo.simulate(paper, 5.0, record=nonholo.RecordOptions(divergence_bound=3.05))
    assert not res.status.ok and res.verdict is TrackingVerdict.DIVERGED and res.metrics()["converged"] is False
