"""Identities of the wheeled-robot model and its chained form (errata, Section IV)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from conftest import TOL
from nonholo import FullyActuatedWheeledRobot, InputError, UnicycleChainedTransform, WheeledRobot, WheeledRobotParameters

coord = st.floats(-5.0, 5.0, allow_nan=False)
angle = st.floats(-4.0, 4.0, allow_nan=False)
states = st.tuples(coord, coord, angle, coord, coord, coord)

MODEL = WheeledRobot(WheeledRobotParameters(m=0.7, I0=0.3, r=0.06, L=0.25))
TR = UnicycleChainedTransform()


def split(s):
    return np.array(s[:3]), np.array(s[3:])


@settings(max_examples=60, deadline=None)
@given(states)
def test_null_space_annihilates_constraint(s):
    q, _ = split(s)
    J = MODEL.constraint_matrix(q)
    assert_allclose(J @ MODEL.null_space(q), 0.0, atol=TOL["identity"])
    assert_allclose(J @ TR.velocity_matrix(q), 0.0, atol=TOL["identity"])
    # corrected eq. (29): the drive acts along the heading, so J B = 0 and J D^-1 B = 0
    assert_allclose(J @ MODEL.input_matrix(q), 0.0, atol=TOL["identity"])


@settings(max_examples=60, deadline=None)
@given(states)
def test_chained_round_trip_and_input_maps(s):
    q, w = split(s)
    assert_allclose(TR.from_chained(TR.to_chained(q)), q, atol=1e-12)
    u = w[:2]
    dq = TR.velocity(q, u)
    assert_allclose(TR.chained_input(q, dq), u, atol=1e-10)
    # the generic least-squares inverse agrees with the closed form
    R2 = TR.velocity_matrix(q)
    assert_allclose(np.linalg.lstsq(R2, dq, rcond=None)[0], u, atol=1e-9)
    # R2 = R Ω1 (Remark 2)
    assert_allclose(MODEL.null_space(q) @ TR.independent_velocity_map(q), R2, atol=TOL["identity"])
    assert TR.singularity_margin(q) > 0


@settings(max_examples=40, deadline=None)
@given(states)
def test_kinematics_become_chained_form(s):
    q, w = split(s)
    u = w[:2]
    dq = TR.velocity(q, u)
    h = 1e-6
    xdot = (TR.to_chained(q + h * dq) - TR.to_chained(q - h * dq)) / (2 * h)
    x = TR.to_chained(q)
    assert_allclose(xdot, TR.chained_vector_fields(x) @ u, atol=1e-7)
    assert_allclose(xdot, [u[0], u[1], x[1] * u[0]], atol=1e-7)


@settings(max_examples=40, deadline=None)
@given(states)
def test_rates_match_finite_differences(s):
    q, dq = split(s)
    h = 1e-6
    dR2 = (TR.velocity_matrix(q + h * dq) - TR.velocity_matrix(q - h * dq)) / (2 * h)
    assert_allclose(TR.velocity_matrix_rate(q, dq), dR2, atol=1e-6 * (1 + np.abs(dR2).max()))
    dJ = (MODEL.constraint_matrix(q + h * dq) - MODEL.constraint_matrix(q - h * dq)) / (2 * h)
    assert_allclose(MODEL.constraint_drift(q, dq), dJ @ dq, atol=1e-6 * (1 + np.abs(dq).max() ** 2))


def reduced(q, dq):
    R2 = TR.velocity_matrix(q)
    dR2 = TR.velocity_matrix_rate(q, dq)
    D = MODEL.mass_matrix(q)
    return R2.T @ D @ R2, R2.T @ (D @ dR2 + MODEL.coriolis_matrix(q, dq) @ R2)


@settings(max_examples=60, deadline=None)
@given(states)
def test_reduced_inertia_and_coriolis_match_errata(s):
    q, w = split(s)
    u = w[:2]
    dq = TR.velocity(q, u)
    D3, C3 = reduced(q, dq)
    m, I0 = MODEL.params.m, MODEL.params.I0
    x = TR.to_chained(q)
    x3, dx3 = x[2], x[1] * u[0]
    assert_allclose(D3, [[m * x3**2 + I0, m * x3], [m * x3, m]], atol=1e-10)
    assert_allclose(C3, [[m * x3 * dx3, 0.0], [m * dx3, 0.0]], atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(states)
def test_reduced_skew_symmetry(s):
    """Property 4 (citing Property 1): Ḋ3 − 2 C3 is skew-symmetric."""
    q, w = split(s)
    dq = TR.velocity(q, w[:2])
    h = 1e-6
    dD3 = (reduced(q + h * dq, dq)[0] - reduced(q - h * dq, dq)[0]) / (2 * h)
    S = dD3 - 2 * reduced(q, dq)[1]
    assert_allclose(S + S.T, 0.0, atol=1e-6 * (1 + np.abs(dD3).max()))


@settings(max_examples=60, deadline=None)
@given(states, st.tuples(coord, coord, coord, coord))
def test_regressor_identity(s, ab):
    """Property 2 (eq. 3, with the v̇ restored) and its reduced form (20)."""
    q, w = split(s)
    dq = TR.velocity(q, w[:2])
    a, b = np.array(ab[:2]), np.array(ab[2:])
    R2, dR2 = TR.velocity_matrix(q), TR.velocity_matrix_rate(q, dq)
    dq_ref, ddq_ref = R2 @ b, R2 @ a + dR2 @ b
    beta = MODEL.parameter_vector()
    full = MODEL.mass_matrix(q) @ ddq_ref + MODEL.coriolis_matrix(q, dq) @ dq_ref + MODEL.gravity(q)
    assert_allclose(MODEL.regressor(q, dq, dq_ref, ddq_ref) @ beta, full, atol=1e-10 * (1 + np.abs(full).max()))
    D3, C3 = reduced(q, dq)
    Phi = R2.T @ MODEL.regressor(q, dq, dq_ref, ddq_ref)
    assert_allclose(Phi @ beta, D3 @ a + C3 @ b + R2.T @ MODEL.gravity(q), atol=1e-9 * (1 + np.abs(D3 @ a).max()))


def test_force_controllability():
    q = np.array([0.3, -0.2, 0.7])
    J = MODEL.constraint_matrix(q)
    JDB = J @ np.linalg.solve(MODEL.mass_matrix(q), MODEL.input_matrix(q))
    assert_allclose(JDB, 0.0, atol=TOL["identity"])
    assert not MODEL.force_controllable(q)
    full = FullyActuatedWheeledRobot(MODEL.params)
    assert full.force_controllable(q)
    # the extra input acts exactly along Jᵀ
    assert_allclose(full.input_matrix(q)[:, 2], J[0], atol=TOL["identity"])


def test_printed_sign_would_break_the_model():
    """With eq. (29)'s printed second row, J B ≠ 0 and det(R2ᵀB) vanishes at θ = π/4."""
    th = np.pi / 4
    s, c = np.sin(th), np.cos(th)
    r, L = MODEL.params.r, MODEL.params.L
    B_printed = np.array([[-s, -s], [-c, -c], [L, -L]]) / r
    q = np.array([1.0, 0.5, th])
    assert abs((MODEL.constraint_matrix(q) @ B_printed)[0, 0]) > 1.0
    assert abs(np.linalg.det(TR.velocity_matrix(q).T @ B_printed)) < 1e-12
    assert abs(np.linalg.det(TR.velocity_matrix(q).T @ MODEL.input_matrix(q))) > 1.0


def test_parameters_are_validated_and_immutable():
    with pytest.raises(InputError, match="must be positive"):
        WheeledRobotParameters(m=-1.0)
    with pytest.raises(InputError, match="not finite"):
        WheeledRobotParameters(I0=float("nan"))
    with pytest.raises(InputError, match="valid names"):
        MODEL.replace(mass=2.0)
    heavier = MODEL.replace(m=2.0)
    assert heavier.params.m == 2.0 and MODEL.params.m == 0.7
    with pytest.raises(AttributeError):
        MODEL.params.m = 3.0  # type: ignore[misc]
