"""Force tracking (issue 4): the (I + K_λ)⁻¹ law, unaffected motion, honest reporting."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

import nonholo
from nonholo.reference import SinusoidForce, StepForce
from nonholo.simulation import ForceSensor
from nonholo.studies.force import force_gain_sweep, natural_force


def full_case(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("error", nonholo.ForceNotControllableWarning)  # must not warn
        return nonholo.paper_case(actuation="full", **kw)


@pytest.fixture(scope="module")
def sweep():
    return force_gain_sweep((0.0, 1.0, 10.0), t_final=12.0)


def test_force_error_law_within_one_percent(sweep):
    assert np.all(sweep.relative_deviation < 1e-2)
    # and against the nominal law on the circle: λ_nat = −m v ω = −1 N
    assert_allclose(sweep.error_simulated, -1.0 / (1.0 + sweep.gains), rtol=1e-2)
    # the error shrinks as K_λ grows
    assert np.all(np.diff(np.abs(sweep.error_simulated)) < 0)


def test_motion_is_unaffected_by_the_force_loop(sweep):
    assert_allclose(sweep.final_position_error, sweep.final_position_error[0], rtol=1e-6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        wheels = nonholo.simulate(nonholo.paper_case(t_final=12.0), 12.0)
    full = nonholo.simulate(full_case(force_gain=3.0, t_final=12.0), 12.0)
    assert_allclose(full.q, wheels.q, atol=1e-7)
    assert_allclose(full.beta_hat, wheels.beta_hat, atol=1e-7)


def test_force_loop_along_the_whole_run():
    case = full_case(force_gain=2.0, t_final=10.0)
    res = nonholo.simulate(case, 10.0)
    for i in range(0, len(res.t), 50):
        lam_nat = natural_force(case, res.q[i], res.dq[i])
        assert_allclose(res.lam[i] - res.lam_desired[i], lam_nat / 3.0, atol=1e-9)


def test_time_varying_force_references():
    for ref in (StepForce(before=2.0, after=10.0, t_step=4.0), SinusoidForce(mean=10.0, amplitude=3.0, frequency=0.3)):
        case = full_case(force_gain=4.0, lambda_desired=ref, t_final=10.0)
        res = nonholo.simulate(case, 10.0)
        late = res.t > 6.0
        assert_allclose(res.lam_desired[late, 0], [ref(t)[0] for t in res.t[late]], atol=1e-12)
        # on the circle λ_nat ≈ −1 N: the error is ≈ −1/(1 + 4) = −0.2 N whatever λ_d(t) does
        assert_allclose(res.lam[late, 0] - res.lam_desired[late, 0], -0.2, atol=5e-3)


def test_measured_force_bias_and_noise():
    K = 1.0
    case = full_case(force_gain=K, t_final=10.0)
    biased = nonholo.simulate(case, 10.0, force_sensor=ForceSensor(bias=0.5))
    # λ − λ_d = (1 + K)⁻¹ (λ_nat − K b)
    assert_allclose(biased.lam[-1, 0] - 10.0, (-1.0 - K * 0.5) / (1 + K), atol=2e-3)
    noisy = nonholo.simulate(case, 10.0, force_sensor=ForceSensor(noise_std=0.2, seed=3))
    err = noisy.lam[noisy.t > 5, 0] - 10.0 + 0.5
    # noise passes with gain K/(1+K) = 0.5: std ≈ 0.1 N
    assert 0.05 < err.std() < 0.15
    assert noisy.provenance["force_sensor"]["noise_std"] == 0.2


def test_feedforward_of_the_estimated_natural_force():
    plain = nonholo.simulate(full_case(force_gain=1.0, t_final=10.0), 10.0)
    with pytest.warns(nonholo.ForceFeedforwardWarning, match="need not converge"):
        case = full_case(force_gain=1.0, force_feedforward=True, t_final=10.0)
    ff = nonholo.simulate(case, 10.0)
    assert abs(ff.lam[-1, 0] - 10.0) < abs(plain.lam[-1, 0] - 10.0)


def test_feedforward_can_make_the_force_error_worse_and_says_so():
    """At k1 = 1 the estimates have not converged and the feed-forward overshoots: the warning is not idle."""
    plain = nonholo.simulate(full_case(force_gain=1.0, k1=1.0), 20.0)
    with pytest.warns(nonholo.ForceFeedforwardWarning):
        case = full_case(force_gain=1.0, k1=1.0, force_feedforward=True)
    ff = nonholo.simulate(case, 20.0)
    err_plain = plain.lam[-1, 0] - plain.lam_desired[-1, 0]
    err_ff = ff.lam[-1, 0] - ff.lam_desired[-1, 0]
    assert err_plain == pytest.approx(-0.50, abs=0.02)
    assert abs(err_ff) > abs(err_plain)  # measured +0.91 N against -0.50 N


def test_two_input_robot_warns_and_reports_honestly():
    with pytest.warns(nonholo.ForceNotControllableWarning):
        case = nonholo.paper_case(t_final=5.0)
    res = nonholo.simulate(case, 5.0)
    m = res.metrics()
    assert m["force_controllable"] is False
    assert m["lambda_error_final"] > 9.0  # λ_d = 10 N is not tracked, and nothing pretends it is
    assert_allclose(res.lam_command, 0.0, atol=0)


def test_bad_force_gains_are_rejected():
    with pytest.raises(nonholo.InputError, match="K_λ"):
        full_case(force_gain=-1.0)
    with pytest.raises(nonholo.InputError, match="K_λ"):
        full_case(force_gain=-3.0)
    with pytest.raises(nonholo.ShapeError, match=r"expected \(1, 1\)"):
        full_case(force_gain=np.eye(2))
    with pytest.raises(nonholo.InputError, match="> −1"):
        force_gain_sweep((0.0, -1.5), t_final=1.0)


def test_sampled_force_loop_with_large_gain_warns():
    case = full_case(force_gain=2.0, t_final=0.1)
    with pytest.warns(nonholo.NonholoWarning, match="spectral radius"):
        nonholo.simulate(case, 0.1, sampling=nonholo.ZeroOrderHold(1000.0))


@pytest.mark.parametrize("actuation", ["wheels", "full"])
def test_recorded_natural_force_is_the_plant_at_zero_input_and_survives_a_reload(actuation, tmp_path):
    """λ_nat, recorded by the recorder kernel, equals λ of the true plant at the recorded (q, q̇) with τ = 0
    (the Python plant kernels, an independent path), equals λ itself when the inputs cannot act along Jᵀ and
    differs from it when the force loop moves λ; a saved and loaded result draws it on the force figure."""
    from nonholo.plotting.figures import plot_force
    from nonholo.simulation import constrained_dynamics

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        case = nonholo.paper_case(actuation=actuation)
    res = nonholo.simulate(case, 5.0, backend="compiled")
    assert res.lam_natural.shape == res.lam.shape
    zero = np.zeros(case.plant.n_inputs)
    for i in (0, len(res.t) // 2, len(res.t) - 1):
        lam0 = constrained_dynamics(case.plant, res.q[i], res.dq[i], zero, case.plant_stabilization)[1]
        assert_allclose(res.lam_natural[i], lam0, rtol=1e-9, atol=1e-9)
    gap = float(np.abs(res.lam_natural[-1] - res.lam[-1]).max())
    if actuation == "wheels":
        assert gap < 1e-9  # J D⁻¹ B = 0: the inputs cannot move λ
    else:
        assert gap > 1.0  # the force loop drives λ towards λ_d = 10 N, far from λ_nat ≈ −1 N
    res.save(tmp_path / "r.npz")
    fig = plot_force(nonholo.load_result(tmp_path / "r.npz"))
    lines = [ln for ln in fig.axes[0].get_lines() if "nat" in ln.get_label()]
    assert len(lines) == 1
    assert_allclose(lines[0].get_ydata(), res.lam_natural[:, 0], rtol=0, atol=0)
