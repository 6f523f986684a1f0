"""Identifying the wheel friction under realistic noise (issue 23): `nonholo run realistic-identification`.

The must-show: the friction estimates within 20 % of the true coefficients in a long run with excitation under
realistic.toml's noise.  Two causes kept them 15-120 % off (docs/real_robot.md §4), each isolated here by
changing one thing of the scenario: the excitation (with the speed varied at Ω = 0.5 rad/s m̂ swings between
the box's 0.1 and 0.74 kg against F̂_c, even without noise; at 2 rad/s it stays within 3 %) and the velocity
noise the composite filter lets in (bandwidth a = 5 1/s: the friction estimates settle 20-63 % off; a = 1:
within 8 %).  Each test runs the shipped scenario with overrides, 600 s at 100 Hz (about 3 s compiled).
"""

from __future__ import annotations

import functools
import warnings

import numpy as np
import pytest

import nonholo
from nonholo.scenarios import find_scenario, load_scenario
from nonholo.scenarios.validate import ScenarioError

TRUE = np.array([0.5, 0.5, 1e-4, 1e-4, 2e-3, 2e-3])  # m, I0, F_v (right, left), F_c (right, left) of the conditions
NO_NOISE = (("conditions.noise_q_std", 0.0), ("conditions.noise_dq_std", 0.0))
FAST_FILTER = (("controller.composite_bandwidth", 5.0),)  # CompositeAdaptation's default


@functools.cache
def _run(overrides: tuple = ()):
    """(scenario, result, worst relative estimate error at each record) of realistic-identification with overrides."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        sc = load_scenario(find_scenario("realistic-identification"), overrides=dict(overrides))
        res = nonholo.simulate(sc.case, **{**sc.simulate_options, "backend": "compiled"})
    assert res.success
    return sc, res, (np.abs(res.beta_hat - TRUE) / TRUE).max(axis=1)


def test_the_friction_is_identified_to_within_20_percent_under_realistic_noise():
    sc, res, worst = _run()
    assert tuple(res.names["beta"]) == ("m", "I0", "F_v_tau_right", "F_v_tau_left", "F_c_tau_right", "F_c_tau_left")
    assert worst[-1] <= 0.12  # measured 7.4 % (F_c right); m 1.4 %, I0 0.4 %, F_v 3.5 %, 1.0 %, F_c left 3.1 %
    assert worst[res.t >= 300.0].max() <= 0.2  # measured 13.6 %: within 20 % over the whole second half
    assert np.abs(res.tau).max() <= 0.8 + 1e-12  # the limit binds only in the first 30 ms
    lo, hi = sc.case.controller.safeguards.bounds(res.beta_hat.shape[1])
    assert np.all((res.beta_hat >= lo) & (res.beta_hat <= hi))
    assert res.position_error[res.t >= res.t[-1] - 10.0].mean() <= 0.01  # measured 3.1e-3 m


@pytest.mark.parametrize("seed", [1, 2])
def test_other_noise_draws_identify_as_well(seed):
    _, _, worst = _run((("conditions.seed", seed),))
    assert worst[-1] <= 0.12  # measured 7.9 %, 7.8 %


def test_the_default_filter_bandwidth_lets_the_velocity_noise_bias_the_friction():
    """a = 5 1/s passes the velocity noise into the filtered dynamics: 63 % off at worst after 300 s, against 7 %
    for the same run without noise (and 14 % with a = 1, the scenario's)."""
    res, worst = _run(FAST_FILTER)[1:]
    clean = _run(FAST_FILTER + NO_NOISE)[2]
    assert worst[res.t >= 300.0].max() >= 0.4  # measured 63 %
    assert clean[res.t >= 300.0].max() <= 0.1  # measured 7.1 %


def test_the_slow_speed_variation_does_not_separate_the_mass_from_the_coulomb_friction():
    """No noise, a = 5: with Ω = 0.5 rad/s (scenarios/identification.toml's) m̂ swings between 0.10 and 0.74 kg with
    a ≈ 240 s period as F̂_c swings against it; with the scenario's Ω = 2 rad/s between 0.486 and 0.501 kg."""
    slow = _run(FAST_FILTER + NO_NOISE + (("reference.variation_rate", 0.5),))[1]
    fast = _run(FAST_FILTER + NO_NOISE)[1]
    assert np.ptp(slow.beta_hat[slow.t >= 60.0, 0]) >= 0.3  # measured 0.64 kg
    assert np.ptp(fast.beta_hat[fast.t >= 60.0, 0]) <= 0.05  # measured 0.015 kg


def test_a_filter_bandwidth_without_composite_adaptation_is_refused(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[model]\nfamily = "paper"\n[controller]\ncomposite_bandwidth = 1.0\n', encoding="utf-8")
    with pytest.raises((ScenarioError, nonholo.errors.InputError), match=r"composite_bandwidth.*composite = true"):
        load_scenario(path)


def test_realistic_adaptive_identifies_the_friction_on_a_long_exciting_run():
    """The issue's must-show: `realistic-adaptive`'s controller (a = 1, Γ_f (1e6, 1e4)) on the exciting circle
    for 600 s identifies every estimate to within 20 % (measured 13 %; with a = 5: 94 %)."""
    long_run = {"reference.kind": "exciting", "reference.variation_rate": 2.0, "simulation.t_final": 600.0}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        sc = load_scenario(find_scenario("realistic-adaptive"), overrides=long_run)
        res = nonholo.simulate(sc.case, **{**sc.simulate_options, "backend": "compiled"})
    assert res.success
    worst = (np.abs(res.beta_hat - TRUE) / TRUE).max(axis=1)
    assert worst[-1] <= 0.2  # measured 13.0 % (F_c right)
    assert np.abs(res.tau).max() <= 0.8 + 1e-12
