"""Findings of the code review (issue 25 item 8): the batch seed rule as documented, the estimates verdict under
composite adaptation with a delay, the electric loop's substep against L/R, and what real_time(conditions=...)
does not model."""

from __future__ import annotations

import warnings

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
    from nonholo.compiled.batch import run_seed

    for seed in (0, 1, 5, 2**40 + 3):
        expected = [documented_run_seed(seed, i) for i in range(50)]
        assert run_seed(seed, np.arange(50)).tolist() == expected
        assert all(0 <= s < 2**53 for s in expected)
    assert documented_run_seed(0, 1) != documented_run_seed(1, 0)  # batches with different seeds stay apart
    text = (nonholo.__file__.rsplit("src", 1)[0] + "docs/conditions.md").replace("\\", "/")
    with open(text, encoding="utf-8") as fh:
        doc = fh.read()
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


# ------------------------------------------------------------------ composite adaptation with a delay
@pytest.mark.parametrize("backend", ["scipy", "compiled"])
def test_composite_adaptation_with_a_delay_is_never_called_identified(backend):
    case = quiet(reference="exciting", composite=True, conditions=Conditions(control_rate=100.0, delay=0.02))
    m = nonholo.simulate(case, 0.5, backend=backend).metrics()
    assert m["estimates_caveats"] and "undelayed command" in m["estimates_caveats"][0]
    assert m["estimates_excited_and_settled"] is False and m["estimates_trusted"] is False
    assert m["identification_verdict"].startswith("estimates not assessed: composite adaptation with an input delay")
    undelayed = quiet(reference="exciting", composite=True, conditions=Conditions(control_rate=100.0))
    assert nonholo.simulate(undelayed, 0.5, backend=backend).metrics()["estimates_caveats"] == []
