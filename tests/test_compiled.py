"""The compiled (numba) simulation core, batch engine and real-time controller.

The closed loop is written once, as the loop kernels of :mod:`nonholo.loop`;
the compiled core is those kernels compiled, the Python path
(``execution="python"``, :func:`closed_loop_step`, ``RealTimeController``)
runs them as Python.  "Compiled vs Python" below compares the two.

Tolerances are explicit in each test.  Compilation goes through the on-disk
cache (``nonholo.compiled.cache_dir()``): the first run of the suite on a
machine compiles (~10 s per loop structure), later runs load the machine code.
"""

from __future__ import annotations

import collections
import dataclasses
import json
import math
import os
import subprocess
import sys
import textwrap
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

import nonholo
from nonholo import (
    ForceSensor,
    InputError,
    ProgressOptions,
    RecordOptions,
    RunStatus,
    ShapeError,
    SimulationError,
    SolverOptions,
    ZeroOrderHold,
)
from nonholo.compiled import (
    CompiledRealTimeController,
    compile_case,
    perturb,
    run_batch,
    simulate_compiled,
)
from nonholo.compiled.values import CODE_NAMES
from nonholo.controllers import CascadedAdaptiveController
from nonholo.models import wheeled as W
from nonholo.models.base import KernelModel, MechanicalModel, ModelKernels
from nonholo.models.library import offset_wheeled_robot
from nonholo.reference import TrajectoryReference
from nonholo.simulation import InitialState, LoopEvaluation, closed_loop_step, constrained_dynamics

TIGHT = SolverOptions(rtol=1e-10, atol=1e-12)
TIGHT853 = SolverOptions(method="DOP853", rtol=1e-10, atol=1e-12)

#: A force sensor with a bias and band-limited noise (the same offset on every component of λ).
NOISY = ForceSensor(bias=0.8, noise_std=0.5, bandwidth=5.0, seed=3)


def compiled(case, t_final, **kw):
    """A run of the compiled backend (compiled integrators over the compiled loop kernels)."""
    return nonholo.simulate(case, t_final, backend="compiled", **kw)


def python(case, t_final, **kw):
    """A run of the Python path: scipy's integrators over the loop kernels run as Python."""
    res = nonholo.simulate(case, t_final, backend="scipy", execution="python", **kw)
    assert res.stats["execution"] == "python"
    return res


def quiet_case(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return nonholo.paper_case(**kw)


@pytest.fixture(scope="module")
def wheels():
    return quiet_case()


@pytest.fixture(scope="module")
def full():
    case = quiet_case(actuation="full")
    assert case.controller.force_controllable
    return case


def final_state(res):
    return np.concatenate([res.q[-1], res.dq[-1], res.beta_hat[-1]])


def random_states(case, rng, k):
    n, p = case.plant.n, case.plant.p
    ts = rng.uniform(0.0, 20.0, k)
    if n == 3:
        q = np.column_stack([rng.uniform(-3, 3, (k, 2)), rng.uniform(-math.pi, math.pi, k)])
    else:  # the car: heading and steering inside the chart of its chained form (|θ|, |φ| < π/2)
        q = np.column_stack([rng.uniform(-3, 3, (k, 2)), rng.uniform(-1.0, 1.0, k), rng.uniform(-0.5, 0.5, (k, n - 3))])
    dq = rng.uniform(-2, 2, (k, n))
    beta = case.controller.initial_estimates * rng.uniform(0.5, 1.5, (k, p))
    return ts, np.hstack([q, dq, beta])


def assert_rel(got, ref, rtol, label):
    """Row-wise ‖got − ref‖ ≤ rtol · max(‖ref‖, 1e-2 · median ‖ref‖) (the floor guards quantities that pass near 0)."""
    got, ref = np.atleast_2d(got), np.atleast_2d(ref)
    norms = np.linalg.norm(ref, axis=1)
    floor = 1e-2 * max(float(np.median(norms)), 1e-300)
    err = np.linalg.norm(got - ref, axis=1)
    worst = float(np.max(err / np.maximum(norms, floor)))
    assert worst <= rtol, f"{label}: relative error {worst:.3g} > {rtol:g}"


# ------------------------------------------------------- a second structure
# A robot whose centre of mass sits a distance d ahead of the axle, on a slope
# (gravity gs along y): D(q) is not diagonal, C and G do not vanish, β has 3
# entries.  Kernels of this module are mixed with the wheeled robot's.
@dataclass(frozen=True)
class OffsetParams:
    m: float = 0.5
    Ic: float = 0.4
    d: float = 0.05
    r: float = 0.05
    L: float = 0.2
    gs: float = 0.3


def offset_mass_matrix(q, p, out):
    s, c = math.sin(q[2]), math.cos(q[2])
    md = p[0] * p[2]
    out[0, 0] = p[0]
    out[0, 1] = 0.0
    out[0, 2] = -md * c
    out[1, 0] = 0.0
    out[1, 1] = p[0]
    out[1, 2] = -md * s
    out[2, 0] = -md * c
    out[2, 1] = -md * s
    out[2, 2] = p[1] + md * p[2]


def offset_coriolis_matrix(q, dq, p, out):
    s, c = math.sin(q[2]), math.cos(q[2])
    md = p[0] * p[2]
    out[:, :] = 0.0
    out[0, 2] = md * s * dq[2]
    out[1, 2] = -md * c * dq[2]


def offset_gravity(q, p, out):
    out[0] = 0.0
    out[1] = p[0] * p[5]
    out[2] = -p[0] * p[2] * p[5] * math.sin(q[2])


def offset_input_matrix(q, p, out):
    s, c = math.sin(q[2]), math.cos(q[2])
    k = 1.0 / p[3]
    out[0, 0] = -s * k
    out[0, 1] = -s * k
    out[1, 0] = c * k
    out[1, 1] = c * k
    out[2, 0] = p[4] * k
    out[2, 1] = -p[4] * k


def offset_regressor(q, dq, dq_ref, ddq_ref, p, out):
    s, c = math.sin(q[2]), math.cos(q[2])
    w = dq[2]
    out[0, 0] = ddq_ref[0]
    out[1, 0] = ddq_ref[1] + p[5]
    out[2, 0] = 0.0
    out[0, 1] = -c * ddq_ref[2] + s * w * dq_ref[2]
    out[1, 1] = -s * ddq_ref[2] - c * w * dq_ref[2]
    out[2, 1] = -c * ddq_ref[0] - s * ddq_ref[1] - p[5] * s
    out[0, 2] = 0.0
    out[1, 2] = 0.0
    out[2, 2] = ddq_ref[2]


class OffsetRobot(KernelModel):
    """Two-wheel robot with its centre of mass ahead of the axle, on a slope; β = (m, m d, I_c + m d²)."""

    n, m, r = 3, 1, 2
    name = "offset-robot"
    coordinate_names = ("x", "y", "theta")
    input_names = ("tau_right", "tau_left")
    parameter_names = ("m", "md", "I")
    kernels = ModelKernels(
        offset_mass_matrix,
        offset_coriolis_matrix,
        offset_gravity,
        offset_input_matrix,
        W.wheeled_constraint_matrix,
        W.wheeled_constraint_drift,
        W.wheeled_null_space,
        offset_regressor,
    )

    def __init__(self, params=None):
        self.params = params if params is not None else OffsetParams()

    def kernel_parameters(self):
        p = self.params
        return np.array([p.m, p.Ic, p.d, p.r, p.L, p.gs])

    def parameter_vector(self):
        p = self.params
        return np.array([p.m, p.m * p.d, p.Ic + p.m * p.d**2])


@pytest.fixture(scope="module")
def offset():
    return quiet_case(model=OffsetRobot(), initial_estimates=(0.6, 0.02, 0.4), adaptation=(0.36, 0.36, 0.36))


@pytest.fixture(scope="module")
def offset_lib():
    """The library's off-axle robot (Lagrangian-generated kernels, centre of mass ahead of the axle, β of size 3)."""
    return quiet_case(model=offset_wheeled_robot(), initial_estimates=(0.6, 0.03, 0.4), adaptation=(0.36, 0.36, 0.36))


@pytest.fixture(scope="module")
def car():
    """The car-like robot (n = 4, m = 2, p = 4): Lagrangian-generated kernels and a chained reference."""
    car_case = pytest.importorskip("nonholo.cases.car").car_case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return car_case()


# ============================================== the right-hand side itself
@pytest.mark.parametrize("which", ["wheels", "full", "full_ff", "full_sine", "full_sensor", "offset", "offset_lib", "car"])
def test_compiled_closed_loop_equals_python_at_random_states(which, request):
    """The compiled loop kernels against the same kernels run as Python (closed_loop_step), 1e-12 relative."""
    sensor = None
    if which == "full_ff":
        case = quiet_case(actuation="full", force_feedforward=True, interconnection=False)
    elif which == "full_sine":
        from nonholo.reference.force import SinusoidForce

        case = quiet_case(actuation="full", lambda_desired=SinusoidForce(mean=8.0, amplitude=2.0, frequency=0.5))
    elif which == "full_sensor":
        case, sensor = request.getfixturevalue("full"), NOISY
    else:
        case = request.getfixturevalue(which)
    cc = compile_case(case, force_sensor=sensor, warm=())
    assert cc.force_sensor == (ForceSensor() if sensor is None else sensor)
    rng = np.random.default_rng(7)
    ts, Z = random_states(case, rng, 40)
    got = cc.outputs(ts, Z)
    n = case.plant.n
    names = ("tau", "ddq", "lam", "beta_rate", "lam_command", "y", "xi", "V", "lam_desired", "q_desired", "x_desired")
    ref = {k: [] for k in (*names, "lam_d", "q_d", "x_d")}
    for t, z in zip(ts, Z, strict=True):
        ev = closed_loop_step(case, t, z[:n], z[n : 2 * n], z[2 * n :], force_sensor=sensor)
        assert isinstance(ev, LoopEvaluation)
        for k in names:
            ref[k].append(getattr(ev, k))
        # independent of the loop kernels: the controller's λ_d and the reference's own sample
        sample = case.reference.sample(t)
        ref["lam_d"].append(case.controller.lambda_desired(t))
        ref["q_d"].append(sample.q)
        ref["x_d"].append(sample.x)
    rtol = 1e-12
    for k in ("tau", "ddq", "lam", "beta_rate", "y", "xi", "q_desired", "x_desired"):
        assert_rel(got[k], ref[k], rtol, k)
    assert_rel(got["V"][:, None], np.asarray(ref["V"])[:, None], rtol, "V")
    assert_rel(got["q_desired"], ref["q_d"], rtol, "q_d (Reference.sample)")
    assert_rel(got["x_desired"], ref["x_d"], rtol, "x_d (Reference.sample)")
    assert_allclose(got["lam_desired"], ref["lam_desired"], rtol=1e-14, atol=1e-14)
    assert_allclose(got["lam_desired"], ref["lam_d"], rtol=1e-14, atol=1e-14)
    if case.controller.force_controllable:
        assert_rel(got["lam_command"], ref["lam_command"], rtol, "lambda_c")
        assert np.abs(np.asarray(ref["lam_command"])).max() > 1.0  # the force loop is really active
    if sensor is not None:
        # the sensor really enters the loop: without it λ_c and τ differ by far more than the tolerance
        ideal = compile_case(case, warm=()).outputs(ts, Z)
        assert np.abs(ideal["lam_command"] - got["lam_command"]).max() > 0.1
        assert np.abs(ideal["tau"] - got["tau"]).max() > 1e-3
    # the integrators' right-hand side is the same function
    dz = np.array([cc.rhs(t, z) for t, z in zip(ts, Z, strict=True)])
    assert_rel(dz[:, n : 2 * n], ref["ddq"], rtol, "rhs ddq")
    assert_rel(dz[:, 2 * n :], ref["beta_rate"], rtol, "rhs rate")
    assert_allclose(dz[:, :n], Z[:, n : 2 * n], rtol=0, atol=0)
    # the plant alone: the compiled plant kernel against constrained_dynamics (run as Python) under the law's τ
    ddq, lam = np.empty(n), np.empty(case.plant.m)
    cfg = np.array(cc.cfg)
    for i in range(0, len(ts), 4):
        tau = np.array(ref["tau"][i])
        cc.function("plant_accel")(float(ts[i]), Z[i, :n].copy(), Z[i, n : 2 * n].copy(), tau, cfg, ddq, lam)
        ddq_ref, lam_ref = constrained_dynamics(case.plant, Z[i, :n], Z[i, n : 2 * n], tau, case.plant_stabilization)
        assert_rel(ddq, ddq_ref, rtol, "plant_accel ddq")
        assert_allclose(lam, lam_ref, rtol=rtol, atol=rtol * max(1.0, float(np.abs(lam_ref).max())))


def test_generated_module_imports_the_kernels_instead_of_copying_them(wheels):
    cc = compile_case(wheels, warm=())
    assert cc.core.persistent and cc.core.path is not None and cc.core.path.exists()
    src = cc.core.path.read_text()
    assert "_resolve('nonholo.models.wheeled', 'wheeled_mass_matrix')" in src
    assert "_resolve('nonholo.reference.base', 'circle_position')" in src
    assert "_resolve('nonholo.sensors', 'force_sensor_offset')" in src
    assert "def wheeled_mass_matrix" not in src and "def unicycle_to_chained" not in src
    assert "cache=CACHE" in src and "CACHE = True" in src
    # the entry points of the generated module
    for name in (
        "rhs",
        "rhs_many",
        "rhs_repeat",
        "output_row",
        "outputs_many",
        "plant_accel",
        "realtime_update",
        "control_law",
        "zoh",
        *(f"{kind}_{m}" for kind in ("integrate", "batch") for m in ("RK45", "DOP853", "RK23")),
    ):
        assert f"def {name}(" in src, name
        assert callable(cc.function(name)) and cc.function(name) is getattr(cc.module, name)
    assert not hasattr(cc.module, "rt_update")
    # a different structure has its own module, the same structure with other values shares it
    other = compile_case(quiet_case(m=0.7, k1=0.2), warm=())
    assert other.core is cc.core and other.structure is cc.structure
    assert compile_case(quiet_case(actuation="full"), warm=()).core is not cc.core
    assert cc.structure.n == 3 and cc.structure.p == 2 and cc.nz == 8 and cc.layout == cc.structure.layout
    # the packed values: read-only, replaced block by block
    assert not cc.cfg.flags.writeable
    changed = {}
    for name, (o, size) in cc.layout.cfg.items():
        if not np.array_equal(cc.cfg[o : o + size], other.cfg[o : o + size]):
            changed[name] = other.cfg[o : o + size]
    assert {"PP", "K1"} <= set(changed)
    before = cc.cfg.copy()
    with pytest.warns(DeprecationWarning, match="deprecated"):  # the old codes as keywords: one more release
        old = cc.with_values(**changed)
    cfg = cc.with_values({CODE_NAMES[code]: v for code, v in changed.items()})  # by option name (issue 21 item 5)
    assert_allclose(cfg, other.cfg, rtol=0, atol=0)
    assert_allclose(old, cfg, rtol=0, atol=0)
    assert_allclose(cc.cfg, before, rtol=0, atol=0)
    ts, Z = random_states(wheels, np.random.default_rng(1), 5)
    got, want = cc.outputs(ts, Z, cfg=cfg), other.evaluate(ts, Z)
    for key in ("tau", "lam", "beta_rate", "V"):
        assert_allclose(got[key], want[key], rtol=0, atol=0, err_msg=key)
    assert np.abs(cc.outputs(ts, Z)["tau"] - got["tau"]).max() > 1e-3
    assert_allclose(cc.rhs(ts[0], Z[0], cfg=cfg), other.rhs(ts[0], Z[0]), rtol=0, atol=0)
    with pytest.raises(InputError, match="unknown packed block"):
        cc.with_values(NOPE=1.0)
    with pytest.raises(InputError, match="unknown packed block"):
        cc.with_values({"gains.k2": 1.0})
    with pytest.raises(InputError, match="needs"):
        cc.with_values({"gains.k1": [1.0, 2.0]})
    with pytest.raises(InputError, match="same value"), pytest.warns(DeprecationWarning):
        cc.with_values({"gains.k1": 1.0, "K1": 2.0})
    # the state vector z = (q, q̇, β̂)
    z = cc.state(q=[1.0, 2.0, 3.0], beta_hat=[0.1, 0.2])
    assert_allclose(z, [1.0, 2.0, 3.0, *wheels.initial.dq, 0.1, 0.2], rtol=0, atol=0)
    assert_allclose(cc.state(), cc.z0, rtol=0, atol=0)


# ================================================ integrators vs scipy
def test_dopri5_matches_scipy_rk45_at_tight_tolerance(wheels):
    comp = compiled(wheels, 20.0, solver=TIGHT)
    ref = python(wheels, 20.0, solver=TIGHT)
    assert comp.success and ref.success
    assert comp.status is RunStatus.SUCCESS and comp.status == "success"
    assert comp.stats["backend"] == "compiled" and ref.stats["backend"] == "scipy"
    assert np.abs(final_state(comp) - final_state(ref)).max() < 1e-6
    # the whole record, not just the end point
    assert_allclose(comp.t, ref.t, rtol=0, atol=1e-12)
    assert np.abs(comp.q - ref.q).max() < 1e-6
    assert np.abs(comp.tau - ref.tau).max() < 1e-6
    assert np.abs(comp.lam - ref.lam).max() < 1e-6
    assert np.abs(comp.V - ref.V).max() < 1e-6
    mc, mr = comp.metrics(), ref.metrics()
    for key in ("final_position_error", "final_heading_error", "final_chained_error", "peak_torque", "V_final"):
        assert abs(mc[key] - mr[key]) < 1e-6, key
    assert mc["settling_time"] == mr["settling_time"]
    assert mc["lambda_desired"] == mr["lambda_desired"] == 10.0


def test_dop853_option_agrees(wheels):
    comp = compiled(wheels, 20.0, solver=TIGHT853)
    ref = nonholo.simulate(wheels, 20.0, solver=TIGHT853)  # scipy's DOP853 over the compiled kernels
    assert ref.stats["execution"] == "compiled"
    rk45 = compiled(wheels, 20.0, solver=TIGHT)
    assert comp.success
    assert np.abs(final_state(comp) - final_state(ref)).max() < 1e-6
    assert np.abs(final_state(comp) - final_state(rk45)).max() < 1e-6
    assert abs(comp.stats["nfev"] - ref.stats["nfev"]) <= 0.2 * ref.stats["nfev"]
    assert comp.stats["steps"] < 0.5 * rk45.stats["steps"]  # the 8th-order method takes far fewer steps


def test_step_count_comparable_to_scipy(wheels):
    solver = SolverOptions(rtol=1e-6, atol=1e-9)
    comp = compiled(wheels, 20.0, solver=solver)
    n = 3

    def rhs(t, z):
        ev = closed_loop_step(wheels, t, z[:n], z[n : 2 * n], z[2 * n :])
        return np.concatenate((z[n : 2 * n], ev.ddq, ev.beta_rate))

    z0 = np.concatenate((wheels.initial.q, wheels.initial.dq, wheels.controller.initial_estimates))
    sol = solve_ivp(rhs, (0.0, 20.0), z0, method="RK45", rtol=1e-6, atol=1e-9)
    steps_ref = len(sol.t) - 1
    assert abs(comp.stats["steps"] - steps_ref) <= 0.2 * steps_ref
    assert abs(comp.stats["nfev"] - sol.nfev) <= 0.2 * sol.nfev
    # and with the package's scipy backend
    ref = nonholo.simulate(wheels, 20.0, solver=solver)
    assert abs(comp.stats["nfev"] - ref.stats["nfev"]) <= 0.2 * ref.stats["nfev"]
    # at this loose tolerance the two still agree to the tolerance's order
    assert np.abs(final_state(comp) - sol.y[:, -1]).max() < 1e-4


def test_force_loop_case_matches_reference(full):
    solver = SolverOptions(rtol=1e-10, atol=1e-12)
    comp = compiled(full, 10.0, solver=solver)
    ref = python(full, 10.0, solver=solver)
    assert comp.success and ref.success
    assert np.abs(final_state(comp) - final_state(ref)).max() < 1e-6
    assert np.abs(comp.lam - ref.lam).max() < 1e-6
    assert np.abs(comp.lam_command - ref.lam_command).max() < 1e-6
    assert comp.lam[-1, 0] > 5.0  # the force loop pulls λ towards λ_d = 10 N (the motion alone gives −1 N)


@pytest.mark.parametrize("which, t_final", [("offset", 5.0), ("offset_lib", 5.0), ("car", 10.0)])
def test_other_model_structures_match_reference(which, t_final, request):
    case = request.getfixturevalue(which)
    comp = compiled(case, t_final, solver=TIGHT)
    ref = python(case, t_final, solver=TIGHT)
    assert comp.success and ref.success
    assert np.abs(final_state(comp) - final_state(ref)).max() < 1e-8
    assert np.abs(comp.lam - ref.lam).max() < 1e-8
    assert np.abs(comp.V - ref.V).max() < 1e-8
    assert np.abs(comp.q_desired - ref.q_desired).max() < 1e-12
    assert abs(comp.stats["nfev"] - ref.stats["nfev"]) <= 0.2 * ref.stats["nfev"]


@pytest.mark.parametrize("kind", ["step", "sine"])
def test_time_varying_force_reference(kind, full):
    from nonholo.reference.force import SinusoidForce, StepForce

    lam_d = StepForce(before=2.0, after=10.0, t_step=1.5) if kind == "step" else SinusoidForce(mean=8.0, amplitude=2.0, frequency=0.5)
    case = quiet_case(actuation="full", lambda_desired=lam_d)
    # the kind of λ_d is a stage kernel of the structure, its values are run-time values
    other = StepForce(before=1.0, after=6.0, t_step=0.5) if kind == "step" else SinusoidForce(mean=3.0, amplitude=1.0, frequency=2.0)
    core = compile_case(case, warm=()).core
    assert compile_case(quiet_case(actuation="full", lambda_desired=other), warm=()).core is core
    assert core is not compile_case(full, warm=()).core
    comp = compiled(case, 4.0, solver=TIGHT)
    ref = python(case, 4.0, solver=TIGHT)
    assert np.abs(final_state(comp) - final_state(ref)).max() < 1e-8
    assert_allclose(comp.lam_desired, ref.lam_desired, rtol=0, atol=1e-14)
    assert_allclose(comp.lam_desired[:, 0], [case.controller.lambda_desired(t)[0] for t in comp.t], rtol=0, atol=1e-14)
    assert np.abs(comp.lam_command - ref.lam_command).max() < 1e-8
    zoh = ZeroOrderHold(rate=1000.0)
    comp = compiled(case, 2.0, sampling=zoh)
    ref = python(case, 2.0, sampling=zoh)
    assert np.abs(final_state(comp) - final_state(ref)).max() < 1e-9
    assert np.abs(comp.lam_command - ref.lam_command).max() < 1e-9


@pytest.mark.parametrize("which, t_final", [("wheels", 4.0), ("full", 2.0)])
def test_zero_order_hold_matches_reference(which, t_final, wheels, full):
    case = wheels if which == "wheels" else full
    zoh = ZeroOrderHold(rate=1000.0)
    comp = compiled(case, t_final, sampling=zoh)
    ref = python(case, t_final, sampling=zoh)
    assert comp.success and ref.success
    assert comp.stats["method"] == "RK4-ZOH" and comp.stats["nfev"] == ref.stats["nfev"]
    assert_allclose(comp.t, ref.t, rtol=0, atol=1e-12)
    assert np.abs(final_state(comp) - final_state(ref)).max() < 1e-9
    assert np.abs(comp.q - ref.q).max() < 1e-9
    assert np.abs(comp.tau - ref.tau).max() < 1e-9
    assert np.abs(comp.lam - ref.lam).max() < 1e-9
    assert np.abs(comp.beta_hat - ref.beta_hat).max() < 1e-9
    assert np.abs(comp.lam_command - ref.lam_command).max() < 1e-9  # the command of the real-time law
    # substeps as well
    zoh2 = ZeroOrderHold(rate=500.0, substeps=2)
    assert np.abs(final_state(compiled(case, 1.0, sampling=zoh2)) - final_state(python(case, 1.0, sampling=zoh2))).max() < 1e-9


@pytest.mark.parametrize("sampling", [None, ZeroOrderHold(rate=1000.0)], ids=["continuous", "zoh"])
def test_force_sensor_compiled_agrees_with_python(sampling, full):
    """Bias and noise of the measured λ: compiled and Python execution agree (the compiled backend used to refuse)."""
    t_final = 3.0
    kw = dict(solver=TIGHT, sampling=sampling, force_sensor=NOISY)
    py = python(full, t_final, **kw)
    ex = nonholo.simulate(full, t_final, execution="compiled", **kw)  # the same scipy integrator, kernels compiled
    comp = compiled(full, t_final, **kw)  # the compiled integrators as well
    ideal = compiled(full, t_final, solver=TIGHT, sampling=sampling)
    assert py.success and ex.success and comp.success and ideal.success
    assert ex.stats["execution"] == "compiled"
    tol = 1e-9  # the compiled integrators follow scipy's step for step, so the compiled backend agrees as closely
    for other in (ex, comp):
        assert_allclose(other.t, py.t, rtol=0, atol=1e-12)
        assert np.abs(final_state(other) - final_state(py)).max() < tol
        for key in ("q", "dq", "beta_hat", "tau", "lam", "lam_command"):
            assert np.abs(getattr(other, key) - getattr(py, key)).max() < tol * max(1.0, np.abs(getattr(py, key)).max()), key
    # the sensor is really in the loop: bias and noise change the force command and the force
    assert np.abs(comp.lam_command - ideal.lam_command).max() > 0.1
    assert np.abs(comp.lam - ideal.lam).max() > 1e-3
    # and the sensor stage is the one recorded
    assert compile_case(full, force_sensor=NOISY, warm=()).force_sensor is NOISY
    assert comp.provenance["force_sensor"] is not None and ideal.provenance["force_sensor"] is None


def test_force_sensor_given_with_a_compiled_case_is_used(full):
    cc = compile_case(full, warm=())
    want = compiled(full, 1.0, solver=TIGHT, force_sensor=NOISY)
    got = compiled(cc, 1.0, solver=TIGHT, force_sensor=NOISY)
    assert np.abs(got.lam_command - want.lam_command).max() < 1e-12
    assert got.provenance["force_sensor"] is not None


def test_simulate_compiled_reports_failures_and_validates(wheels):
    res = compiled(wheels, 5.0, solver=TIGHT, record=RecordOptions(divergence_bound=2.0))
    assert res.status is RunStatus.DIVERGED and res.status == "diverged" and not res.status.ok and not res.success
    assert res.status.code == 4 and "divergence bound" in res.message
    assert len(res.t) < 501 and res.t[-1] < 5.0
    res = compiled(wheels, 5.0, solver=SolverOptions(rtol=1e-10, atol=1e-12, max_steps=20))
    assert res.status is RunStatus.TOO_MANY_STEPS and "max_steps" in res.message
    assert res.stats["steps"] == 20 and res.t[-1] < 5.0
    with pytest.raises(SimulationError, match="divergence bound") as info:
        compiled(wheels, 5.0, solver=TIGHT, record=RecordOptions(divergence_bound=2.0), on_failure="raise")
    assert info.value.result.status is RunStatus.DIVERGED
    with pytest.raises(InputError, match="compiled backend integrates"):
        compiled(wheels, 1.0, solver=SolverOptions(method="Radau"))
    with pytest.raises(InputError):
        compiled(wheels, -1.0)
    with pytest.raises(InputError):
        compiled("not a case", 1.0)
    with pytest.raises(InputError, match="compile_case expects"):
        simulate_compiled(
            "not a case", 1.0, solver=TIGHT, sampling=None, record=RecordOptions(), force_sensor=None, progress=ProgressOptions()
        )
    with pytest.raises(TypeError):
        simulate_compiled(wheels, 1.0, TIGHT)  # every option is keyword-only
    calls = []
    compiled(wheels, 1.0, progress=lambda t, tf: calls.append((t, tf)))
    assert calls == [(1.0, 1.0)]
    # the function itself, with every option given
    direct = simulate_compiled(
        wheels, 1.0, solver=TIGHT, sampling=None, record=RecordOptions(), force_sensor=None, progress=ProgressOptions()
    )
    assert_allclose(final_state(direct), final_state(compiled(wheels, 1.0, solver=TIGHT)), rtol=0, atol=0)


# ========================================================= batch engine
def varied_case(base, q0, dq0, kp, beta0):
    """The single-run case that one batch run describes (kp = (m, I0, r, L) of the true plant)."""
    plant = base.plant.replace(m=kp[0], I0=kp[1], r=kp[2], L=kp[3])
    c0 = base.controller
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        ctrl = CascadedAdaptiveController(c0.model, c0.transform, c0.reference, c0.gains, beta0, force_reference=10.0)
    return dataclasses.replace(base, plant=plant, controller=ctrl, initial=InitialState.build(q0, dq0, base.plant.n))


def test_batch_equals_single_compiled_runs(wheels):
    solver = SolverOptions(rtol=1e-8, atol=1e-10)
    kw = perturb(wheels, 64, seed=11, q0=(0.3, 0.3, 0.2), dq0=0.05, plant_parameters=(0.2, 0.2, 0.0, 0.0), initial_estimates=0.2)
    assert set(kw) == {"initial_states", "plant_parameters", "initial_estimates"}
    grid = run_batch(wheels, t_final=10.0, solver=solver, metrics_on="grid", **kw)
    assert grid.n_runs == 64 and grid.n_failed == 0, grid.messages
    for i in (0, 17, 42, 63):
        case_i = varied_case(
            wheels, kw["initial_states"][i, :3], kw["initial_states"][i, 3:], kw["plant_parameters"][i], kw["initial_estimates"][i]
        )
        single = compiled(case_i, 10.0, solver=solver)
        m = single.metrics()
        assert_allclose(grid.final_state[i], final_state(single), rtol=1e-12, atol=1e-14)
        for key in ("final_position_error", "final_heading_error", "final_chained_error", "peak_torque", "settling_time"):
            expected = math.inf if m[key] is None else m[key]  # metrics() writes inf (never settled) as None
            assert_allclose(grid.metrics[key][i], expected, rtol=1e-12, atol=1e-14, err_msg=key)
        assert_allclose(grid.metrics["estimates"][i], m["estimates"], rtol=1e-12)
        assert grid.metrics["nfev"][i] == single.stats["nfev"]
    # metrics on the accepted steps: same integration, nearly the same peak torque / settling time
    steps = run_batch(wheels, t_final=10.0, solver=solver, threads=1, **kw)
    assert_allclose(steps.final_state, grid.final_state, rtol=1e-14, atol=1e-15)
    assert_allclose(steps.metrics["final_position_error"], grid.metrics["final_position_error"], rtol=1e-14)
    assert np.all(np.abs(steps.metrics["peak_torque"] - grid.metrics["peak_torque"]) <= 0.05 * grid.metrics["peak_torque"])
    fin = np.isfinite(grid.metrics["settling_time"])
    assert np.array_equal(fin, np.isfinite(steps.metrics["settling_time"]))
    assert np.all(np.abs(steps.metrics["settling_time"][fin] - grid.metrics["settling_time"][fin]) <= 0.5)
    assert steps.stats["threads"] == 1
    # trajectories on request, decimated
    tr = run_batch(wheels, t_final=10.0, solver=solver, keep_trajectories=True, decimate=10, n_runs=64, **kw).trajectories
    assert tr["q"].shape == (64, 101, 3) and tr["beta_hat"].shape == (64, 101, 2)
    assert_allclose(tr["t"][-1], 10.0)
    assert_allclose(tr["q"][:, -1], grid.final_state[:, :3], rtol=1e-12, atol=1e-14)
    # summary and pandas view
    s = grid.summary()
    assert s["n_runs"] == 64 and s["n_failed"] == 0
    assert s["final_position_error"]["p5"] <= s["final_position_error"]["p50"] <= s["final_position_error"]["p95"]
    pd = pytest.importorskip("pandas")
    df = grid.to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) == 64 and "m_hat" in df.columns


def test_failed_runs_do_not_spoil_the_batch(wheels):
    solver = SolverOptions(rtol=1e-7, atol=1e-9)
    kw = perturb(wheels, 8, seed=3, q0=0.2)
    states = kw["initial_states"].copy()
    params = np.tile(wheels.plant.kernel_parameters(), (8, 1))
    states[2, 0] = 5e6  # beyond the divergence bound 1e6
    params[5, 0] = 0.0  # massless plant: D singular, non-finite accelerations
    bad = run_batch(wheels, t_final=5.0, solver=solver, initial_states=states, plant_parameters=params)
    assert bad.status.dtype.kind == "i"
    assert bad.status[2] == RunStatus.DIVERGED.code and "divergence bound" in bad.messages[2]
    bad5 = RunStatus.from_code(int(bad.status[5]))
    assert bad5 in (RunStatus.NONFINITE, RunStatus.STEP_TOO_SMALL, RunStatus.DIVERGED, RunStatus.SINGULAR), bad5
    assert bad.messages[5].startswith(bad5.summary)
    ok = np.setdiff1d(np.arange(8), [2, 5])
    assert np.all(bad.status[ok] == RunStatus.SUCCESS.code) and bad.n_failed == 2 and set(bad.failed) == {2, 5}
    assert list(bad.success) == [i not in (2, 5) for i in range(8)]
    assert all(bad.messages[i].startswith(RunStatus.SUCCESS.summary) for i in ok)
    assert np.isnan(bad.metrics["final_position_error"][2]) and np.all(np.isfinite(bad.metrics["final_position_error"][ok]))
    good = run_batch(wheels, t_final=5.0, solver=solver, initial_states=states[ok], plant_parameters=params[ok])
    assert_allclose(bad.final_state[ok], good.final_state, rtol=1e-14, atol=1e-15)
    # the summary counts each failure under the name of its status
    summary = bad.summary()
    assert summary["n_failed"] == 2 and summary["n_runs"] == 8
    assert summary["failures"] == dict(collections.Counter([RunStatus.DIVERGED.value, bad5.value]))
    assert summary["final_position_error"]["max"] == np.max(bad.metrics["final_position_error"][ok])
    # a tiny divergence bound fails every run; a step limit too
    tiny = run_batch(wheels, t_final=5.0, solver=solver, n_runs=3, record=RecordOptions(divergence_bound=1.0))
    assert np.all(tiny.status == RunStatus.DIVERGED.code) and tiny.summary()["failures"] == {"diverged": 3}
    few = run_batch(wheels, t_final=5.0, solver=solver, n_runs=2, max_steps=5)
    assert np.all(few.status == RunStatus.TOO_MANY_STEPS.code) and "max_steps" in few.messages[0]
    assert few.stats["max_steps"] == 5 and np.all(few.metrics["steps"] == 5)
    # the step limit defaults to the solver's
    few = run_batch(wheels, t_final=5.0, solver=SolverOptions(rtol=1e-7, atol=1e-9, max_steps=7), n_runs=2)
    assert np.all(few.status == RunStatus.TOO_MANY_STEPS.code) and few.stats["max_steps"] == 7


def test_batch_gains_and_validation(wheels):
    solver = SolverOptions(rtol=1e-7, atol=1e-9)
    g = wheels.controller.gains
    base = run_batch(wheels, t_final=3.0, solver=solver, n_runs=3)
    k1 = np.array([g.k1, 0.3, 0.5])
    varied = run_batch(wheels, t_final=3.0, solver=solver, gains={"k1": k1, "K": np.tile(g.K[0], (3, 1)), "P": np.tile(g.P, (3, 1, 1))})
    assert_allclose(varied.final_state[0], base.final_state[0], rtol=1e-14)
    assert np.abs(varied.final_state[2] - base.final_state[2]).max() > 1e-6
    single = compiled(quiet_case(k1=0.5), 3.0, solver=solver)
    assert_allclose(varied.final_state[2], final_state(single), rtol=1e-12, atol=1e-14)
    # each run's gains are validated by ControllerGains.build, the message names the run
    with pytest.raises(InputError, match=r"^gains of run 1: .*k1"):
        run_batch(wheels, t_final=1.0, gains={"k1": np.array([0.1, -1.0])})
    with pytest.raises(InputError, match=r"^gains of run 0: .*positive definite"):
        run_batch(wheels, t_final=1.0, gains={"P": np.tile(-np.eye(2), (2, 1, 1))})
    with pytest.raises(InputError, match="unknown gain"):
        run_batch(wheels, t_final=1.0, n_runs=2, gains={"k2": 1.0})
    with pytest.raises(ShapeError):
        run_batch(wheels, t_final=1.0, initial_states=np.zeros((4, 6)), initial_estimates=np.ones((3, 2)))
    with pytest.raises(InputError):
        run_batch(wheels, t_final=1.0)
    with pytest.raises(InputError, match="non-finite"):
        run_batch(wheels, t_final=1.0, q0=np.array([[np.nan, 0, 0]]))
    # reproducible draws; per-run seeds do not depend on the batch size
    a = perturb(wheels, 5, seed=1, q0=0.1)["initial_states"]
    assert_allclose(a, perturb(wheels, 5, seed=1, q0=0.1)["initial_states"], rtol=0, atol=0)
    s5 = perturb(wheels, 5, seeds=np.arange(5), q0=0.1)["initial_states"]
    s3 = perturb(wheels, 3, seeds=np.arange(3), q0=0.1)["initial_states"]
    assert_allclose(s5[:3], s3, rtol=0, atol=0)


# ==================================================== real-time face
@pytest.mark.parametrize("which", ["wheels", "full"])
def test_compiled_realtime_controller_matches_python(which, wheels, full):
    case = wheels if which == "wheels" else full
    ref = case.controller.real_time()
    comp = CompiledRealTimeController(case)
    assert comp.last_time is None and ref.last_time is None
    rng = np.random.default_rng(5)
    traj = compiled(case, 2.0, solver=SolverOptions(rtol=1e-8, atol=1e-10))
    beta0 = ref.estimates.copy()
    # the adaptive law integrated by the trapezoidal rule, from the law's rate at each update (continuous face)
    expected, prev = beta0.copy(), None
    t = 0.0
    for k in range(200):
        i = min(k, len(traj.t) - 1)
        q = traj.q[i] + 1e-3 * rng.standard_normal(3)
        dq = traj.dq[i] + 1e-3 * rng.standard_normal(3)
        lam = None if k % 3 == 0 else traj.lam[i] + 0.1 * rng.standard_normal(case.plant.m)
        a = comp.update(t, q, dq, lam)
        b = ref.update(t, q, dq, lam)
        assert_allclose(a, b, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(b).max()))
        assert comp.last_time == ref.last_time == t
        assert_allclose(comp.lambda_command, ref.lambda_command, rtol=1e-12, atol=1e-12)
        # the change of β̂, relative to the change itself (not to β̂, which hardly moves in a step)
        moved = ref.estimates - beta0
        assert_allclose(comp.estimates - beta0, moved, rtol=1e-9, atol=1e-12 * np.abs(moved).max())
        rate = case.controller.evaluate(t, q, dq, ref.estimates, lam).beta_hat_rate
        if prev is not None:
            expected = expected + 0.5 * (t - prev[0]) * (prev[1] + rate)
        prev = (t, rate)
        assert_allclose(moved, expected - beta0, rtol=1e-9, atol=1e-12 * max(np.abs(moved).max(), 1e-3))
        # τ is the law at the updated estimates
        ev = case.controller.evaluate(t, q, dq, ref.estimates, lam)
        assert_allclose(b, ev.tau, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(b).max()))
        if case.controller.force_controllable:
            assert_allclose(ref.lambda_command, ev.lambda_command, rtol=1e-12, atol=1e-12)
        t += 1e-3 * (1 + k % 4)
    # over the run every estimate moved well beyond the tolerances (so a wrong adaptation law fails above)
    moved = ref.estimates - beta0
    assert np.all(np.abs(moved) > 1e-2 * np.abs(beta0)), moved
    assert_allclose(comp.estimates, ref.estimates, rtol=1e-12, atol=1e-15)
    # reset to other estimates, errors leave the state untouched
    comp.reset([0.6, 0.4])
    ref.reset([0.6, 0.4])
    assert comp.last_time is None and ref.last_time is None
    assert_allclose(comp.update(0.0, traj.q[0], traj.dq[0]), ref.update(0.0, traj.q[0], traj.dq[0]), rtol=1e-12)
    assert_allclose(comp.estimates, [0.6, 0.4], rtol=0, atol=0)  # the first update only starts the clock
    with pytest.raises(InputError, match="increase"):
        comp.update(0.0, traj.q[1], traj.dq[1])
    with pytest.raises(ShapeError):
        comp.update(0.1, traj.q[1][:2], traj.dq[1])
    with pytest.raises(InputError, match="non-finite"):
        comp.update(0.1, [np.nan, 0.0, 0.0], traj.dq[1])
    assert comp.last_time == 0.0
    assert_allclose(comp.update(0.1, traj.q[1], traj.dq[1]), ref.update(0.1, traj.q[1], traj.dq[1]), rtol=1e-12)
    assert_allclose(comp.estimates - [0.6, 0.4], ref.estimates - [0.6, 0.4], rtol=1e-9)
    assert np.all(np.abs(ref.estimates - [0.6, 0.4]) > 1e-4)
    # built from the controller alone as well
    assert_allclose(
        CompiledRealTimeController(case.controller).update(0.0, traj.q[5], traj.dq[5]),
        case.controller.real_time().update(0.0, traj.q[5], traj.dq[5]),
        rtol=1e-12,
    )


def test_compiled_control_law_matches_python(full):
    """The continuous face of the law, compiled (``control_law``) against CascadedAdaptiveController.evaluate."""
    cc = compile_case(full, warm=())
    ctrl = full.controller
    ts, Z = random_states(full, np.random.default_rng(3), 10)
    n, m, r, p = 3, 1, 3, 2
    cfg = np.array(cc.cfg)
    for t, z in zip(ts, Z, strict=True):
        for lam in (None, np.array([4.0])):
            tau, rate, y, xi = np.empty(r), np.empty(p), np.empty(n), np.empty(2)
            u, us, dus, lam_c = np.empty(2), np.empty(2), np.empty(2), np.empty(m)
            cc.function("control_law")(
                t,
                z[:n].copy(),
                z[n : 2 * n].copy(),
                z[2 * n :].copy(),
                np.zeros(m) if lam is None else lam,
                lam is not None,
                cfg,
                tau,
                rate,
                y,
                xi,
                u,
                us,
                dus,
                lam_c,
            )
            ev = ctrl.evaluate(t, z[:n], z[n : 2 * n], z[2 * n :], lam)
            for got, want, label in (
                (tau, ev.tau, "tau"),
                (rate, ev.beta_hat_rate, "rate"),
                (y, ev.y, "y"),
                (xi, ev.xi, "xi"),
                (u, ev.u, "u"),
                (us, ev.u_star, "u*"),
                (dus, ev.du_star, "du*"),
                (lam_c, ev.lambda_command, "lambda_c"),
            ):
                assert_rel(got, want, 1e-12, label)
        assert abs(lam_c[0]) > 1.0


# ======================================================== refusals
class PlainRobot(MechanicalModel):
    """The paper's robot written with numpy methods only: no kernels."""

    n, m, r = 3, 1, 2
    name = "plain"
    parameter_names = ("m", "I0")

    def __init__(self):
        self._w = nonholo.WheeledRobot()
        self.params = self._w.params

    def mass_matrix(self, q):
        return self._w.mass_matrix(q)

    def coriolis_matrix(self, q, dq):
        return self._w.coriolis_matrix(q, dq)

    def gravity(self, q):
        return self._w.gravity(q)

    def input_matrix(self, q):
        return self._w.input_matrix(q)

    def constraint_matrix(self, q):
        return self._w.constraint_matrix(q)

    def constraint_drift(self, q, dq):
        return self._w.constraint_drift(q, dq)

    def null_space(self, q):
        return self._w.null_space(q)

    def regressor(self, q, dq, dq_ref, ddq_ref):
        return self._w.regressor(q, dq, dq_ref, ddq_ref)

    def parameter_vector(self):
        return self._w.parameter_vector()


class SlopedWheeledRobot(nonholo.WheeledRobot):
    """Overrides a method so that it disagrees with its (inherited) kernels."""

    def gravity(self, q):
        return np.array([0.0, 0.3, 0.0])


def test_case_without_kernels_is_refused(wheels):
    plain = quiet_case(model=PlainRobot())
    for fn in (
        compile_case,
        lambda c: compiled(c, 1.0),
        lambda c: run_batch(c, n_runs=2),
        CompiledRealTimeController,
        lambda c: nonholo.simulate(c, 1.0, execution="compiled"),
    ):
        with pytest.raises(InputError, match=r"cannot run this case: the plant model \(PlainRobot\) has no kernels"):
            fn(plain)
    # the scipy backend runs it as Python (automatically, or on request), like the robot with kernels
    auto = nonholo.simulate(plain, 1.0, solver=TIGHT)
    assert auto.success and auto.stats["execution"] == "python"
    same = nonholo.simulate(wheels, 1.0, solver=TIGHT)
    assert np.abs(final_state(auto) - final_state(same)).max() < 1e-10
    assert python(plain, 1.0, solver=TIGHT).success
    # a reference given by plain callables
    c0 = wheels.controller
    ref = TrajectoryReference(
        c0.transform,
        lambda t: np.array([2 * np.cos(t), 2 * np.sin(t), t]),
        lambda t: np.array([-2 * np.sin(t), 2 * np.cos(t), 1.0]),
        lambda t: np.array([-2 * np.cos(t), -2 * np.sin(t), 0.0]),
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        ctrl = CascadedAdaptiveController(c0.model, c0.transform, ref, c0.gains, c0.initial_estimates, force_reference=10.0)
    lambda_ref = dataclasses.replace(wheels, controller=ctrl)
    with pytest.raises(InputError, match=r"the reference \(TrajectoryReference\) has no kernels"):
        compile_case(lambda_ref)
    assert nonholo.simulate(lambda_ref, 0.5).stats["execution"] == "python"
    # λ_d given as a Python function of t
    full_fn = quiet_case(actuation="full", lambda_desired=lambda t: np.array([8.0 + np.sin(t)]))
    with pytest.raises(InputError, match="λ_d is a Python function"):
        compile_case(full_fn)
    with pytest.raises(InputError, match="λ_d is a Python function"):
        compiled(full_fn, 1.0)


def test_method_that_disagrees_with_its_kernels_is_not_silently_ignored(wheels):
    sloped = quiet_case(model=SlopedWheeledRobot())
    try:
        res = nonholo.simulate(sloped, 2.0, solver=TIGHT, execution="python")
    except InputError as exc:  # refusing the model is fine too
        assert "gravity" in str(exc) or "disagrees" in str(exc)
        return
    flat = nonholo.simulate(wheels, 2.0, solver=TIGHT, execution="python")
    assert np.abs(final_state(res) - final_state(flat)).max() > 1e-6  # the slope of gravity() must act


def test_simulate_compiled_checks_the_horizon(wheels):
    with pytest.raises(InputError):
        simulate_compiled(wheels, -1.0, solver=TIGHT, sampling=None, record=RecordOptions(), force_sensor=None, progress=ProgressOptions())


# ============================================================ the cache
def test_second_process_loads_from_disk_cache(wheels):
    cc = compile_case(wheels, warm=("RK45", "outputs"))
    assert cc.core.persistent
    pycache = cc.core.path.parent / "__pycache__"
    assert any(pycache.glob(f"{cc.core.path.stem}.integrate_RK45-*.nbi"))
    assert any(pycache.glob(f"{cc.core.path.stem}.*.nbc"))
    script = textwrap.dedent(
        """
        import json, time, warnings
        warnings.simplefilter("ignore")
        import nonholo
        from nonholo.compiled import compile_case
        case = nonholo.paper_case()
        t0 = time.perf_counter()
        cc = compile_case(case, warm=("RK45", "outputs"))
        res = nonholo.simulate(cc, 20.0, backend="compiled", solver=nonholo.SolverOptions(rtol=1e-6, atol=1e-9))
        dt = time.perf_counter() - t0
        print(json.dumps({"seconds": dt, "from_cache": cc.from_cache, "report": cc.cache_report(),
                          "key": cc.core.key, "status": res.status.value, "code": res.status.code}))
        """
    )
    env = dict(os.environ)
    src = str(Path(nonholo.__file__).resolve().parents[1])
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout.strip().splitlines()[-1])
    assert info["key"] == cc.core.key
    assert info["status"] == "success" and info["code"] == RunStatus.SUCCESS.code
    assert info["from_cache"] is True, info["report"]
    assert set(info["report"]) >= {"integrate_RK45", "outputs_many"}
    # (how much faster loading is than compiling is a benchmark figure, not asserted here)


COLD_SCRIPT = """
import json, sys, warnings
warnings.simplefilter("ignore")
import nonholo
from nonholo.compiled import codegen, compile_case
if sys.argv[1] == "warm":
    def refuse(*args, **kwargs):
        raise AssertionError("generate_source called although the module file is intact")
    codegen.generate_source = refuse
cc = compile_case(nonholo.paper_case(), warm=())
cc.warm("RK45", "outputs")
res = nonholo.simulate(cc, 5.0, backend="compiled")
print(json.dumps({"report": cc.cache_report(), "q": res.q[-1].tolist(), "tau": res.tau[-1].tolist()}))
"""


def test_cold_and_warm_processes_run_the_same_cached_code(tmp_path):
    """On a cold cache the recorder is compiled by a child process (and read here from the cache) while this one
    compiles the integrator; a second process started at the same moment waits for the first (the compile lock)
    and reads its work from the cache instead of compiling it again; a third imports the intact generated file
    without generating it and reads everything from the cache."""
    env = {**os.environ, "NONHOLO_CACHE_DIR": str(tmp_path / "cache")}
    env["PYTHONPATH"] = str(Path(nonholo.__file__).resolve().parents[1]) + os.pathsep + env.get("PYTHONPATH", "")

    def start(mode):
        return subprocess.Popen(
            [sys.executable, "-c", COLD_SCRIPT, mode], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
        )

    def finish(proc):
        out, err = proc.communicate(timeout=900)
        assert proc.returncode == 0, err
        return json.loads(out.strip().splitlines()[-1])

    first, second = start("cold"), start("cold")
    together = [finish(first), finish(second)]
    runs = {"warm": finish(start("warm"))}
    compiled = [r for r in together if "compiled" in r["report"].values()]
    assert len(compiled) == 1, [r["report"] for r in together]  # without the lock both compile
    runs["cold"], waited = compiled[0], next(r for r in together if r is not compiled[0])
    assert runs["cold"]["report"]["integrate_RK45"] == "compiled"
    assert runs["cold"]["report"]["outputs_many"] == "disk"  # compiled by the child, read from the cache
    assert set(waited["report"].values()) == {"disk"}, waited["report"]
    assert set(runs["warm"]["report"].values()) == {"disk"}, runs["warm"]["report"]
    # compiled here or read from the cache: the same code up to the last bits (measured 1e-15)
    for other in (runs["warm"], waited):
        assert_allclose(other["q"], runs["cold"]["q"], rtol=1e-13, atol=1e-13)
        assert_allclose(other["tau"], runs["cold"]["tau"], rtol=1e-12, atol=1e-12)


def test_compile_lock_is_held_across_processes_and_given_up_after_its_timeout(tmp_path):
    """While one process holds a core's compile lock another cannot take it (it gives up after its timeout and
    compiles for itself); once released, it can."""
    from nonholo.compiled.child import compile_lock

    path = tmp_path / "nonholo_core_x.py"
    probe = (
        "import sys, pathlib; from nonholo.compiled.child import compile_lock\n"
        "with compile_lock(pathlib.Path(sys.argv[1]), timeout=0.3) as held: print(held)"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(nonholo.__file__).resolve().parents[1]) + os.pathsep + os.environ.get("PYTHONPATH", "")}

    def other_takes_it():
        out = subprocess.run([sys.executable, "-c", probe, str(path)], capture_output=True, text=True, env=env, timeout=120)
        assert out.returncode == 0, out.stderr
        return out.stdout.strip() == "True"

    with compile_lock(path) as held:
        assert held
        assert not other_takes_it()
    assert other_takes_it()
    with compile_lock(None) as held:  # an in-memory core has no file to lock
        assert not held


def test_truncated_generated_module_is_generated_again(wheels, tmp_path):
    from nonholo.compiled import codegen

    cc = compile_case(wheels, warm=())
    text = cc.core.path.read_text(encoding="utf-8")
    copy = tmp_path / cc.core.path.name
    copy.write_text(text, encoding="utf-8")
    assert codegen._intact(copy)
    copy.write_text(text[: len(text) // 2], encoding="utf-8")  # a write cut short
    assert not codegen._intact(copy)
    copy.write_text(text.replace("N = 3", "N = 4", 1), encoding="utf-8")  # an edit
    assert not codegen._intact(copy)
