"""Tests of nonholo.synthesis: LMI (19) gain synthesis and its verification.

Jin & Fu, Section III-B.  Tolerances are explicit in every assertion.
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from fractions import Fraction

import control
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nonholo.errors import (
    AssumptionError,
    InaccurateSolveWarning,
    InfeasibleError,
    InputError,
    ShapeError,
    SynthesisError,
)
from nonholo.synthesis import (
    OBJECTIVES,
    PAPER_GAIN,
    chained_error_matrices,
    check_gain,
    hinf_norm,
    lmi19_matrix,
    lmi_problem,
    max_feasible_uncertainty,
    synthesize_gain,
    uncertainty_supremum,
    verify_gain,
)

N3, D1, T05 = 3, 1.0, 0.5


def grid_hinf(A, B, C, D=None, w=None):
    """max over a log grid of sigma_max(C (jwI - A)^-1 B + D) via python-control."""
    A = np.atleast_2d(np.asarray(A, float))
    B = np.asarray(B, float).reshape(A.shape[0], -1)
    C = np.asarray(C, float).reshape(-1, A.shape[0])
    if D is None:
        D = np.zeros((C.shape[0], B.shape[1]))
    if w is None:
        w = np.logspace(-4, 4, 20001)
    resp = control.frequency_response(control.ss(A, B, C, D), w)
    G = np.asarray(resp.frdata).reshape(C.shape[0], B.shape[1], len(w))
    sv = np.linalg.svd(np.moveaxis(G, -1, 0), compute_uv=False)
    # also omega = 0 (python-control's log grid excludes it)
    g0 = np.linalg.norm(C @ np.linalg.solve(-A, B) + D, 2)
    return max(float(sv.max()), float(g0))


# --------------------------------------------------------------------------
# matrices
# --------------------------------------------------------------------------
@pytest.mark.parametrize("n", [3, 4, 6])
def test_chained_error_matrices_shapes_and_entries(n):
    s = chained_error_matrices(n, 1.5, 0.7)
    m = n - 1
    assert s.A.shape == (m, m) and s.B.shape == (m, 1)
    assert s.E.shape == (m, m) and s.F.shape == (m, m)
    expected_A = np.zeros((m, m))
    expected_E = np.zeros((m, m))
    for i in range(m - 1):
        expected_A[i + 1, i] = 1.5
        expected_E[i + 1, i] = 1.0
    np.testing.assert_array_equal(s.A, expected_A)
    np.testing.assert_array_equal(s.E, expected_E)
    np.testing.assert_array_equal(s.B.ravel(), np.eye(m)[0])
    np.testing.assert_array_equal(s.F, 0.7 * np.eye(m))
    for arr in (s.A, s.B, s.E, s.F):
        assert not arr.flags.writeable
        with pytest.raises(ValueError):
            arr[0, 0] = 3.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.T = 0.1  # type: ignore[misc]
    # A + E Σ F with Σ = (d - D)/T I is the nominal A with D replaced by d
    np.testing.assert_allclose(s.uncertain_matrix(2.0), expected_A / 1.5 * 2.0, atol=1e-15)


# --------------------------------------------------------------------------
# H-infinity norm
# --------------------------------------------------------------------------
@pytest.mark.parametrize("a,b,c", [(1.0, 1.0, 1.0), (0.25, 2.0, -3.0), (7.0, 0.5, 0.5)])
def test_hinf_first_order_known_norm(a, b, c):
    # G(s) = b c / (s + a): peak |b c| / a at omega = 0
    g = hinf_norm([[-a]], [[b]], [[c]])
    assert g == pytest.approx(abs(b * c) / a, rel=1e-8)
    assert g >= abs(b * c) / a * (1 - 1e-12)


def test_hinf_first_order_with_feedthrough():
    # G(s) = 1/(s+1) + 1 has |G(j0)| = 2 (maximum over omega)
    assert hinf_norm([[-1.0]], [[1.0]], [[1.0]], [[1.0]]) == pytest.approx(2.0, rel=1e-8)
    # G(s) = -1/(s+1) + 1 = s/(s+1): supremum 1 reached at omega -> inf
    assert hinf_norm([[-1.0]], [[1.0]], [[-1.0]], [[1.0]]) == pytest.approx(1.0, rel=1e-8)


def _systems():
    rng = np.random.default_rng(12345)
    out = []
    # lightly damped second-order resonance, zeta = 0.01, peak ~ 1/(2 zeta)
    wn, z = 2.0, 0.01
    out.append((np.array([[0.0, 1.0], [-(wn**2), -2 * z * wn]]), np.array([[0.0], [wn**2]]), np.array([[1.0, 0.0]]), None))
    for n, m, p, with_d in [(3, 1, 1, False), (4, 2, 3, True), (5, 3, 2, False), (6, 1, 2, True)]:
        A = rng.standard_normal((n, n))
        A -= (np.max(np.linalg.eigvals(A).real) + 0.2) * np.eye(n)
        B = rng.standard_normal((n, m))
        C = rng.standard_normal((p, n))
        D = rng.standard_normal((p, m)) if with_d else None
        out.append((A, B, C, D))
    # the closed loop of the paper's gain
    s = chained_error_matrices(3, 1.0, 0.5)
    out.append((s.A + s.B @ PAPER_GAIN, s.E, s.F, None))
    return out


@pytest.mark.parametrize("idx", range(6))
def test_hinf_matches_python_control_grid(idx):
    A, B, C, D = _systems()[idx]
    g = hinf_norm(A, B, C, D)
    w = np.logspace(-3, 3, 20001)
    if idx == 0:  # resolve the sharp resonance peak
        w = np.sort(np.concatenate([w, np.linspace(1.9, 2.1, 20001)]))
    grid = grid_hinf(A, B, C, D, w)
    assert grid <= g * (1 + 1e-9)
    assert grid >= g * (1 - 1e-3)


def test_hinf_resonance_value():
    wn, z = 2.0, 0.01
    A = np.array([[0.0, 1.0], [-(wn**2), -2 * z * wn]])
    g = hinf_norm(A, [[0.0], [wn**2]], [[1.0, 0.0]])
    exact = 1.0 / (2 * z * math.sqrt(1 - z**2))
    assert g == pytest.approx(exact, rel=1e-8)


def test_hinf_non_hurwitz_is_inf():
    assert hinf_norm([[0.5]], [[1.0]], [[1.0]]) == math.inf
    assert hinf_norm([[0.0]], [[1.0]], [[1.0]]) == math.inf  # integrator
    # undamped oscillator (eigenvalues on the imaginary axis)
    assert hinf_norm([[0.0, 1.0], [-1.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]]) == math.inf
    # paper's open loop A (nilpotent) is not Hurwitz
    s = chained_error_matrices(4, 1.0, 0.5)
    assert hinf_norm(s.A, s.E, s.F) == math.inf


def test_hinf_shape_errors():
    with pytest.raises(ShapeError):
        hinf_norm(np.zeros((2, 3)), np.zeros((2, 1)), np.zeros((1, 2)))
    with pytest.raises(ShapeError):
        hinf_norm(-np.eye(2), np.zeros((3, 1)), np.zeros((1, 2)))
    with pytest.raises(ShapeError):
        hinf_norm(-np.eye(2), np.zeros((2, 1)), np.zeros((1, 3)))
    with pytest.raises(ShapeError, match=r"expected \(1, 1\)"):
        hinf_norm(-np.eye(2), np.ones((2, 1)), np.ones((1, 2)), np.zeros((2, 2)))
    with pytest.raises(InputError):
        hinf_norm([[-1.0]], [[np.nan]], [[1.0]])


# --------------------------------------------------------------------------
# paper's gain
# --------------------------------------------------------------------------
def test_paper_gain_admissible_at_T_half():
    cert = check_gain(PAPER_GAIN, N3, D1, T05)
    assert cert.admissible, cert.message
    assert cert.spectral_abscissa < 0
    assert cert.hinf_norm < 1
    assert cert.lmi_residual < 0
    assert cert.p_min_eigenvalue > 0
    # the Riccati certificate really satisfies (18)
    s = chained_error_matrices(N3, D1, T05)
    Acl = s.A + s.B @ PAPER_GAIN
    P = cert.P
    L = Acl.T @ P + P @ Acl + P @ s.E @ s.E.T @ P + s.F.T @ s.F
    assert np.max(np.linalg.eigvalsh(0.5 * (L + L.T))) < -1e-6
    assert np.min(np.linalg.eigvalsh(P)) > 1e-6


def test_paper_gain_max_uncertainty():
    cert = check_gain(PAPER_GAIN, N3, D1, T05)
    assert 0.55 <= cert.max_uncertainty <= 0.61
    # consistent with an independent frequency grid: 1 / ||(sI - A_cl)^-1 E||
    s = chained_error_matrices(N3, D1, T05)
    grid = grid_hinf(s.A + s.B @ PAPER_GAIN, s.E, np.eye(2))
    assert cert.max_uncertainty == pytest.approx(1.0 / grid, rel=1e-3)
    assert check_gain(PAPER_GAIN, N3, D1, 0.99 * cert.max_uncertainty).admissible
    assert not check_gain(PAPER_GAIN, N3, D1, 1.01 * cert.max_uncertainty).admissible


def test_paper_gain_not_admissible_at_065():
    cert = check_gain(PAPER_GAIN, N3, D1, 0.65)
    assert not cert.admissible
    assert cert.hinf_norm > 1
    assert cert.P is None
    assert "NOT admissible" in cert.message


def test_verify_gain_accepts_both_gain_shapes():
    c1 = verify_gain(PAPER_GAIN.ravel(), N3, D1, T05)
    c2 = verify_gain(PAPER_GAIN, N3, D1, T05)
    assert c1.K.shape == (1, 2) and c2.K.shape == (1, 2)
    assert c1.hinf_norm == c2.hinf_norm


def test_verify_gain_rejects_bad_P():
    # P that does not satisfy (18) -> not admissible, residual reported >= 0
    cert = verify_gain(PAPER_GAIN, N3, D1, T05, P=1e-3 * np.eye(2))
    assert not cert.admissible
    assert cert.lmi_residual > 0
    # indefinite P
    cert = verify_gain(PAPER_GAIN, N3, D1, T05, P=np.diag([1.0, -1.0]))
    assert not cert.admissible and cert.p_min_eigenvalue < 0
    with pytest.raises(ShapeError):
        verify_gain(PAPER_GAIN, N3, D1, T05, P=np.eye(3))
    with pytest.raises(InputError, match="symmetric"):
        verify_gain(PAPER_GAIN, N3, D1, T05, P=[[1.0, 0.5], [0.0, 1.0]])


def test_verify_gain_unstable_gain():
    cert = verify_gain([1.0, 1.0], N3, D1, T05)
    assert not cert.admissible
    assert cert.spectral_abscissa > 0
    assert cert.hinf_norm == math.inf
    assert cert.max_uncertainty == 0.0
    assert "not Hurwitz" in cert.message
    json.dumps(cert.to_dict(), allow_nan=False)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    k1=st.floats(0.2, 8.0),
    k2=st.floats(0.2, 8.0),
)
def test_max_uncertainty_is_the_admissibility_threshold(k1, k2):
    # u2 = -k1 y2 - k2 y3 : A + BK = [[-k1, -k2], [1, 0]] is Hurwitz for k1, k2 > 0
    K = np.array([[-k1, -k2]])
    cert = verify_gain(K, 3, 1.0, 0.5)
    tmax = cert.max_uncertainty
    assert tmax > 0
    if tmax < 0.97:
        below = verify_gain(K, 3, 1.0, 0.99 * tmax)
        assert below.admissible, below.message
        assert below.lmi_residual < 0 and below.p_min_eigenvalue > 0
    if 1.01 * tmax < 1.0:
        assert not verify_gain(K, 3, 1.0, 1.01 * tmax).admissible


# --------------------------------------------------------------------------
# synthesis
# --------------------------------------------------------------------------
def _assert_result_certified(res, margin=1e-6):
    s = chained_error_matrices(res.n, res.D, res.T)
    m = res.n - 1
    assert res.K.shape == (1, m) and res.P.shape == (m, m)
    assert res.X.shape == (m, m) and res.W.shape == (1, m)
    # independent re-check with the returned P
    cert = verify_gain(res.K, res.n, res.D, res.T, res.P, decay_rate=res.decay_rate)
    assert cert.admissible, cert.message
    assert cert.spectral_abscissa < -res.decay_rate
    assert cert.hinf_norm < 1
    assert cert.lmi_residual < 0
    assert cert.p_min_eigenvalue > 0
    # also (18) without the shift
    cert0 = verify_gain(res.K, res.n, res.D, res.T, res.P)
    assert cert0.admissible, cert0.message
    # the block matrix (19) is negative definite at the returned X, W
    M = lmi19_matrix(s, res.X, res.W, res.decay_rate)
    assert np.max(np.linalg.eigvalsh(M)) < -0.5 * margin
    assert np.min(np.linalg.eigvalsh(res.X)) > 0.5 * margin
    np.testing.assert_allclose(res.P @ res.X, np.eye(m), atol=1e-8)
    np.testing.assert_allclose(res.K, res.W @ np.linalg.inv(res.X), rtol=1e-8, atol=1e-10)
    assert res.gain_norm == pytest.approx(np.linalg.norm(res.K), rel=1e-12)
    # quadratic stability at the vertices Σ = ±I and at random ||Σ|| <= 1
    rng = np.random.default_rng(0)
    Acl = s.A + s.B @ res.K
    sigmas = [np.eye(m), -np.eye(m)]
    for _ in range(20):
        S = rng.standard_normal((m, m))
        sigmas.append(S / np.linalg.norm(S, 2))
    for S in sigmas:
        Au = Acl + s.E @ S @ s.F
        Lyap = Au.T @ res.P + res.P @ Au
        assert np.max(np.linalg.eigvalsh(0.5 * (Lyap + Lyap.T))) < 0


@pytest.fixture(scope="module")
def results_n3():
    return {obj: synthesize_gain(N3, D1, T05, objective=obj) for obj in OBJECTIVES}


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_synthesize_each_objective_is_certified(results_n3, objective):
    res = results_n3[objective]
    assert res.objective == objective
    assert res.status == "optimal"
    assert res.solver == "CLARABEL"
    assert res.n_solves >= 1 and res.solve_time_s > 0
    assert res.certificate.admissible
    _assert_result_certified(res)
    d = res.to_dict()
    text = json.dumps(d, allow_nan=False)
    back = json.loads(text)
    assert back["objective"] == objective
    np.testing.assert_allclose(np.array(back["K"]), res.K, rtol=0, atol=0)
    assert back["certificate"]["admissible"] is True


def test_min_gain_is_default_moderate_and_deterministic(results_n3):
    res = results_n3["min_gain"]
    again = synthesize_gain(N3, D1, T05)
    assert again.objective == "min_gain"
    assert res.gain_norm < 20
    assert res.gain_norm <= res.gain_norm_bound * (1 + 1e-9)
    np.testing.assert_allclose(again.K, res.K, rtol=1e-6)
    # smaller than the paper's gain and than a plain feasibility gain
    assert res.gain_norm < np.linalg.norm(PAPER_GAIN)
    assert res.gain_norm < results_n3["feasibility"].gain_norm


def test_min_gain_solver_independent():
    a = synthesize_gain(N3, D1, T05)
    b = synthesize_gain(N3, D1, T05, solver="SCS", solver_options=dict(eps_abs=1e-9, eps_rel=1e-9, max_iters=100000))
    assert b.certificate.admissible
    assert b.gain_norm == pytest.approx(a.gain_norm, rel=0.03)
    np.testing.assert_allclose(b.K, a.K, rtol=0.03, atol=0.03)


def test_max_decay_beats_min_gain(results_n3):
    dec = results_n3["max_decay"]
    mg = results_n3["min_gain"]
    assert dec.gain_bound == 10.0
    assert dec.gain_norm <= 10.0 * (1 + 1e-6)
    assert dec.decay_rate > -mg.certificate.spectral_abscissa
    # the LMI-certified decay is a lower bound on the true one
    assert dec.certificate.spectral_abscissa <= -dec.decay_rate
    assert verify_gain(dec.K, N3, D1, T05, decay_rate=dec.decay_rate).admissible
    # maximal: a decay 0.01 beyond the returned alpha is not certifiable with ||K|| <= 10
    with pytest.raises(InfeasibleError):
        synthesize_gain(N3, D1, T05, objective="max_decay", gain_bound=10.0, decay_rate=dec.decay_rate + 0.01)


def test_max_decay_respects_gain_bound():
    res = synthesize_gain(N3, D1, T05, objective="max_decay", gain_bound=3.0)
    assert res.gain_norm <= 3.0 * (1 + 1e-6)
    _assert_result_certified(res)
    big = synthesize_gain(N3, D1, T05, objective="max_decay", gain_bound=10.0)
    assert big.decay_rate >= res.decay_rate - 1e-4


def test_fixed_decay_rate_requirement():
    res = synthesize_gain(N3, D1, T05, decay_rate=0.3)
    assert res.requested_decay_rate == 0.3 and res.decay_rate == 0.3
    _assert_result_certified(res)
    assert res.certificate.spectral_abscissa <= -0.3
    base = synthesize_gain(N3, D1, T05)
    assert res.gain_norm > base.gain_norm  # faster decay costs gain


def test_feasibility_with_gain_bound_is_respected():
    res = synthesize_gain(N3, D1, T05, objective="feasibility", gain_bound=2.0)
    assert res.gain_norm <= 2.0 * (1 + 1e-6)
    _assert_result_certified(res)


@pytest.mark.parametrize("n", [4, 5])
def test_higher_order_solved_and_verified(n):
    res = synthesize_gain(n, D1, 0.25)
    assert res.K.shape == (1, n - 1)
    _assert_result_certified(res)
    assert res.gain_norm < 50


def test_max_feasible_uncertainty_decreases_with_n():
    g = 10.0
    tmax = {n: max_feasible_uncertainty(n, 1.0, gain_bound=g) for n in range(3, 7)}
    for n in range(3, 6):
        assert tmax[n + 1] <= tmax[n] + 1e-3, tmax
    assert tmax[3] - tmax[6] > 0.3, tmax  # strictly more conservative in practice
    for n, t in tmax.items():
        assert 0 < t < 1.0
        res = synthesize_gain(n, 1.0, 0.98 * t, objective="feasibility", gain_bound=g)
        assert res.gain_norm <= g * (1 + 1e-6)
        _assert_result_certified(res)
        with pytest.raises(InfeasibleError):
            synthesize_gain(n, 1.0, min(1.05 * t, 0.999), objective="feasibility", gain_bound=g)


def test_max_feasible_uncertainty_without_gain_bound():
    t4 = max_feasible_uncertainty(4, 1.0)
    t5 = max_feasible_uncertainty(5, 1.0)
    assert t5 <= t4 + 1e-3
    # the pure LMI is exact for state feedback: its supremum is sup over K of
    # 1/||(sI-A-BK)^-1 E||, which is 1/sqrt(2) for n = 4, D = 1 (reduced Riccati
    # bracket below); the result is certified (never above it) and promised within tol = 1e-3
    assert 1.0 / math.sqrt(2.0) - 1e-3 <= t4 <= 1.0 / math.sqrt(2.0)


# --------------------------------------------------------------------------
# the supremum of T, bracketed without cvxpy
# --------------------------------------------------------------------------
# Without a gain bound, (19) is feasible iff some K makes ||(sI - A - BK)^-1 E||_inf < 1/T,
# so sup T = 1 / inf_K ||(sI - A - BK)^-1 E||_inf.  In (16)-(17) the disturbance E Σ F Y enters
# y3..yn only and the output F Y is all of Y = (y2..yn): with y2 as the control v, the closed
# loop w -> Y of any K is the reduced plant
#     ξ = (y3..yn),  ξ' = D·(subdiagonal) ξ + D e1 v + w,  z = (v, ξ)
# under a dynamic state feedback (its state is y2).  This is a regular state-feedback H∞
# problem (D12 = e1), for which no dynamic controller beats the static one: ||·|| < γ is
# achievable iff  A_rᵀX + X A_r + X (I/γ² - B_r B_rᵀ) X + I = 0  has a stabilising X >= 0.
# Bisection on γ gives the upper end U of the bracket.  The lower end L is the H∞ norm of an
# explicit high-gain K: y2' = k (c ξ - y2) with the central reduced gain c = -B_rᵀX and k large.
def _reduced_plant(n, D):
    k = n - 2
    B_r = np.zeros((k, 1))
    B_r[0, 0] = D
    return D * np.eye(k, k=-1), B_r


def _reduced_riccati_solution(gamma, n, D):
    """Stabilising X > 0 of the reduced H∞ Riccati equation at level γ (Hamiltonian), or None."""
    A_r, B_r = _reduced_plant(n, D)
    k = A_r.shape[0]
    H = np.block([[A_r, np.eye(k) / gamma**2 - B_r @ B_r.T], [-np.eye(k), -A_r.T]])
    if np.min(np.abs(np.linalg.eigvals(H).real)) <= 1e-10 * np.max(np.abs(np.linalg.eigvals(H))):
        return None  # eigenvalues on the imaginary axis: γ not achievable
    _, Z, sdim = sla.schur(H, output="real", sort="lhp")
    X1, X2 = Z[:k, :k], Z[k:, :k]
    if sdim != k or np.linalg.cond(X1) > 1e10:
        return None
    X = np.linalg.solve(X1.T, X2.T).T
    X = 0.5 * (X + X.T)
    return X if np.min(np.linalg.eigvalsh(X)) > 0 else None


def _reduced_gamma_bracket(n, D):
    """(γ_lo, γ_hi): γ_lo not achievable, γ_hi achievable, γ_hi/γ_lo - 1 <= 1e-12 (bisection)."""
    lo, hi = 1e-3, 1e3
    while hi / lo - 1.0 > 1e-12:
        mid = math.sqrt(lo * hi)
        if _reduced_riccati_solution(mid, n, D) is None:
            lo = mid
        else:
            hi = mid
    return lo, hi


def _high_gain(n, D, gamma, k):
    """K of y2' = k' (c ξ - y2), c = -B_rᵀX the central reduced gain at level γ, k' = k (1 + Σ|c|)."""
    _, B_r = _reduced_plant(n, D)
    c = -(B_r.T @ _reduced_riccati_solution(gamma, n, D))
    return k * (1.0 + np.abs(c).sum()) * np.hstack([[[-1.0]], c])


def _supremum_bracket(n, D):
    """(L, U, K): L <= sup T <= U, L = 1/||(sI-A-BK)^-1 E||_inf of the explicit gain K."""
    lo, hi = _reduced_gamma_bracket(n, D)
    K = _high_gain(n, D, hi * (1.0 + 2e-4), 1e3)
    s = chained_error_matrices(n, D, 0.5 * abs(D))
    return 1.0 / hinf_norm(s.A + s.B @ K, s.E, np.eye(n - 1)), 1.0 / lo, K


def test_supremum_bracket_is_tight_and_known():
    U4 = _supremum_bracket(4, 1.0)[1]
    assert U4 == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-9)  # n = 4: 1/sqrt(2)
    assert _supremum_bracket(3, 1.0)[1] == pytest.approx(1.0, rel=1e-9)  # n = 3: |D| (Assumption 1 is the only limit)
    for n in (5, 6):
        U = _supremum_bracket(n, 1.0)[1]
        assert _supremum_bracket(n, -1.0)[1] == pytest.approx(U, rel=1e-9)  # the sign of D does not matter
        assert U < U4


@pytest.mark.parametrize("n,D,tol", [(3, 1.0, 1e-3), (4, 1.0, 1e-3), (5, 1.0, 1e-3), (6, 1.0, 1e-3), (4, -1.0, 1e-3), (5, 2.0, 2e-3)])
def test_max_feasible_uncertainty_within_tol_of_independent_supremum(n, D, tol):
    L, U, K = _supremum_bracket(n, D)
    # the lower end is the H∞ norm of an explicit gain: python-control's frequency response agrees
    s = chained_error_matrices(n, D, 0.5 * abs(D))
    grid = grid_hinf(s.A + s.B @ K, s.E, np.eye(n - 1))
    assert L <= 1.0 / grid <= L * (1.0 + 1e-6)
    assert 0.0 <= U - L <= 3e-4 * U  # the bracket pins the supremum far inside tol
    t = max_feasible_uncertainty(n, D, tol=tol)
    # certified, so never above the supremum; within the promised tol of it (0.7031 at n = 4 fails)
    assert U - tol <= t <= U * (1.0 + 1e-12), (t, L, U)


def test_max_feasible_uncertainty_falls_back_to_riccati(monkeypatch):
    # with a gain bound the bisection solves (19): reject every solver certificate P = X^-1, and the
    # Riccati certificate of the same gains decides, to the same T within tol
    g = 10.0
    expected = max_feasible_uncertainty(4, 1.0, gain_bound=g)
    monkeypatch.setattr(lmi_problem.SolveSession, "verified", lambda self, cand: False)
    t = max_feasible_uncertainty(4, 1.0, gain_bound=g)
    assert abs(t - expected) <= 1e-3, (t, expected)
    assert 0.3 < t < 1.0


def test_max_feasible_uncertainty_without_gain_bound_needs_no_solver(monkeypatch):
    # the promise holds whatever solver version is installed: without a gain bound no LMI is solved
    def no_solver(self, kind):
        raise AssertionError("the LMI solver was called")

    monkeypatch.setattr(lmi_problem.SolveSession, "solve", no_solver)
    U = _supremum_bracket(5, 2.0)[1]
    t = max_feasible_uncertainty(5, 2.0, tol=2e-3)
    assert U - 2e-3 <= t <= U
    with pytest.raises(AssertionError, match="solver was called"):  # the gain-bounded path does use it
        max_feasible_uncertainty(5, 2.0, gain_bound=10.0)


@pytest.mark.parametrize("n", [4, 5, 6])
def test_uncertainty_supremum_bracket_is_certified_and_scales_with_D(n):
    # the bracket's lower end: verify_gain of its explicit K, and python-control's frequency response
    # of the same closed loop; its upper end: (19) is infeasible just above it (the solver, independently)
    b = uncertainty_supremum(n, 1.0)
    assert b.certificate.admissible and b.certificate.T == b.lower
    assert 0.0 < b.width <= 3e-4 * b.upper
    s = chained_error_matrices(n, 1.0, b.lower)
    assert b.lower * grid_hinf(s.A + s.B @ b.K, s.E, np.eye(n - 1)) < 1.0
    with pytest.raises(InfeasibleError):
        synthesize_gain(n, 1.0, b.upper * 1.02, objective="feasibility")  # (nearer, solvers fail)
    # A = D·N: the similarity diag(1, σ, 1, σ, …) maps D < 0 to |D|, and the time scale s/|D| maps |D| to 1,
    # with α/|D|: sup T(n, D, α) = |D| sup T(n, 1, α/|D|)
    for D, alpha in ((2.0, 0.0), (-2.0, 0.0), (-2.0, 0.4)):
        scaled = uncertainty_supremum(n, D, decay_rate=alpha)
        unit = uncertainty_supremum(n, 1.0, decay_rate=alpha / abs(D))
        assert scaled.upper == pytest.approx(abs(D) * unit.upper, rel=1e-9)
        assert scaled.lower <= scaled.upper and scaled.width <= 3e-4 * scaled.upper
    # a decay rate costs uncertainty margin
    assert uncertainty_supremum(n, 1.0, decay_rate=0.3).upper < b.upper


def test_max_feasible_uncertainty_warns_when_tol_is_below_the_certified_bracket():
    with pytest.warns(InaccurateSolveWarning, match="larger tol"):
        t = max_feasible_uncertainty(4, 1.0, tol=1e-7)
    assert 1.0 / math.sqrt(2.0) - 1e-3 <= t <= 1.0 / math.sqrt(2.0)


def _exactly_negative_definite(M):
    """Sylvester's criterion on -M in exact rational arithmetic (entries are the floats of M)."""
    Q = [[-Fraction(float(x)) for x in row] for row in M]
    m = len(Q)
    for i in range(m):  # Gaussian elimination without pivoting: all pivots > 0 iff -M > 0
        if Q[i][i] <= 0:
            return False
        for j in range(i + 1, m):
            f = Q[j][i] / Q[i][i]
            for k in range(i, m):
                Q[j][k] -= f * Q[i][k]
    return True


def _exact_inequality18(A, E, F, P):
    """Left side of (18) at the float matrices A, E, F, P, in exact rationals."""

    def fr(M):
        return [[Fraction(float(x)) for x in row] for row in np.atleast_2d(M)]

    def mul(X, Y):
        return [[sum(X[i][k] * Y[k][j] for k in range(len(Y))) for j in range(len(Y[0]))] for i in range(len(X))]

    def tr(X):
        return [list(r) for r in zip(*X, strict=True)]

    A, E, F, P = fr(A), fr(E), fr(F), fr(P)
    terms = [mul(tr(A), P), mul(P, A), mul(mul(P, mul(E, tr(E))), P), mul(tr(F), F)]
    m = len(A)
    return [[sum(t[i][j] for t in terms) for j in range(m)] for i in range(m)]


def test_high_gain_certificate_is_not_rejected_for_its_scaling():
    # a gain with ||K|| ~ 7e7 (n = 4) at 0.999 of its own limit T_K: the residual of (18) at its
    # Riccati P is about -5e-4, far inside the old norm-based rounding guard 1e3 eps (2||A||·||P|| + ...)
    # (about 1.5e-2), yet valid: (18) and P > 0 are checked here in exact rational arithmetic
    n, D = 4, 1.0
    K = _high_gain(n, D, _reduced_gamma_bracket(n, D)[1] * 1.001, 1e2)
    assert 1e7 < np.linalg.norm(K) < 1e9
    T = 0.999 * check_gain(K, n, D, 0.5).max_uncertainty
    cert = check_gain(K, n, D, T)
    assert cert.admissible, cert.message
    s = chained_error_matrices(n, D, T)
    A = s.A + s.B @ K
    P = cert.P
    nP = np.linalg.norm(P, 2)
    old_guard = 1e3 * np.finfo(float).eps * (2 * np.linalg.norm(A, 2) * nP + nP**2 + T**2)
    assert cert.lmi_residual > -old_guard  # the old check rejected this certificate
    assert _exactly_negative_definite(_exact_inequality18(A, s.E, s.F, P))
    assert _exactly_negative_definite(-np.asarray(P))


# --------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------
def test_assumption1_violation():
    with pytest.raises(AssumptionError, match="Assumption 1") as ei:
        synthesize_gain(3, 1.0, 1.0)
    assert "T=1.0" in str(ei.value) and "D=1.0" in str(ei.value)
    with pytest.raises(AssumptionError):
        synthesize_gain(3, -0.5, 0.7)
    with pytest.raises(AssumptionError):
        verify_gain(PAPER_GAIN, 3, 1.0, 1.2)
    with pytest.raises(AssumptionError):
        chained_error_matrices(3, 0.4, 0.5)


@pytest.mark.parametrize("T", [0.0, -0.1, float("nan"), float("inf")])
def test_bad_T(T):
    with pytest.raises(InputError):
        synthesize_gain(3, 1.0, T)


@pytest.mark.parametrize("n", [2, 0, 3.0, True, "3"])
def test_bad_n(n):
    with pytest.raises(InputError):
        synthesize_gain(n, 1.0, 0.5)


def test_bad_options():
    with pytest.raises(InputError, match="min_gain, feasibility, max_decay"):
        synthesize_gain(3, 1.0, 0.5, objective="fastest")
    with pytest.raises(InputError, match="margin"):
        synthesize_gain(3, 1.0, 0.5, margin=0.0)
    with pytest.raises(InputError, match="gain_bound"):
        synthesize_gain(3, 1.0, 0.5, gain_bound=-1.0)
    with pytest.raises(InputError, match="decay_rate"):
        synthesize_gain(3, 1.0, 0.5, decay_rate=-0.1)
    with pytest.raises(InputError, match="not installed"):
        synthesize_gain(3, 1.0, 0.5, solver="NO_SUCH_SOLVER")


def test_gain_shape_errors():
    for K in ([1.0, 2.0, 3.0], np.ones((2, 1)), np.ones((2, 2)), 1.0):
        with pytest.raises(ShapeError) as ei:
            verify_gain(K, 3, 1.0, 0.5)
        msg = str(ei.value)
        assert "expected (2,) or (1, 2)" in msg and "has shape" in msg
    with pytest.raises(InputError):
        verify_gain([np.nan, 1.0], 3, 1.0, 0.5)
    with pytest.raises(InputError):
        verify_gain([np.inf, 1.0], 3, 1.0, 0.5)


def test_infeasible_request_raises_with_details():
    with pytest.raises(InfeasibleError) as ei:
        synthesize_gain(6, 1.0, 0.99, gain_bound=1e-3)
    msg = str(ei.value)
    assert "infeasible" in msg
    assert "status '" in msg and "CLARABEL" in msg
    assert "T=0.99" in msg and "n=6" in msg and "reduce T" in msg
    assert isinstance(ei.value, SynthesisError)


def test_infeasible_because_of_gain_bound():
    # min ||K|| certifiable at (3, 1, 0.5) is about 1.17 > 0.5
    for obj in ("min_gain", "feasibility", "max_decay"):
        with pytest.raises(InfeasibleError) as ei:
            synthesize_gain(3, 1.0, 0.5, objective=obj, gain_bound=0.5)
        msg = str(ei.value)
        assert "gain_bound=0.5" in msg and "T=0.5" in msg and "status '" in msg


# --------------------------------------------------------------------------
# solver status handling (simulated statuses)
# --------------------------------------------------------------------------
def _patch_status(monkeypatch, fake):
    orig = lmi_problem.SolveSession.solve

    def solve(self, kind):
        return fake(orig(self, kind))

    monkeypatch.setattr(lmi_problem.SolveSession, "solve", solve)


def test_optimal_inaccurate_warns_when_verified(monkeypatch):
    _patch_status(monkeypatch, lambda st: "optimal_inaccurate" if st == "optimal" else st)
    with pytest.warns(InaccurateSolveWarning, match="optimal_inaccurate"):
        res = synthesize_gain(3, 1.0, 0.5, objective="feasibility")
    assert res.status == "optimal_inaccurate"
    assert res.certificate.admissible


def test_solver_failure_raises_synthesis_error(monkeypatch):
    _patch_status(monkeypatch, lambda st: "solver_error (simulated)")
    with pytest.raises(SynthesisError, match="solver_error") as ei:
        synthesize_gain(3, 1.0, 0.5)
    assert not isinstance(ei.value, InfeasibleError)


def test_failed_certificate_raises(monkeypatch):
    orig = lmi_problem.verify_gain

    def bad_verify(*args, **kwargs):
        cert = orig(*args, **kwargs)
        return dataclasses.replace(cert, admissible=False, message="forced failure")

    monkeypatch.setattr(lmi_problem, "verify_gain", bad_verify)
    with pytest.raises(SynthesisError, match="failed independent verification"):
        synthesize_gain(3, 1.0, 0.5, objective="feasibility")


def test_no_stray_warnings(results_n3):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        synthesize_gain(3, 1.0, 0.4, objective="feasibility")
        check_gain(PAPER_GAIN, 3, 1.0, 0.5)


def test_gain_with_a_pole_on_the_imaginary_axis_is_inadmissible_not_a_crash():
    """n = 4, K = (−1, −1, −1): A + BK has eigenvalues on the imaginary axis to rounding; the norm is inf, no LinAlgError."""
    cert = verify_gain([-1.0, -1.0, -1.0], 4, 1.0, 0.3)
    assert not cert.admissible
