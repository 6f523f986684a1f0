"""Findings of the code review (issue 25 item 8): the batch seed rule as documented, the estimates verdict under
composite adaptation with a delay, the electric loop's substep against L/R, and what real_time(conditions=...)
does not model."""

from __future__ import annotations

import itertools
import warnings
from pathlib import Path

import numpy as np
import pytest

import nonholo
from nonholo import Conditions

MASK = (1 << 64) - 1


def documented_run_seed(seed: int, i: int) -> int:
    """docs/conditions.md's rule, in Python integers (independent of nonholo's numpy code)."""
    z = (seed * 0x9E3779B97F4A7C15 + i + 1) & MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return (z ^ (z >> 31)) >> 11


def quiet(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.NonholoWarning)
        return nonholo.paper_case(**kw)


def test_run_seed_is_the_documented_splitmix64_hash_not_seed_plus_i():
    from nonholo.compiled.batch_inputs import run_seed

    for seed in (0, 1, 5, 2**40 + 3):
        expected = [documented_run_seed(seed, i) for i in range(50)]
        assert run_seed(seed, np.arange(50)).tolist() == expected
        assert all(0 <= s < 2**53 for s in expected)
    assert documented_run_seed(0, 1) != documented_run_seed(1, 0)  # batches with different seeds stay apart
    doc = (Path(__file__).resolve().parents[1] / "docs" / "conditions.md").read_text(encoding="utf-8")  # the checkout's docs
    assert "`seed + i` unless" not in doc and "run_seed(seed, i)" in doc and "0x9E3779B97F4A7C15" in doc


def test_a_batch_without_seeds_uses_the_documented_rule():
    """Sensor noise makes the seed visible: the default batch equals the one given the documented seeds, not seed + i."""
    from nonholo.compiled import run_batch

    case = quiet(conditions=Conditions(control_rate=100.0, noise_q_std=1e-3, seed=5))
    default = run_batch(case, n_runs=2, t_final=0.5)
    hashed = run_batch(case, n_runs=2, t_final=0.5, seeds=np.array([documented_run_seed(5, i) for i in range(2)]))
    plus = run_batch(case, n_runs=2, t_final=0.5, seeds=np.array([5, 6]))
    np.testing.assert_array_equal(default.final_state, hashed.final_state)
    assert np.abs(default.final_state - plus.final_state).max(axis=1).min() > 1e-9  # every run differs from seed + i


# ------------------------------------------------------------------ composite adaptation with a delay or noise
@pytest.mark.parametrize("backend", ["scipy", "compiled"])
def test_composite_adaptation_with_noise_is_never_called_identified_and_a_delay_no_longer_biases(backend):
    """The sampled loop feeds the composite filter the delayed torque the plant receives (issue 23), so a delay is
    no caveat; measurement noise biases the filtered dynamics, so it is one."""
    noisy = quiet(reference="exciting", composite=True, conditions=Conditions(control_rate=100.0, noise_dq_std=0.01))
    m = nonholo.simulate(noisy, 0.5, backend=backend).metrics()
    assert m["estimates_caveats"] and "measurement noise" in m["estimates_caveats"][0]
    assert m["estimates_excited_and_settled"] is False and m["estimates_trusted"] is False
    assert m["identification_verdict"].startswith("estimates not assessed: composite adaptation with measurement noise")
    delayed = quiet(reference="exciting", composite=True, conditions=Conditions(control_rate=100.0, delay=0.02))
    assert nonholo.simulate(delayed, 0.5, backend=backend).metrics()["estimates_caveats"] == []


# ------------------------------------------------------------------ the electric sampled loop's substep against L/R
def test_an_electric_sampled_loop_with_an_unstable_substep_is_refused_before_running():
    import re

    from nonholo import ZeroOrderHold
    from nonholo.motors import RK4_STABILITY_LIMIT, check_substep

    case = quiet(drive="electric")
    tau = case.drive.motors_for(2)[0].electrical_time_constant
    assert tau == pytest.approx(1e-3 / 2.2, rel=1e-12)  # the default motor: L/R = 0.455 ms
    with pytest.raises(nonholo.InputError) as info:
        nonholo.simulate(case, 0.1, sampling=ZeroOrderHold(rate=200.0, substeps=2))
    text = str(info.value)
    assert "steps of 2.5 ms = 5.5 L/R (L/R = 0.455 ms, motor 1)" in text and "unstable beyond 2.785 L/R" in text
    assert "lower the gains" not in text
    need, rate = int(re.search(r"use at least (\d+) substeps", text)[1]), int(re.search(r"a rate of at least (\d+) Hz", text)[1])
    assert need == 4 and rate == 395  # 5 ms / 4 = 1.25 ms = 2.75 L/R; 1/(2 · 395 Hz) = 1.27 ms = 2.78 L/R
    check_substep(case.drive, 2, 200.0, need)  # the advice is accepted …
    check_substep(case.drive, 2, float(rate), 2)
    with pytest.raises(nonholo.InputError):  # … and is the least that is
        check_substep(case.drive, 2, 200.0, need - 1)
    with pytest.raises(nonholo.InputError):
        check_substep(case.drive, 2, float(rate - 1), 2)
    check_substep(case.drive, 2, 1000.0, 1)  # 1 kHz, 1 substep: 2.2 L/R, the run docs/electric.md reports as tracking
    assert 1 / (1000.0 * tau) < RK4_STABILITY_LIMIT
    with pytest.raises(nonholo.InputError, match="use at least 4 substeps at 200 Hz"):
        quiet(drive="electric", conditions=Conditions(control_rate=200.0, control_substeps=2))  # the case's own loop


# ------------------------------------------------------------------ real_time(conditions=...)
@pytest.mark.parametrize(
    ("conditions", "named"),
    [
        (Conditions(control_rate=100.0, delay=0.02), "delay = 0.02 s"),
        (Conditions(control_rate=100.0, noise_q_std=1e-3), "noise_q_std = (0.001,)"),
        (Conditions(control_rate=100.0, noise_dq_std=(0.0, 0.0, 0.01)), "noise_dq_std = (0.0, 0.0, 0.01)"),
    ],
)
def test_real_time_refuses_the_delay_and_the_noise_it_would_ignore(conditions, named):
    from nonholo.compiled import CompiledRealTimeController

    controller = quiet().controller
    with pytest.raises(nonholo.InputError) as info:
        controller.real_time(conditions=conditions)
    text = str(info.value)
    assert text.startswith("real_time(conditions=...) applies only the torque_limit and torque_rate_limit") and named in text
    assert "give these Conditions to the case" in text
    with pytest.raises(nonholo.InputError, match=r"CompiledRealTimeController\(case\) applies only"):
        CompiledRealTimeController(quiet(conditions=conditions))


def test_real_time_applies_the_limits_it_accepts():
    """The output stage: |τ| ≤ torque_limit from the first call, and |Δτ| ≤ rate · Δt after it."""
    case = quiet()
    rt = case.controller.real_time(conditions=Conditions(control_rate=100.0, torque_limit=0.05, torque_rate_limit=2.0))
    free = case.controller.real_time()
    s = case.reference.sample(0.0)
    q, dq = s.q + np.array([0.3, -0.2, 0.1]), s.dq
    assert np.abs(free.update(0.0, q, dq)).max() > 0.05  # the limit binds
    taus = [rt.update(t, q, dq) for t in (0.0, 0.01, 0.02)]
    assert np.abs(taus[0]).max() <= 0.05 + 1e-15
    for a, b in itertools.pairwise(taus):
        assert np.abs(b - a).max() <= 2.0 * 0.01 + 1e-12
