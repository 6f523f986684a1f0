"""Delay-consistent composite identification (issue 23): the filter is fed the torque the plant received.

Before, the sampled loop fed the composite filter the command at t_k while the plant received the one of
t_k − delay: at 100 Hz with a 20 ms delay the estimates settled 5.2 % (m) and 1.4 % (I0) off, excited and
settled.  Now the filter's input is the delayed torque of the period and the filter is exact: with the tracking
term Φᵀξ of the rate removed (a one-line experiment in ``loop.law.adaptation_rate``) the same run identifies
m, I0 to 1e-10 with or without the delay.  What remains is the tracking term's balance point: a delay leaves a
tracking error ξ ≠ 0 even at β̂ = β, and the rate −Γ⁻¹(Φᵀξ + Wᵀ R W β̃) settles where Wᵀ R W β̃ = −Φᵀξ.  That
error grows with the loop's whole effective delay, the zero-order hold's half period plus the transport delay,
so the estimate errors do too (docs/derivation.md §14): 4.2e-6, 3.1e-5 at 100 Hz without delay (5 ms of hold),
2.1e-5, 1.5e-4 with 20 ms (25 ms): five times, not the issue's two.  These tests are the loop without delay
compensation; `delay_prediction` removes the delay's share (tests/test_delay_prediction.py).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import nonholo
from nonholo import Conditions
from nonholo.cases.paper import paper_case


def _errors(delay: float, rate: float = 100.0, **conditions) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        case = paper_case(reference="exciting", composite=True, conditions=Conditions(control_rate=rate, delay=delay, **conditions))
    return nonholo.simulate(case, 60.0, backend="compiled").metrics()


def test_a_delay_no_longer_biases_composite_identification():
    ideal, delayed = _errors(0.0), _errors(0.02)
    for name in ("m", "I0"):
        e0, e = ideal["estimate_errors"][name], delayed["estimate_errors"][name]
        assert e0 < 1e-4  # the sampled loop's floor
        assert e < 5e-4  # the filter fed the command instead gave 5.2e-2 and 1.4e-2
    assert delayed["estimates_caveats"] == [] and delayed["estimates_trusted"] is True


def test_the_remaining_error_scales_with_the_whole_effective_delay():
    """Errors ∝ h/2 + d (the hold's half period plus the delay): 1 : 3 : 5 at 100 Hz for d = 0, 10, 20 ms, and
    at 1 kHz a 20 ms delay costs 20.5/5 = 4.1 times the undelayed 100 Hz error.  Measured: 3.04, 5.08 (m),
    3.02, 5.04 (I0); 4.18 (m), 4.14 (I0).  A mis-timed filter input breaks the proportionality (5.2e-2 at 20 ms)."""
    base = _errors(0.0)["estimate_errors"]
    cases = [(_errors(0.01), 15.0 / 5.0), (_errors(0.02), 25.0 / 5.0), (_errors(0.02, rate=1000.0), 20.5 / 5.0)]
    for metrics, expected in cases:
        for name in ("m", "I0"):
            ratio = metrics["estimate_errors"][name] / base[name]
            assert ratio == pytest.approx(expected, rel=0.1), (name, ratio, expected)


@pytest.mark.parametrize("noise", [{"noise_dq_std": 0.01}, {"noise_q_std": 0.001}])
def test_noise_withholds_the_verdict(noise):
    """Measurement noise biases the filtered dynamics (m̂ 40 % off with 0.01 m/s): the verdict is not given."""
    m = _errors(0.005, **noise)
    assert m["estimates_trusted"] is False and m["estimates_excited_and_settled"] is False
    assert m["identification_verdict"].startswith("estimates not assessed: composite adaptation with measurement noise")
    assert np.isfinite(m["final_position_error"])
