"""Known terms Y0, the choice of adapted parameters, the excitation diagnostic and composite adaptation (issue 16).

docs/derivation.md §11–12 and docs/identification.md.  The 20 s and 60 s runs use the compiled backend
(shared at module scope); the identities at random states run the loop kernels as Python.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from nonholo import ForceSensor, InputError, RecordOptions, SolverOptions, ZeroOrderHold, paper_case, simulate
from nonholo.compiled import CompiledRealTimeController, compile_case, run_batch
from nonholo.controllers.cascaded import masked_adaptation
from nonholo.controllers.composite import CompositeAdaptation
from nonholo.loop import composite as loop_composite
from nonholo.loop import identification as loop_ident
from nonholo.loop.binding import PythonBinding
from nonholo.models.library import offset_wheeled_robot
from nonholo.results.identification import EXCITATION_THRESHOLD, information_matrices, window_excitation
from nonholo.simulation.executor import PythonExecutor

#: Measured (compiled, RK45 rtol 1e-8): paper's circle 1.02e-3 m at 20 s; the md-known robot 1.05e-3 m; the
#: fully adaptive offset robot (m, m d, I_a unknown) 4.46e-2 m.  Composite on the exciting reference: both
#: estimates within 2 % from 2.3 s on, 1.5e-8 / 5.0e-8 at 60 s, position error 4.7e-8 m against 1.76e-2 m with (27).
TOL = {"track_md": 0.01, "same_loop_zoh": 1e-10, "same_loop_continuous": 1e-7, "converged": 0.02}


def quiet(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return paper_case(**kw)


KNOWN_MD = offset_wheeled_robot(unknown=("m", "I_a"))  # the first moment m d = 0.05 kg·m is known
FULL = offset_wheeled_robot()  # β = (m, m d, I_a), all unknown
MD = FULL.parameter_vector()[1]


def known_case(**kw):
    return quiet(model=KNOWN_MD, initial_estimates=(0.767, 0.475), **kw)


def fixed_md_case(**kw):
    """The fully adaptive model with the adaptation of m d switched off at its exact value."""
    return quiet(model=FULL, initial_estimates=(0.767, MD, 0.475), adapt=("m", "I_a"), **kw)


@pytest.fixture(scope="module")
def md_runs():
    return {
        "known": simulate(known_case(), backend="compiled"),
        "fixed": simulate(fixed_md_case(), backend="compiled"),
        "full": simulate(quiet(model="wheeled-offset"), backend="compiled"),
    }


@pytest.fixture(scope="module")
def exciting_runs():
    return {
        "paper": simulate(quiet(reference="exciting", t_final=60.0), backend="compiled"),
        "composite": simulate(quiet(reference="exciting", t_final=60.0, composite=True), backend="compiled"),
    }


@pytest.fixture(scope="module")
def circle_run():
    return simulate(quiet(), backend="compiled")


def random_state(case, rng):
    n = case.plant.n_coords
    q = np.array([rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-np.pi, np.pi)])
    R = case.plant.null_space(q)
    dq = R @ rng.normal(size=n - 1)
    return q, dq


# ============================================================ known terms
def test_known_terms_complete_the_regressor(rng):
    """Y β + Y0 of the md-known model equals Y β of the fully adaptive one (D q̈_r + C q̇_r + G) at random arguments."""
    assert KNOWN_MD.has_known_terms and not FULL.has_known_terms
    assert KNOWN_MD.parameter_names == ("m", "I_a")
    for _ in range(10):
        q, dq, v, a = rng.normal(size=(4, 3))
        full = FULL.regressor(q, dq, v, a) @ FULL.parameter_vector()
        known = KNOWN_MD.regressor(q, dq, v, a) @ KNOWN_MD.parameter_vector() + KNOWN_MD.known_terms(q, dq, v, a)
        assert_allclose(known, full, atol=1e-12)
        # Y0 is m d times the m d column of the full regressor
        assert_allclose(KNOWN_MD.known_terms(q, dq, v, a), MD * FULL.regressor(q, dq, v, a)[:, 1], atol=1e-12)


def test_nonlinear_term_of_an_unknown_is_still_refused():
    with pytest.raises(InputError, match=r"nonlinear in \['m'\]"):
        import sympy as sp

        x, y, th, dx, dy, dth, m, md, Ia = sp.symbols("x y theta dx dy dtheta m m_d I_a")
        s, c = sp.sin(th), sp.cos(th)
        from nonholo import from_lagrangian

        from_lagrangian(
            q=[x, y, th],
            dq=[dx, dy, dth],
            kinetic_energy=m**2 * (dx**2 + dy**2) / 2 - md * dth * (dx * c + dy * s) + Ia * dth**2 / 2,
            constraints=sp.Matrix([[c, s, 0]]),
            input_matrix=sp.Matrix([[-s, -s], [c, c], [1, -1]]),
            parameters={m: 0.5, md: 0.05, Ia: 0.5},
            unknown=[m, Ia],
        )


def _kernel_mutant(model, how):
    """The md-known model with its known-terms kernel dropped (Y0 = 0) or negated (−Y0), Python path only."""
    base = model.kernels.known_terms

    def dropped(q, dq, dqr, ddqr, p, out):
        out[:] = 0.0

    def negated(q, dq, dqr, ddqr, p, out):
        base(q, dq, dqr, ddqr, p, out)
        out[:] = -out

    cls = type(model)
    mutant = type(
        cls.__name__ + "Mutant", (cls,), {"kernels": model.kernels._replace(known_terms={"dropped": dropped, "negated": negated}[how])}
    )
    return mutant()


def test_known_terms_law_equals_fixed_adaptation_and_mutants_differ(rng):
    """(27) with Y0 fed forward gives the τ of the fully adaptive law whose m d is fixed at its exact value,
    to 1e-12 at random states and estimates; dropping Y0 or flipping its sign changes τ by far more."""
    known, fixed = known_case().controller, fixed_md_case().controller
    mutants = {
        how: quiet(model=_kernel_mutant(KNOWN_MD, how), initial_estimates=(0.767, 0.475)).controller for how in ("dropped", "negated")
    }
    worst = dict.fromkeys(mutants, 0.0)
    for _ in range(12):
        q, dq = random_state(known_case(), rng)
        t = rng.uniform(0, 20)
        b = rng.uniform(0.2, 1.0, 2)
        a = known.evaluate(t, q, dq, b)
        f = fixed.evaluate(t, q, dq, np.array([b[0], MD, b[1]]))
        assert_allclose(a.tau, f.tau, rtol=1e-12, atol=1e-12)
        assert_allclose(a.beta_hat_rate, f.beta_hat_rate[[0, 2]], rtol=1e-12, atol=1e-12)
        assert f.beta_hat_rate[1] == 0.0
        for how, c in mutants.items():
            worst[how] = max(worst[how], float(np.abs(c.evaluate(t, q, dq, b).tau - a.tau).max()))
    assert min(worst.values()) > 1e-2, worst


def test_md_known_robot_tracks_and_equals_the_fixed_adaptive_loop(md_runs):
    """The md-known robot tracks the paper's circle with k1 = 0.1 (< 0.01 m at 20 s), better than adapting m d too,
    and its closed loop is that of the fully adaptive model with m d fixed at the exact value."""
    known, fixed, full = md_runs["known"], md_runs["fixed"], md_runs["full"]
    e_known = known.metrics()["final_position_error"]
    assert e_known < TOL["track_md"]  # measured 1.05e-3 m
    assert e_known < full.metrics()["final_position_error"]  # adapting the known m d too: 4.46e-2 m
    assert np.diff(known.V).max() <= 1e-9 * known.V[0]
    assert np.all(fixed.beta_hat[:, 1] == MD)  # the fixed estimate never moves
    # continuous runs: equal to the solver's tolerance (the step sizes see a third, constant, state)
    assert np.abs(known.q - fixed.q).max() < TOL["same_loop_continuous"]
    assert np.abs(known.beta_hat - fixed.beta_hat[:, [0, 2]]).max() < TOL["same_loop_continuous"]


def test_md_known_sampled_loop_equals_the_fixed_adaptive_one():
    """Through the real-time law at 1 kHz (fixed steps) the two loops agree to 1e-10 over 20 s."""
    zoh = ZeroOrderHold(rate=1000.0)
    a = simulate(known_case(), sampling=zoh, backend="compiled")
    b = simulate(fixed_md_case(), sampling=zoh, backend="compiled")
    assert a.metrics()["final_position_error"] < TOL["track_md"]
    assert np.abs(a.q - b.q).max() < TOL["same_loop_zoh"]
    assert np.abs(a.beta_hat - b.beta_hat[:, [0, 2]]).max() < TOL["same_loop_zoh"]


def test_known_terms_compiled_equals_python(rng):
    case = known_case()
    cc = compile_case(case, warm=())
    py = PythonExecutor(case, ForceSensor())
    for _ in range(10):
        q, dq = random_state(case, rng)
        z = np.concatenate([q, dq, rng.uniform(0.2, 1.0, 2)])
        t = rng.uniform(0, 20)
        dz, aux = np.empty(py.nz), np.empty(py.k.NAUX)
        py.derivative(t, z, dz, aux)
        assert_allclose(cc.rhs(t, z), dz, rtol=1e-12, atol=1e-12)


# ======================================================= which parameters to adapt
def test_adapt_choice_fixes_the_others_at_their_true_values(circle_run):
    """paper_case(adapt=("m",)) on the hand-written robot: Î0 stays at the true 0.5, m̂ adapts, V does not increase,
    and the compiled core is the one of the fully adaptive case (the choice is packed values only)."""
    case = quiet(adapt=("m",))
    assert case.controller.initial_estimates.tolist() == [0.767, 0.5]
    res = simulate(case, backend="compiled")
    assert np.all(res.beta_hat[:, 1] == 0.5)
    assert abs(res.beta_hat[-1, 0] - 0.767) > 0.05
    assert np.diff(res.V).max() <= 1e-9 * res.V[0]
    assert res.metrics()["final_position_error"] < 0.01
    assert compile_case(case, warm=()).core is compile_case(quiet(), warm=()).core
    assert res.case_summary["adapted_parameters"] == ["m"]
    # given initial estimates are the nominal values of the fixed parameters
    assert quiet(adapt=("m",), initial_estimates=(0.767, 0.4)).controller.initial_estimates.tolist() == [0.767, 0.4]


def test_masked_adaptation_blocks():
    """GI = (Γ_aa)⁻¹ on the adapted block, zero elsewhere; G without the adapted–fixed cross blocks."""
    G = np.array([[2.0, 0.3, 0.1], [0.3, 1.0, 0.2], [0.1, 0.2, 3.0]])
    out = masked_adaptation(G, np.array([True, False, True]))
    a = [0, 2]
    assert_allclose(out["GI"][np.ix_(a, a)], np.linalg.inv(G[np.ix_(a, a)]), rtol=1e-14)
    assert np.all(out["GI"][1] == 0) and np.all(out["GI"][:, 1] == 0)
    assert out["G"][0, 1] == out["G"][1, 0] == out["G"][2, 1] == 0 and out["G"][1, 1] == 1.0
    assert_allclose(out["G"][np.ix_(a, a)], G[np.ix_(a, a)])
    none = masked_adaptation(G, np.zeros(3, bool))
    assert np.all(none["GI"] == 0) and np.all(none["G"] == G)  # adapt=False as before


def test_adapt_choice_is_validated():
    with pytest.raises(InputError, match=r"not parameters of the model; valid names: \['m', 'I0'\]"):
        quiet(adapt=("mass",))
    with pytest.raises(InputError, match="must be True, False or a tuple"):
        quiet(adapt="m")
    assert quiet(adapt=("m", "I0")).controller.adapt is True
    assert quiet(adapt=()).controller.adapt is False


# ========================================================== excitation diagnostic
def test_window_excitation_of_a_constant_regressor():
    """Φ = [[1, 0], [0, 2]] constant: ∫_{t−T}^t ΦᵀΦ = T diag(1, 4), so λ_min = T; I(t) = t diag(1, 4), cond 4."""
    t = np.linspace(0.0, 20.0, 401)
    phi = np.tile([1.0, 0.0, 0.0, 2.0], (t.size, 1))
    info = information_matrices(t, phi)
    assert_allclose(info[-1], 20.0 * np.diag([1.0, 4.0]), rtol=1e-12)
    ends, lam = window_excitation(t, info, 5.0)
    assert ends[0] == pytest.approx(5.0) and ends[-1] == 20.0
    assert_allclose(lam, 5.0, rtol=1e-12)


def test_excitation_is_near_zero_on_the_circle_and_positive_on_the_exciting_reference(circle_run, exciting_runs):
    """On the paper's circle Φ → 0 once the robot tracks (u̇* = 0): not persistently exciting; the circle with a
    speed variation keeps λ_min of every 10 s window above the trust threshold (measured 5.4e-9 against 4.8e-2)."""
    mc = circle_run.metrics()
    me = exciting_runs["paper"].metrics()
    assert 0 <= mc["excitation_min_eigenvalue"] < 1e-6
    assert me["excitation_min_eigenvalue"] > EXCITATION_THRESHOLD
    assert not mc["estimates_trusted"] and "not persistently exciting" in mc["identification_verdict"]
    assert me["information_condition_number"] < 100 < mc["information_condition_number"]
    # the recorded Φ is the law's: R2ᵀ Y(q, q̇, R2u*, R2u̇* + Ṙ2u*) at the records, recomputed by the Python kernels
    case = quiet()
    k, cfg = PythonBinding.of(compile_case(case, warm=()).structure), compile_case(case, warm=()).cfg
    lay = compile_case(case, warm=()).structure.layout.cfg
    blocks = [np.array(cfg[lay[b][0] : lay[b][0] + lay[b][1]]) for b in ("CP", "TP", "RTP", "RP")]
    for i in (0, 50, 500, 2000):
        phi = np.empty(4)
        loop_ident.regressor_row(k, circle_run.t[i], circle_run.q[i], circle_run.dq[i], np.array(cfg), *blocks, phi)
        assert_allclose(circle_run.regressor[i], phi, rtol=1e-12, atol=1e-14)


def test_metrics_report_estimate_errors_and_the_trust_rule(exciting_runs):
    m = exciting_runs["composite"].metrics()
    assert set(m["estimate_errors"]) == {"m", "I0"}
    assert max(m["estimate_errors"].values()) < TOL["converged"]
    assert m["estimates_trusted"] and m["estimates_settled"] and m["identification_verdict"].startswith("estimates excited and settled")
    p = exciting_runs["paper"].metrics()
    assert p["estimate_errors"]["I0"] > 0.1 and not p["estimates_trusted"]  # (27) alone: Î0 26 % off at 60 s
    units = exciting_runs["composite"].metric_units()
    assert units["excitation_window"] == "s" and "excitation_min_eigenvalue" in units


# ============================================================ composite adaptation
def _time_within(res, tol):
    """The first time from which every relative estimate error stays below tol (inf: not at the end)."""
    true = np.asarray(res.case_summary["true_parameters"])
    bad = np.nonzero(np.any(np.abs(res.beta_hat - true) / np.abs(true) >= tol, axis=1))[0]
    if bad.size and bad[-1] == res.t.size - 1:
        return math.inf
    return res.t[bad[-1] + 1] if bad.size else res.t[0]


def test_composite_adaptation_converges_on_the_exciting_reference(exciting_runs):
    """Within 2 % of the true values from 2.3 s on (docs/identification.md), 0.1 % from 12.7 s, 5e-8 at 60 s, where
    (27) alone never gets within 2 % (Î0 26 % off at 60 s); rms error after 20 s 51× lower than (27); V non-increasing."""
    comp, paper = exciting_runs["composite"], exciting_runs["paper"]
    assert _time_within(comp, TOL["converged"]) == pytest.approx(2.29, abs=0.05)  # the documented 2.3 s
    assert _time_within(comp, 1e-3) == pytest.approx(12.7, abs=0.2)
    assert _time_within(paper, TOL["converged"]) == math.inf  # the composite term's doing, not the reference's
    true = np.asarray(comp.case_summary["true_parameters"])
    assert np.abs(comp.beta_hat[-1] - true).max() / true.min() < 1e-6  # measured 5.0e-8
    assert np.abs(paper.beta_hat[-1] - true)[1] / true[1] == pytest.approx(0.26, abs=0.01)
    assert comp.metrics()["final_position_error"] < 1e-6 < 0.01 < paper.metrics()["final_position_error"]  # 4.7e-8, 0.0176 m
    rms = [np.sqrt(np.mean(r.position_error[r.t > 20] ** 2)) for r in (comp, paper)]
    assert rms[0] < rms[1] / 20  # measured 3.4e-4 against 1.77e-2 m
    # V of (23) does not increase (rtol 1e-8 of the solver: a tolerance of 1e-9 V(0) on each record step)
    assert np.diff(comp.V).max() <= 1e-9 * comp.V[0]


def _consistent_filter_state(k, cfg, q, dq, beta, rng):
    """Random z_W and the z_τ that makes e = W β − τ_f zero (a state on the filter's invariant set)."""
    cp, tp = (np.array(cfg[getattr(k, "O_" + b) : getattr(k, "O_" + b) + getattr(k, "L" + b)]) for b in ("CP", "TP"))
    Pm, Cm, p0, c0 = np.empty((2, k.P)), np.empty((2, k.P)), np.empty(2), np.empty(2)
    loop_ident.filtered_dynamics_terms(k, q, dq, cfg, cp, tp, Pm, Cm, p0, c0)
    a = cfg[k.composite__O_bandwidth]  # the composite block's parameter
    zw = rng.normal(size=(2, k.P))
    zt = (a * Pm + zw) @ beta + a * p0
    return zw, zt, (a * Pm + zw)


def filter_error(k, cfg, z, beta):
    """e = W β − τ_f at z (W, τ_f of (C2)) for the true β."""
    n = k.N
    cp, tp = (np.array(cfg[getattr(k, "O_" + b) : getattr(k, "O_" + b) + getattr(k, "L" + b)]) for b in ("CP", "TP"))
    Pm, Cm, p0, c0 = np.empty((2, k.P)), np.empty((2, k.P)), np.empty(2), np.empty(2)
    loop_ident.filtered_dynamics_terms(k, z[:n], z[n : 2 * n], cfg, cp, tp, Pm, Cm, p0, c0)
    a = cfg[k.composite__O_bandwidth]  # the composite block's parameter
    zc = z[k.composite__Z_filter : k.composite__Z_filter + k.composite__L_filter]  # the block's states in z
    W = a * Pm + zc[: 2 * k.P].reshape(2, k.P)
    return W @ beta - (zc[2 * k.P :] - a * p0)


@pytest.mark.parametrize("which", ["wheeled", "offset", "known-md"])
def test_filtered_prediction_error_decays_at_the_filter_rate(which, rng, monkeypatch):
    """Along the true closed loop e = W β − τ_f obeys ė = −a e (C1, C2: no acceleration, Ḋ = C + Cᵀ), on the paper's
    robot (C = 0), the offset robot (C ≠ 0) and the md-known one (known terms p0, c0); a flipped Cᵀq̇ term breaks it."""
    kw = {"wheeled": {}, "offset": {"model": "wheeled-offset"}, "known-md": {"model": KNOWN_MD, "initial_estimates": (0.767, 0.475)}}[which]
    case = quiet(reference="exciting", composite=CompositeAdaptation(bandwidth=3.0), **kw)
    ex = PythonExecutor(case, ForceSensor())
    k, cfg = ex.k, ex.cfg
    beta = case.plant.parameter_vector()

    def residuals():
        r = np.random.default_rng(5)
        out = []
        for _ in range(6):
            q, dq = random_state(case, r)
            z = np.concatenate([q, dq, r.uniform(0.2, 1.0, k.P), r.normal(size=2 * k.P + 2)])
            t = r.uniform(0, 20)
            dz, aux = np.empty(k.NZ), np.empty(k.NAUX)
            ex.derivative(t, z, dz, aux)
            h = 1e-6
            de = (filter_error(k, cfg, z + h * dz, beta) - filter_error(k, cfg, z - h * dz, beta)) / (2 * h)
            e = filter_error(k, cfg, z, beta)
            out.append(np.abs(de + 3.0 * e).max() / (1e-6 + np.abs(de).max()))
        return max(out)

    assert residuals() < 1e-5
    good = loop_ident.dynamics_split

    def flipped(k_, q, dq, cp, YD, YG, H):
        good(k_, q, dq, cp, YD, YG, H)
        H[...] = -H

    if which == "offset":  # C = 0 for the paper's robot, so only a model with C ≠ 0 can tell
        monkeypatch.setattr(loop_ident, "dynamics_split", flipped)
        assert residuals() > 1e-2


def test_composite_term_makes_V_decrease_and_its_flipped_sign_increase(rng, monkeypatch):
    """On the filter's invariant set (e = 0) the composite rate adds −|W β̃|²_R to V̇ of (27); with the prediction
    error's sign flipped it adds +|W β̃|²_R (V grows)."""
    case = quiet(reference="exciting", composite=True)
    paper = quiet(reference="exciting")
    ex, ep = PythonExecutor(case, ForceSensor()), PythonExecutor(paper, ForceSensor())
    k, cfg = ex.k, ex.cfg
    beta = case.plant.parameter_vector()
    Gamma = case.controller.gains.adaptation
    R = case.controller.composite.weight_matrix

    def extra_dV(q, dq, bh, zw, zt, t):
        z = np.concatenate([q, dq, bh, zw.ravel(), zt])
        dz, aux = np.empty(k.NZ), np.empty(k.NAUX)
        ex.derivative(t, z, dz, aux)
        dzp, auxp = np.empty(ep.k.NZ), np.empty(ep.k.NAUX)
        ep.derivative(t, z[: ep.k.NZ], dzp, auxp)
        assert_allclose(dz[: 2 * k.N], dzp[: 2 * k.N], rtol=1e-13, atol=1e-13)  # the motion is the paper's
        bt = beta - bh
        return -bt @ Gamma @ (dz[2 * k.N : 2 * k.N + k.P] - dzp[2 * k.N :])

    def check(sign):
        r = np.random.default_rng(11)
        for _ in range(8):
            q, dq = random_state(case, r)
            bh = r.uniform(0.2, 1.0, 2)
            zw, zt, W = _consistent_filter_state(k, cfg, q, dq, beta, r)
            got = extra_dV(q, dq, bh, zw, zt, r.uniform(0, 20))
            wb = W @ (beta - bh)
            assert_allclose(got, -sign * wb @ R @ wb, rtol=1e-9, atol=1e-12)
            assert sign * got < 0

    check(+1)
    good = loop_ident.prediction_term

    def flipped(*args):
        good(*args)
        args[-1][...] = -args[-1]

    monkeypatch.setattr(loop_composite, "prediction_term", flipped)
    check(-1)


def test_composite_compiled_equals_python(rng):
    case = quiet(reference="exciting", composite=True)
    cc = compile_case(case, warm=())
    py = PythonExecutor(case, ForceSensor())
    assert cc.nz == py.nz == 3 * 2 + 2 + 2 * 2 + 2
    for _ in range(10):
        q, dq = random_state(case, rng)
        z = np.concatenate([q, dq, rng.uniform(0.2, 1.0, 2), rng.normal(size=6)])
        t = rng.uniform(0, 60)
        dz, aux = np.empty(py.nz), np.empty(py.k.NAUX)
        py.derivative(t, z, dz, aux)
        assert_allclose(cc.rhs(t, z), dz, rtol=1e-12, atol=1e-12)
    got, ref = cc.outputs(np.array([1.0, 2.0]), np.tile(z, (2, 1))), py.outputs(np.array([1.0, 2.0]), np.tile(z, (2, 1)))
    for key in ("tau", "beta_rate", "V", "regressor"):
        assert_allclose(got[key], ref[key], rtol=1e-12, atol=1e-13)


def test_composite_in_the_sampled_loop_and_the_batch_engine(exciting_runs):
    """The real-time law sampled at 200 Hz (trapezoidal filter step, β̂ step implicit in the composite term) and the
    batch engine run the composite law too and converge."""
    case = quiet(reference="exciting", t_final=60.0, composite=True)
    zoh = simulate(case, sampling=ZeroOrderHold(rate=200.0), backend="compiled")
    true = np.asarray(zoh.case_summary["true_parameters"])
    assert np.abs(zoh.beta_hat[-1] - true).max() / true.min() < TOL["converged"]
    assert zoh.metrics()["final_position_error"] < 1e-3
    batch = run_batch(case, n_runs=2, t_final=60.0, solver=SolverOptions())
    assert_allclose(batch.metrics["estimates"], np.tile(exciting_runs["composite"].beta_hat[-1], (2, 1)), rtol=1e-6)


def test_real_time_face_replays_the_sampled_composite_loop():
    """Replaying the recorded (t, q, q̇) of a 200 Hz run into the real-time face (Python and compiled) gives its τ."""
    case = quiet(reference="exciting", composite=True)
    zoh = simulate(case, 1.0, sampling=ZeroOrderHold(rate=200.0), record=RecordOptions(interval=5e-3), backend="compiled")
    rt, crt = case.controller.real_time(), CompiledRealTimeController(case)
    for i, t in enumerate(zoh.t):
        tau = rt.update(t, zoh.q[i], zoh.dq[i])
        assert_allclose(tau, zoh.tau[i], rtol=1e-10, atol=1e-10)
        assert_allclose(crt.update(t, zoh.q[i], zoh.dq[i]), tau, rtol=1e-9, atol=1e-12)
    assert_allclose(rt.estimates, zoh.beta_hat[-1], rtol=1e-10)
    assert np.abs(zoh.beta_hat[-1] - zoh.beta_hat[0]).max() > 0.05  # the estimates really moved


def test_composite_options_are_validated():
    with pytest.raises(InputError, match="bandwidth"):
        CompositeAdaptation(bandwidth=0.0)
    with pytest.raises(InputError, match="symmetric positive definite"):
        CompositeAdaptation(weight=[[1.0, 2.0], [2.0, 1.0]])
    with pytest.raises(InputError, match="composite="):
        quiet(composite="yes")
    with pytest.raises(InputError, match="add reference='exciting'"):
        quiet(speed_variation=0.3)
    with pytest.raises(InputError, match=r"speed_variation=1.2 must lie in \[0, 1\)"):
        quiet(reference="exciting", speed_variation=1.2)
    with pytest.raises(InputError, match="electric"):
        quiet(composite=True, drive="electric")
