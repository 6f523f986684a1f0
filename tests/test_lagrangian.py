"""Models from a Lagrangian (from_lagrangian), symbolic chained transforms, their checks and cache."""

from __future__ import annotations

import itertools
import pickle
import warnings

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import nonholo
from nonholo import InputError, ShapeError, WheeledRobot, WheeledRobotParameters, from_lagrangian
from nonholo.models import lagrangian as lagrangian_module
from nonholo.models.library import car_robot, lagrangian_wheeled_robot, offset_wheeled_robot
from nonholo.transforms import SymbolicChainedTransform, UnicycleChainedTransform, check_chained_form

#: Tolerances of this file (absolute).
TOL = {
    "match": 1e-12,  # generated vs hand-written kernels
    "identity": 1e-12,  # algebraic identities (J R = 0, regressor)
    "fd": 1e-7,  # central differences, step 1e-6, on O(1) quantities
    "track": 2e-2,  # m, final position error on the paper circle at 20 s
}

x, y, th, dx, dy, dth = sp.symbols("x y theta dx dy dtheta")
m, I0, r, L = sp.symbols("m I0 r L")
S, C = sp.sin(th), sp.cos(th)
J_ROBOT = sp.Matrix([[C, S, 0]])
B_ROBOT = sp.Matrix([[-S, -S], [C, C], [L, -L]]) / r
T_ROBOT = (m * (dx**2 + dy**2) + I0 * dth**2) / 2
VALUES = {m: 0.5, I0: 0.5, r: 0.05, L: 0.2}


def robot(**kw):
    args = dict(
        q=[x, y, th],
        dq=[dx, dy, dth],
        kinetic_energy=T_ROBOT,
        constraints=J_ROBOT,
        input_matrix=B_ROBOT,
        parameters=VALUES,
        unknown=[m, I0],
    )
    args.update(kw)
    return from_lagrangian(**args)


SYMBOLIC = lagrangian_wheeled_robot(m=0.7, I0=0.3, r=0.06, L=0.25)
HAND = WheeledRobot(WheeledRobotParameters(m=0.7, I0=0.3, r=0.06, L=0.25))
coord = st.floats(-5.0, 5.0, allow_nan=False)
state = st.tuples(*([coord] * 12))


# ------------------------------------------------------------ the paper robot
@settings(max_examples=50, deadline=None)
@given(state)
def test_symbolic_paper_robot_matches_hand_written(s):
    s = np.array(s)
    q, dq, a, b = s[:3], s[3:6], s[6:9], s[9:]
    for name, args in (
        ("mass_matrix", (q,)),
        ("coriolis_matrix", (q, dq)),
        ("gravity", (q,)),
        ("input_matrix", (q,)),
        ("constraint_matrix", (q,)),
        ("constraint_drift", (q, dq)),
        ("regressor", (q, dq, a, b)),
    ):
        assert_allclose(getattr(SYMBOLIC, name)(*args), getattr(HAND, name)(*args), rtol=0, atol=TOL["match"], err_msg=name)
    # R up to a change of column basis: J R = 0 and the same span
    R, R_hand = SYMBOLIC.null_space(q), HAND.null_space(q)
    assert_allclose(SYMBOLIC.constraint_matrix(q) @ R, 0.0, atol=TOL["identity"])
    M = np.linalg.lstsq(R, R_hand, rcond=None)[0]
    assert_allclose(R @ M, R_hand, atol=TOL["match"])
    assert abs(np.linalg.det(M)) > 1e-6
    assert_allclose(SYMBOLIC.parameter_vector(), HAND.parameter_vector(), atol=0)


def test_model_interface_names_replace_and_pickle():
    model = SYMBOLIC
    assert isinstance(model, nonholo.LagrangianModel) and isinstance(model, nonholo.models.KernelModel)
    assert model.parameter_names == ("m", "I0")
    assert model.coordinate_names == ("x", "y", "theta")
    assert model.input_names == ("tau_right", "tau_left")
    assert model.name == "wheeled-lagrangian"
    assert (model.n, model.m, model.r, model.p) == (3, 1, 2, 2)
    assert_allclose(model.kernel_parameters(), [0.7, 0.3, 0.06, 0.25], atol=0)
    heavier = model.replace(m=1.5)
    assert type(heavier) is type(model)
    assert_allclose(heavier.parameter_vector(), [1.5, 0.3], atol=0)
    assert_allclose(heavier.mass_matrix(np.zeros(3)), np.diag([1.5, 1.5, 0.3]), atol=0)
    assert model.parameter_vector()[0] == 0.7  # the original is unchanged (immutable)
    with pytest.raises(InputError, match="unknown parameter"):
        model.replace(mass=1.0)
    with pytest.raises(InputError, match="not finite"):
        model.replace(m=float("nan"))
    clone = pickle.loads(pickle.dumps(model))
    assert clone == model and type(clone) is type(model)


def test_generated_kernels_compile_with_numba():
    numba = pytest.importorskip("numba")
    car = car_robot()
    q, dq, a, b = np.array([0.3, -0.2, 0.4, 0.1]), np.array([0.5, 0.1, -0.3, 0.2]), np.ones(4), -np.ones(4)
    p = car.kernel_parameters()
    for name, args, shape in (("mass_matrix", (q,), (4, 4)), ("regressor", (q, dq, a, b), (4, 4))):
        out = np.full(shape, np.nan)
        numba.njit(getattr(car.kernels, name))(*args, p, out)
        assert_allclose(out, getattr(car, name)(*args), rtol=0, atol=1e-14)


# ------------------------------------------------------- identities, the car
CAR = car_robot()
OFFSET = offset_wheeled_robot()


def _random_state(model, rng):
    q = rng.uniform(-1.2, 1.2, model.n)
    return q, rng.normal(size=model.n), rng.normal(size=model.n), rng.normal(size=model.n)


def _skew_residual(model, q, dq, h=1e-6, C=None):
    dD = (model.mass_matrix(q + h * dq) - model.mass_matrix(q - h * dq)) / (2 * h)
    N = dD - 2 * (model.coriolis_matrix(q, dq) if C is None else C)
    return float(np.abs(N + N.T).max())


def _other_factorisation(model, q, dq, h=1e-6):
    """C'_kj = Ḋ_kj − ½ Σ_i ∂D_ij/∂q_k q̇_i: the same C' q̇ as the Christoffel C, but Ḋ − 2C' is not skew."""
    n = model.n
    dD = (model.mass_matrix(q + h * dq) - model.mass_matrix(q - h * dq)) / (2 * h)
    grad = [(model.mass_matrix(q + h * e) - model.mass_matrix(q - h * e)) / (2 * h) for e in np.eye(n)]
    return dD - 0.5 * np.array([dq @ grad[k] for k in range(n)])


@pytest.mark.parametrize("model", [CAR, OFFSET], ids=lambda mdl: mdl.name)
def test_skew_symmetry_of_Ddot_minus_2C(model, rng):
    worst = 0.0
    for _ in range(20):
        q, dq, _, _ = _random_state(model, rng)
        worst = max(worst, _skew_residual(model, q, dq))
    assert worst < TOL["fd"]
    # the test can fail: another factorisation with the same C q̇ is not skew
    q, dq, _, _ = _random_state(model, rng)
    C_other = _other_factorisation(model, q, dq)
    assert_allclose(C_other @ dq, model.coriolis_matrix(q, dq) @ dq, atol=TOL["fd"])
    assert _skew_residual(model, q, dq, C=C_other) > 1e-3


@pytest.mark.parametrize("model", [CAR, OFFSET], ids=lambda mdl: mdl.name)
def test_regressor_identity(model, rng):
    beta = model.parameter_vector()
    for _ in range(20):
        q, dq, dqr, ddqr = _random_state(model, rng)
        lhs = model.mass_matrix(q) @ ddqr + model.coriolis_matrix(q, dq) @ dqr + model.gravity(q)
        assert_allclose(model.regressor(q, dq, dqr, ddqr) @ beta, lhs, rtol=0, atol=TOL["identity"])
    # and it depends on β: a different β gives a different left side
    other = model.replace(**{model.parameter_names[0]: 2.0 * beta[0]})
    q, dq, dqr, ddqr = _random_state(model, rng)
    assert not np.allclose(other.mass_matrix(q) @ ddqr, model.mass_matrix(q) @ ddqr)


def test_car_null_space_and_constraints(rng):
    for _ in range(50):
        q = rng.uniform(-1.5, 1.5, 4)
        J, R = CAR.constraint_matrix(q), CAR.null_space(q)
        assert_allclose(J @ R, 0.0, atol=TOL["identity"])
        assert np.linalg.matrix_rank(R) == 2
        # J̇ q̇ equals the derivative of J along q̇ (central differences)
        dq = rng.normal(size=4)
        h = 1e-6
        dJ = (CAR.constraint_matrix(q + h * dq) - CAR.constraint_matrix(q - h * dq)) / (2 * h)
        assert_allclose(CAR.constraint_drift(q, dq), dJ @ dq, atol=TOL["fd"])
    # the computed basis is the car's rolling direction and the steering rate
    assert sp.simplify(CAR.symbolic.null_space[:, 1] - sp.Matrix([0, 0, 0, 1])) == sp.zeros(4, 1)


# ------------------------------------------------------------ transforms
def test_check_chained_form_passes_for_car_and_unicycle():
    car = check_chained_form(nonholo.transforms.car_chained_transform(0.5), CAR, box=1.2)
    assert car.ok, car.message
    assert car.max_error < 1e-6 and car.round_trip_error < 1e-12 and car.constraint_error < 1e-12
    assert car.min_singular_value > 0 and len(car.min_singular_at) == 4 and car.singular_points == ()
    uni = check_chained_form(UnicycleChainedTransform(), WheeledRobot(), box=3.0)
    assert uni.ok, uni.message


def test_check_chained_form_fails_for_a_wrong_transform():
    xs, ys, ths, phs, ell = sp.symbols("x y theta phi ell")
    good = nonholo.transforms.car_chained_transform(0.5)
    wrong_state = SymbolicChainedTransform(  # x2 = tan φ / ℓ: the cos³θ is missing
        [xs, ys, ths, phs],
        [xs, sp.tan(phs) / ell, sp.tan(ths), ys],
        velocity_matrix=_car_R2(ths, phs, ell),
        parameters={ell: 0.5},
        name="wrong",
    )
    res = check_chained_form(wrong_state, CAR)
    assert not res.ok
    assert res.max_error > 1e-2 and "chained vector fields" in res.message
    # a velocity matrix that violates the front-wheel constraint
    bad_R2 = _car_R2(ths, phs, ell)
    bad_R2[2, 0] = 2 * bad_R2[2, 0]
    res = check_chained_form(
        SymbolicChainedTransform(
            [xs, ys, ths, phs], [xs, sp.tan(phs) / (ell * sp.cos(ths) ** 3), sp.tan(ths), ys], velocity_matrix=bad_R2, parameters={ell: 0.5}
        ),
        CAR,
    )
    assert not res.ok and res.constraint_error > 1e-2 and "J R2" in res.message
    # singular points are found and reported: the car's R2 is singular at |θ| = π/2
    res = check_chained_form(good, CAR, samples=20, box=np.array([[-1, 1], [-1, 1], [1.5707963, 1.5707964], [-1, 1]]))
    assert not res.ok and len(res.singular_points) > 0


def _car_R2(th_, ph_, ell):
    s, c = sp.sin(th_), sp.cos(th_)
    return sp.Matrix(
        [[1, 0], [s / c, 0], [sp.tan(ph_) / (ell * c), 0], [-3 * s * sp.sin(ph_) ** 2 / (ell * c**2), ell * c**3 * sp.cos(ph_) ** 2]]
    )


def test_symbolic_transform_from_null_space_with_newton_inverse():
    # the unicycle chained form written by hand, Ω1 computed, Ψ⁻¹ by Newton
    tr = SymbolicChainedTransform([x, y, th], [th, -x * S + y * C, x * C + y * S], null_space=SYMBOLIC.symbolic.null_space)
    assert not tr.has_inverse
    res = check_chained_form(tr, SYMBOLIC, box=2.0)
    assert res.ok, res.message
    hand = UnicycleChainedTransform()
    q = np.array([0.4, -1.1, 0.8])
    assert_allclose(tr.velocity_matrix(q), hand.velocity_matrix(q), atol=1e-12)
    assert_allclose(tr.independent_velocity_map(q), hand.independent_velocity_map(q), atol=1e-12)
    w = np.array([0.1, 0.2, 0.3])
    assert_allclose(tr.velocity_matrix_rate(q, w), hand.velocity_matrix_rate(q, w), atol=1e-12)
    with pytest.raises(InputError, match="Newton"):
        SymbolicChainedTransform([x, y, th], [sp.exp(th), x, y], velocity_matrix=sp.zeros(3, 2)).from_chained(np.array([-1.0, 0, 0]))
    with pytest.raises(InputError, match="exactly one"):
        SymbolicChainedTransform([x, y, th], [th, x, y])


# ------------------------------------------------------- LMI for n = 4, 5, 6
def test_lmi_for_n4_n5_and_conservativeness_with_n():
    from nonholo.synthesis import max_feasible_uncertainty

    for n in (4, 5):
        syn = nonholo.synthesize_gain(n, 1.0, 0.3)
        cert = nonholo.verify_gain(syn.K, n, 1.0, 0.3, syn.P)
        assert cert.admissible, cert.message
        assert cert.spectral_abscissa < 0 and cert.lmi_residual < 0 and cert.hinf_norm < 1
        assert syn.K.shape == (1, n - 1)
    t_max = [max_feasible_uncertainty(n, 1.0, gain_bound=10.0, tol=1e-3) for n in range(3, 7)]
    assert all(a > b + 0.05 for a, b in itertools.pairwise(t_max)), t_max  # measured ≈ 0.886, 0.481, 0.238, 0.107


# ----------------------------------------- an off-axle centre of mass, paper case
def test_off_axle_robot_tracks_the_paper_circle():
    model = offset_wheeled_robot(m=0.5, d=0.1, I_c=0.495)  # β = (m, m d, I_c + m d²) = (0.5, 0.05, 0.5)
    assert_allclose(model.parameter_vector(), [0.5, 0.05, 0.5], atol=1e-15)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        # k1 = 0.3: with the paper's k1 = 0.1 the third estimate slows the heading loop (0.044 m at 20 s)
        case = nonholo.paper_case(model=model, initial_estimates=(0.767, 0.07, 0.475), adaptation=0.36, k1=0.3)
    res = nonholo.simulate(case, t_final=20.0)
    assert res.success, res.message
    metrics = res.metrics()
    assert metrics["final_position_error"] < TOL["track"]  # measured 1.2e-3 m
    assert np.diff(res.V).max() <= 1e-9 * res.V[0]
    assert metrics["max_constraint_residual"] < 1e-6


# ----------------------------------------------------------- ill-posed input
def test_rejects_constraint_matrix_of_wrong_shape():
    with pytest.raises(ShapeError, match=r"constraints has shape \(3, 1\), expected \(m, 3\)"):
        robot(constraints=sp.Matrix([C, S, 0]))
    with pytest.raises(ShapeError, match="1 ≤ m < 3"):
        robot(constraints=sp.Matrix([[C, S, 0]] * 3))
    with pytest.raises(ShapeError, match="input_matrix has shape"):
        robot(input_matrix=sp.Matrix([[1, 0]]))


@pytest.mark.parametrize(
    "T, match",
    [
        ((m**2 * (dx**2 + dy**2) + I0 * dth**2) / 2, r"not linear in the unknown parameters.*m\*\*2"),
        ((sp.sin(m) * (dx**2 + dy**2) + I0 * dth**2) / 2, r"not linear in the unknown parameters.*sin\(m\)"),
        ((m * I0 * (dx**2 + dy**2) + I0 * dth**2) / 2, r"nonlinear in \['I0', 'm'\]"),
        (((m + r) * m * (dx**2 + dy**2) + I0 * dth**2) / 2, r"row 0 \(x\).*m\*\*2\*x_ddot_r.*nonlinear in \['m'\]"),
    ],
    ids=["m**2", "sin(m)", "m*I0", "m*(m + r): a known term beside a nonlinear one"],
)
def test_rejects_dynamics_not_linear_in_the_unknowns(T, match):
    with pytest.raises(InputError, match=match):
        robot(kinetic_energy=T)


@pytest.mark.parametrize(
    "T, known",
    [
        (((m + r) * (dx**2 + dy**2) + I0 * dth**2) / 2, lambda q, dq, v, a: np.array([0.05 * a[0], 0.05 * a[1], 0.0])),
        (((m + 1) * (dx**2 + dy**2) + I0 * dth**2) / 2, lambda q, dq, v, a: np.array([a[0], a[1], 0.0])),
    ],
    ids=["known-parameter term", "constant term"],
)
def test_terms_independent_of_the_unknowns_are_known_terms(T, known, rng):
    """A term no unknown multiplies is accepted as Y0 (docs/derivation.md §11): D q̈_r + C q̇_r + G = Y β + Y0."""
    model = robot(kinetic_energy=T)
    assert model.has_known_terms and model.parameter_names == ("m", "I0")
    for _ in range(8):
        q, dq, v, a = rng.normal(size=(4, 3))
        D = model.mass_matrix(q)
        assert_allclose(model.regressor(q, dq, v, a) @ model.parameter_vector() + model.known_terms(q, dq, v, a), D @ a, atol=1e-12)
        assert_allclose(model.known_terms(q, dq, v, a), known(q, dq, v, a), atol=1e-12)
    assert not robot().has_known_terms  # no such term: Y0 ≡ 0 and the loop folds the known-term code away


def test_rejects_singular_mass_matrix_missing_values_and_bad_symbols():
    with pytest.raises(InputError, match="not positive definite"):
        robot(kinetic_energy=(m * dx**2 + I0 * dth**2) / 2)  # no kinetic energy along y
    with pytest.raises(InputError, match=r"uses \['I0'\], which have no value"):
        robot(parameters={m: 0.5, r: 0.05, L: 0.2}, unknown=[m])
    with pytest.raises(InputError, match=r"unknown parameters \['k'\] are not in parameters"):
        robot(unknown=[m, sp.Symbol("k")])
    with pytest.raises(InputError, match="is not finite"):
        robot(parameters={**VALUES, m: float("inf")})
    with pytest.raises(InputError, match="q has 3 symbols but dq has 2"):
        robot(dq=[dx, dy])
    with pytest.raises(InputError, match="not quadratic"):
        robot(kinetic_energy=T_ROBOT + m * dx)
    with pytest.raises(InputError, match="known kinematics"):
        robot(input_matrix=B_ROBOT * m)
    with pytest.raises(InputError, match=r"J R = 0|J\(q\) R\(q\) = 0"):
        robot(null_space=sp.Matrix([[1, 0], [0, 0], [0, 1]]))
    with pytest.raises(InputError, match="not positive definite"):
        SYMBOLIC.replace(m=-1.0)


def test_input_checks_of_the_split_validators():
    with pytest.raises(InputError, match=r"symbols \['x'\] appear in both q and dq"):
        robot(dq=[x, dy, dth])
    with pytest.raises(InputError, match="not a valid field name"):
        robot(parameters={**VALUES, sp.Symbol("_hidden"): 1.0})
    with pytest.raises(InputError, match="several symbols named"):
        robot(parameters={**VALUES, sp.Symbol("m", positive=True): 1.0})
    with pytest.raises(InputError, match="input_names has 1 names for 2 inputs"):
        robot(input_names=["only_one"])
    with pytest.raises(ShapeError, match="null_space has shape"):
        robot(null_space=sp.Matrix([[1], [0], [0]]))
    k = sp.Symbol("k_free")
    with pytest.raises(InputError, match=r"kinetic_energy uses \['k_free'\].*; constraints depends on unknown parameters \['m'\]"):
        robot(kinetic_energy=T_ROBOT + k * dx**2, constraints=J_ROBOT * m)  # every problem in one message


# ------------------------------------------------------------------ caching
def test_code_is_generated_once_and_cached(tmp_path, monkeypatch):
    from nonholo import codegen

    monkeypatch.setenv("NONHOLO_CACHE_DIR", str(tmp_path))
    a_sym = sp.Symbol("a_cache_test")  # a structure no other test uses: a guaranteed miss
    kw = dict(kinetic_energy=T_ROBOT + a_sym * dth**2, parameters={**VALUES, a_sym: 0.1}, unknown=[m, I0, a_sym])
    first = robot(**kw)
    files = list((tmp_path / "lagrangian").glob("*.py"))
    assert len(files) == 1 and files[0].stem == first.key
    assert "import math" in files[0].read_text() and "import numpy" not in files[0].read_text()
    assert not list((tmp_path / "lagrangian").glob(".*"))  # atomic write: no temporary left

    def no_derivation(*args, **kwargs):
        raise AssertionError("the symbolic derivation ran again")

    monkeypatch.setattr(lagrangian_module, "_derive", no_derivation)
    second = robot(**kw)  # in-process hit
    assert type(second) is type(first) and second == first
    codegen.clear_memory_cache()
    lagrangian_module._CLASSES.clear()
    third = robot(**kw)  # disk hit: imports the file, derives nothing
    assert_allclose(third.mass_matrix(np.ones(3)), first.mass_matrix(np.ones(3)), atol=0)
    assert third.symbolic.regressor.shape == (3, 3)
