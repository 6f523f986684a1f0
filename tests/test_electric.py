"""Electrically driven robots (docs/electric.md): the motor stage, the current loop, its Lyapunov function, its limits.

Long runs use the compiled backend (one more compiled structure: the paper case with its DC motors); the
identities run the loop kernels as Python at random states.  Tolerances are explicit in each test.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import warnings

import independent_plant as independent
import numpy as np
import pytest
from numpy.testing import assert_allclose

import nonholo
from nonholo import Conditions, InputError, RecordOptions, ShapeError, SolverOptions, ZeroOrderHold
from nonholo.cli.main import main
from nonholo.compiled import CompiledRealTimeController
from nonholo.controllers.current import current_gain_bound
from nonholo.loop import electric as loop_electric
from nonholo.motors import DEFAULT_MOTOR, CurrentLoop, ElectricDrive
from nonholo.sensors import ForceSensor
from nonholo.simulation.case import initial_vector
from nonholo.simulation.executor import PythonExecutor

TIGHT = SolverOptions(rtol=1e-10, atol=1e-12)


def case(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return nonholo.paper_case(**kw)


@pytest.fixture(scope="module")
def electric():
    return case(drive="electric")


@pytest.fixture(scope="module")
def run(electric):
    """The default electric case over the paper's 20 s (compiled backend)."""
    return nonholo.simulate(electric, 20.0, backend="compiled")


# ------------------------------------------------------------------ the actuator model and its inputs
@pytest.mark.parametrize("field", ["inductance", "resistance", "torque_constant", "back_emf_constant", "gear_ratio"])
@pytest.mark.parametrize("value", [0.0, -1e-3, math.nan, math.inf])
def test_motor_parameters_refuse_non_positive_values_naming_the_field(field, value):
    with pytest.raises(InputError, match=f"MotorParameters.{field}="):
        dataclasses.replace(DEFAULT_MOTOR, **{field: value})


def test_the_drive_and_the_current_loop_are_validated():
    with pytest.raises(InputError, match="MotorParameters or a sequence"):
        ElectricDrive(motors=(1.0, 2.0))
    with pytest.raises(InputError, match="voltage_limit"):
        CurrentLoop(DEFAULT_MOTOR, voltage_limit=0.0)
    with pytest.raises(ShapeError, match="3"):
        CurrentLoop(DEFAULT_MOTOR, adaptation=(1.0, 2.0))
    with pytest.raises(ShapeError, match="r = 2 inputs"):
        case(drive="electric", motor=(DEFAULT_MOTOR,) * 3)
    with pytest.raises(InputError, match="drive='electric'"):
        case(motor=DEFAULT_MOTOR)  # an electric option on the torque-driven case
    with pytest.raises(InputError, match="voltage_limit"):  # torque limits do not apply to voltage inputs
        case(drive="electric", conditions=Conditions(torque_limit=0.3))
    with pytest.raises(InputError, match="drive"):
        case(drive="hydraulic")


def test_real_time_face_needs_the_currents_of_an_electric_drive(electric):
    rt = electric.controller.real_time()
    q, dq = electric.initial.q, electric.initial.dq
    with pytest.raises(InputError, match="needs the measured currents"):
        rt.update(0.0, q, dq)
    with pytest.raises(ShapeError):
        rt.update(0.0, q, dq, current=np.zeros(3))
    with pytest.raises(InputError, match="current"):
        rt.update(0.0, q, dq, current=[math.nan, 0.0])
    with pytest.raises(InputError, match="torque-driven"):
        case().controller.real_time().update(0.0, q, dq, current=np.zeros(2))
    v = rt.update(0.0, q, dq, current=np.zeros(2))
    assert v.shape == (2,) and np.all(np.isfinite(v))


def test_default_current_gain_dominates_the_torque_error(electric):
    """K_i = 2 × ¼ λ_max(Mᵀ Kd⁻¹ M): for the paper's robot ¼ λ_max = (N k_t)²/(2 k_e r²) whatever q (B lies in range R2)."""
    ctrl = electric.controller
    nk, ke, r = DEFAULT_MOTOR.torque_per_ampere, 5.0, electric.plant.params.r
    for q in (electric.initial.q, np.array([0.3, -1.0, 2.0])):
        bound = current_gain_bound(ctrl.model, ctrl.transform, ctrl.gains.damping, ctrl.current_loop, q)
        assert bound == pytest.approx(nk**2 / (2 * ke * r**2), rel=1e-12)
    assert ctrl.current_loop.current_gain[0] == pytest.approx(2 * nk**2 / (2 * ke * r**2), rel=1e-12)
    with pytest.warns(nonholo.NonholoWarning, match="V_e need not decrease"):
        case(drive="electric", current_gain=1.0)


# ------------------------------------------------------------------ the Lyapunov argument, as identities
def _random_state(ex, z0, rng):
    """A state near the reference: z0 moved, with J q̇ = 0, currents and filter states apart, β̂_e off."""
    z = z0.copy()
    th = rng.uniform(-1, 1)
    v, w = rng.normal(1.5, 0.3), rng.normal(1.0, 0.2)
    z[:3] = [2.0 + rng.normal(0, 0.3), rng.normal(0, 0.3), math.pi / 2 + th]
    z[3:6] = [-v * math.sin(z[2]), v * math.cos(z[2]), w]
    k = ex.k
    z[k.Z_I : k.Z_I + 2] = rng.normal(0.5, 0.5, 2)
    z[k.Z_IF : k.Z_IF + 2] = rng.normal(0.5, 0.5, 2)
    z[k.Z_BE : k.Z_BE + k.PE] *= rng.uniform(0.6, 1.4, k.PE)
    return z


def _rates(ex, t, z):
    dz, aux = np.empty(ex.nz), np.empty(ex.structure.layout.naux)
    assert ex.derivative(t, z, dz, aux)
    return dz


def _along(ex, fn, t, z, h=1e-6):
    """d/dt fn(t, z(t)) along the closed loop at (t, z), central difference."""
    dz = _rates(ex, t, z)
    return (fn(t + h, z + h * dz) - fn(t - h, z - h * dz)) / (2 * h)


def test_electrical_part_of_the_lyapunov_derivative_is_minus_e_K_e(electric, rng):
    """d/dt(½ eᵀ L e + ½ β̃_eᵀ Γ_e β̃_e) = −eᵀ K_i e (E11): the β̃_e terms cancel for every β̂_e."""
    ex = PythonExecutor(electric, ForceSensor())
    k, gain = ex.k, electric.controller.current_loop.gains(2)
    z0 = initial_vector(electric)
    for _ in range(4):
        z = _random_state(ex, z0, rng)
        got = _along(ex, lambda t, zz: loop_electric.electric_energy(k, ex.cfg, zz), 0.7, z)
        e = z[k.Z_I : k.Z_I + 2] - z[k.Z_IF : k.Z_IF + 2]
        assert got == pytest.approx(-np.sum(gain * e**2), rel=1e-6, abs=1e-9)


def test_flipped_electrical_adaptation_breaks_the_identity(electric, rng, monkeypatch):
    ex = PythonExecutor(electric, ForceSensor())
    k, gain = ex.k, electric.controller.current_loop.gains(2)
    original = loop_electric.electric_rate

    def flipped(*args):
        original(*args)
        args[-1][...] = -args[-1]

    monkeypatch.setattr(loop_electric, "electric_rate", flipped)
    z = _random_state(ex, initial_vector(electric), rng)
    got = _along(ex, lambda t, zz: loop_electric.electric_energy(k, ex.cfg, zz), 0.7, z)
    e = z[k.Z_I : k.Z_I + 2] - z[k.Z_IF : k.Z_IF + 2]
    assert abs(got + np.sum(gain * e**2)) > 1e-3


def test_torque_error_enters_the_mechanical_derivative_as_xi_R2T_B_delta_tau(electric, rng):
    """V̇ along the electric loop − V̇ along the torque loop at the same (t, q, q̇, β̂) = ξᵀ R2ᵀ B (N k_t i − τ*) (E10)."""
    torque = case()
    ex_e, ex_t = PythonExecutor(electric, ForceSensor()), PythonExecutor(torque, ForceSensor())
    n, p, t = 3, 2, 0.7

    def V(executor):
        return lambda tt, zz: float(executor.outputs(np.array([tt]), zz.reshape(1, -1))["V"][0])

    for _ in range(3):
        z = _random_state(ex_e, initial_vector(electric), rng)
        zt = z[: 2 * n + p].copy()
        row_e = ex_e.outputs(np.array([t]), z.reshape(1, -1))
        tau_star = ex_t.outputs(np.array([t]), zt.reshape(1, -1))["tau"][0]
        xi, q = row_e["xi"][0], z[:n]
        R2 = electric.transform.velocity_matrix(q)
        predicted = xi @ R2.T @ electric.plant.input_matrix(q) @ (row_e["tau"][0] - tau_star)
        got = _along(ex_e, V(ex_e), t, z) - _along(ex_t, V(ex_t), t, zt)
        assert got == pytest.approx(predicted, rel=1e-5, abs=1e-8)


# ------------------------------------------------------------------ the closed loop
def test_whole_loop_tracks_the_circle_and_the_current_error_converges(run):
    """The documented figures (docs/electric.md §8.1, first row): 1.03 mm at 20 s, settled at 7.1 s, 14.2 V, 1.87 A."""
    m = run.metrics()
    assert run.status.ok and m["tracking_status"] == "converged"
    assert m["final_position_error"] == pytest.approx(1.03e-3, rel=0.02)  # m at 20 s, default motors (1.0335e-3)
    assert m["settling_time"] == pytest.approx(7.1, abs=0.05)
    assert m["peak_voltage"] == pytest.approx(14.2, rel=0.005) and m["peak_current"] == pytest.approx(1.87, rel=0.005)
    e = np.abs(run.current - run.current_reference)  # i − i* (includes the command filter's lag)
    assert e[0].max() > 1.0  # i(0) = 0 while i*(0) ≈ 2.2 A
    assert e[run.t >= 5.0].max() < 1e-4 and m["final_current_error"] < 1e-6  # A
    late = np.abs(run.current - run.current_filtered)[run.t >= 10.0]
    assert late.max() < 1e-6
    assert run.beta_hat[:, 0].min() > 0.05 and m["impossible_estimates"] == []  # without a limit m̂ stays positive (0.069 kg)
    assert len(m["electrical_estimates"]) == 6 and m["electrical_estimates"][2] == pytest.approx(0.011, rel=1e-3)  # k̂_b → k_b


def test_extended_lyapunov_function_does_not_increase(run):
    """V_e (E9) along the 20 s run: non-increasing on the record grid to 1e-9 of V_e(0) (the filter error term stays below it)."""
    dV = np.diff(run.V_e)
    assert dV.max() <= 1e-9 * run.V_e[0]
    assert np.all(run.V_e >= run.V - 1e-15)  # the electrical terms are ≥ 0
    assert run.V_e[-1] < 0.3 * run.V_e[0]


def test_voltage_driven_loop_approaches_torque_driven_as_inductance_vanishes():
    """max |q − q_torque| over 5 s shrinks in proportion to L (exact nominal motor; T_f = 4 L/R): the singular-perturbation limit."""
    torque = nonholo.simulate(case(t_final=5.0), 5.0, backend="compiled")
    diffs = []
    for L in (1e-3, 3e-4, 1e-4):
        motor = dataclasses.replace(DEFAULT_MOTOR, inductance=L)
        res = nonholo.simulate(case(drive="electric", motor=motor, motor_nominal=motor, t_final=5.0), 5.0, backend="compiled")
        diffs.append(float(np.abs(res.q - torque.q).max()))
    assert diffs[0] < 1e-2  # m (measured 3.5e-3, 1.0e-3, 3.5e-4)
    for a, b in itertools.pairwise(diffs):
        assert b < 0.45 * a  # L shrinks by 3.3 each step


def test_sampled_loop_at_1khz_tracks_as_the_continuous_loop(electric, run):
    """The real-time law at 1 kHz under a zero-order hold (v held; (q, q̇, i) by 10 RK4 substeps) against continuous control."""
    zoh = nonholo.simulate(electric, 20.0, backend="compiled", sampling=ZeroOrderHold(rate=1000.0, substeps=10))
    mz, mc = zoh.metrics(), run.metrics()
    assert zoh.status.ok and mz["final_position_error"] < 0.01
    assert mz["final_position_error"] == pytest.approx(mc["final_position_error"], rel=0.05)
    assert np.abs(zoh.q - run.q).max() < 2e-3  # m (measured 7.8e-4, the first instants)
    assert np.diff(zoh.V_e).max() <= 1e-9 * zoh.V_e[0]


def test_real_time_face_is_the_sampled_loop_law(electric):
    """Replaying the recorded (t, q, q̇, i) of a 1 kHz run into case.controller.real_time() gives the applied voltages."""
    zoh = nonholo.simulate(electric, 0.03, sampling=ZeroOrderHold(rate=1000.0, substeps=10), record=RecordOptions(interval=1e-3))
    k = PythonExecutor(electric, ForceSensor()).k
    rt, crt = electric.controller.real_time(), CompiledRealTimeController(electric)
    for i, t in enumerate(zoh.t):
        q, dq, cur = zoh.q[i], zoh.dq[i], zoh.current[i]
        v = rt.update(t, q, dq, current=cur)
        assert_allclose(v, zoh.voltage[i], rtol=1e-12, atol=1e-12)
        assert_allclose(crt.update(t, q, dq, current=cur), v, rtol=1e-9, atol=1e-12)
    assert_allclose(rt.electrical_estimates, zoh.electrical_estimates[-1], rtol=1e-12)
    assert rt.electrical_estimates.shape == (k.PE,)


def test_backends_agree(electric):
    """scipy (compiled kernels) against the compiled integrators at tight tolerance, and the kernels run as Python."""
    a = nonholo.simulate(electric, 0.3, solver=TIGHT)
    b = nonholo.simulate(electric, 0.3, solver=TIGHT, backend="compiled")
    for name in ("q", "dq", "current", "current_filtered", "voltage", "electrical_estimates", "V_e"):
        assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-8, atol=1e-9, err_msg=name)
    py = nonholo.simulate(electric, 0.02, solver=TIGHT, execution="python")
    cc = nonholo.simulate(electric, 0.02, solver=TIGHT)
    for name in ("q", "current", "voltage", "V_e"):
        assert_allclose(py.__getattribute__(name), cc.__getattribute__(name), rtol=1e-10, atol=1e-12, err_msg=name)


def test_voltage_limit_is_respected_and_where_tracking_is_lost():
    """12 V: the limit binds and the circle is tracked; 9 V is below the outer wheel's back-EMF N k_b ω = 9.08 V: lost."""
    ok = nonholo.simulate(case(drive="electric", voltage_limit=12.0), 20.0, backend="compiled")
    assert np.abs(ok.voltage).max() <= 12.0 + 1e-12
    assert ok.metrics()["peak_voltage"] == pytest.approx(12.0, abs=1e-12)
    assert ok.metrics()["final_position_error"] < 0.01
    # the mass estimate goes negative under the limit (docs/electric.md §8.1: −0.30 kg at 0.6 s, −0.037 kg at 20 s)
    m_hat = ok.beta_hat[:, 0]
    assert m_hat.min() == pytest.approx(-0.297, abs=0.01) and ok.t[m_hat.argmin()] == pytest.approx(0.6, abs=0.05)
    assert m_hat[-1] == pytest.approx(-0.037, abs=0.005)
    assert ok.metrics()["impossible_estimates"] == [f"m = {m_hat[-1]:.4g} kg < 0"]
    lost = nonholo.simulate(case(drive="electric", voltage_limit=9.0), 20.0, backend="compiled")
    assert lost.status.ok and lost.metrics()["tracking_status"] == "not_converged"


def test_torque_driven_results_have_empty_electric_records(paper_result):
    r = paper_result
    assert r.current.shape == (len(r.t), 0) and r.voltage.shape == (len(r.t), 0) and r.electrical_estimates.shape == (len(r.t), 0)
    assert_allclose(r.V_e, r.V, rtol=0, atol=0)
    m = r.metrics()
    assert all(m[key] is None for key in ("peak_voltage", "peak_current", "final_current_error", "electrical_estimates"))
    assert "current1" not in r.columns()


def test_paper_command_with_an_electric_drive(tmp_path):
    rc = main(["paper", "--drive", "electric", "--out", str(tmp_path), "--t-final", "2", "--backend", "compiled", "--quiet"])
    assert rc == 0
    for name in ("currents.png", "voltages.png", "electrical_estimates.png", "drive_comparison.png", "timeseries.csv"):
        assert (tmp_path / name).is_file(), name
    m = json.loads((tmp_path / "metrics.json").read_text())
    for key in ("peak_voltage", "peak_current", "final_current_error", "electrical_estimates"):
        assert m[key] is not None, key
    assert m["drive_comparison"]["torque_driven"]["final_position_error"] is not None
    assert m["provenance"]["drive"]["current_loop"]["current_gain"]
    header = (tmp_path / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert {"current1", "voltage1", "current1_reference", "kb1_hat", "V_e"} <= set(header)
    assert main(["paper", "--voltage-limit", "12", "--out", str(tmp_path / "x"), "--quiet"]) == 2  # needs --drive electric


# ------------------------------------------------------------------ the motor model against one written in the test
def test_the_motor_and_robot_rates_are_those_of_the_model_written_in_the_test(electric, rng):
    """At random admissible states: di/dt = (v − R i − k_b N ω)/L and the robot driven by τ = N k_t i (Newton in the
    forward speed and the turn rate, tests/independent_plant.py), with v the loop's own voltage."""
    ex = PythonExecutor(electric, ForceSensor())
    k, motor, params = ex.k, electric.drive.motors_for(2)[0], electric.plant.params
    for _ in range(6):
        z = _random_state(ex, initial_vector(electric), rng)
        dz = _rates(ex, 0.7, z)
        volts = ex.outputs(np.array([0.7]), z.reshape(1, -1))["voltage"][0]
        s = independent.reduced(z[:3], z[3:6])
        omega = independent.wheel_speeds(params, s[3], s[4])
        i = z[k.Z_I : k.Z_I + 2]
        assert_allclose(dz[k.Z_I : k.Z_I + 2], independent.motor_current_rate(motor, volts, i, omega), rtol=1e-12, atol=1e-9)
        ds = independent.reduced_rate(params, s, independent.motor_torque(motor, i))
        th, v, w = s[2], s[3], s[4]
        ddq = [-ds[3] * math.sin(th) - v * w * math.cos(th), ds[3] * math.cos(th) - v * w * math.sin(th), ds[4]]
        assert_allclose(dz[3:6], ddq, rtol=1e-12, atol=1e-12)


def _electric_loop(case, t_final: float, rate: float, substeps: int):
    """The sampled electric loop on the plant written in the test: v from the real-time face, (x, y, θ, v, ω, i) by RK4."""
    motor, params = case.drive.motors_for(2)[0], case.plant.params
    h, n = 1.0 / rate, int(round(t_final * rate))

    def f(t, state, volts):
        s, i = state[:5], state[5:]
        ds = independent.reduced_rate(params, s, independent.motor_torque(motor, i))
        return np.concatenate([ds, independent.motor_current_rate(motor, volts, i, independent.wheel_speeds(params, s[3], s[4]))])

    rt = case.controller.real_time()
    state = np.concatenate([independent.reduced(case.initial.q, case.initial.dq), case.drive.initial_currents(2)])
    qs, currents = [], []
    for step in range(n + 1):
        q, dq = independent.generalised(state[:5])
        qs.append(q)
        currents.append(state[5:].copy())
        if step < n:
            state = independent.rk4(f, state, np.asarray(rt.update(step * h, q, dq, current=state[5:]), float), h, substeps, step * h)
    return np.array(qs), np.array(currents)


def test_the_sampled_electric_loop_is_the_one_on_the_plant_written_in_the_test(electric):
    """1 kHz, 10 substeps, 0.3 s (the current's transient from i(0) = 0 included): states and currents agree."""
    run = nonholo.simulate(electric, 0.3, sampling=ZeroOrderHold(rate=1000.0, substeps=10), record=RecordOptions(interval=1e-3))
    q, current = _electric_loop(electric, 0.3, 1000.0, 10)
    assert np.abs(current).max() > 1.0  # the currents move (A)
    assert_allclose(run.q, q, rtol=0, atol=1e-10)  # measured 1.6e-13 m
    assert_allclose(run.current, current, rtol=0, atol=1e-9)  # measured 2.7e-12 A
    wrong = dataclasses.replace(electric, drive=ElectricDrive(dataclasses.replace(DEFAULT_MOTOR, back_emf_constant=0.0121)))
    q_wrong, _ = _electric_loop(wrong, 0.3, 1000.0, 10)
    assert np.abs(run.q - q_wrong).max() > 1e-3  # a 10 % error in k_b would be seen (measured 7.2 mm)
