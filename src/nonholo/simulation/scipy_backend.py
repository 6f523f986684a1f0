"""The scipy backend: scipy's integrators over the loop kernels (interpreted or compiled).

Continuous-time control is integrated step by step with scipy's solver
classes (the ones ``solve_ivp`` uses), the right-hand side being the loop
kernel :func:`nonholo.loop.closed_loop.rhs` evaluated by an executor;
sampled-data control runs the loop kernel :func:`nonholo.loop.sampled.zoh`.
The recorder is the loop kernel :func:`nonholo.loop.recorder.output_row`.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..errors import InputError, SimulationInterrupted
from ..loop.realtime import RT_MESSAGES
from ..status import TRACKING_THRESHOLD as SETTLING_THRESHOLD
from ..status import RunStatus
from .case import Case, initial_vector
from .executor import RESULT_INDEX
from .options import ProgressOptions, RecordOptions, SolverOptions, ZeroOrderHold
from .records import build_result

__all__ = ["simulate_scipy", "record_grid", "sampled_steps", "run_sampled", "check_delay"]


def _solver_class(method: str):
    """scipy's solver class of ``method`` (a name of ``SolverOptions.method``).

    ``scipy.integrate`` is imported here, when the scipy backend integrates, not when this module is: the compiled
    backend uses this module's grids and checks, and a process whose first result is compiled never loads it
    (``tests/test_startup_imports.py``).
    """
    import scipy.integrate

    return getattr(scipy.integrate, method)


class _NonFinite(Exception):
    pass


def record_samples(t_final: float, record: RecordOptions) -> int:
    """Number of recorded samples on [0, t_final]."""
    return max(1, int(round(t_final / record.interval))) + 1


def check_record_fits(t_final: float, record: RecordOptions, columns: int) -> None:
    """Refuse a recording that would not fit in memory (samples × columns × 8 bytes, with room to spare)."""
    import os

    samples = record_samples(t_final, record)
    need = 3.0 * samples * max(columns, 1) * 8.0
    try:
        avail = float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not a POSIX system
        avail = 8e9
    if need > 0.5 * avail:
        raise InputError(
            f"recording {samples:,} samples of {columns} signals ({need / 1e9:.3g} GB) does not fit in the "
            f"{avail / 1e9:.3g} GB of free memory; record less: a larger RecordOptions(interval=…) than "
            f"{record.interval:g} s or a shorter t_final than {t_final:g} s"
        )


def record_grid(t_final: float, record: RecordOptions) -> np.ndarray:
    """The recording instants on [0, t_final]."""
    n_rec = int(round(t_final / record.interval))
    if n_rec < 1:
        return np.array([0.0, t_final])
    # np.linspace(0.0, t_final, n_rec + 1) bit for bit (its arange * step, the end set to t_final) without its
    # Python overhead, about 5–10 µs of every compiled run (tests/test_simulation.py checks the equality)
    grid = np.arange(n_rec + 1, dtype=np.float64) * (t_final / n_rec)
    grid[-1] = t_final
    return grid


def sampled_steps(t_final: float, sampling: ZeroOrderHold, record: RecordOptions) -> tuple[int, float, int]:
    """(number of control periods, period h, record every k-th sample); t_final must be whole periods."""
    h = 1.0 / sampling.rate
    n_steps = int(round(t_final / h))
    if abs(n_steps * h - t_final) > 1e-9 * max(1.0, t_final):
        below, above = math.floor(t_final / h), math.ceil(t_final / h)  # whole periods; never 0 (a horizon must be > 0)
        use = f"t_final = {below * h!r} ({below} periods) or {above * h!r}" if below > 0 else f"t_final = {h!r} (one period)"
        raise InputError(f"t_final={t_final} is not a whole number of control periods 1/{sampling.rate} s; use {use}, or another rate")
    return n_steps, h, max(1, int(round(record.interval / h)))


def _integrate(executor, z0, t_final, solver: SolverOptions, record: RecordOptions, progress: ProgressOptions):
    """Step scipy's solver from 0 to t_final; returns (ts, states, status, message, stats)."""
    aux = np.empty(executor.structure.layout.naux)

    def fun(t, z):
        dz = np.empty_like(z)
        if not executor.derivative(t, z, dz, aux):
            raise _NonFinite(t)
        return dz

    grid = record_grid(t_final, record)
    ts, states = [0.0], [np.asarray(z0, dtype=float).copy()]
    try:  # the solver evaluates the right-hand side to choose its first step
        ode = _solver_class(solver.method)(
            fun, 0.0, np.asarray(z0, dtype=float), t_final, rtol=solver.rtol, atol=solver.atol, max_step=solver.max_step
        )
    except _NonFinite as exc:
        status = RunStatus.NONFINITE
        return (
            np.array(ts),
            np.array(states),
            status,
            status.describe(float(exc.args[0])),
            {"nfev": 1, "steps": 0, "method": solver.method, "rtol": solver.rtol, "atol": solver.atol},
        )
    steps = [0]
    try:
        status, message = _steps(ode, grid, ts, states, solver, record, progress, t_final, steps)
    except KeyboardInterrupt:  # Ctrl-C: keep the samples recorded so far (simulate_scipy raises SimulationInterrupted)
        n = min(len(ts), len(states))
        del ts[n:], states[n:]
        status = RunStatus.INTERRUPTED
        message = status.describe(ts[-1], "Ctrl-C (SIGINT); the samples up to then are kept")
    stats = {"nfev": int(ode.nfev), "steps": steps[0], "method": solver.method, "rtol": solver.rtol, "atol": solver.atol}
    return np.array(ts), np.array(states), status, message, stats


def _steps(ode, grid, ts, states, solver, record, progress, t_final, counter):
    """The step loop of :func:`_integrate`: appends the recorded samples to ts, states, counts the steps in
    ``counter[0]``; returns (status, message)."""
    status, message, steps = RunStatus.SUCCESS, RunStatus.SUCCESS.summary, 0
    ir = len(ts)
    next_report = progress.every
    while ode.status == "running":
        if steps >= solver.max_steps:
            status = RunStatus.TOO_MANY_STEPS
            message = status.describe(ode.t, f"more than max_steps = {solver.max_steps} steps")
            break
        t_before = ode.t
        try:
            msg = ode.step()
        except _NonFinite as exc:
            status, message = RunStatus.NONFINITE, RunStatus.NONFINITE.describe(float(exc.args[0]))
            break
        except np.linalg.LinAlgError as exc:
            status, message = RunStatus.SINGULAR, RunStatus.SINGULAR.describe(t_before, str(exc))
            break
        steps += 1
        counter[0] = steps
        if ode.status == "failed":
            status, message = RunStatus.SOLVER_FAILED, RunStatus.SOLVER_FAILED.describe(ode.t, str(msg))
            break
        if ir < len(grid) and grid[ir] <= ode.t:
            ir = _record_step(ode, grid, ir, ts, states)
        if not np.abs(ode.y).max() <= record.divergence_bound:
            status = RunStatus.DIVERGED
            message = status.describe(ode.t, f"|z| > {record.divergence_bound:g}")
            break
        if progress.callback is not None and ode.t >= next_report:
            progress.callback(ode.t, t_final)
            next_report = ode.t + progress.every
    return status, message


def _record_step(ode, grid, ir: int, ts: list, states: list) -> int:
    """Append the record instants ``grid[ir:]`` the last step passed, all from one call of its dense output
    (a polynomial in the step, evaluated at every instant at once as ``solve_ivp``'s ``t_eval`` does); returns the next ``ir``."""
    end = int(np.searchsorted(grid, ode.t, side="right"))
    at = grid[ir:end]
    if at[-1] == ode.t:  # the step's own end: the solver's state, not the interpolant's
        states.extend(interpolate_step(ode.dense_output(), at[:-1]).T if len(at) > 1 else ())
        states.append(ode.y.copy())
    else:
        states.extend(interpolate_step(ode.dense_output(), at).T)
    ts.extend(at.tolist())
    return end


def interpolate_step(dense, at: np.ndarray) -> np.ndarray:
    """The dense output of one step at the instants ``at``, shape (nz, len(at)).

    For the explicit Runge–Kutta pairs RK45 and RK23 the interpolant is
    y(t) = y_old + h Σ_j Q[:, j] x^(j+1), x = (t − t_old)/h (scipy's
    ``RkDenseOutput``); it is evaluated here as one matrix product, without the
    per-call tiling of scipy's generic evaluation, which took most of the time of a
    run recorded densely.  Any other interpolant is called as scipy defines it.
    """
    Q = getattr(dense, "Q", None)
    if type(dense).__name__ != "RkDenseOutput" or Q is None or getattr(dense, "h", 0.0) == 0.0:
        return dense(at)
    x = (at - dense.t_old) / dense.h
    powers = x[None, :] ** np.arange(1, Q.shape[1] + 1)[:, None]
    return dense.y_old[:, None] + dense.h * (Q @ powers)


def check_delay(lag: int, phase: float, h: float, n_steps: int) -> None:
    """Refuse a delay as long as the horizon: no command would reach the plant before t_final."""
    if lag * h + phase >= n_steps * h:
        raise InputError(
            f"conditions.delay = {lag * h + phase:g} s is not shorter than the horizon {n_steps * h:g} s: no command would "
            "reach the plant; shorten the delay or lengthen t_final"
        )


def run_sampled(executor, z0, t_final: float, sampling: ZeroOrderHold, record: RecordOptions):
    """The sampled-data loop through the executor; returns (ts, states, applied, status, message, stats)."""
    n_steps, h, rec_every = sampled_steps(t_final, sampling, record)
    size = n_steps // rec_every + 2
    st = executor.structure
    rec_t, rec_z = np.empty(size), np.empty((size, executor.nz))
    rec_tau, rec_lamc = np.empty((size, st.r)), np.empty((size, st.m))
    res = np.zeros(len(RESULT_INDEX))
    lag, phase = executor.case.conditions.delay_steps(h)
    check_delay(lag, phase, h, n_steps)
    buf = np.zeros((lag + 2, st.r))
    bound = float(record.divergence_bound)
    executor.zoh(
        n_steps,
        h,
        int(sampling.substeps),
        rec_every,
        bound,
        SETTLING_THRESHOLD,
        lag,
        phase,
        z0,
        buf,
        rec_t,
        rec_z,
        rec_tau,
        rec_lamc,
        res,
        np.zeros(executor.nz),
    )
    nrec = int(res[RESULT_INDEX["records"]])
    status = RunStatus.from_code(int(res[RESULT_INDEX["status"]]))
    detail = RT_MESSAGES.get(int(res[RESULT_INDEX["detail"]]), "")
    message = status.summary if status.ok else status.describe(float(res[RESULT_INDEX["t_end"]]), detail)
    stats = {
        "method": "RK4-ZOH",
        "control_rate_hz": sampling.rate,
        "substeps": int(sampling.substeps),
        "nfev": int(res[RESULT_INDEX["nfev"]]),
        "steps": int(res[RESULT_INDEX["steps"]]),
        "delay_s": lag * h + phase,
    }
    applied = {"tau": rec_tau[:nrec], "lam_command": rec_lamc[:nrec]}
    return rec_t[:nrec], rec_z[:nrec], applied, status, message, stats


def simulate_scipy(
    case: Case,
    executor,
    t_final: float,
    *,
    solver: SolverOptions,
    sampling: ZeroOrderHold | None,
    record: RecordOptions,
    force_sensor,
    progress: ProgressOptions,
):
    """Simulate ``case`` with scipy's integrators over the executor's loop kernels (see :func:`nonholo.simulate`)."""
    z0 = initial_vector(case)
    t0 = time.perf_counter()
    if sampling is None:
        ts, states, status, message, stats = _integrate(executor, z0, t_final, solver, record, progress)
        applied = None
    else:
        ts, states, applied, status, message, stats = run_sampled(executor, z0, t_final, sampling, record)
    stats.update(backend="scipy", execution=executor.execution, wall_time_s=time.perf_counter() - t0)
    result = build_result(
        case,
        executor,
        ts,
        states,
        applied,
        status,
        message,
        stats,
        t_final=t_final,
        solver=solver,
        sampling=sampling,
        force_sensor=force_sensor,
    )
    if status is RunStatus.INTERRUPTED:
        raise SimulationInterrupted(result)
    if progress.callback is not None:
        progress.callback(float(ts[-1]) if len(ts) else 0.0, t_final)
    return result


def finite_horizon(t_final) -> float:
    """t_final as a positive finite float, or InputError."""
    if isinstance(t_final, bool) or not isinstance(t_final, (int, float, np.floating, np.integer)):
        raise InputError(f"t_final={t_final!r} must be a positive finite time in s")
    if not (math.isfinite(t_final) and t_final > 0):
        raise InputError(f"t_final={t_final!r} must be a positive finite time in s")
    return float(t_final)
