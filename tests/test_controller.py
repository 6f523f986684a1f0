"""The corrected control law: Lyapunov identity, adaptation sign, real-time face, errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

import nonholo
from nonholo import ControllerGains, InputError, ShapeError
from nonholo.simulation import closed_loop_step


def quiet_case(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return nonholo.paper_case(**kw)


def lyap(case, t, q, dq, beta):
    c = case.controller
    terms = c._terms(t, q, dq)
    return c.lyapunov(terms.y, terms.xi, q, beta, case.plant), terms


def random_state(case, rng):
    q = np.array([rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3)])
    u = rng.uniform(-2, 2, size=2)
    dq = case.transform.velocity(q, u)
    beta = rng.uniform(0.2, 1.0, size=2)
    return q, dq, beta


@pytest.mark.parametrize("interconnection", [True, False])
def test_lyapunov_derivative_identity(interconnection, rng):
    """V̇ along the true closed loop equals the expression of the derivation.

    V̇ = −k1 y1² + Yᵀ P (d(t) S + B K) Y − k1 y1 Yᵀ P g(x) − ξᵀ Kd ξ  [+ (y1 + YᵀPg − N1) ξ1]

    This fixes the signs of N, of the adaptation law and the regressor: with
    any of the paper's printed signs the identity fails.
    """
    case = quiet_case(interconnection=interconnection, force_gain=0.0)
    c = case.controller
    g = c.gains
    n = 3
    S = np.diag(np.ones(n - 2), -1)
    Bv = np.eye(n - 1)[:, :1]
    for _ in range(20):
        q, dq, beta = random_state(case, rng)
        t = rng.uniform(0, 10)
        _, ddq, _, rate, terms, _ = closed_loop_step(case, t, q, dq, beta)
        h = 1e-6
        Vp, _ = lyap(case, t + h, q + h * dq, dq + h * ddq, beta + h * rate)
        Vm, _ = lyap(case, t - h, q - h * dq, dq - h * ddq, beta - h * rate)
        dV_fd = (Vp - Vm) / (2 * h)
        y, xi = terms.y, terms.xi
        Y = y[1:]
        x = case.transform.to_chained(q)
        gx = np.concatenate(([0.0], x[1 : n - 1]))
        d = case.reference.chained(t)[1][0]
        R2 = case.transform.velocity_matrix(q)
        Kd = R2.T @ g.damping @ R2
        cross = Y @ g.P @ gx
        pred = -g.k1 * y[0] ** 2 + Y @ g.P @ ((d * S + Bv @ g.K) @ Y) - g.k1 * y[0] * cross - xi @ Kd @ xi
        if not interconnection:
            pred += cross * xi[0]  # the term that N1 = y1 alone leaves uncancelled
        assert_allclose(dV_fd, pred, rtol=1e-5, atol=1e-6)


def test_adaptation_law_cancels_parameter_error(rng):
    """dβ̂/dt = −Γ⁻¹Φᵀξ: the β̃ terms of V̇ vanish for every β̂ (eq. 26 corrected)."""
    case = quiet_case(force_gain=0.0)
    q, dq, _ = random_state(case, rng)
    t = 1.3
    vals = []
    for beta in (np.array([0.3, 0.9]), np.array([1.4, 0.1])):
        _, ddq, _, rate, _, _ = closed_loop_step(case, t, q, dq, beta)
        h = 1e-6
        Vp, _ = lyap(case, t + h, q + h * dq, dq + h * ddq, beta + h * rate)
        Vm, _ = lyap(case, t - h, q - h * dq, dq - h * ddq, beta - h * rate)
        vals.append((Vp - Vm) / (2 * h))
    # β̂ enters τ and the adaptation, but V̇ is independent of it
    assert_allclose(vals[0], vals[1], rtol=1e-6, atol=1e-7)


def test_wrong_coupling_sign_breaks_decrease(rng):
    """With +N (the paper's printed sign) V̇ is not the negative expression any more."""
    case = quiet_case(force_gain=0.0)
    c = case.controller
    q, dq, beta = random_state(case, rng)
    terms = c._terms(0.7, q, dq)
    tau_ok, _ = c._generalised_force_split(terms, beta)
    flipped = type(terms)(**{**terms.__dict__, "N": -terms.N})
    tau_bad, _ = c._generalised_force_split(flipped, beta)
    assert np.linalg.norm(tau_ok - tau_bad) > 1e-3


def test_gains_are_validated():
    kw = dict(k1=0.1, K=[-1.0, -1.0], P=np.eye(2), damping=5.0, adaptation=0.36, force_gain=0.0, n=3, p=2, m=1)
    ControllerGains.build(**kw)
    with pytest.raises(InputError, match="k1"):
        ControllerGains.build(**{**kw, "k1": 0.0})
    with pytest.raises(ShapeError, match=r"expected \(1, 2\)"):
        ControllerGains.build(**{**kw, "K": [1.0, 2.0, 3.0]})
    with pytest.raises(InputError, match="positive definite"):
        ControllerGains.build(**{**kw, "P": -np.eye(2)})
    with pytest.raises(InputError, match="K_λ"):
        ControllerGains.build(**{**kw, "force_gain": -1.0})
    with pytest.raises(ShapeError):
        ControllerGains.build(**{**kw, "force_gain": np.eye(2)})


def test_real_time_update_validates_and_integrates(paper):
    rt = paper.controller.real_time()
    q0, dq0 = paper.initial.q, paper.initial.dq
    tau = rt.update(0.0, q0, dq0)
    assert tau.shape == (2,) and np.all(np.isfinite(tau))
    assert_allclose(rt.estimates, paper.controller.initial_estimates, atol=0)
    rt.update(0.001, q0, dq0)
    rate = paper.controller.evaluate(0.0, q0, dq0, rt.estimates).beta_hat_rate
    assert np.linalg.norm(rt.estimates - paper.controller.initial_estimates) > 0
    assert_allclose(rt.estimates, paper.controller.initial_estimates + 0.001 * rate, rtol=1e-3)
    with pytest.raises(InputError, match="increase"):
        rt.update(0.0005, q0, dq0)
    with pytest.raises(ShapeError, match=r"expected \(3,\)"):
        rt.update(0.002, q0[:2], dq0)
    with pytest.raises(InputError, match="non-finite"):
        rt.update(0.002, [np.nan, 0, 0], dq0)
    rt.reset()
    assert_allclose(rt.estimates, paper.controller.initial_estimates, atol=0)


def test_underactuated_force_warning():
    with pytest.warns(nonholo.ForceNotControllableWarning, match="cannot act along"):
        case = nonholo.paper_case()
    assert case.controller.force_controllable is False
