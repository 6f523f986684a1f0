"""Property-based tests of the public entry points: malformed input gets the package's error.

The contract (``nonholo.errors``): every error the package raises derives from
:class:`nonholo.NonholoError`; bad input is an :class:`~nonholo.InputError`
(also a ``ValueError``).  For every entry point below, hypothesis draws
malformed input (wrong types, NaN/inf, zero or negative where a positive value
is needed, wrong shapes, unknown keys, strings for numbers) and checks that the
package answers with its own error and a non-empty message, never with another
exception type (TypeError, AttributeError, KeyError, ZeroDivisionError, numpy's
LinAlgError, a RuntimeWarning of nonholo's, which pyproject.toml turns into an
error, ...), never with a hang, and never with a NaN in a result reported as a
success.  For the command line: exit code 2 and one error line on stderr,
without a traceback.

Groups, one per entry point: ``paper_case``, ``car_case``, ``simulate`` (and its
option objects), ``synthesize_gain``, ``verify_gain``, ``from_lagrangian`` and
the CLI.  Each group ends with a ``KNOWN_*`` table: inputs that break the
contract today, marked ``xfail(strict=True, raises=<what they raise now>)`` with
the source location in the reason.  A fix flips the entry to XPASS, which fails
the run: then delete the entry and the matching exclusion that keeps those
inputs out of the hypothesis strategies meanwhile (a clause of the group's
``*_known_bug`` predicate or a comment marked "excluded").  A table with no
known violation is empty (its test is reported as skipped).

Settings: examples are drawn deterministically (``derandomize``) without the
example database, horizons are at most 0.2 s, every call runs under an alarm
(:func:`time_limit`) so that a hang fails instead of blocking the suite, and
the paper case's compiled kernels are warmed once (:func:`warm_case`).
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import signal
import warnings

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import nonholo
from nonholo import (
    CAR_DEFAULTS,
    PAPER_DEFAULTS,
    ForceSensor,
    InputError,
    NonholoError,
    ProgressOptions,
    RecordOptions,
    ShapeError,
    SimulationError,
    SolverOptions,
    SynthesisError,
    ZeroOrderHold,
    from_lagrangian,
    synthesize_gain,
    verify_gain,
)
from nonholo.cli.main import main as cli_main

# --------------------------------------------------------------------------- settings
#: Cheap properties (validation only, a verify_gain call, a refused CLI line).
#: No deadlines: an example's wall time says nothing about correctness, and on a loaded 2-core CI machine a first
#: example that loads compiled code from the disk cache took 13.6 s (a flaky DeadlineExceeded, never a defect).
QUICK = settings(
    max_examples=40,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.filter_too_much],
)
#: Properties that may build a case, solve SDPs or simulate (an example takes up to ~0.3 s).
COSTLY = settings(QUICK, max_examples=25)
#: The few properties that build a case *and* simulate it.
HEAVY = settings(QUICK, max_examples=12)

#: Seconds after which a single call counts as a hang.
HANG_LIMIT = 60.0


class Hang(Exception):
    """A call exceeded :data:`HANG_LIMIT`."""


@contextlib.contextmanager
def time_limit(seconds: float = HANG_LIMIT):
    """Raise :class:`Hang` in the calling (main) thread after ``seconds`` (no-op where SIGALRM is unavailable)."""
    if not hasattr(signal, "setitimer"):  # pragma: no cover - Windows
        yield
        return

    def on_alarm(signum, frame):
        raise Hang(f"the call did not return within {seconds} s")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def outcome(fn, *args, **kwargs):
    """``(value, None)`` on return, ``(None, exc)`` for a NonholoError; any other exception propagates (fails the test).

    A NonholoError must carry a message, and an InputError must be a ValueError.
    """
    with time_limit():
        try:
            value = fn(*args, **kwargs)
        except NonholoError as exc:
            assert str(exc).strip(), f"{type(exc).__name__} without a message"
            if isinstance(exc, InputError):
                assert isinstance(exc, ValueError)
            return None, exc
    return value, None


def refused(fn, *args, kinds=(InputError,), **kwargs) -> NonholoError:
    """The call must raise one of ``kinds`` (NonholoError subclasses); returns the exception."""
    value, exc = outcome(fn, *args, **kwargs)
    assert exc is not None, f"accepted malformed input and returned {type(value).__name__}"
    assert isinstance(exc, kinds), f"raised {type(exc).__name__}, expected one of {[k.__name__ for k in kinds]}: {exc}"
    return exc


def quiet(fn, *args, **kwargs):
    """Call with ForceNotControllableWarning silenced (the two-wheel paper case emits it by design)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return fn(*args, **kwargs)


def assert_finite_result(result, t_final: float) -> None:
    """A result reported as a success reached t_final and holds no NaN/inf; a failure says why."""
    if not result.success:
        assert result.message.strip(), "a failed run must say why"
        return
    assert result.t[-1] == pytest.approx(t_final, rel=1e-9, abs=1e-12)
    for name in ("t", "q", "dq", "tau", "lam", "lam_command", "beta_hat", "y", "xi", "V"):
        arr = np.asarray(getattr(result, name), dtype=float)
        assert np.all(np.isfinite(arr)), f"success reported with non-finite {name}"


def xfail(reason: str, raises):
    """A known contract violation in src (strict: a fix makes the entry fail until it is removed)."""
    return pytest.mark.xfail(strict=True, raises=raises, reason="src: " + reason)


#: What a call that *accepts* malformed input fails with in :func:`refused`.
ACCEPTED = AssertionError


# --------------------------------------------------------------------------- strategies
def _parses_as_float(s) -> bool:
    try:
        float(s)
    except (TypeError, ValueError):
        return False
    return True


#: Values that are not real numbers at all (None, text, numeric strings, containers, objects, complex).
NOT_A_NUMBER = st.one_of(
    st.none(),
    st.text(max_size=4).filter(lambda s: not _parses_as_float(s)),
    st.sampled_from(["1.0", "0.5", "nan", "2"]),  # strings for numbers
    st.dictionaries(st.sampled_from(["a", "b"]), st.integers(0, 3), max_size=2),
    st.sampled_from([object(), {1, 2}, b"1", 1j, [[1.0], [2.0, 3.0]]]),
)
#: NOT_A_NUMBER without None (where None is a documented default); numeric strings and bytes stay in.
NOT_A_NUMBER_STRICT = NOT_A_NUMBER.filter(lambda v: v is not None)
NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf, np.float64("nan"), np.array(np.nan)])
NON_POSITIVE = st.one_of(st.sampled_from([0.0, -0.0, 0, -1, -1e300]), st.floats(max_value=0.0, allow_nan=False, allow_infinity=False))
#: Finite gains, tiny ones included.
finite_gain = st.floats(-50, 50)


def _is_inf(v) -> bool:
    try:
        return bool(np.isinf(v))
    except (TypeError, ValueError):
        return False


def wrong_shape(n: int):
    """Arrays of finite numbers whose shape is not (n,)."""
    return st.one_of(
        st.integers(0, 6).filter(lambda k: k != n).map(lambda k: [0.5] * k),
        st.just(np.zeros((n, 1))),
        st.just(np.zeros((1, n))),
        st.just(0.5),
    )


# =========================================================================== fixtures
@pytest.fixture(scope="module")
def warm_case():
    """The paper case with the printed gain (no SDP), its compiled kernels warmed once for both backends."""
    case = quiet(nonholo.paper_case, gain="paper", t_final=0.2)
    nonholo.simulate(case, 0.02)
    nonholo.simulate(case, 0.02, sampling=ZeroOrderHold(rate=100.0))
    nonholo.simulate(case, 0.02, sampling=ZeroOrderHold(rate=100.0), backend="compiled")
    for method in ("RK45", "RK23", "DOP853"):
        nonholo.simulate(case, 0.02, solver=SolverOptions(method=method), backend="compiled")
    return case


@pytest.fixture(scope="module")
def full_case():
    """The fully actuated paper robot (λ assignable, so the force sensor matters); simulated with Python kernels only."""
    return nonholo.paper_case(gain="paper", actuation="full", t_final=0.2)


# =========================================================================== paper_case
PAPER_POSITIVE = ("m", "I0", "r", "L", "k1", "radius", "t_final")
PAPER_NUMBERS = PAPER_POSITIVE + ("angular_rate", "T", "lambda_desired", "force_gain", "damping", "adaptation")
PAPER_ARRAYS = {"q0": 3, "dq0": 3, "initial_estimates": 2}
PAPER_CHOICES = ("actuation", "objective", "gain", "model")


@QUICK
@given(key=st.text(min_size=1, max_size=12).filter(lambda k: k not in PAPER_DEFAULTS))
def test_paper_case_unknown_key_lists_the_valid_keys(key):
    """An unknown override is an InputError whose message lists every valid key."""
    exc = refused(nonholo.paper_case, **{key: 1.0})
    for valid in PAPER_DEFAULTS:
        assert repr(valid) in str(exc)


@QUICK
@given(key=st.sampled_from(PAPER_NUMBERS), value=st.one_of(NOT_A_NUMBER, NON_FINITE))
def test_paper_case_numeric_option_refuses_non_numbers(key, value):
    """A numeric option given a non-number, a numeric string or NaN/inf is an InputError."""
    assume(not (key == "T" and value is None))  # T=None is the documented default
    refused(quiet, nonholo.paper_case, gain="paper", **{key: value})


@COSTLY
@given(key=st.sampled_from(PAPER_POSITIVE), value=NON_POSITIVE)
def test_paper_case_positive_option_refuses_zero_and_negative(key, value):
    """Masses, lengths, k1, the radius and the horizon must be > 0: zero or negative is an InputError."""
    refused(quiet, nonholo.paper_case, gain="paper", **{key: value})


@QUICK
@given(key=st.sampled_from(sorted(PAPER_ARRAYS)), data=st.data())
def test_paper_case_array_option_refuses_wrong_shapes_and_types(key, data):
    """q0, dq0 and the initial estimates must be finite arrays of the right length (ShapeError/InputError)."""
    n = PAPER_ARRAYS[key]
    value = data.draw(
        st.one_of(wrong_shape(n), NOT_A_NUMBER, st.just([math.nan] * n), st.just([0.0] * (n - 1) + [math.inf])), label="value"
    )
    refused(quiet, nonholo.paper_case, gain="paper", **{key: value})


@QUICK
@given(key=st.sampled_from(PAPER_CHOICES), value=st.one_of(st.text(max_size=6), NOT_A_NUMBER, NON_FINITE, st.integers()))
def test_paper_case_choice_option_refuses_unknown_choices(key, value):
    """actuation, objective, gain and model accept only their documented names (or a K / a model object)."""
    if isinstance(value, str):
        assume(value not in ("wheels", "full", "min_gain", "feasibility", "max_decay", "lmi", "paper"))
        assume(key != "model" or value not in nonholo.cases.paper.PAPER_MODELS)
    assume(not (key == "model" and value is None))  # model=None is the default
    refused(quiet, nonholo.paper_case, **{key: value}, kinds=(NonholoError,))


@QUICK
@given(key=st.sampled_from(["interconnection", "force_feedforward"]), value=st.one_of(NOT_A_NUMBER, st.floats(), st.integers()))
def test_paper_case_bool_option_refuses_non_bools(key, value):
    """The switches interconnection and force_feedforward take True or False only."""
    refused(quiet, nonholo.paper_case, gain="paper", **{key: value})


@COSTLY
@given(gain=st.lists(finite_gain, min_size=2, max_size=2))
def test_paper_case_explicit_gain_is_verified(gain):
    """An explicit K is accepted only when admissible (checked independently); otherwise a SynthesisError."""
    case, exc = outcome(quiet, nonholo.paper_case, gain=gain, t_final=0.2)
    if exc is not None:
        assert isinstance(exc, SynthesisError), exc
        return
    assert verify_gain(gain, 3, case.assumption.D, case.assumption.T).admissible


@HEAVY
@given(
    m=st.floats(0.1, 5.0),
    I0=st.floats(0.1, 5.0),
    k1=st.floats(0.01, 5.0),
    damping=st.floats(0.5, 20.0),
    lam=st.floats(-20.0, 20.0),
    q0=st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-1.5, 1.5)),
    radius=st.floats(0.5, 5.0),
    t_final=st.floats(0.02, 0.2),
)
def test_paper_case_valid_overrides_build_a_case_that_simulates_without_nan(warm_case, m, I0, k1, damping, lam, q0, radius, t_final):
    """In-range overrides give a Case (or the package's refusal) whose short simulation never reports NaN as success."""
    case, exc = outcome(
        quiet,
        nonholo.paper_case,
        gain="paper",
        m=m,
        I0=I0,
        k1=k1,
        damping=damping,
        lambda_desired=lam,
        q0=q0,
        radius=radius,
        t_final=t_final,
    )
    if exc is not None:
        return
    assert case.t_final == pytest.approx(t_final)
    result, exc = outcome(nonholo.simulate, case, t_final)
    if exc is None:
        assert_finite_result(result, t_final)


KNOWN_PAPER: list = []


@pytest.mark.parametrize("overrides", KNOWN_PAPER)
def test_paper_case_known_contract_violations(overrides):
    """Regression inputs that break the contract today: each must get the package's error."""
    refused(quiet, nonholo.paper_case, gain="paper", **overrides, kinds=(NonholoError,))


# =========================================================================== car_case
#: excluded: "a" (the centre of mass may lie on or behind the rear axle), "I_c" (I_r = I_c + m a² > 0 suffices).
CAR_POSITIVE = ("m", "I_phi", "ell", "k1", "t_final")
CAR_NUMBERS = CAR_POSITIVE + ("a", "I_c", "speed", "amplitude", "wavenumber", "lateral_offset", "T", "damping", "adaptation")
CAR_LANE = ("lane_width", "lane_length", "lane_position")
CAR_ARRAYS = {"q0": 4, "dq0": 4, "initial_estimates": 4}


@QUICK
@given(key=st.text(min_size=1, max_size=12).filter(lambda k: k not in CAR_DEFAULTS))
def test_car_case_unknown_key_lists_the_valid_keys(key):
    """An unknown override is an InputError whose message lists every valid key."""
    exc = refused(nonholo.car_case, **{key: 1.0})
    for valid in CAR_DEFAULTS:
        assert repr(valid) in str(exc)


@QUICK
@given(key=st.sampled_from(CAR_NUMBERS), value=st.one_of(NOT_A_NUMBER, NON_FINITE))
def test_car_case_numeric_option_refuses_non_numbers(key, value):
    """A numeric option given a non-number, a numeric string or NaN/inf is an InputError."""
    assume(not (key == "T" and value is None))
    refused(nonholo.car_case, **{key: value})


@QUICK
@given(key=st.sampled_from(CAR_LANE), value=st.one_of(NOT_A_NUMBER, NON_FINITE))
def test_car_case_lane_change_option_refuses_non_numbers(key, value):
    """The lane-change geometry must be finite numbers (checked with path="lane-change")."""
    refused(nonholo.car_case, path="lane-change", **{key: value})


@COSTLY
@given(key=st.sampled_from(CAR_POSITIVE + ("lane_length",)), value=NON_POSITIVE)
def test_car_case_positive_option_refuses_zero_and_negative(key, value):
    """The mass, the steering inertia, k1, the horizon and the lane-change length must be > 0."""
    refused(nonholo.car_case, **{key: value}, **({"path": "lane-change"} if key == "lane_length" else {}), kinds=(NonholoError,))


@QUICK
@given(key=st.sampled_from(sorted(CAR_ARRAYS)), data=st.data())
def test_car_case_array_option_refuses_wrong_shapes_and_types(key, data):
    """q0, dq0 and the initial estimates must be finite arrays of length 4."""
    n = CAR_ARRAYS[key]
    value = data.draw(st.one_of(wrong_shape(n), NOT_A_NUMBER.filter(lambda v: v is not None), st.just([math.nan] * n)), label="value")
    refused(nonholo.car_case, **{key: value})


@QUICK
@given(key=st.sampled_from(["path", "objective", "gain", "model"]), value=st.one_of(st.text(max_size=6), NOT_A_NUMBER, st.integers()))
def test_car_case_choice_option_refuses_unknown_choices(key, value):
    """path, objective, gain and model accept only their documented names (or a K / a model object)."""
    if isinstance(value, str):
        assume(value not in ("sine", "lane-change", "min_gain", "feasibility", "max_decay", "lmi", "car"))
    assume(not (key == "model" and value is None))  # model=None is the default
    refused(nonholo.car_case, **{key: value}, kinds=(NonholoError,))


@COSTLY
@given(
    speed=st.floats(0.3, 3.0) | st.floats(-3.0, -0.3),
    amplitude=st.floats(0.0, 1.0),
    wavenumber=st.floats(0.1, 1.0),
    lateral_offset=st.floats(-0.5, 0.5),
    path=st.sampled_from(["sine", "lane-change"]),
)
def test_car_case_valid_overrides_build_a_finite_case_or_refuse(speed, amplitude, wavenumber, lateral_offset, path):
    """In-range overrides give a Case with finite gains and initial state, or the package's refusal."""
    case, exc = outcome(
        nonholo.car_case, speed=speed, amplitude=amplitude, wavenumber=wavenumber, lateral_offset=lateral_offset, path=path, t_final=0.2
    )
    if exc is not None:
        return
    gains = case.controller.gains
    for arr in (gains.K, gains.P, case.initial.q, case.initial.dq):
        assert np.all(np.isfinite(arr))


KNOWN_CAR: list = []


@pytest.mark.parametrize("overrides", KNOWN_CAR)
def test_car_case_known_contract_violations(overrides):
    """Regression inputs that break the contract today: each must get the package's error."""
    refused(nonholo.car_case, **overrides, kinds=(NonholoError,))


# =========================================================================== simulate
OPTION_FIELDS = {
    SolverOptions: ("rtol", "atol", "max_step", "max_steps"),
    RecordOptions: ("interval", "divergence_bound"),
    ZeroOrderHold: ("rate", "substeps"),
    ForceSensor: ("bias", "noise_std", "bandwidth", "seed", "components"),
    ProgressOptions: ("every",),
}
OPTION_CHOICES = [(cls, f) for cls, fields in OPTION_FIELDS.items() for f in fields]
#: Fields where +inf is a documented value ("no limit").
INF_ALLOWED = {(SolverOptions, "max_step"), (RecordOptions, "divergence_bound")}
POSITIVE_FIELDS = {
    (SolverOptions, "rtol"),
    (SolverOptions, "atol"),
    (SolverOptions, "max_step"),
    (SolverOptions, "max_steps"),
    (RecordOptions, "interval"),
    (RecordOptions, "divergence_bound"),
    (ZeroOrderHold, "rate"),
    (ZeroOrderHold, "substeps"),
    (ForceSensor, "bandwidth"),
    (ForceSensor, "components"),
    (ProgressOptions, "every"),
}


@QUICK
@given(
    which=st.sampled_from(OPTION_CHOICES),
    value=st.one_of(NOT_A_NUMBER, NON_FINITE, st.booleans()),
)
def test_option_objects_refuse_non_numbers_and_non_finite_values(which, value):
    """Every numeric field of SolverOptions, RecordOptions, ZeroOrderHold, ForceSensor, ProgressOptions refuses non-numbers and NaN/inf."""
    assume(not (which in INF_ALLOWED and _is_inf(value) and value > 0))
    assume(not isinstance(value, bool))  # bools pass as 1/0: not treated as malformed here
    cls, field = which
    refused(cls, **{field: value})


@QUICK
@given(which=st.sampled_from(sorted(POSITIVE_FIELDS, key=str)), value=NON_POSITIVE)
def test_option_objects_refuse_zero_and_negative(which, value):
    """Tolerances, steps, intervals, rates and counts must be > 0."""
    cls, field = which
    refused(cls, **{field: value})


@QUICK
@given(method=st.text(max_size=8).filter(lambda s: s not in ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")))
def test_solver_options_refuse_unknown_methods(method):
    """An unknown integration method is an InputError listing the valid ones."""
    exc = refused(SolverOptions, method=method)
    assert "RK45" in str(exc)


@QUICK
@given(
    key=st.sampled_from(["t_final", "backend", "execution", "on_failure", "solver", "record", "sampling", "force_sensor", "progress"]),
    value=st.one_of(NOT_A_NUMBER, NON_FINITE, NON_POSITIVE, st.text(max_size=6)),
)
def test_simulate_refuses_malformed_arguments(warm_case, key, value):
    """Every argument of simulate, malformed, is an InputError (raised before any integration)."""
    if value is None:
        assume(key not in ("t_final", "sampling", "force_sensor", "progress"))  # None is a documented default
    if key in ("backend", "execution", "on_failure") and isinstance(value, str):
        assume(value not in ("scipy", "compiled", "auto", "python", "return", "raise"))
    refused(nonholo.simulate, warm_case, **({key: value} if key == "t_final" else {key: value, "t_final": 0.05}))


@QUICK
@given(case=st.one_of(NOT_A_NUMBER, st.just(nonholo.paper_case), st.just(PAPER_DEFAULTS)))
def test_simulate_refuses_what_is_not_a_case(case):
    """simulate(x) for anything but a Case is an InputError naming the type."""
    refused(nonholo.simulate, case, 0.05)


def _solver_options(backend: str):
    methods = ["RK45", "RK23", "DOP853"] + (["BDF", "LSODA"] if backend == "scipy" else [])
    return st.builds(
        SolverOptions,
        method=st.sampled_from(methods),
        rtol=st.floats(1e-10, 1e-2),
        atol=st.floats(1e-12, 1e-3),
        max_step=st.sampled_from([math.inf, 0.1, 0.01, 1e-3]),
        max_steps=st.sampled_from([1, 10, 1000, 10_000_000, 10_000_000]),
    )


#: Sensors without noise: bias only (a noisy sensor's component count is compiled in, see NOISY_SENSORS).
BIAS_SENSORS = st.one_of(st.none(), st.builds(ForceSensor, bias=st.floats(-100, 100)))
#: Noisy sensors, for the Python kernels (each new component count would compile the loop anew, ~10 s).
NOISY_SENSORS = st.builds(
    ForceSensor,
    bias=st.floats(-100, 100),
    noise_std=st.floats(0, 100),
    bandwidth=st.floats(0.1, 200),
    seed=st.integers(0, 2**31),
    components=st.integers(1, 64),
)
#: Mostly bounds the short runs stay within (1e-6 stops them at once: a "diverged" failure).
RECORDS = st.builds(RecordOptions, interval=st.floats(1e-3, 1.0), divergence_bound=st.sampled_from([1e-6, 1e3, 1e6, 1e9, math.inf]))


@COSTLY
@given(
    data=st.data(),
    backend=st.sampled_from(["scipy", "compiled"]),
    execution=st.sampled_from(["auto", "compiled", "python"]),
    record=RECORDS,
    sensor=BIAS_SENSORS,
    t_final=st.floats(1e-3, 0.2),
)
def test_simulate_continuous_never_reports_nan_as_success(warm_case, data, backend, execution, record, sensor, t_final):
    """Any valid solver/record/sensor options, backend and execution: a success reached t_final with finite records."""
    solver = data.draw(_solver_options(backend), label="solver")
    result, exc = outcome(
        nonholo.simulate, warm_case, t_final, solver=solver, record=record, force_sensor=sensor, backend=backend, execution=execution
    )
    if exc is None:
        assert_finite_result(result, t_final)


@COSTLY
@given(
    data=st.data(),
    rate=st.sampled_from([10.0, 20.0, 50.0, 100.0, 1000.0]),
    substeps=st.integers(1, 4),
    backend=st.sampled_from(["scipy", "compiled"]),
    record=RECORDS,
    sensor=BIAS_SENSORS,
)
def test_simulate_sampled_never_reports_nan_as_success(warm_case, data, rate, substeps, backend, record, sensor):
    """A ZeroOrderHold run over whole periods (at most 0.2 s): a success reached t_final with finite records."""
    t_final = data.draw(st.integers(1, int(0.2 * rate)), label="periods") / rate
    sampling = ZeroOrderHold(rate=rate, substeps=substeps)
    result, exc = outcome(nonholo.simulate, warm_case, t_final, sampling=sampling, record=record, force_sensor=sensor, backend=backend)
    if exc is None:
        assert_finite_result(result, t_final)


@HEAVY
@given(sensor=NOISY_SENSORS, t_final=st.floats(0.01, 0.1), sampled=st.booleans())
def test_simulate_force_loop_with_any_sensor_never_reports_nan_as_success(full_case, sensor, t_final, sampled):
    """With λ assignable, any bias and noise of the force sensor: no NaN reported as success (Python kernels)."""
    kw = {"sampling": ZeroOrderHold(rate=100.0)} if sampled else {}
    if sampled:
        t_final = max(1, round(t_final * 100)) / 100
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.NonholoWarning)  # the sampled force loop warns for K_λ >= 1 (documented)
        result, exc = outcome(nonholo.simulate, full_case, t_final, force_sensor=sensor, execution="python", **kw)
    if exc is None:
        assert_finite_result(result, t_final)


@QUICK
@given(rate=st.sampled_from([7.0, 13.0, 33.0, 0.5, 1e-300]), backend=st.sampled_from(["scipy", "compiled"]))
def test_simulate_sampled_refuses_a_horizon_of_partial_periods(warm_case, rate, backend):
    """t_final that is not a whole number of control periods is an InputError proposing one that is."""
    refused(nonholo.simulate, warm_case, 0.1, sampling=ZeroOrderHold(rate=rate), backend=backend)


@QUICK
@given(backend=st.sampled_from(["scipy", "compiled"]), bound=st.sampled_from([1e-300, 1e-6]))
def test_simulate_failure_raises_simulation_error_with_the_partial_result(warm_case, backend, bound):
    """on_failure="raise": a failed run is a SimulationError carrying the partial result."""
    record = RecordOptions(divergence_bound=bound)
    exc = refused(nonholo.simulate, warm_case, 0.05, record=record, backend=backend, on_failure="raise", kinds=(SimulationError,))
    assert exc.result is not None and not exc.result.success


KNOWN_OPTIONS: list = []


@pytest.mark.parametrize("build", KNOWN_OPTIONS)
def test_option_objects_known_contract_violations(build):
    """Regression inputs that break the contract today: each option object must refuse them with an InputError."""
    refused(build)


KNOWN_SIMULATE = [
    # fixed: rtol = inf and a 1e30 Hz hold are now refused by SolverOptions and ZeroOrderHold themselves
    pytest.param(dict(record=RecordOptions(interval=1e-300)), id="record-interval=1e-300"),
]


@pytest.mark.parametrize("kwargs", KNOWN_SIMULATE)
def test_simulate_known_contract_violations(warm_case, kwargs):
    """Regression inputs that break the contract today: a failed status or the package's error, nothing else."""
    kwargs = {"t_final": 0.05, **kwargs}
    result, exc = outcome(nonholo.simulate, warm_case, **kwargs)
    if exc is None:
        assert_finite_result(result, kwargs["t_final"])


# =========================================================================== synthesize_gain
@QUICK
@given(n=st.one_of(NOT_A_NUMBER, NON_FINITE, st.integers(-5, 2), st.floats(3.1, 9.9), st.just(True)))
def test_synthesize_gain_refuses_a_bad_dimension(n):
    """n must be an integer >= 3: anything else is an InputError."""
    refused(synthesize_gain, n, 1.0, 0.5)


@QUICK
@given(which=st.sampled_from(["D", "T"]), value=st.one_of(NOT_A_NUMBER_STRICT, NON_FINITE))
def test_synthesize_gain_refuses_non_numeric_drift_and_bound(which, value):
    """D and T must be finite real numbers."""
    args = {"D": 1.0, "T": 0.5, which: value}
    refused(synthesize_gain, 3, args["D"], args["T"])


@QUICK
@given(D=st.floats(-10, 10), T=st.floats(-10, 10))
def test_synthesize_gain_refuses_assumption1_violations(D, T):
    """|D| > T > 0 (Assumption 1) is checked before any solve: otherwise InputError or AssumptionError."""
    assume(not (abs(D) > T > 0))
    refused(synthesize_gain, 3, D, T)


@QUICK
@given(
    key=st.sampled_from(["objective", "gain_bound", "decay_rate", "margin", "solver", "solver_options", "search_iters", "decay_tol"]),
    value=st.one_of(NOT_A_NUMBER_STRICT, NON_FINITE, st.sampled_from([-1.0, -1, 0.0])),
)
def test_synthesize_gain_refuses_malformed_options(key, value):
    """Objective, bounds, margin, solver, solver settings and iteration options, malformed, are an InputError."""
    assume(not (key == "decay_rate" and value == 0))  # decay_rate 0 is the default
    assume(not (key == "solver_options" and isinstance(value, dict) and not value))  # {}: no settings
    if key == "solver" and isinstance(value, str):
        assume(value.upper() not in ("CLARABEL", "SCS", "SCIPY", "HIGHS", "OSQP", "ECOS", "MOSEK", "CVXOPT"))
    refused(synthesize_gain, 3, 1.0, 0.5, **{key: value})


@COSTLY
@given(
    n=st.integers(3, 5),
    D=st.floats(0.2, 5.0) | st.floats(-5.0, -0.2),
    ratio=st.floats(0.05, 0.95),
    objective=st.sampled_from(["min_gain", "feasibility", "max_decay"]),
    decay=st.none() | st.floats(0.0, 0.5),
    gain_bound=st.none() | st.floats(0.5, 1e3),
)
def test_synthesize_gain_result_is_independently_admissible(n, D, ratio, objective, decay, gain_bound):
    """A returned K is finite, of shape (1, n-1), and verify_gain (cvxpy-free) certifies it, with and without its P."""
    T = ratio * abs(D)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.InaccurateSolveWarning)  # documented: passed verification anyway
        res, exc = outcome(synthesize_gain, n, D, T, objective=objective, decay_rate=decay, gain_bound=gain_bound, search_iters=6)
    if exc is not None:
        assert isinstance(exc, SynthesisError), exc  # infeasible data or a solver failure, reported as such
        return
    assert res.K.shape == (1, n - 1) and np.all(np.isfinite(res.K)) and np.all(np.isfinite(res.P))
    assert res.certificate.admissible
    assert verify_gain(res.K, n, D, T, decay_rate=res.requested_decay_rate).admissible
    assert verify_gain(res.K, n, D, T, res.P, decay_rate=res.requested_decay_rate).admissible


KNOWN_SYNTHESIS: list = []


@pytest.mark.parametrize("kwargs", KNOWN_SYNTHESIS)
def test_synthesize_gain_known_contract_violations(kwargs):
    """Regression inputs that break the contract today: each must get an InputError."""
    args = {"n": 3, "D": 1.0, "T": 0.5, **kwargs}
    refused(synthesize_gain, **args)


# =========================================================================== verify_gain
@QUICK
@given(
    n=st.integers(3, 6),
    data=st.data(),
    D=st.floats(0.1, 10.0) | st.floats(-10.0, -0.1),
    ratio=st.floats(1e-3, 0.999),
    decay=st.floats(0.0, 2.0),
)
def test_verify_gain_never_raises_for_a_finite_gain_and_is_consistent(n, data, D, ratio, decay):
    """Any finite K of shape (n-1,) gets a certificate; admissible means Hurwitz, ‖·‖∞ < 1, P > 0 and T < max_uncertainty."""
    K = data.draw(st.lists(finite_gain, min_size=n - 1, max_size=n - 1), label="K")
    T = ratio * abs(D)
    cert, exc = outcome(verify_gain, K, n, D, T, decay_rate=decay)
    assert exc is None, f"verify_gain raised for a well-formed K: {exc!r}"
    assert cert.K.shape == (1, n - 1)
    if cert.admissible:
        assert cert.spectral_abscissa + decay < 0
        assert cert.hinf_norm < 1
        assert cert.P is not None and np.all(np.isfinite(cert.P))
        assert np.linalg.eigvalsh(cert.P).min() > 0
        assert cert.max_uncertainty > T
    else:
        assert "NOT admissible" in cert.message


@QUICK
@given(data=st.data(), n=st.integers(3, 5))
def test_verify_gain_refuses_malformed_gain_and_certificate(data, n):
    """K or P that are not numbers, of the wrong shape or with NaN/inf, a P not symmetric or too large: ShapeError or InputError."""
    what = data.draw(st.sampled_from(["K type", "K shape", "K nan", "P type", "P shape", "P nan", "P asym", "P huge"]), label="what")
    K = [-1.0] * (n - 1)
    P = None
    if what == "K type":
        K = data.draw(NOT_A_NUMBER, label="K")
    elif what == "P type":
        P = data.draw(NOT_A_NUMBER_STRICT, label="P")  # P=None is the default (a Riccati certificate)
    elif what == "P huge":
        P = np.eye(n - 1) * data.draw(st.sampled_from([1e160, 1e200, 1e300]), label="scale")
    elif what == "K shape":
        K = data.draw(wrong_shape(n - 1).filter(lambda v: np.shape(v) not in ((n - 1,), (1, n - 1))), label="K")
    elif what == "K nan":
        K = data.draw(st.lists(st.sampled_from([math.nan, math.inf, -math.inf, None]), min_size=n - 1, max_size=n - 1), label="K")
    elif what == "P shape":
        P = np.eye(data.draw(st.integers(1, 6).filter(lambda k: k != n - 1), label="size"))
    elif what == "P nan":
        P = np.eye(n - 1)
        P[0, -1] = P[-1, 0] = math.nan
    else:
        P = np.eye(n - 1)
        P[0, -1] = 1.0
    refused(verify_gain, K, n, 1.0, 0.5, P)


@QUICK
@given(which=st.sampled_from(["n", "D", "T", "decay_rate", "tol"]), value=st.one_of(NOT_A_NUMBER_STRICT, NON_FINITE, st.just(-1.0)))
def test_verify_gain_refuses_malformed_scalars(which, value):
    """n, D, T, decay_rate and tol, malformed, are an InputError (or AssumptionError for |D| <= T)."""
    args = {"n": 3, "D": 1.0, "T": 0.5, "decay_rate": 0.0, "tol": 1e-9, which: value}
    assume(not (which == "D" and value == -1.0))  # D = -1 is a valid drift
    refused(verify_gain, [-1.1388, -1.5583], args["n"], args["D"], args["T"], decay_rate=args["decay_rate"], tol=args["tol"])


KNOWN_VERIFY: list = []


@pytest.mark.parametrize("kwargs", KNOWN_VERIFY)
def test_verify_gain_known_contract_violations(kwargs):
    """Regression inputs that break the contract today: each must get an InputError (or ShapeError)."""
    args = {"K": [-1.1388, -1.5583], "n": 3, "D": 1.0, "T": 0.5, "P": None, **kwargs}
    refused(verify_gain, args.pop("K"), args.pop("n"), args.pop("D"), args.pop("T"), args.pop("P"))


@pytest.mark.parametrize("T", [1e-300, 1e-200, 1e-30])
def test_verify_gain_certifies_a_tiny_uncertainty_bound(T):
    """A tiny but valid T (T² underflows) is certified like any other: F = T I is scaled out of the H∞ iteration."""
    cert, exc = outcome(verify_gain, [-1.1388, -1.5583], 3, 1.0, T)
    assert exc is None, exc
    assert cert.admissible, cert.message
    reference = verify_gain([-1.1388, -1.5583], 3, 1.0, 0.5)
    assert cert.hinf_norm / T == pytest.approx(reference.hinf_norm / 0.5, rel=1e-6)
    assert cert.max_uncertainty == pytest.approx(reference.max_uncertainty, rel=1e-6)


# =========================================================================== from_lagrangian
X, Y, TH, DX, DY, DTH = sp.symbols("x y theta dx dy dtheta")
M_, I0_, R_, L_ = sp.symbols("m I0 r L")
_S, _C = sp.sin(TH), sp.cos(TH)
ROBOT = dict(
    q=[X, Y, TH],
    dq=[DX, DY, DTH],
    kinetic_energy=(M_ * (DX**2 + DY**2) + I0_ * DTH**2) / 2,
    constraints=sp.Matrix([[_C, _S, 0]]),
    input_matrix=sp.Matrix([[-_S, -_S], [_C, _C], [L_, -L_]]) / R_,
    parameters={M_: 0.5, I0_: 0.5, R_: 0.05, L_: 0.2},
    unknown=[M_, I0_],
)


def robot(**changes):
    """The paper's robot through from_lagrangian, with some inputs replaced."""
    return from_lagrangian(**{**ROBOT, **changes})


@QUICK
@given(dropped=st.sets(st.sampled_from([M_, I0_, R_, L_]), min_size=1))
def test_from_lagrangian_refuses_missing_parameters(dropped):
    """Every symbol must have a value: dropping any parameter is an InputError naming one of them."""
    params = {s: v for s, v in ROBOT["parameters"].items() if s not in dropped}
    exc = refused(robot, parameters=params)
    assert any(str(s) in str(exc) for s in dropped)


@QUICK
@given(symbol=st.sampled_from([M_, I0_, R_, L_]), value=st.one_of(NOT_A_NUMBER_STRICT, st.none(), NON_FINITE))
def test_from_lagrangian_refuses_non_numeric_parameter_values(symbol, value):
    """A parameter value that is not a finite real number is an InputError."""
    refused(robot, parameters={**ROBOT["parameters"], symbol: value})


@QUICK
@given(rows=st.integers(0, 4), cols=st.integers(0, 5), which=st.sampled_from(["constraints", "input_matrix", "null_space"]))
def test_from_lagrangian_refuses_matrices_of_the_wrong_shape(rows, cols, which):
    """J must be m × 3 with 1 ≤ m < 3, B 3 × r with r ≥ 1, R 3 × (3 − m): other shapes are a ShapeError."""
    valid = {"constraints": rows in (1, 2) and cols == 3, "input_matrix": rows == 3 and cols >= 1, "null_space": (rows, cols) == (3, 2)}
    assume(not valid[which])
    refused(robot, **{which: sp.ones(rows, cols) if rows and cols else sp.zeros(rows, cols)}, kinds=(ShapeError, InputError))


NONLINEAR = {
    "square": lambda m, i: m**2,
    "sqrt": lambda m, i: sp.sqrt(m),
    "product": lambda m, i: m * i,
    "sin": lambda m, i: sp.sin(m),
    "inverse": lambda m, i: 1 / m,
    "exp": lambda m, i: sp.exp(m),
}


@pytest.mark.parametrize("where", ["translation", "rotation", "potential"])
@pytest.mark.parametrize("f", list(NONLINEAR.values()), ids=list(NONLINEAR))
def test_from_lagrangian_refuses_dynamics_not_linear_in_the_unknowns(f, where):
    """D q̈ + C q̇ + G must be linear in β: a term nonlinear in the unknowns is an InputError."""
    T, V = ROBOT["kinetic_energy"], 0
    if where == "translation":
        T = (f(M_, I0_) * (DX**2 + DY**2) + I0_ * DTH**2) / 2
    elif where == "rotation":
        T = (M_ * (DX**2 + DY**2) + f(I0_, M_) * DTH**2) / 2
    else:
        V = f(M_, I0_) * X
    exc = refused(robot, kinetic_energy=T, potential_energy=V)
    assert "linear" in str(exc) or "positive definite" in str(exc)


ILL_POSED = {
    "q-shorter-than-dq": {"q": [X, Y]},
    "one-coordinate": {"q": [X], "dq": [DX]},
    "dq-equals-q": {"dq": [X, Y, TH]},
    "q-duplicate": {"q": [X, X, TH]},
    "q-strings": {"q": ["x", "y", "theta"]},
    "q-None": {"q": None},
    "q-symbol": {"q": X},
    "unknown-empty": {"unknown": []},
    "unknown-None": {"unknown": None},
    "unknown-without-value": {"unknown": [sp.Symbol("k")]},
    "unknown-in-B": {"unknown": [R_]},
    "unknown-string": {"unknown": ["m"]},
    "parameters-None": {"parameters": None},
    "parameters-list": {"parameters": [(M_, 0.5)]},
    "parameters-string-key": {"parameters": {"m": 0.5}},
    "parameters-coordinate": {"parameters": {**ROBOT["parameters"], X: 1.0}},
    "parameters-bad-name": {"parameters": {**ROBOT["parameters"], sp.Symbol("_p"): 1.0}},
    "negative-mass": {"parameters": {**ROBOT["parameters"], M_: -0.5}},
    "T-cubic": {"kinetic_energy": (M_ * (DX**3 + DY**2) + I0_ * DTH**2) / 2},
    "T-linear": {"kinetic_energy": (M_ * (DX + DY**2) + I0_ * DTH**2) / 2},
    "T-zero": {"kinetic_energy": 0},
    "T-negative": {"kinetic_energy": -ROBOT["kinetic_energy"]},
    "T-singular": {"kinetic_energy": (M_ * DX**2 + I0_ * DTH**2) / 2},
    "V-velocity": {"potential_energy": M_ * DX},
    "J-velocity": {"constraints": sp.Matrix([[_C, _S, DX]])},
    "J-unknown": {"constraints": sp.Matrix([[M_ * _C, _S, 0]])},
    "J-zero": {"constraints": sp.Matrix([[0, 0, 0]])},
    "J-string": {"constraints": "abc"},
    "J-None": {"constraints": None},
    "B-None": {"input_matrix": None},
    "B-unknown": {"input_matrix": sp.Matrix([[-_S, -_S], [_C, _C], [L_, -L_]]) * M_},
    "R-not-null": {"null_space": sp.Matrix([[1, 0], [0, 1], [0, 0]])},
    "R-zero": {"null_space": sp.zeros(3, 2)},
    "input-names-count": {"input_names": ["a"]},
    "T-unparsable-str": {"kinetic_energy": "m*dx**"},
    "V-unparsable-str": {"potential_energy": "abc("},
    "T-None": {"kinetic_energy": None},
    "V-None": {"potential_energy": None},
    "J-with-nan": {"constraints": sp.Matrix([[sp.nan, _S, 0]])},
    "B-with-zoo": {"input_matrix": sp.Matrix([[-_S, -_S], [_C, _C], [sp.zoo, -L_]])},
    "name-None": {"name": None},
    "input-names-int": {"input_names": 3},
    "input-names-str": {"input_names": "ab"},
    "parameter-numeric-str": {"parameters": {**ROBOT["parameters"], L_: "0.2"}},
    "r=0-makes-B-infinite": {"parameters": {**ROBOT["parameters"], R_: 0.0}},
}


@pytest.mark.parametrize("change", list(ILL_POSED.values()), ids=list(ILL_POSED))
def test_from_lagrangian_refuses_ill_posed_input(change):
    """Ill-posed coordinates, parameters, unknowns, energies or matrices are an InputError (or ShapeError)."""
    refused(robot, **change)


@QUICK
@given(m=st.floats(0.01, 100.0), I0=st.floats(0.01, 100.0), r=st.floats(0.01, 1.0), L=st.floats(0.01, 2.0))
def test_from_lagrangian_valid_values_give_a_finite_model(m, I0, r, L):
    """With positive values the model is built (from the cache after the first), with finite kernels and D > 0."""
    model, exc = outcome(robot, parameters={M_: m, I0_: I0, R_: r, L_: L})
    assert exc is None, exc
    q = np.array([0.3, -0.2, 0.7])
    D = model.mass_matrix(q)
    assert np.all(np.isfinite(D)) and np.linalg.eigvalsh(D).min() > 0
    assert np.all(np.isfinite(model.input_matrix(q)))
    assert model.n_params == 2


KNOWN_LAGRANGIAN: list = []


@pytest.mark.parametrize("call", KNOWN_LAGRANGIAN)
def test_from_lagrangian_known_contract_violations(call):
    """Regression inputs that break the contract today: each must get an InputError (or ShapeError)."""
    refused(call)


# =========================================================================== CLI
def run_cli(argv: list[str]) -> tuple[int, str]:
    """Run ``nonholo argv`` in-process; (exit code, stderr).  argparse's SystemExit counts as its code.

    The CLI may attach a handler bound to the current stderr to the ``nonholo.compiled``
    logger; the logger is restored afterwards so that other tests see their own stderr.
    """
    log = logging.getLogger("nonholo.compiled")
    saved = (list(log.handlers), log.propagate)
    err, out = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out), warnings.catch_warnings():
            warnings.simplefilter("ignore", nonholo.NonholoWarning)
            with time_limit():
                try:
                    code = cli_main(argv)
                except SystemExit as exc:
                    code = exc.code
    finally:
        log.handlers[:] = saved[0]
        log.propagate = saved[1]
    return code, err.getvalue()


def assert_usage_error(code, stderr: str) -> None:
    """Exit code 2, no traceback, exactly one error line (starting with "nonholo") on stderr."""
    assert code == 2, f"exit code {code!r}; stderr: {stderr!r}"
    assert "Traceback" not in stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("nonholo")]
    assert len(errors) == 1, f"expected one error line on stderr, got {lines!r}"
    assert len(errors[0]) > len("nonholo x: error: ")


def _bad_float_text(valid):
    """Text that is not a valid value: non-numbers, NaN/inf, and numbers failing ``valid``."""
    return st.one_of(
        st.text(max_size=6).filter(lambda s: not _parses_as_float(s)),
        st.sampled_from(["nan", "inf", "-inf", "NaN", "1e999", "0", "0.0", "-1", "-0.5", "-1e300", "1,2", ""]),
        st.floats(allow_nan=False, allow_infinity=False).filter(lambda v: not valid(v)).map(repr),
    ).filter(lambda s: not (_parses_as_float(s) and math.isfinite(float(s)) and valid(float(s))))


POS = lambda v: v > 0
#: Numeric options of each command and what a valid value is.
CLI_FLOATS = {
    "paper": {"--t-final": POS, "--force-gain": lambda v: v > -1, "--rtol": POS, "--atol": POS},
    "car": {"--t-final": POS},
    "study": {"--t-final": POS, "--parameter-std": lambda v: v >= 0, "--estimate-std": lambda v: v >= 0, "--rtol": POS, "--atol": POS},
}


@COSTLY
@given(data=st.data(), command=st.sampled_from(sorted(CLI_FLOATS)))
def test_cli_malformed_number_exits_2_with_one_line(tmp_path_factory, data, command):
    """A malformed numeric option value: exit code 2 and a single error line on stderr, no traceback."""
    option = data.draw(st.sampled_from(sorted(CLI_FLOATS[command])), label="option")
    value = data.draw(_bad_float_text(CLI_FLOATS[command][option]), label="value")
    out = tmp_path_factory.mktemp("cli")
    argv = [command, "--out", str(out)] + (["--quiet"] if command != "study" else ["--runs", "2"])
    argv += ["--t-final", "0.05"] if option != "--t-final" else []
    code, stderr = run_cli(argv + [option, value])
    assert_usage_error(code, stderr)


def _could_be_admissible_pair(text: str) -> bool:
    """'k1,k2' with finite numbers and k1 < 0 might be admissible (a full run): kept out of the malformed gains."""
    try:
        parts = [float(v) for v in text.split(",")]
    except ValueError:
        return False
    return len(parts) == 2 and all(map(math.isfinite, parts)) and parts[0] < 0


@COSTLY
@given(
    gain=st.one_of(
        st.text(max_size=8),
        st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=4).map(lambda v: ",".join(map(repr, v))),
        st.sampled_from(["", ",", "1,", ",1", "1,,2", "nan,nan", "inf,-1", "1e999,1", "0,0", "1,2", "1;2", "k1,k2", "-nan,1"]),
    ).filter(lambda s: s not in ("lmi", "paper") and not _could_be_admissible_pair(s))
)
def test_cli_malformed_gain_exits_2_with_one_line(tmp_path, gain):
    """--gain that is not 'lmi', 'paper' or an admissible pair 'k1,k2': exit code 2, one error line, no traceback."""
    code, stderr = run_cli(["paper", "--out", str(tmp_path), "--quiet", "--t-final", "0.05", "--gain", gain])
    assert_usage_error(code, stderr)


def _valid_study_value(option: str, value: str) -> bool:
    try:
        if option in ("--runs", "--seed"):
            return int(value) >= (1 if option == "--runs" else 0)
        parts = [float(v) for v in value.split(",")]
    except ValueError:
        return False
    return len(parts) in (1, 3) and all(math.isfinite(p) and p >= 0 for p in parts)


@COSTLY
@given(
    option=st.sampled_from(["--runs", "--seed", "--q0-std"]),
    value=st.one_of(
        st.text(max_size=5), st.sampled_from(["0", "-1", "1.5", "1,2", "nan,0,0", "0,0,inf", "-1,0,0", "", "1,2,3,4", "a,b,c"])
    ),
)
def test_cli_study_malformed_integers_and_lists_exit_2(tmp_path, option, value):
    """study --runs/--seed/--q0-std malformed: exit code 2, one error line, no traceback."""
    assume(not _valid_study_value(option, value))
    argv = ["study", "--out", str(tmp_path), "--t-final", "0.05"] + (["--runs", "2"] if option != "--runs" else [])
    code, stderr = run_cli(argv + [option, value])
    assert_usage_error(code, stderr)


@QUICK
@given(
    command=st.sampled_from([None, "paper", "car", "study", "models", "bogus"]),
    tokens=st.lists(st.sampled_from(["--out", "OUT", "--t-final", "abc", "0.1", "--bogus", "-x", "--runs", "--path", "up"]), max_size=5),
)
def test_cli_malformed_command_lines_exit_2(tmp_path, command, tokens):
    """Unknown commands or options, missing values, a missing --out: exit 2 and one error line, no traceback."""
    broken = command in (None, "bogus") or "--bogus" in tokens or "-x" in tokens
    broken = broken or (command == "models" and bool(tokens)) or (command not in ("models", None) and "--out" not in tokens)
    assume(broken)
    tokens = [str(tmp_path / "out") if t == "OUT" else t for t in tokens]  # never a folder in the working directory
    code, stderr = run_cli(([command] if command else []) + tokens)
    assert_usage_error(code, stderr)
