"""Delay compensation by state prediction (issue 23, `[controller] delay_prediction`, docs/derivation.md §16).

Without it a 20 ms delay at 100 Hz leaves a tracking error even at the true parameters (6.7e-4 m against 1.3e-4 m
on the exciting circle) and composite adaptation settles where Φᵀξ balances WᵀRWβ̃: estimate errors five times the
undelayed ones.  The law evaluated at the state the controller's model predicts at t + d removes both.
"""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import nonholo
from nonholo import Conditions
from nonholo.cases.paper import paper_case
from nonholo.errors import InputError
from nonholo.loop import plant as lp
from nonholo.loop import prediction as lpred

M, I0, R, L = 0.5, 0.5, 0.05, 0.2  # the paper's robot (mass, inertia, wheel radius, half-track)


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        yield


def _case(delay, prediction=False, composite=True, **options):
    cond = Conditions(control_rate=100.0, delay=delay)
    return paper_case(reference="exciting", composite=composite, delay_prediction=prediction, conditions=cond, **options)


def _metrics(delay, prediction=False, **options):
    return nonholo.simulate(_case(delay, prediction, **options), 60.0, backend="compiled").metrics()


def test_prediction_brings_the_composite_estimates_within_twice_the_undelayed_errors():
    """Measured (60 s, exciting circle, 100 Hz): m 4.2e-6, I0 3.1e-5 without delay; with 20 ms 2.1e-5, 1.5e-4
    (5.1, 5.0 times) and with the prediction 6.2e-6, 3.0e-5 (1.47, 0.98 times)."""
    base = _metrics(0.0)["estimate_errors"]
    off = _metrics(0.02)["estimate_errors"]
    on = _metrics(0.02, prediction=True)["estimate_errors"]
    for name in ("m", "I0"):
        assert on[name] <= 2.0 * base[name], (name, on[name] / base[name])
        assert off[name] >= 4.0 * base[name], (name, off[name] / base[name])  # what the prediction removes


def test_at_the_true_parameters_the_predicted_loop_tracks_like_the_undelayed_one():
    """β̂ = β, no adaptation: the final error at 60 s is 1.31e-4 m without delay, 6.69e-4 m with 20 ms, 1.31e-4 m
    with 20 ms and the prediction (exact up to the model's one RK4 step per period)."""
    beta = tuple(paper_case().plant.parameter_vector())
    opts = dict(composite=None, adapt=False, initial_estimates=beta)
    e0 = _metrics(0.0, **opts)["final_position_error"]
    off = _metrics(0.02, **opts)["final_position_error"]
    on = _metrics(0.02, prediction=True, **opts)["final_position_error"]
    assert on == pytest.approx(e0, rel=0.05), (on, e0)
    assert off >= 4.0 * e0


def test_the_sampled_loop_is_the_same_in_the_python_path_the_compiled_core_and_the_batch_engine():
    """25 ms at 100 Hz: two whole periods and a 5 ms phase, so every segment kind of the ring is predicted."""
    case = _case(0.025, prediction=True)
    python = nonholo.simulate(case, 0.5, execution="python")
    compiled = nonholo.simulate(case, 0.5, backend="compiled")
    np.testing.assert_allclose(compiled.q, python.q, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(compiled.tau, python.tau, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(compiled.beta_hat, python.beta_hat, rtol=1e-9, atol=1e-12)
    from nonholo.compiled import run_batch

    batch = run_batch(case, n_runs=2, t_final=0.5)
    np.testing.assert_allclose(batch.final_state[0, 6:8], python.beta_hat[-1], rtol=1e-9, atol=1e-12)
    plain = nonholo.simulate(_case(0.025), 0.5, execution="python")
    assert np.abs(plain.tau - python.tau).max() > 1e-3  # the prediction changes the commands


def _robot_rate(tau_of_t, fv=0.0, fc=0.0, ws=1.0):
    """The robot written here: diag(M, M, I0) q̈ = B (τ − τ_f(ω)) + Jᵀ λ, J = (cos θ, sin θ, 0), J q̈ = −J̇ q̇, with
    the wheel friction τ_f = F_v ω + F_c tanh(ω/ω_s) at ω = Bᵀ q̇."""

    def rate(t, z):
        q, dq = z[:3], z[3:]
        s, c = math.sin(q[2]), math.cos(q[2])
        B = np.array([[-s, -s], [c, c], [L, -L]]) / R
        J = np.array([c, s, 0.0])
        A = np.zeros((4, 4))
        A[:3, :3] = np.diag([M, M, I0])
        A[:3, 3] = -J
        A[3, :3] = J
        w = B.T @ dq
        rhs = np.concatenate([B @ (tau_of_t(t) - fv * w - fc * np.tanh(w / ws)), [-dq[2] * (-s * dq[0] + c * dq[1])]])
        return np.concatenate([dq, np.linalg.solve(A, rhs)[:3]])

    return rate


@pytest.mark.parametrize("friction", [False, True])
def test_the_prediction_is_the_motion_of_the_robot_written_independently(friction):
    """At β̂ = β the model run over the line (commands sent at −15, −5, 5, 15 ms, acting 20 ms later) is the robot's
    motion from the measured state, integrated here to 1e-12: within 1e-9 m (one RK4 step per segment).  With
    friction adaptation β̂ carries the friction coefficients, and the model their torque."""
    fr = dict(fv=5e-4, fc=5e-3, ws=0.5) if friction else {}  # the friction-only case of issue 23
    cond = Conditions(control_rate=100.0, delay=0.02, **({"friction_viscous": fr["fv"], "friction_coulomb": fr["fc"]} if friction else {}))
    extra = dict(adapt_friction=True, friction_velocity=fr["ws"]) if friction else {}
    case = paper_case(delay_prediction=True, conditions=cond, **extra)
    beta = np.array([M, I0, *([fr["fv"]] * 2 + [fr["fc"]] * 2 if friction else [])])
    _, k, cfg = case.controller.loop(case.plant, conditions=cond)
    assert k.P == beta.size
    state = np.zeros(k.NSTATE)
    state[2 + k.P : 2 + 2 * k.P] = beta
    line_t = np.array([-0.015, -0.005, 0.005, 0.015])
    line_tau = np.array([[0.05, -0.02], [0.1, 0.08], [-0.04, 0.12], [0.3, 0.3]])
    q = np.array([1.0, 0.5, 0.3])
    dq = np.array([-math.sin(0.3) * 1.5, math.cos(0.3) * 1.5, 0.7])  # on the constraint
    d, t = 0.02, 0.01
    for n in (4, 0):
        qp, dqp = np.empty(3), np.empty(3)
        st = state.copy()
        lpred.predict_line(k, t, d, line_t, line_tau, n, q, dq, st, cfg, qp, dqp)

        def tau_of_t(s, n=n):
            acting = [i for i in range(n) if line_t[i] + d <= s + 1e-15]
            return line_tau[acting[-1]] if acting else np.zeros(2)

        bps = sorted({t, t + d, *[x + d for x in line_t[:n] if t < x + d < t + d]})
        z = np.concatenate([q, dq])
        for a, b in itertools.pairwise(bps):
            mid = 0.5 * (a + b)
            z = solve_ivp(_robot_rate(lambda s, m=mid: tau_of_t(m), **fr), (a, b), z, rtol=1e-12, atol=1e-14, method="DOP853").y[:, -1]
        np.testing.assert_allclose(qp, z[:3], atol=1e-9)
        np.testing.assert_allclose(dqp, z[3:], atol=1e-7)
        np.testing.assert_allclose(st[k.S_PM : k.S_PM + 6], np.concatenate([q, dq]))  # the filter's point
        if n:
            wrong = qp.copy()
            st[2 + k.P : 2 + 2 * k.P] = 2.0 * beta  # the estimates enter the prediction
            lpred.predict_line(k, t, d, line_t, line_tau, n, q, dq, st, cfg, qp, dqp)
            assert np.abs(qp - wrong).max() > 1e-6


@pytest.mark.parametrize(("prediction", "delay"), [(True, 0.02), (False, 0.02), (True, 0.025), (False, 0.025)])
def test_the_real_time_face_with_its_delay_line_reproduces_the_sampled_loop(prediction, delay):
    """A robot simulated here (the plant kernel, RK4 under the held input, our own delay line) driven by
    ``real_time(delay=d)``: the face's delay line feeds the composite filter (and the predictor) exactly as
    the sampled loop does, so its commands and estimates are the sampled loop's.  At 25 ms (two periods and a
    5 ms phase) the sampled loop's phase segment is checked against the face's line, whose prediction is the
    independent robot's (``test_the_prediction_is_the_motion_of_the_robot_written_independently``)."""
    case = _case(delay, prediction=prediction)
    ref = nonholo.simulate(case, 0.3, execution="python")
    _, k, cfg = case.controller.loop(case.plant, conditions=case.conditions)
    rt = case.controller.real_time(delay=delay)
    h, sub = 0.01, int(case.conditions.control_substeps)
    lag, phase = case.conditions.delay_steps(h)
    q, dq = ref.q[0].copy(), ref.dq[0].copy()
    sent, taus = [], []
    for step in range(31):
        t = step * h
        sent.append(rt.update(t, q, dq))
        tau_a = sent[step - lag - 1] if step >= lag + 1 else np.zeros(2)  # on [t, t + phase)
        tau_b = sent[step - lag] if step >= lag else np.zeros(2)  # on [t + phase, t + h)
        taus.append(tau_a if phase > 0.0 else tau_b)
        if phase > 0.0:
            q, dq = _rk4_held(k, t, phase, sub, q, dq, tau_a, cfg)
        q, dq = _rk4_held(k, t + phase, h - phase, sub, q, dq, tau_b, cfg)
    np.testing.assert_allclose(np.array(taus), ref.tau, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rt.estimates, ref.beta_hat[-1], rtol=1e-9, atol=1e-13)
    assert rt.last_time == pytest.approx(0.3)


def _rk4_held(k, t, length, sub, q, dq, tau, cfg):
    """``sub`` classical Runge–Kutta steps of the plant kernel over [t, t + length] with τ held."""
    dt = length / sub
    for s in range(sub):
        ts = t + s * dt
        k1q, k1v = dq, _acc(k, ts, q, dq, tau, cfg)
        k2q, k2v = dq + 0.5 * dt * k1v, _acc(k, ts + 0.5 * dt, q + 0.5 * dt * k1q, dq + 0.5 * dt * k1v, tau, cfg)
        k3q, k3v = dq + 0.5 * dt * k2v, _acc(k, ts + 0.5 * dt, q + 0.5 * dt * k2q, dq + 0.5 * dt * k2v, tau, cfg)
        k4q, k4v = dq + dt * k3v, _acc(k, ts + dt, q + dt * k3q, dq + dt * k3v, tau, cfg)
        q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        dq = dq + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return q, dq


def _acc(k, t, q, dq, tau, cfg):
    ddq, lam = np.zeros(3), np.zeros(1)
    lp.plant_accel(k, t, q, dq, tau, cfg, ddq, lam)
    return ddq


def test_the_face_feeds_the_filter_the_torque_the_caller_says_was_applied():
    """Without a delay line, ``applied=`` replaces the command in the filter: fed the command back, nothing changes;
    fed another torque, the estimates move differently."""
    case = paper_case(reference="exciting", composite=True)
    a, b, c = (case.controller.real_time() for _ in range(3))
    s = [case.controller.reference.sample(t) for t in (0.0, 0.01, 0.02, 0.03)]
    last = None
    for i, smp in enumerate(s):
        t, q, dq = 0.01 * i, smp.q + 0.02, smp.dq * 1.03
        ta = a.update(t, q, dq)
        b.update(t, q, dq, applied=last)
        c.update(t, q, dq, applied=None if last is None else 0.5 * last)
        last = ta
    np.testing.assert_allclose(b.estimates, a.estimates, rtol=1e-12)
    assert np.abs(c.estimates - a.estimates).max() > 1e-9


@pytest.mark.parametrize(
    ("make", "says"),
    [
        (lambda: nonholo.simulate(_case(0.0, prediction=True), 0.1), "delay_prediction"),
        (lambda: paper_case(delay_prediction=True), "delay_prediction"),
        (lambda: _case(0.02, prediction=True).controller.real_time(), r"real_time\(delay=d\)"),
        (lambda: paper_case().controller.real_time(delay=-0.01), "delay"),
        (lambda: paper_case().controller.real_time(delay=0.02), "the delay would be ignored; drop delay="),
        (lambda: _case(0.02).controller.real_time(Conditions(control_rate=100.0, delay=0.02)), r"real_time\(delay=d\)"),
        (lambda: paper_case().controller.real_time().update(0.0, np.zeros(3), np.zeros(3), applied=np.zeros(2)), "composite"),
        (lambda: paper_case(delay_prediction="yes"), "delay_prediction"),
        (lambda: _case(0.02, prediction=True, composite=None, drive="electric"), "not available with an electric drive"),
    ],
)
def test_bad_delay_prediction_input_is_one_clear_error(make, says):
    with pytest.raises(InputError, match=says) as err:
        make()
    assert "\n" not in str(err.value)


def test_a_scenario_with_delay_prediction_and_no_delay_names_the_key(tmp_path):
    from nonholo.scenarios import ScenarioError, load_scenario

    path = tmp_path / "bad.toml"
    path.write_text('[model]\nfamily = "paper"\n[controller]\ndelay_prediction = true\n', encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"controller\.delay_prediction: .*set \[conditions\] control_rate"):
        load_scenario(path)
    ok = tmp_path / "ok.toml"
    ok.write_text(
        '[model]\nfamily = "paper"\n[controller]\ndelay_prediction = true\n[conditions]\ncontrol_rate = 100.0\ndelay = 0.02\n',
        encoding="utf-8",
    )
    assert load_scenario(ok).case.controller.delay_prediction is True


def test_off_by_default_the_generated_module_holds_no_prediction_code():
    """Compile count: without delay_prediction the module is today's (the prediction's branches are folded away);
    with it the ZOH loop runs the model."""
    from nonholo.compiled.emit import generate_source
    from nonholo.loop.assemble import loop_structure
    from nonholo.sensors import ForceSensor

    def text(case):
        return generate_source(loop_structure(case.plant, case.controller, ForceSensor(), case.conditions, case.blocks), "k", True)

    off, on = text(_case(0.02)), text(_case(0.02, prediction=True))
    assert "model_acceleration" not in off and "predict_ring" not in off and "measured_point" not in off
    assert "model_acceleration" in on or "tr_chained_input(qt_model_segment" in on


def test_the_compiled_face_and_the_c_export_refuse_what_they_cannot_predict(tmp_path):
    from nonholo.compiled import CompiledRealTimeController

    case = _case(0.02, prediction=True)
    with pytest.raises(InputError, match=r"real_time\(delay=d\)"):
        CompiledRealTimeController(case.controller)
    with pytest.raises(InputError, match="delay_prediction"):
        case.controller.export_c(tmp_path / "c")


def test_the_model_acceleration_keeps_the_coriolis_terms_of_a_model_that_has_them():
    """The paper robot has a constant D (no Ĉq̇ term), so its independent check cannot see a dropped Coriolis term;
    the car (inertia depending on θ, φ) can: at β̂ = β the reduced dynamics (P2) solved for q̈ is the plant
    kernel's constrained acceleration (a KKT solve with λ, another formulation) to 1e-10 (measured 4e-15; with
    Ĉq̇ dropped from the model, 4.5e-4)."""
    from nonholo.cases.car import car_case
    from nonholo.controllers.delay_line import parameters

    case = car_case()
    _, k, cfg = case.controller.loop(case.plant)
    cp, tp = parameters(k, cfg)
    beta = np.array(case.plant.parameter_vector(), dtype=float)
    q = case.controller.reference.sample(0.7).q + np.array([0.0, 0.1, 0.05, 0.05])
    R2 = np.empty((k.N, 2))
    k.tr_velocity_matrix(q, tp, R2)
    dq = R2 @ np.array([1.1, -0.4])  # on the constraints
    tau = np.array([0.7, -0.2])
    model, plant, lam = np.empty(k.N), np.empty(k.N), np.empty(k.M)
    lpred.model_acceleration(k, q, dq, beta, tau, cp, tp, cfg, model)
    lp.plant_accel(k, 0.7, q, dq, tau, cfg, plant, lam)
    np.testing.assert_allclose(model, plant, rtol=0, atol=1e-10)


def test_the_face_says_the_prediction_failed_not_that_the_measured_state_is_not_finite():
    """At m̂ = Î0 = 0 (a start the law itself accepts) the model's reduced inertia R2ᵀD̂R2 is singular and the
    predicted state is NaN: the face's error names the prediction and the fix, not the caller's finite q."""
    cond = Conditions(control_rate=100.0, delay=0.02)
    case = paper_case(delay_prediction=True, conditions=cond)
    rt = case.controller.real_time(delay=0.02)
    rt.reset(estimates=(0.0, 0.0))  # as if adaptation had driven them there (a case refuses to start there)
    with np.errstate(all="ignore"), pytest.raises(InputError, match="state predicted over the delay is not finite") as err:
        rt.update(0.0, case.initial.q, case.initial.dq)
    assert "projection_lower" in str(err.value) and "\n" not in str(err.value)
    plain = paper_case(initial_estimates=(0.0, 0.0), conditions=cond).controller.real_time(delay=None)
    assert np.all(np.isfinite(plain.update(0.0, case.initial.q, case.initial.dq)))  # the law alone is fine there


def test_a_case_whose_initial_estimates_leave_the_prediction_undefined_is_refused_before_it_runs():
    """At m̂ = Î0 = 0 the first sample's prediction is NaN (the run then ended with no sample recorded and a
    traceback while building the result): one clear error at construction instead; a start above zero is fine."""
    cond = Conditions(control_rate=100.0, delay=0.02)
    with pytest.raises(InputError, match=r"singular at the initial estimates \[0\.0, 0\.0\].*initial_estimates") as err:
        paper_case(initial_estimates=(0.0, 0.0), delay_prediction=True, conditions=cond)
    assert "\n" not in str(err.value)
    assert paper_case(initial_estimates=(0.01, 0.01), delay_prediction=True, conditions=cond).controller.delay_prediction
