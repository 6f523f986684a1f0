"""Realistic conditions (nonholo.Conditions) and adaptation safeguards: their effects, reproducibility and backends.

The runs use the compiled backend (one extra compiled structure: the paper
case with conditions on) or the kernels run as Python; each effect is
checked against the ideal run so that a condition that does nothing fails.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import independent_plant as independent
import numpy as np
import pytest
from numpy.testing import assert_allclose

import nonholo
from nonholo import AdaptationSafeguards, Conditions, InputDisturbance, Payload, RecordOptions
from nonholo.errors import InputError, ShapeError
from nonholo.loop import conditions as loop_conditions
from nonholo.loop import plant as loop_plant
from nonholo.loop.assemble import loop_structure, pack_parameters
from nonholo.loop.binding import PythonBinding
from nonholo.loop.measurement_noise import noise_measure
from nonholo.sensors import ForceSensor

THRESHOLD = nonholo.status.TRACKING_THRESHOLD


def case(**conditions):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return nonholo.paper_case(conditions=Conditions(**conditions))


def late_error(result, t_from=10.0) -> float:
    """Mean planar position error over [t_from, t_final], m."""
    e = np.hypot(*(result.q[:, :2] - result.q_desired[:, :2]).T)
    return float(e[result.t >= t_from].mean())


@pytest.fixture(scope="module")
def ideal():
    return nonholo.simulate(case(), 20.0, backend="compiled")


def _on_samples(rate: float, t_final: float, substeps: int = 1, **conditions):
    """nonholo's sampled run recorded at the samples, and the same loop on the plant written in the test."""
    c = case(control_rate=rate, control_substeps=substeps, **conditions)
    r = nonholo.simulate(c, t_final, backend="compiled", record=RecordOptions(interval=1.0 / rate))
    return c, r


def test_coarse_hold_and_delay_degrade_tracking_but_keep_it(ideal):
    """10 Hz, and 100 Hz with a 55 ms delay: the runs are the loop on the independent plant, and cost what was measured
    (mean error over 10–20 s 5.57 mm and 9.05 mm against 3.96 mm continuous), still converged."""
    base = late_error(ideal)
    assert base == pytest.approx(3.956e-3, rel=0.01)
    for rate, delay, measured in ((10.0, 0.0, 5.573e-3), (100.0, 0.055, 9.048e-3)):
        fine, on_samples = _on_samples(rate, 20.0, substeps=10, delay=delay)  # RK4 in other coordinates: resolve it
        _, q, _, _ = independent.sampled_loop(fine, 20.0, rate, delay=delay, substeps=10)
        assert_allclose(on_samples.q, q, rtol=0, atol=1e-8)  # the same loop
        r = nonholo.simulate(case(control_rate=rate, delay=delay), 20.0, backend="compiled")
        assert r.status.ok and r.metrics()["converged"]
        assert late_error(r) == pytest.approx(measured, rel=0.01)
        assert late_error(r) > 1.3 * base  # worse than the continuous loop (×1.41, ×2.29) …
        assert r.metrics()["final_position_error"] < THRESHOLD  # … but still tracking
    assert r.stats["delay_s"] == pytest.approx(0.055, abs=1e-12)


@pytest.mark.parametrize("delay", [0.0, 0.02, 0.013, 0.005])
def test_delay_shifts_the_applied_input_by_exactly_the_delay(delay):
    """Whole (2 periods), fractional (1.3) and sub-period (0.5) delays at 100 Hz: the run is the loop on the plant
    written in the test, whose command of sample k reaches the plant at t_k + delay; one period more or less is far."""
    c, r = _on_samples(100.0, 1.0, substeps=10, delay=delay)
    t, q, dq, applied = independent.sampled_loop(c, 1.0, 100.0, delay=delay, substeps=10)
    assert_allclose(r.t, t, rtol=0, atol=1e-12)
    assert_allclose(r.q, q, rtol=0, atol=1e-11)  # measured 2.5e-14
    assert_allclose(r.dq, dq, rtol=0, atol=1e-11)
    assert_allclose(r.tau[:-1], applied[:-1], rtol=0, atol=1e-12)  # τ recorded at t_k: the input held from t_k
    for wrong in (delay + 0.01, max(delay - 0.01, 0.0) if delay >= 0.01 else delay + 0.005):
        _, q_wrong, *_ = independent.sampled_loop(c, 1.0, 100.0, delay=wrong, substeps=10)
        assert np.abs(r.q - q_wrong).max() > 1e-3  # measured 0.012–0.017 m for one period more
    if delay == 0.02:
        plain = nonholo.simulate(case(control_rate=100.0), 0.2, backend="compiled")
        assert_allclose(r.tau[:2], 0.0, atol=0)  # nothing applied before the first command arrives
        assert_allclose(r.tau[2], plain.tau[0], rtol=1e-12)  # the first command, computed from the same initial state


@pytest.mark.parametrize("sampled", [False, True])
def test_torque_never_exceeds_the_limit_and_the_limit_binds(ideal, sampled):
    limit = 0.3
    assert ideal.metrics()["peak_torque"] > limit + 0.1  # the limit is active
    kw = {"control_rate": 100.0} if sampled else {}
    r = nonholo.simulate(case(torque_limit=limit, **kw), 20.0, backend="compiled")
    assert np.abs(r.tau).max() <= limit + 1e-15
    assert r.metrics()["peak_torque"] == pytest.approx(limit, abs=1e-12)


def test_torque_rate_limit_bounds_each_sample_step():
    rate, hz = 5.0, 100.0
    r = nonholo.simulate(case(control_rate=hz, torque_rate_limit=rate), 5.0, backend="compiled")
    steps = np.abs(np.diff(r.tau, axis=0))
    assert steps.max() <= rate / hz * (1 + 1e-12)
    assert steps.max() == pytest.approx(rate / hz, rel=1e-9)  # and it binds


def test_friction_dissipates_exactly_its_power():
    """At admissible velocities (J q̇ = 0, forward speed and turn both nonzero): the friction's change of q̈ is the one
    of the plant written in the test (wheel speeds (v ± L ω)/r), and q̇ᵀ D (q̈_f − q̈_0) = −Σ ω_j f_j(ω_j) < 0."""
    fv, fc, ws = (0.01, 0.02), 0.03, 0.5
    c = case(friction_viscous=fv, friction_coulomb=fc, friction_velocity=ws)
    plant, ctrl = c.plant, c.controller
    st = loop_structure(plant, ctrl, ForceSensor(), c.conditions)
    k, cfg = PythonBinding.of(st), pack_parameters(st, plant, ctrl, ForceSensor(), 0.0, c.conditions)
    st0 = loop_structure(plant, ctrl, ForceSensor())
    k0, cfg0 = PythonBinding.of(st0), pack_parameters(st0, plant, ctrl, ForceSensor(), 0.0)
    friction = {"viscous": fv, "coulomb": (fc, fc), "velocity": ws}
    rng = np.random.default_rng(1)
    for _ in range(8):
        s = np.concatenate([rng.normal(size=3), rng.uniform(0.2, 2.0, 1) * rng.choice([-1, 1]), rng.normal(size=1)])
        q, dq = independent.generalised(s)
        assert abs(plant.constraint_matrix(q) @ dq).max() < 1e-15  # admissible
        v, w = s[3], s[4]
        omega = independent.wheel_speeds(plant.params, v, w)
        assert_allclose(plant.input_matrix(q).T @ dq, omega, rtol=1e-14)  # the model's ω = Bᵀ q̇ is the wheels' speed
        tau = rng.normal(size=2)
        a_f, a_0, lam = np.empty(3), np.empty(3), np.empty(1)
        loop_plant.plant_accel(k, 0.0, q, dq, tau, cfg, a_f, lam)
        loop_plant.plant_accel(k0, 0.0, q, dq, tau, cfg0, a_0, lam)
        d_f = independent.reduced_rate(plant.params, s, tau, friction) - independent.reduced_rate(plant.params, s, tau)
        th = q[2]
        expected = np.array([-d_f[3] * math.sin(th), d_f[3] * math.cos(th), d_f[4]])  # the centripetal terms cancel
        assert_allclose(a_f - a_0, expected, rtol=1e-12, atol=1e-14)
        power = -np.sum(omega * independent.friction_torques(omega, **friction))
        assert power < 0
        assert dq @ plant.mass_matrix(q) @ (a_f - a_0) == pytest.approx(power, rel=1e-10, abs=1e-14)


def test_a_run_with_friction_is_the_loop_on_the_independent_plant():
    """Friction in the closed loop (100 Hz, 4 substeps, 2 s) against the plant written in the test; without it, far."""
    fv, fc, ws = (2e-3, 4e-3), 0.01, 0.5
    c, r = _on_samples(100.0, 2.0, substeps=4, friction_viscous=fv, friction_coulomb=fc, friction_velocity=ws)
    friction = {"viscous": fv, "coulomb": (fc, fc), "velocity": ws}
    _, q, dq, _ = independent.sampled_loop(c, 2.0, 100.0, friction=friction, substeps=4)
    assert_allclose(r.q, q, rtol=0, atol=1e-9)  # measured 6.5e-11 (RK4 in other coordinates: 1.7e-8 with 1 substep)
    assert_allclose(r.dq, dq, rtol=0, atol=1e-9)
    _, q_free, *_ = independent.sampled_loop(c, 2.0, 100.0, substeps=4)
    assert np.abs(r.q - q_free).max() > 0.1  # the friction matters here (measured 0.87 m)


_SINE = {"amplitude": 0.02, "frequency": 0.7, "phase": 0.3}


@pytest.mark.parametrize(
    ("conditions", "loop"),
    [
        ({"torque_limit": 0.2}, {"torque_limit": 0.2}),
        ({"torque_rate_limit": 2.0}, {"torque_rate_limit": 2.0}),
        ({"torque_limit": 0.2, "torque_rate_limit": 2.0, "delay": 0.013}, {"torque_limit": 0.2, "torque_rate_limit": 2.0, "delay": 0.013}),
        (
            {"disturbance": InputDisturbance("sinusoid", **_SINE)},
            {"disturbance": lambda t: np.full(2, _SINE["amplitude"] * math.sin(2 * math.pi * _SINE["frequency"] * t + _SINE["phase"]))},
        ),
        ({"payload": Payload(time=0.5025, add={"m": 0.3, "I0": 0.1})}, {"payload": (0.5025, {"m": 0.3, "I0": 0.1})}),
    ],
    ids=["torque_limit", "torque_rate_limit", "limits_and_delay", "disturbance", "payload"],
)
def test_each_condition_is_the_loop_on_the_independent_plant(conditions, loop):
    """The actuator limits (the output stage: slew from rest, then clip), a sinusoidal input disturbance and a payload
    (the true m, I0 step at its time, between two Runge–Kutta stages) at 100 Hz over 2 s, against the loop written in
    the test; each condition changes the run by more than a millimetre."""
    c, r = _on_samples(100.0, 2.0, substeps=4, **conditions)
    _, q, dq, applied = independent.sampled_loop(c, 2.0, 100.0, substeps=4, **loop)
    assert_allclose(r.q, q, rtol=0, atol=1e-10)  # measured ≤ 1.3e-12
    assert_allclose(r.dq, dq, rtol=0, atol=1e-10)
    assert_allclose(r.tau[:-1], applied[:-1], rtol=0, atol=1e-11)
    _, q_ideal, *_ = independent.sampled_loop(c, 2.0, 100.0, substeps=4)
    assert np.abs(q - q_ideal).max() > 1e-3  # measured 0.014 (payload) to 0.23 m


def test_friction_without_compensation_leaves_a_larger_error(ideal):
    r = nonholo.simulate(case(friction_viscous=5e-4, friction_coulomb=0.005), 20.0, backend="compiled")
    assert late_error(r) > 10 * late_error(ideal)


def test_payload_step_is_recovered_by_adaptation():
    """+1 kg, +0.5 kg·m² picked up at t = 2 s (the robot still accelerating): felt, recovered, better with adaptation."""
    payload = Payload(time=2.0, add={"m": 1.0, "I0": 0.5})
    plain = nonholo.simulate(case(), 30.0, backend="compiled")
    r = nonholo.simulate(case(payload=payload), 30.0, backend="compiled")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        frozen_case = nonholo.paper_case(adaptation=1e6, conditions=Conditions(payload=payload))  # Γ⁻¹ ≈ 0: no adaptation
    frozen = nonholo.simulate(frozen_case, 30.0, backend="compiled")
    e_plain = np.hypot(*(plain.q[:, :2] - plain.q_desired[:, :2]).T)
    e = np.hypot(*(r.q[:, :2] - r.q_desired[:, :2]).T)
    early = r.t < 1.9  # (the adaptive step that meets the jump is shorter: the samples next to it differ by round-off)
    assert_allclose(e[early], e_plain[early], rtol=0, atol=1e-8)  # nothing happens before the pick-up
    window = (r.t > 2.0) & (r.t < 10.0)
    assert np.abs(e[window] - e_plain[window]).max() > 1e-3  # the step is felt …
    assert r.metrics()["final_position_error"] < THRESHOLD  # … and recovered
    assert r.metrics()["final_position_error"] < 0.6 * frozen.metrics()["final_position_error"]  # the adaptation's doing
    # V uses the true β after the step: β̃ jumps by the payload, so V jumps up at t = 2 s
    i = np.searchsorted(r.t, 2.0)
    assert r.V[i + 1] - r.V[i - 1] > 0.5 * 0.36 * (1.0**2 + 0.5**2) * 0.5


def test_payload_names_must_be_plant_parameters():
    with pytest.raises(InputError, match="not parameters of the plant"):
        case(payload=Payload(time=1.0, add={"mass": 0.3}))


def test_same_seed_reproduces_bit_for_bit_and_another_seed_differs():
    kw = dict(control_rate=100.0, noise_q_std=0.002, noise_dq_std=0.01, disturbance=InputDisturbance("noise", 0.02, bandwidth=2.0))
    a = nonholo.simulate(case(seed=7, **kw), 3.0, backend="compiled")
    b = nonholo.simulate(case(seed=7, **kw), 3.0, backend="compiled")
    c = nonholo.simulate(case(seed=8, **kw), 3.0, backend="compiled")
    assert np.array_equal(a.q, b.q) and np.array_equal(a.tau, b.tau)
    assert np.abs(a.q - c.q).max() > 1e-5
    p1 = nonholo.simulate(case(seed=7, **kw), 0.5, execution="python")
    p2 = nonholo.simulate(case(seed=7, **kw), 0.5, execution="python")
    assert np.array_equal(p1.q, p2.q)


def _noise_generator(seed: int, n: int = 3):
    """g(sample) → (g_q, g_dq), shape (n,) each: the loop's generator with unit standard deviations."""
    k = type("K", (), {"N": n, "O_seed": 0, "O_q_std": 1, "O_dq_std": 1 + n})()  # the noise block's names
    cfg = np.concatenate([[float(seed)], np.ones(2 * n)])

    def g(sample: int):
        qm, dqm = np.zeros(n), np.zeros(n)  # the measure hook adds the noise to the measured values
        noise_measure(k, sample, np.zeros(n), np.zeros(n), cfg, qm, dqm)
        return qm, dqm

    return g


def test_measurement_noise_is_standard_gaussian():
    """Every channel of q and q̇ (6 for n = 3), 2·10⁴ samples: mean 0, std 1, the Gaussian's mass within 1σ and beyond
    3σ, no correlation between channels, between consecutive samples, or with another seed's stream (5-sigma bounds)."""
    n_samples = 20_000
    g, other = _noise_generator(3), _noise_generator(4)
    a = np.array([np.concatenate(g(s)) for s in range(n_samples)])  # (samples, 6)
    b = np.array([np.concatenate(other(s)) for s in range(n_samples)])
    bound = 5 / math.sqrt(n_samples)
    assert abs(a.mean(axis=0)).max() < bound
    assert abs(a.std(axis=0) - 1).max() < 5 / math.sqrt(2 * n_samples)
    for p, inside in ((math.erf(1 / math.sqrt(2)), np.abs(a) < 1), (math.erfc(3 / math.sqrt(2)), np.abs(a) > 3)):
        assert abs(inside.mean(axis=0) - p).max() < 5 * math.sqrt(p * (1 - p) / n_samples)
    corr = np.corrcoef(a.T)
    assert abs(corr - np.eye(6)).max() < bound  # the channels are independent
    for c in range(6):
        assert abs(np.corrcoef(a[:-1, c], a[1:, c])[0, 1]) < bound  # sample k + 1 is not sample k's
        assert abs(np.corrcoef(a[:, c], b[:, c])[0, 1]) < bound  # another seed, another stream
    assert not np.array_equal(a[:, 0], a[:, 1])


def test_sample_ks_noise_enters_the_loop_at_sample_k():
    """A noisy run (100 Hz, 2 s) is the loop on the plant written in the test fed the generator's sample-k noise at
    sample k, per coordinate with its own std; the noise of sample k + 1 instead gives another run."""
    q_std, dq_std = np.array([1e-3, 2e-3, 5e-4]), np.array([0.01, 0.01, 0.01])
    c, r = _on_samples(100.0, 2.0, substeps=4, noise_q_std=tuple(q_std), noise_dq_std=0.01, seed=3)
    g = _noise_generator(3)

    def noise(k):
        gq, gdq = g(k)
        return q_std * gq, dq_std * gdq

    _, q, _, applied = independent.sampled_loop(c, 2.0, 100.0, noise=noise, substeps=4)
    assert_allclose(r.q, q, rtol=0, atol=1e-9)
    assert_allclose(r.tau[:-1], applied[:-1], rtol=0, atol=1e-9)
    *_, applied_next = independent.sampled_loop(c, 2.0, 100.0, noise=lambda k: noise(k + 1), substeps=4)
    assert np.abs(r.tau[:-1] - applied_next[:-1]).max() > 1e-3  # measured 0.03 N·m
    _, q_clean, *_ = independent.sampled_loop(c, 2.0, 100.0, substeps=4)
    assert np.abs(r.q - q_clean).max() > 1e-5  # the noise is felt


ALL_ON = dict(
    control_rate=100.0,
    delay=0.013,
    torque_limit=0.4,
    torque_rate_limit=30.0,
    noise_q_std=(0.001, 0.001, 0.0005),
    noise_dq_std=0.01,
    friction_viscous=2e-4,
    friction_coulomb=0.002,
    disturbance=InputDisturbance("noise", 0.01, bandwidth=3.0),
    payload=Payload(time=2.0005, add={"m": 0.2}),  # not at a Runge–Kutta stage time: both backends see the step at once
    seed=11,
)


def test_scipy_and_compiled_backends_agree_with_every_condition_on():
    c = case(**ALL_ON)
    py = nonholo.simulate(c, 4.0, execution="python")
    co = nonholo.simulate(c, 4.0, backend="compiled")
    assert py.status.ok and co.status.ok
    assert_allclose(co.q, py.q, rtol=0, atol=1e-10)  # the same fixed-step loop: round-off only
    assert_allclose(co.tau, py.tau, rtol=0, atol=1e-10)
    assert_allclose(co.beta_hat, py.beta_hat, rtol=0, atol=1e-10)
    assert np.abs(co.tau).max() <= 0.4 + 1e-15


def test_continuous_backends_agree_with_the_plant_side_conditions():
    kw = {k: v for k, v in ALL_ON.items() if k not in ("control_rate", "delay", "torque_rate_limit", "noise_q_std", "noise_dq_std")}
    c = case(**kw)
    solver = nonholo.SolverOptions(rtol=1e-10, atol=1e-12)
    py = nonholo.simulate(c, 4.0, solver=solver, execution="python")
    co = nonholo.simulate(c, 4.0, solver=solver, backend="compiled")
    assert_allclose(co.q, py.q, rtol=0, atol=1e-7)
    assert_allclose(co.tau, py.tau, rtol=0, atol=1e-6)


def test_batch_engine_runs_the_digital_controller_like_single_runs():
    from nonholo.compiled import run_batch

    c = case(**ALL_ON)
    b = run_batch(c, n_runs=3, t_final=2.0, seeds=np.array([11, 12, 11]))
    single = nonholo.simulate(c, 2.0, backend="compiled")
    assert b.stats["method"] == "RK4-ZOH"
    assert_allclose(b.final_state[0], np.concatenate((single.q[-1], single.dq[-1], single.beta_hat[-1])), rtol=0, atol=1e-12)
    assert np.array_equal(b.final_state[0], b.final_state[2])
    assert np.abs(b.final_state[1] - b.final_state[0]).max() > 1e-6  # another seed, other noise
    assert b.metrics["peak_torque"][0] == pytest.approx(single.metrics()["peak_torque"], abs=1e-12)


def test_real_time_face_applies_the_controller_side_limits():
    c = case()
    rt = c.controller.real_time(conditions=Conditions(control_rate=100.0, torque_limit=0.2, torque_rate_limit=30.0))
    free = c.controller.real_time()
    s = c.reference.sample(0.0)
    q0, dq0 = np.asarray(c.initial.q), np.asarray(c.initial.dq)
    a, b = rt.update(0.0, q0, dq0), free.update(0.0, q0, dq0)
    assert np.abs(b).max() > 0.2 and np.abs(a).max() == pytest.approx(0.2)
    a2 = rt.update(0.01, s.q, s.dq)
    assert np.abs(a2 - a).max() <= 30.0 * 0.01 * (1 + 1e-12)
    assert np.abs(a2).max() <= 0.2


def test_digital_conditions_need_a_control_rate():
    for kw in ({"delay": 0.01}, {"noise_q_std": 0.001}, {"torque_rate_limit": 10.0}):
        with pytest.raises(InputError, match="need control_rate"):
            Conditions(**kw)
    with pytest.raises(InputError, match="torque_limit"):
        Conditions(torque_limit=-1.0)
    with pytest.raises(ShapeError, match="3 values but the model has 2 inputs"):
        case(torque_limit=(1.0, 1.0, 1.0))
    with pytest.raises(InputError, match="differs from the case's digital controller"):
        nonholo.simulate(case(control_rate=100.0), 1.0, sampling=nonholo.ZeroOrderHold(rate=50.0))


# ---------------------------------------------------------------- safeguards
def safeguarded(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return nonholo.paper_case(safeguards=AdaptationSafeguards(**kw), conditions=Conditions(**ALL_ON))


def test_projection_keeps_the_estimates_in_their_box():
    lo, hi = (0.4, 0.3), (0.9, 0.6)
    plain = nonholo.simulate(case(**ALL_ON), 4.0, execution="python")
    assert plain.beta_hat[:, 0].min() < lo[0]  # unprojected, m̂ leaves the box
    r = nonholo.simulate(safeguarded(projection_lower=lo, projection_upper=hi), 4.0, execution="python")
    assert np.all(r.beta_hat >= np.array(lo) - 1e-12) and np.all(r.beta_hat <= np.array(hi) + 1e-12)


def test_leakage_pulls_the_estimates_towards_the_initial_ones():
    plain = nonholo.simulate(case(**ALL_ON), 4.0, execution="python")
    leak = nonholo.simulate(safeguarded(leakage=2.0), 4.0, execution="python")
    beta0 = np.asarray(case().controller.initial_estimates)
    assert np.abs(leak.beta_hat[-1] - beta0).max() < 0.5 * np.abs(plain.beta_hat[-1] - beta0).max()


def test_safeguard_rate_identity():
    """rate − σ(β̂ − β̂₀), zeroed only where it pushes out of the box."""
    k = type("K", (), {"P": 3, "O_SGS": 0, "O_SGB": 1, "O_SGL": 4, "O_SGU": 7})()
    cfg = np.array([0.5, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 2.0, 2.0, 2.0])
    beta = np.array([2.0, 0.0, 1.5])
    rate = np.array([1.0, -1.0, 1.0])
    loop_conditions.safeguard_rate(k, cfg, beta, rate)
    assert_allclose(rate, [0.0, 0.0, 1.0 - 0.5 * 0.5])
    beta, rate = np.array([2.0, 0.0, 1.5]), np.array([-1.0, 1.0, -1.0])
    loop_conditions.safeguard_rate(k, cfg, beta, rate)
    assert_allclose(rate, [-1.0 - 0.5, 1.0 + 0.5, -1.0 - 0.25])


def test_safeguards_are_validated():
    with pytest.raises(InputError, match="leakage"):
        AdaptationSafeguards(leakage=-1.0)
    with pytest.raises(InputError, match="outside the projection box"):
        nonholo.paper_case(safeguards=AdaptationSafeguards(projection_lower=1.0))
    with pytest.raises(InputError, match="box is empty"):
        nonholo.paper_case(safeguards=AdaptationSafeguards(projection_lower=0.5, projection_upper=0.4))


def test_drift_scenario_plain_adaptation_drifts_and_the_safeguard_holds():
    """scenarios/drift.toml: without its [adaptation] table m̂ becomes negative; with it β̂ stays in the box."""
    from nonholo.scenarios import load_scenario
    from nonholo.scenarios.shipped import find_scenario

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        sc = load_scenario(find_scenario("drift"), overrides={"simulation.t_final": 20.0})
        plain_case = sc.rebuild(safeguards=None)
    held = nonholo.simulate(sc.case, 20.0, backend="compiled")
    plain = nonholo.simulate(plain_case, 20.0, backend="compiled")
    assert plain.beta_hat[:, 0].min() < 0.0  # a negative mass: out of its physical range
    lo, hi = np.array([0.1, 0.05]), np.array([2.0, 2.0])
    assert np.all(held.beta_hat >= lo - 1e-9) and np.all(held.beta_hat <= hi + 1e-9)
    assert held.beta_hat[:, 0].min() == pytest.approx(0.1, abs=1e-9)  # the bound is what held it


@pytest.mark.parametrize("sampled", [False, True])
def test_batch_iae_and_control_energy_match_the_single_run_integrals(sampled):
    """IAE and ∫τᵀτ dt of the batch engine (running sums in the integrators) against the recorded series."""
    from nonholo.compiled import run_batch

    c = case(control_rate=100.0) if sampled else case()
    single = nonholo.simulate(c, 10.0, backend="compiled")
    m = single.metrics()
    b = run_batch(c, n_runs=1, t_final=10.0, metrics_on="grid")
    assert m["iae"] > 0.5 and m["control_energy"] > 1e-3
    # the same instants (the 0.01 s grid): equal up to the integrator; held inputs are integrated exactly (ZOH)
    assert b.metrics["iae"][0] == pytest.approx(m["iae"], rel=1e-6)
    assert b.metrics["rms_position_error"][0] == pytest.approx(m["rms_position_error"], rel=1e-6)  # √(∫pe² dt / T) the same way
    assert b.metrics["control_energy"][0] == pytest.approx(m["control_energy"], rel=1e-9 if sampled else 1e-6)
    assert m["rms_position_error"] == pytest.approx(math.sqrt(np.trapezoid(single.position_error**2, single.t) / 10.0), rel=1e-12)


def test_batch_runs_get_their_own_seed_everywhere_and_their_own_payload_and_leakage_centre():
    """Review findings: the disturbance phases follow each run's seed, default seeds of two batches do not overlap,
    a payload adds to each run's own plant parameters, and each run's β̂(0) is its leakage centre (inside the box)."""
    from nonholo.compiled import run_batch
    from nonholo.compiled.batch import run_seed

    dist = InputDisturbance("noise", 0.02, bandwidth=2.0)
    c = case(control_rate=100.0, disturbance=dist, seed=5)
    b = run_batch(c, n_runs=2, t_final=1.0, seeds=np.array([5, 6]))
    single = nonholo.simulate(c, 1.0, backend="compiled")
    assert_allclose(b.final_state[0, :3], single.q[-1], rtol=0, atol=1e-12)  # seed 5 in the batch is the seed-5 run
    assert np.abs(b.final_state[0] - b.final_state[1]).max() > 1e-6  # another seed, another disturbance
    s0, s1 = run_seed(0, np.arange(100)), run_seed(1, np.arange(100))
    assert not set(s0.tolist()) & set(s1.tolist()) and len(set(s0.tolist())) == 100

    pay = case(payload=Payload(time=0.5, add={"m": 0.3}))
    pp = np.array(pay.plant.kernel_parameters(), dtype=float)
    heavy = pp.copy()
    heavy[0] = 1.0  # true m = 1.0 kg (the first kernel parameter of the paper robot)
    rb = run_batch(pay, plant_parameters=np.array([heavy]), t_final=1.0)
    one = nonholo.simulate(
        dataclasses.replace(pay, plant=pay.plant.replace(m=1.0)),
        1.0,
        backend="compiled",
        solver=nonholo.SolverOptions(rtol=1e-6, atol=1e-9),
    )
    assert_allclose(rb.final_state[0, :3], one.q[-1], rtol=0, atol=1e-5)  # 1.0 → 1.3 kg, not back to 0.8

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        sg = nonholo.paper_case(safeguards=AdaptationSafeguards(leakage=1.0, projection_lower=0.1, projection_upper=2.0))
    with pytest.raises(InputError, match="outside the projection box"):
        run_batch(sg, initial_estimates=np.array([[3.0, 0.5]]), t_final=0.5)
    lb = run_batch(sg, initial_estimates=np.array([[1.0, 0.6]]), t_final=0.5)
    ones = dataclasses.replace(sg, controller=_with_estimates(sg.controller, (1.0, 0.6)))
    ref = nonholo.simulate(ones, 0.5, backend="compiled", solver=nonholo.SolverOptions(rtol=1e-6, atol=1e-9))
    assert_allclose(lb.final_state[0, 6:8], ref.beta_hat[-1], rtol=0, atol=1e-6)  # pulled towards its own β̂(0)


def _with_estimates(ctrl, beta0):
    from nonholo.controllers import CascadedAdaptiveController

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return CascadedAdaptiveController(
            ctrl.model, ctrl.transform, ctrl.reference, ctrl.gains, beta0, force_reference=ctrl.force_reference, safeguards=ctrl.safeguards
        )


def test_the_rate_limit_holds_from_the_first_command_and_with_a_delay():
    """The actuator starts at rest: the first command slews too (review finding), also when it arrives late."""
    rate, hz = 5.0, 100.0
    r = nonholo.simulate(case(control_rate=hz, torque_rate_limit=rate, delay=0.02), 2.0, backend="compiled")
    steps = np.abs(np.diff(np.vstack([np.zeros(2), r.tau]), axis=0))
    assert steps.max() <= rate / hz * (1 + 1e-12)
    rt = case().controller.real_time(conditions=Conditions(control_rate=hz, torque_rate_limit=rate))
    c = case()
    assert np.abs(rt.update(0.0, c.initial.q, c.initial.dq)).max() <= rate / hz * (1 + 1e-12)


def test_a_diverging_sampled_run_records_the_sample_that_diverged_and_a_delay_beyond_the_horizon_is_refused():
    r = nonholo.simulate(case(control_rate=3.0), 6.0, backend="compiled", record=nonholo.RecordOptions(divergence_bound=50.0))
    assert r.status is nonholo.RunStatus.DIVERGED
    assert f"t = {r.t[-1]:g}" in r.message  # the record ends at the failure's time, which the message names
    with pytest.raises(InputError, match="not shorter than the horizon"):
        nonholo.simulate(case(control_rate=100.0, delay=2.0), 1.0, backend="compiled")
