"""Adaptive friction compensation (issue 23): β̂ extended by (F_v, F_c) per input, checked against closed forms.

The friction τ_f = F_v ω + F_c tanh(ω/ω_s) on ω = Bᵀq̇ enters D q̈ + C q̇ + G = Jᵀλ + B(τ − τ_f); the tests
write the wheeled robot's D and B themselves (not the package's), check the extended regressor and the law's
friction compensation against them, the filtered dynamics (C1) with friction by a numerical derivative, the
tracking of the friction-only case, every backend against the Python path, and the bad inputs.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import nonholo
from nonholo import Conditions
from nonholo.cases.paper import paper_case
from nonholo.errors import InputError
from nonholo.loop import identification as li
from nonholo.loop import plant as lp
from nonholo.models import FrictionAdaptiveModel, WheeledRobot, WheeledRobotParameters

M, I0, R, L = 0.5, 0.5, 0.05, 0.2
FV, FC, WS = 5e-4, 5e-3, 0.01
FRICTION = Conditions(friction_viscous=FV, friction_coulomb=FC)


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        yield


def _B(q):
    """The robot's input matrix, written here: wheels of radius R at ±L along the axle, heading (−sin θ, cos θ)."""
    s, c = math.sin(q[2]), math.cos(q[2])
    return np.array([[-s, -s], [c, c], [L, -L]]) / R


def _friction(w, fv=FV, fc=FC, ws=WS):
    return fv * w + fc * np.tanh(w / ws)


def test_the_extended_regressor_is_the_dynamics_plus_the_friction_written_independently():
    model = FrictionAdaptiveModel(WheeledRobot(WheeledRobotParameters(m=M, I0=I0, r=R, L=L)), WS, FV, FC)
    rng = np.random.default_rng(3)
    beta = model.parameter_vector()
    np.testing.assert_allclose(beta, [M, I0, FV, FV, FC, FC])
    assert model.parameter_names[2:] == ("F_v_tau_right", "F_v_tau_left", "F_c_tau_right", "F_c_tau_left")
    assert model.units["beta"][2:] == ("N·m·s/rad",) * 2 + ("N·m",) * 2
    for _ in range(5):
        q, dq, dqr, ddqr = (rng.normal(size=3) for _ in range(4))
        w = _B(q).T @ dq
        expected = np.diag([M, M, I0]) @ ddqr + _B(q) @ _friction(w)  # D q̈_r + C q̇_r + G + B τ_f (C = 0, G = 0)
        np.testing.assert_allclose(model.regressor(q, dq, dqr, ddqr) @ beta, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("execution", ["python", "compiled"])
def test_the_law_adds_exactly_the_estimated_friction_torque(execution):
    """R2ᵀB is invertible for the two wheels, so β̂_F = (F_v, F_c) adds τ̂_f = F_v ω + F_c tanh(ω/ω_s) to τ: a flipped
    sign or a dropped column fails."""
    case = paper_case(conditions=FRICTION, adapt_friction=True)
    rt0, rt1 = case.controller.real_time(), case.controller.real_time()
    if execution == "compiled":
        from nonholo.compiled import CompiledRealTimeController

        rt0, rt1 = CompiledRealTimeController(case.controller), CompiledRealTimeController(case.controller)
    q, dq = np.array([2.9, 0.1, 0.6]), np.array([-0.3, 0.8, 0.4])
    rt1.reset(estimates=[0.767, 0.475, FV, 2 * FV, FC, 0.5 * FC])
    w = _B(q).T @ dq
    expected = np.array([FV, 2 * FV]) * w + np.array([FC, 0.5 * FC]) * np.tanh(w / WS)
    np.testing.assert_allclose(rt1.update(0.0, q, dq) - rt0.update(0.0, q, dq), expected, rtol=1e-9, atol=1e-12)


def test_the_filtered_dynamics_with_friction_hold_along_the_plant():
    """(C1) with friction: R2ᵀBτ = d/dt(Ψp β) + Ψc β at the true β, the derivative taken numerically along q̈ of the plant."""
    case = paper_case(conditions=FRICTION, adapt_friction=True, composite=True)
    st, k, cfg = case.controller.loop(case.plant, conditions=FRICTION)
    lay = st.layout.cfg
    cp, tp, beta = (cfg[lay[b][0] : lay[b][0] + lay[b][1]].copy() for b in ("CP", "TP", "BT"))
    np.testing.assert_allclose(beta, [M, I0, FV, FV, FC, FC])
    q, tau = np.array([1.0, 0.5, 0.3]), np.array([0.2, -0.1])
    dq = np.array([-math.sin(0.3) * 1.5, math.cos(0.3) * 1.5, 0.7])

    def psi(q, dq):
        Pm, Cm, p0, c0 = np.zeros((2, k.P)), np.zeros((2, k.P)), np.zeros(2), np.zeros(2)
        li.filtered_dynamics_terms(k, q, dq, cfg, cp, tp, Pm, Cm, p0, c0)
        return Pm, Cm

    ddq, lam = np.zeros(3), np.zeros(1)
    lp.plant_accel(k, 0.0, q, dq, tau, cfg, ddq, lam)
    h = 1e-6
    rate = (psi(q + h * dq, dq + h * ddq)[0] - psi(q - h * dq, dq - h * ddq)[0]) @ beta / (2 * h)
    lhs = np.zeros(2)
    li.reduced_input(k, q, cp, tp, tau, lhs)
    np.testing.assert_allclose(rate + psi(q, dq)[1] @ beta, lhs, rtol=1e-7)
    beta[2:] = 0.0  # without the friction columns the identity fails by R2ᵀ B τ_f
    assert np.abs(rate + psi(q, dq)[1] @ beta - lhs).max() > 1e-2


def test_friction_adaptation_tracks_the_friction_only_case_to_within_twice_the_ideal_error():
    ideal = nonholo.simulate(paper_case()).position_error[-1]
    plain = nonholo.simulate(paper_case(conditions=FRICTION)).position_error[-1]
    gradient = nonholo.simulate(paper_case(conditions=FRICTION, adapt_friction=True))
    composite = nonholo.simulate(paper_case(conditions=FRICTION, adapt_friction=True, composite=True))
    assert ideal < 2e-3 and plain > 0.3  # measured 1.0e-3 m and 0.38 m at 20 s
    assert composite.position_error[-1] <= 2 * ideal  # measured 9.7e-5 m
    assert gradient.position_error[-1] < 0.4 * plain  # the gradient law alone: 0.11 m (the friction learnt too late)
    for res in (gradient, composite):
        # projected onto F ≥ 0: the continuous projection zeroes the outward rate at the bound, so an RK45 step can
        # overshoot it by a hair (measured −3.4e-8 N·m, 1e-5 of F_c); the sampled loop clips exactly
        assert res.beta_hat[:, 2:].min() >= -1e-7
        np.testing.assert_allclose(res.beta_hat[0, 2:], 0.0)  # from 0
    m = composite.metrics()
    assert m["parameter_names"][2:] == ["F_v_tau_right", "F_v_tau_left", "F_c_tau_right", "F_c_tau_left"]
    assert m["true_parameters"] == [M, I0, FV, FV, FC, FC]
    assert composite.units["beta"][2:] == ["N·m·s/rad", "N·m·s/rad", "N·m", "N·m"]
    assert "F_v_tau_right_hat" in composite.columns()


@pytest.mark.parametrize("model", ["wheeled-lagrangian", "car"])
def test_every_backend_runs_the_same_friction_adaptive_loop(model):
    if model == "car":
        case = nonholo.car_case(conditions=Conditions(friction_viscous=0.01, friction_coulomb=0.02), adapt_friction=True)
    else:
        case = paper_case(model=model, conditions=FRICTION, adapt_friction=True)
    assert case.controller.model.n_params == case.plant.base.n_params + 4
    python = nonholo.simulate(case, 0.3, execution="python")
    compiled = nonholo.simulate(case, 0.3, backend="compiled")
    assert python.status is nonholo.RunStatus.SUCCESS and compiled.status is nonholo.RunStatus.SUCCESS
    np.testing.assert_allclose(compiled.q[-1], python.q[-1], rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(compiled.beta_hat[-1], python.beta_hat[-1], rtol=1e-5, atol=1e-9)
    assert np.abs(python.beta_hat[-1, -4:]).max() > 0  # the friction estimates moved


def test_the_sampled_loop_and_the_batch_engine_agree_with_the_python_path():
    cond = Conditions(control_rate=100.0, delay=0.005, torque_limit=0.8, friction_viscous=FV, friction_coulomb=FC)
    case = paper_case(conditions=cond, adapt_friction=True, composite=True)
    python = nonholo.simulate(case, 0.5, execution="python")
    compiled = nonholo.simulate(case, 0.5, backend="compiled")
    np.testing.assert_allclose(compiled.beta_hat[-1], python.beta_hat[-1], rtol=1e-7, atol=1e-12)
    from nonholo.compiled import run_batch

    batch = run_batch(case, n_runs=2, t_final=0.5)
    np.testing.assert_allclose(batch.final_state[0, 6:12], python.beta_hat[-1], rtol=1e-7, atol=1e-12)


# ------------------------------------------------------------------ bad input, before any simulation
@pytest.mark.parametrize(
    ("options", "says"),
    [
        (dict(adapt_friction=True, friction_velocity=-0.01), "friction_velocity=-0.01"),
        (dict(adapt_friction=True, friction_velocity=0.0), "must be positive"),
        (dict(friction_velocity=0.01), "add adapt_friction=True"),
        (dict(adapt_friction=True, model="wheeled-full"), "has no input velocity"),
        (dict(adapt_friction=True, friction_adaptation=(1.0, -1.0)), "friction_adaptation"),
    ],
)
def test_bad_friction_options_are_one_clear_error(options, says):
    with pytest.raises(InputError, match=says) as err:
        paper_case(**options)
    assert "\n" not in str(err.value)


def test_a_scenario_with_a_negative_friction_velocity_names_the_key(tmp_path):
    from nonholo.scenarios import ScenarioError, load_scenario

    path = tmp_path / "bad.toml"
    path.write_text('[model]\nfamily = "paper"\n[adaptation]\nfriction = true\nfriction_velocity = -0.5\n', encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"adaptation\.friction_velocity"):
        load_scenario(path)


def test_the_realistic_adaptive_scenario_tracks_within_its_limits():
    """`nonholo run realistic-adaptive`: the robot of realistic.toml (0.10 m off with the paper's law) to 3.3 mm."""
    from nonholo.scenarios import find_scenario, load_scenario

    sc = load_scenario(find_scenario("realistic-adaptive"))
    res = nonholo.simulate(sc.case, **{**sc.simulate_options, "backend": "compiled"})
    t, pe = res.t, res.position_error
    assert pe[t >= t[-1] - 10.0].mean() <= 0.01  # measured 0.0033 m
    assert np.abs(res.tau).max() <= 0.8  # the torque limit (peak 0.47 N·m)
    lo, hi = sc.case.controller.safeguards.bounds(res.beta_hat.shape[1])
    assert np.all((res.beta_hat >= lo) & (res.beta_hat <= hi))  # the sampled loop clips into the box exactly
    assert res.metrics()["estimates_trusted"] is False  # composite adaptation under noise: the verdict is withheld
