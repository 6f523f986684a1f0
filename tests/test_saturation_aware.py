"""Saturation-aware adaptation (issue 23): the adaptation freezes while an input is at its torque limit.

The paper's robot made heavier (m = I0 = 1, estimates 0.767, 0.475) on a faster circle (1.5 rad/s) under a
binding 0.3 N·m limit: the plain law winds the estimates up to 4.7 while the torque is clipped (final position
error 0.0149 m at 20 s); the saturation-aware law keeps them within their initial values (0.767) and ends at
0.0130 m.  docs/derivation.md §15 says where its V cannot increase: V (23) on every interval without an input
at its limit, V_β = ½ β̃ᵀΓβ̃ (β̂ itself) while one is.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import nonholo
from nonholo import AdaptationSafeguards, Conditions, RecordOptions
from nonholo.cases.paper import paper_case
from nonholo.errors import InputError

LIMIT = 0.3  # N·m
HEAVY = dict(m=1.0, I0=1.0, angular_rate=1.5)


def _run(aware: bool, t_final: float, **conditions):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        case = paper_case(
            conditions=Conditions(torque_limit=LIMIT, **conditions), safeguards=AdaptationSafeguards(saturation_aware=aware), **HEAVY
        )
    return nonholo.simulate(case, t_final, backend="compiled", record=RecordOptions(interval=0.001 if t_final < 10 else 0.01))


@pytest.mark.parametrize("sampled", [False, True])
def test_saturation_aware_adaptation_keeps_the_estimates_bounded_and_tracks_no_worse(sampled):
    extra = {"control_rate": 100.0} if sampled else {}
    plain, aware = _run(False, 20.0, **extra), _run(True, 20.0, **extra)
    assert np.abs(plain.tau).max() <= LIMIT and np.abs(aware.tau).max() <= LIMIT
    assert (np.abs(plain.tau).max(axis=1) >= LIMIT).mean() > 0.03  # the limit binds (7 % of the run)
    assert np.abs(plain.beta_hat).max() > 4.0  # wound up while clipped
    assert np.abs(aware.beta_hat).max() <= 0.767 + 1e-9  # measured: never beyond β̂(0)
    assert aware.position_error[-1] <= plain.position_error[-1]  # 0.0130 m against 0.0149 m
    assert aware.metrics()["iae"] <= plain.metrics()["iae"]


def test_its_lyapunov_function_does_not_increase_where_the_docs_say_it_cannot():
    plain, aware = _run(False, 5.0), _run(True, 5.0)
    for res, frozen in ((plain, False), (aware, True)):
        sat = np.abs(res.tau).max(axis=1) >= LIMIT * (1 - 1e-12)
        free, clipped = ~sat[:-1] & ~sat[1:], sat[:-1] & sat[1:]
        assert clipped.sum() > 100 and free.sum() > 1000
        dV = np.diff(res.V)
        db = np.abs(np.diff(res.beta_hat, axis=0)).max(axis=1)
        assert dV[free].max() <= 1e-9 * res.V[0]  # (27) where no input is at its limit: V̇ ≤ 0 (both laws)
        if frozen:
            assert db[clipped].max() == 0.0  # V_β (β̂ itself) holds while an input is at its limit
        else:  # the plain law moves β̂ under clipping and its V then increases: the claim is not trivially true
            assert db[clipped].max() > 1e-3 and dV[clipped].max() > 1e-3


def test_saturation_aware_without_a_torque_limit_is_one_clear_error(tmp_path):
    with pytest.raises(InputError, match=r"saturation_aware = true needs a torque limit.*torque_limit") as err:
        paper_case(safeguards=AdaptationSafeguards(saturation_aware=True))
    assert "\n" not in str(err.value)
    from nonholo.scenarios import ScenarioError, load_scenario

    path = tmp_path / "bad.toml"
    path.write_text('[model]\nfamily = "paper"\n[adaptation]\nsaturation_aware = true\n', encoding="utf-8")
    with pytest.raises(ScenarioError, match="torque_limit"):
        load_scenario(path)
