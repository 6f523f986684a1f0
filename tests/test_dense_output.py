"""The scipy backend's recording: every record instant of a step from one evaluation of the step's interpolant."""

import numpy as np
import pytest
from scipy.integrate import DOP853, RK23, RK45

import nonholo
from nonholo.simulation.scipy_backend import interpolate_step


def _van_der_pol(t, y):
    return np.array([y[1], 2.0 * (1 - y[0] ** 2) * y[1] - y[0], -0.3 * y[2] + np.sin(t)])


@pytest.mark.parametrize("method", [RK45, RK23, DOP853])
def test_interpolate_step_is_scipys_interpolant(method):
    ode = method(_van_der_pol, 0.0, np.array([2.0, 0.0, 1.0]), 10.0, rtol=1e-6, atol=1e-9)
    for _ in range(12):
        ode.step()
        dense = ode.dense_output()
        at = np.linspace(dense.t_old, dense.t, 7)
        mine, theirs = interpolate_step(dense, at), dense(at)
        assert mine.shape == theirs.shape == (3, 7)
        assert np.abs(mine - theirs).max() <= 1e-13 * max(1.0, np.abs(theirs).max())
        assert np.allclose(mine[:, -1], ode.y, rtol=0, atol=1e-12)  # the interpolant ends at the step's end


def test_interpolate_step_fails_on_a_wrong_polynomial():
    """The check above can fail: the interpolant with one power dropped is not scipy's."""
    ode = RK45(_van_der_pol, 0.0, np.array([2.0, 0.0, 1.0]), 10.0)
    for _ in range(6):
        ode.step()
    dense = ode.dense_output()
    at = np.linspace(dense.t_old, dense.t, 5)[1:-1]
    change = np.abs(dense(at) - dense.y_old[:, None]).max()  # how far the state moves inside the step
    dense.Q = dense.Q[:, :-1].copy()
    assert np.abs(interpolate_step(dense, at) - ode.dense_output()(at)).max() > 1e-4 * change


def _states(r):
    return np.hstack([r.q, r.dq, r.beta_hat])


def test_recording_more_densely_leaves_the_common_samples_unchanged():
    """Record instants inside a step come from its interpolant, step ends from the solver: a denser grid
    (more instants per step, the same steps) gives the same states at the common instants."""
    case = nonholo.paper_case()
    solver = nonholo.SolverOptions(method="RK45", rtol=1e-6, atol=1e-8)
    coarse = nonholo.simulate(case, 2.0, solver=solver, record=nonholo.RecordOptions(interval=0.01))
    fine = nonholo.simulate(case, 2.0, solver=solver, record=nonholo.RecordOptions(interval=0.001))
    assert len(coarse.t) == 201 and len(fine.t) == 2001
    assert coarse.stats["nfev"] == fine.stats["nfev"]
    assert np.array_equal(fine.t[::10], coarse.t)
    assert np.abs(_states(fine)[::10] - _states(coarse)).max() <= 1e-12
