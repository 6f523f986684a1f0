"""The tracking verdict: "converged" means the position error stayed under the threshold over the final window.

Issue 25, item 2: a verdict on the last sample alone called a run converged whose error swings between 6 mm and
11 cm under a sinusoidal input disturbance when t_final fell in a dip.  The rule now (``nonholo.status``): a run is
converged iff it reached t_final and its settling time (the first observed instant after the last one above the
threshold) is at most ``t_final − convergence_window(t_final)``, the window being the last quarter of the horizon.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import nonholo
from nonholo.compiled import run_batch
from nonholo.status import (
    CONVERGENCE_WINDOW_FRACTION,
    TRACKING_THRESHOLD,
    RunStatus,
    TrackingVerdict,
    convergence_window,
    settling_time_of,
    tracking_verdict,
)

THR = TRACKING_THRESHOLD

#: The issue's example: 0.015 N·m at 0.1 Hz on both wheels; the error swings between 6 mm and 11 cm with a 5 s period.
SWING = nonholo.InputDisturbance(kind="sinusoid", amplitude=0.015, frequency=0.1)

#: A horizon that ends in a dip of that swing (the error is under 2 cm from about 21.3 s to 21.9 s).
DIP_T_FINAL = 21.5


def _disturbed(disturbance):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return nonholo.paper_case(conditions=nonholo.Conditions(disturbance=disturbance))


def _window_max(t, e, t_final):
    return float(np.max(e[t >= t_final - convergence_window(t_final)]))


# --------------------------------------------------------------- the rule on synthetic error signals
@settings(max_examples=300, derandomize=True, database=None)
@given(
    offset=st.floats(0.0, 0.03),
    amplitude=st.floats(0.0, 0.1),
    frequency=st.floats(0.01, 2.0),
    phase=st.floats(-math.pi, math.pi),
    decay=st.floats(0.05, 5.0),
    t_final=st.floats(1.0, 40.0),
)
def test_verdict_rule_on_random_swinging_errors(offset, amplitude, frequency, phase, decay, t_final):
    """converged ⇒ every sample of the final window is under the threshold; and converged ⇔ settled before the window."""
    t = np.linspace(0.0, t_final, 801)
    e = offset + amplitude * np.exp(-decay * t / t_final) * np.abs(np.sin(2 * np.pi * frequency * t + phase))
    ts = settling_time_of(t, e, THR)
    v = tracking_verdict(RunStatus.SUCCESS, float(e[-1]), THR, settling_time=ts, t_final=t_final)
    in_window = _window_max(t, e, t_final) <= THR
    if v is TrackingVerdict.CONVERGED:
        assert in_window
    # the settling time and the verdict agree
    assert (v is TrackingVerdict.CONVERGED) == (ts <= t_final - convergence_window(t_final))
    # on this grid the window starts at a sample: the converse holds too, unless the last exceedance is just before it
    if in_window and ts > t_final - convergence_window(t_final):
        assert e[t < t_final - convergence_window(t_final)][-1] > THR  # the first sample of the window ends an exceedance
    # a failed run is never converged, whatever its error
    failed = tracking_verdict(RunStatus.DIVERGED, float(e[-1]), THR, settling_time=ts, t_final=t_final)
    assert failed is TrackingVerdict.DIVERGED


def test_settling_time_of_is_the_first_sample_after_the_last_exceedance():
    t = np.arange(6.0)
    assert settling_time_of(t, [0.0] * 6, THR) == 0.0
    assert settling_time_of(t, [1, 0, 1, 0, 0, 0], THR) == 3.0
    assert settling_time_of(t, [1, 0, 0, 0, 0, 1], THR) == math.inf
    assert settling_time_of(t, [0, 0, math.nan, 0, 0, 0], THR) == 3.0  # NaN counts as above
    assert convergence_window(20.0) == CONVERGENCE_WINDOW_FRACTION * 20.0 == 5.0
    # exactly at t_final − window is still converged; a sample later is not
    assert tracking_verdict(RunStatus.SUCCESS, 0.0, settling_time=15.0, t_final=20.0) is TrackingVerdict.CONVERGED
    assert tracking_verdict(RunStatus.SUCCESS, 0.0, settling_time=15.01, t_final=20.0) is TrackingVerdict.NOT_CONVERGED
    assert tracking_verdict(RunStatus.SUCCESS, 0.03, settling_time=0.0, t_final=20.0) is TrackingVerdict.NOT_CONVERGED
    assert tracking_verdict(RunStatus.SUCCESS, 0.0, settling_time=math.nan, t_final=20.0) is TrackingVerdict.NOT_CONVERGED


# --------------------------------------------------------------- the issue's example, in every engine
@pytest.fixture(scope="module")
def swing_case():
    return _disturbed(SWING)


@pytest.fixture(scope="module")
def dip_runs(swing_case):
    return {backend: nonholo.simulate(swing_case, DIP_T_FINAL, backend=backend) for backend in ("compiled", "scipy")}


@pytest.mark.parametrize("backend", ["compiled", "scipy"])
def test_issue_example_ending_in_a_dip_is_not_converged(dip_runs, backend):
    res = dip_runs[backend]
    m = res.metrics()
    # the old rule would have said converged: the run reached t_final with a final error under 2 cm ...
    assert res.status == "success" and m["final_position_error"] < THR
    # ... but the error swung above 10 cm within the final window
    assert _window_max(res.t, res.position_error, DIP_T_FINAL) > 0.1
    assert not res.converged and res.verdict is TrackingVerdict.NOT_CONVERGED
    assert m["converged"] is False and m["tracking_status"] == "not_converged"
    assert m["convergence_window"] == pytest.approx(0.25 * DIP_T_FINAL, rel=0, abs=1e-12)
    assert m["settling_time"] > DIP_T_FINAL - m["convergence_window"]
    assert "final" in res.message and "window" in res.message and "not_converged" in res.message
    assert res.metric_units()["convergence_window"] == "s"


def test_issue_example_in_the_batch_engine_is_not_converged(swing_case, dip_runs):
    for metrics_on in ("grid", "steps"):
        b = run_batch(swing_case, n_runs=1, t_final=DIP_T_FINAL, metrics_on=metrics_on)
        assert b.metrics["final_position_error"][0] < THR
        assert b.verdict[0] == TrackingVerdict.NOT_CONVERGED.code and b.n_converged == 0, metrics_on
        assert "window" in b.messages[0]
        assert b.summary()["convergence_window"] == pytest.approx(0.25 * DIP_T_FINAL)
    # the grid metrics are the records': the same settling time as the single run
    grid = run_batch(swing_case, n_runs=1, t_final=DIP_T_FINAL, metrics_on="grid")
    assert grid.metrics["settling_time"][0] == pytest.approx(dip_runs["compiled"].metrics()["settling_time"], rel=0, abs=1e-9)


def test_the_undisturbed_paper_run_still_converges():
    res = nonholo.simulate(nonholo.paper_case(), 20.0, backend="compiled")
    m = res.metrics()
    assert m["converged"] is True and m["settling_time"] < 15.0 and m["convergence_window"] == 5.0
    assert _window_max(res.t, res.position_error, 20.0) <= THR


# --------------------------------------------------------------- property on simulated runs
#: Outcomes seen by the property below (converged, last sample under the threshold): the examples must cover both
#: verdicts and the trap of a run whose last sample is under the threshold but which is not converged.
_SEEN: set = set()


@settings(
    max_examples=14,
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    kind=st.sampled_from(["sinusoid", "noise", "constant"]),
    amplitude=st.floats(0.0, 0.02),
    frequency=st.floats(0.05, 1.0),
    phase=st.floats(-math.pi, math.pi),
    seed=st.integers(0, 2**20),
    t_final=st.floats(12.0, 22.0),
)
@example(kind="sinusoid", amplitude=0.005, frequency=0.3, phase=0.0, seed=0, t_final=20.0)  # converged, disturbed
@example(kind="sinusoid", amplitude=0.015, frequency=0.1, phase=0.0, seed=0, t_final=DIP_T_FINAL)  # ends in a dip
@example(kind="noise", amplitude=0.01, frequency=1.0, phase=0.0, seed=3, t_final=16.0)  # converged under noise
def test_converged_implies_the_error_stayed_under_the_threshold_over_the_window(kind, amplitude, frequency, phase, seed, t_final):
    """Across random input disturbances (sinusoids, seeded band-limited noise, constants): a converged run's error never
    exceeded the threshold at any recorded instant of the stated window [t_final − convergence_window, t_final]; a run
    is converged exactly when it reached t_final and stayed so; the batch engine (grid metrics) gives the same verdict."""
    disturbance = nonholo.InputDisturbance(kind=kind, amplitude=amplitude, frequency=frequency, phase=phase)
    case = _disturbed(disturbance)
    case = dataclasses.replace(case, conditions=dataclasses.replace(case.conditions, seed=seed))
    res = nonholo.simulate(case, t_final, backend="compiled")
    m = res.metrics()
    window = m["convergence_window"]
    assert window == pytest.approx(0.25 * t_final, rel=0, abs=1e-12)
    inside = res.t >= t_final - window
    assert res.t[inside][0] - (t_final - window) < 0.011 and res.t[-1] == pytest.approx(t_final, abs=1e-12)  # it is observed
    if m["converged"]:
        assert float(res.position_error[inside].max()) <= THR
    else:
        assert res.status != "success" or float(res.position_error[inside].max()) > THR  # and only then is it not
    settled = m["settling_time"] is not None and m["settling_time"] <= t_final - window
    assert m["converged"] == (res.status == "success" and settled)
    _SEEN.add((bool(m["converged"]), bool(res.position_error[-1] <= THR)))
    b = run_batch(case, n_runs=1, t_final=t_final, metrics_on="grid")
    assert b.verdict_of(0) is res.verdict


def test_the_property_saw_both_verdicts_and_the_dip():
    """The examples above are not vacuous: some runs converged, and some ended under the threshold without converging."""
    if not _SEEN:  # run alone (or on another worker): draw the examples here
        test_converged_implies_the_error_stayed_under_the_threshold_over_the_window()
    assert (True, True) in _SEEN and (False, True) in _SEEN and (False, False) in _SEEN, _SEEN
