"""The car-like robot: chained reference, closed loop through the generic controller, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

import nonholo
from nonholo import InputError
from nonholo.cli.main import main
from nonholo.reference import ChainedReference
from nonholo.transforms import car_chained_transform

#: Tolerances of this file.
TOL = {
    "identity": 1e-12,  # chained-state identities
    "fd": 1e-6,  # central differences in time, step 1e-5 s
    "final_pos": 2e-3,  # m, car final position error at 20 s (measured 4.6e-4 m on the sine)
}

TR = car_chained_transform(0.5)
CAR = nonholo.models.car_robot()


@pytest.fixture(scope="module")
def car():
    return nonholo.car_case()


@pytest.fixture(scope="module")
def car_result(car):
    return nonholo.simulate(car, t_final=20.0)


def test_car_mass_matrix_has_the_steered_wheel_turning_with_the_body():
    """D of the car against the hand derivation, with the wheel's yaw rate θ̇ + φ̇.

    T = ½ m |v_c|² + ½ I_c θ̇² + ½ I_φ (θ̇ + φ̇)², v_c the velocity of the centre
    of mass (x + a cos θ, y + a sin θ), so D[θ, θ] = I_c + m a² + I_φ,
    D[θ, φ] = D[φ, φ] = I_φ, D[x, θ] = −m a sin θ, D[y, θ] = m a cos θ.  A
    model with ½ I_φ φ̇² (the wheel not turning with the body) has D[θ, φ] = 0.
    """
    m, a, I_c, I_phi = 1.3, 0.15, 0.07, 0.02  # not the defaults: no coincidence with CAR_PARAMETERS
    model = nonholo.models.car_robot(m=m, a=a, I_c=I_c, I_phi=I_phi, ell=0.5)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q, dq = rng.uniform(-1.0, 1.0, 4), rng.normal(size=4)
        D = model.mass_matrix(q)
        th = q[2]
        expected = np.array(
            [
                [m, 0.0, -m * a * np.sin(th), 0.0],
                [0.0, m, m * a * np.cos(th), 0.0],
                [-m * a * np.sin(th), m * a * np.cos(th), I_c + m * a * a + I_phi, I_phi],
                [0.0, 0.0, I_phi, I_phi],
            ]
        )
        assert_allclose(D[2, 3], I_phi, rtol=1e-12)  # the coupling of heading and steering
        assert_allclose(D[2, 2], I_c + m * a * a + I_phi, rtol=1e-12)
        assert_allclose(D, expected, atol=TOL["identity"])
        # ½ q̇ᵀ D q̇ is the physical kinetic energy
        vc = dq[:2] + a * dq[2] * np.array([-np.sin(th), np.cos(th)])
        T = 0.5 * m * vc @ vc + 0.5 * I_c * dq[2] ** 2 + 0.5 * I_phi * (dq[2] + dq[3]) ** 2
        assert_allclose(0.5 * dq @ D @ dq, T, rtol=1e-12)
    assert model.parameter_names == ("m", "m_a", "I_r", "I_phi")
    assert_allclose(model.parameter_vector(), [m, m * a, I_c + m * a * a, I_phi], rtol=1e-12)


def test_car_reduced_regressor_has_no_m_a_column():
    """Along admissible motions R2ᵀY has a zero m_a column (car_robot's docstring); the I_φ column does not vanish."""
    rng = np.random.default_rng(11)
    rows = []
    for _ in range(5):
        q = np.array([*rng.uniform(-1.0, 1.0, 2), *rng.uniform(-0.6, 0.6, 2)])
        u, du = rng.normal(size=2), rng.normal(size=2)
        R2 = TR.velocity_matrix(q)
        dq = R2 @ u
        Phi = R2.T @ CAR.regressor(q, dq, dq, R2 @ du + TR.velocity_matrix_rate(q, dq) @ u)
        assert_allclose(Phi[:, 1], 0.0, atol=TOL["identity"])
        rows.append(Phi[0, 3])
    assert np.max(np.abs(rows)) > 1e-3


@pytest.mark.parametrize("ref", [ChainedReference.sine(TR), ChainedReference.lane_change(TR)], ids=["sine", "lane-change"])
def test_chained_reference_satisfies_the_chained_form(ref):
    h = 1e-5
    for t in np.linspace(0.0, 15.0, 31):
        x, u, du = ref.chained(t)
        xp, up, _ = ref.chained(t + h)
        xm, um, _ = ref.chained(t - h)
        # ẋ_d = g(x_d) u_d and u̇_d = d/dt u_d
        assert_allclose((xp - xm) / (2 * h), TR.chained_vector_fields(x) @ u, atol=TOL["fd"])
        assert_allclose((up - um) / (2 * h), du, atol=TOL["fd"])
        assert u[0] == 1.0  # u1d = V, away from zero
        s = ref.sample(t)
        assert_allclose(TR.to_chained(s.q), x, atol=TOL["identity"])
        assert_allclose(CAR.constraint_matrix(s.q) @ s.dq, 0.0, atol=TOL["identity"])  # q̇_d admissible
        assert abs(s.q[2]) < 0.5 * np.pi
    a1 = nonholo.check_assumption1(ref, 20.0, T=0.5)
    assert a1.D == 1.0 and a1.u1d_min == a1.u1d_max == 1.0


def test_chained_reference_rejects_bad_input():
    with pytest.raises(InputError, match="Assumption 1"):
        ChainedReference.sine(TR, speed=0.0)
    import sympy as sp

    s, k = sp.symbols("s k")
    with pytest.raises(InputError, match=r"\['k'\], which have no value"):
        ChainedReference(TR, sp.sin(k * s), variable=s)


def test_car_case_converges_through_the_generic_controller(car, car_result):
    assert type(car.controller) is nonholo.CascadedAdaptiveController
    assert car.controller.gains.K.shape == (1, 3)  # 3×3 LMI for n = 4
    cert = car.synthesis.certificate
    assert cert.admissible and cert.hinf_norm < 1 and cert.lmi_residual < 0
    assert car.assumption.D == 1.0 and car.assumption.T == 0.5
    # the initial error and the wrong estimates are real
    assert_allclose(np.linalg.norm(car.initial.q[:2] - car.reference.sample(0.0).q[:2]), 0.3, atol=1e-12)
    beta, beta0 = car.plant.parameter_vector(), car.controller.initial_estimates
    assert np.all(np.abs(beta0 / beta - 1) >= 0.2 - 1e-12)
    res = car_result
    assert res.success, res.message
    m = res.metrics()
    assert m["final_position_error"] < TOL["final_pos"]
    assert m["final_heading_error"] < 1e-2
    assert m["final_chained_error"] < 1e-2
    assert 0 < m["settling_time"] < 10
    assert np.diff(res.V).max() <= 1e-9 * res.V[0]  # V nonincreasing
    assert res.V[-1] < 0.5 * res.V[0]
    assert m["max_constraint_residual"] < 1e-6
    assert np.all(np.abs(res.q[:, 2]) < 0.5 * np.pi)  # stayed inside the chained form's domain


def test_car_case_options():
    with pytest.raises(InputError, match=r"unknown car_case option\(s\) \['wheelbase'\]; valid options are .*'ell'"):
        nonholo.car_case(wheelbase=0.4)
    with pytest.raises(InputError, match="path="):
        nonholo.car_case(path="circle")
    with pytest.raises(nonholo.SynthesisError, match="not admissible"):
        nonholo.car_case(gain=(1.0, 1.0, 1.0))
    case = nonholo.car_case(path="lane-change", ell=0.4, t_final=5.0)
    assert case.plant.kernel_parameters()[-1] == 0.4 and case.reference.name == "lane-change"


def test_car_cli_writes_metrics(tmp_path, capsys):
    rc = main(["car", "--out", str(tmp_path), "--t-final", "3", "--path", "lane-change", "--quiet"])
    assert rc == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["t_final"] == 3.0 and metrics["path"] == "lane-change"
    for key in ("K", "T", "D", "final_position_error", "estimates", "parameter_names", "assumption1", "synthesis"):
        assert key in metrics, key
    assert len(metrics["K"][0]) == 3 and metrics["parameter_names"] == ["m", "m_a", "I_r", "I_phi"]
    assert (tmp_path / "timeseries.csv").exists() and (tmp_path / "fig08_path.png").stat().st_size > 10_000
    out = capsys.readouterr().out
    assert "nonholo car" in out and "final position error" in out
    assert main(["models"]) == 0 and "car " in capsys.readouterr().out
