"""Delay-consistent composite identification (issue 23): the filter is fed the torque the plant received.

Before, the sampled loop fed the composite filter the command at t_k while the plant received the one of
t_k − delay: at 100 Hz with a 20 ms delay the estimates settled 5.2 % (m) and 1.4 % (I0) off, excited and
settled.  Now the filter's input is the delayed torque of the period, and the delay costs nothing but the
sampled loop's own discretisation error (measured 2.1e-5 and 1.5e-4, against 4.2e-6 and 3.1e-5 without delay).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import nonholo
from nonholo import Conditions
from nonholo.cases.paper import paper_case


def _errors(delay: float, **conditions) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        case = paper_case(reference="exciting", composite=True, conditions=Conditions(control_rate=100.0, delay=delay, **conditions))
    return nonholo.simulate(case, 60.0, backend="compiled").metrics()


def test_a_delay_no_longer_biases_composite_identification():
    ideal, delayed = _errors(0.0), _errors(0.02)
    for name in ("m", "I0"):
        e0, e = ideal["estimate_errors"][name], delayed["estimate_errors"][name]
        assert e0 < 1e-4  # the sampled loop's discretisation floor
        assert e <= max(2 * e0, 5e-4)  # 2× the undelayed error, or far below the 1.4 % the biased filter gave
    assert delayed["estimates_caveats"] == [] and delayed["estimates_trusted"] is True


@pytest.mark.parametrize("noise", [{"noise_dq_std": 0.01}, {"noise_q_std": 0.001}])
def test_noise_withholds_the_verdict(noise):
    """Measurement noise biases the filtered dynamics (m̂ 40 % off with 0.01 m/s): the verdict is not given."""
    m = _errors(0.005, **noise)
    assert m["estimates_trusted"] is False and m["estimates_excited_and_settled"] is False
    assert m["identification_verdict"].startswith("estimates not assessed: composite adaptation with measurement noise")
    assert np.isfinite(m["final_position_error"])
