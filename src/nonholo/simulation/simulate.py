"""Simulation of the true constrained plant in closed loop with the controller."""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import InputError, NonholoWarning, check_finite
from ..results.simulation_result import SimulationResult, provenance
from .case import Case
from .options import ForceSensor, RecordOptions, SolverOptions, ZeroOrderHold
from .plant import constrained_dynamics, force_sensitivity

__all__ = ["simulate", "closed_loop_step"]


class _Diverged(Exception):
    pass


def closed_loop_step(case: Case, t: float, q: np.ndarray, dq: np.ndarray, beta_hat: np.ndarray, stabilization: float = 0.0, lam_offset: float = 0.0):
    """One evaluation of the continuous closed loop.

    The algebraic loop of the force feedback (λ depends on τ, τ on the
    measured λ) is resolved exactly: λ is affine in λ_c and λ_c in λ.  The
    controller sees λ_meas = λ + ``lam_offset`` (sensor bias and noise, N).

    Returns
    -------
    tau : ndarray (r,)
    ddq : ndarray (n,)
    lam : ndarray (m,)
    beta_rate : ndarray (p,)
    terms : controller terms (y, ξ, u, u*, …)
    lam_c : ndarray (m,)
    """
    ctrl = case.controller
    plant = case.plant
    terms = ctrl._terms(t, q, dq)
    tau_m, M = ctrl._generalised_force_split(terms, beta_hat)
    if M is None:
        tau = tau_m
        ddq, lam = constrained_dynamics(plant, q, dq, tau, stabilization)
        lam_c = np.zeros(plant.m)
    else:
        lam_hat = ctrl.estimated_natural_force(terms, tau_m, beta_hat) if ctrl.force_feedforward else None
        # λ_c = c0 − K_λ λ_meas, λ_meas = λ + offset
        c0 = ctrl.force_command(t, np.full(plant.m, lam_offset), lam_hat)
        _, lam_m = constrained_dynamics(plant, q, dq, tau_m, stabilization)
        S = force_sensitivity(plant, q) @ M
        lam = np.linalg.solve(np.eye(plant.m) + S @ ctrl.gains.force_gain, lam_m + S @ c0)
        lam_c = c0 - ctrl.gains.force_gain @ lam
        tau = tau_m + M @ lam_c
        ddq, lam = constrained_dynamics(plant, q, dq, tau, stabilization)
    return tau, ddq, lam, ctrl.adaptation_rate(terms), terms, lam_c


def _validate(case: Case, t_final: float) -> None:
    if not isinstance(case, Case):
        raise InputError(f"simulate expects a nonholo Case (e.g. nonholo.paper_case()), got {type(case).__name__}")
    if not (isinstance(t_final, (int, float)) and math.isfinite(t_final) and t_final > 0):
        raise InputError(f"t_final={t_final!r} must be a positive finite time in s")
    if t_final > case.assumption.horizon[1] * (1 + 1e-12) and case.assumption.horizon[1] > 0:
        # The Assumption 1 bounds were computed on a shorter horizon: recheck on the requested one.
        from ..reference.base import check_assumption1

        check_assumption1(case.reference, t_final, T=case.assumption.T)
    check_finite("initial q", case.initial.q)
    check_finite("initial dq", case.initial.dq)


def simulate(
    case: Case,
    t_final: float | None = None,
    *,
    solver: SolverOptions = SolverOptions(),
    sampling: ZeroOrderHold | None = None,
    record: RecordOptions = RecordOptions(),
    force_sensor: ForceSensor | None = None,
    progress: Callable[[float, float], None] | None = None,
    backend: str = "scipy",
) -> SimulationResult:
    """Simulate the closed loop of ``case`` on [0, t_final].

    Parameters
    ----------
    case : Case
        Plant, controller and initial state (e.g. :func:`nonholo.paper_case`).
    t_final : float, optional
        Horizon, s; defaults to ``case.t_final``.
    solver : SolverOptions
        Adaptive integrator for continuous-time control (ignored by ZOH runs).
    sampling : ZeroOrderHold, optional
        Sampled-data control at a fixed rate through the real-time face; the
        default (None) integrates the controller's adaptive state with the plant.
    record : RecordOptions
        Output sampling and divergence bound.
    force_sensor : ForceSensor, optional
        Bias and noise of the measured λ fed to the force loop (ideal if None).
    progress : callable (t, t_final) -> None, optional
        Called after each integrated window.
    backend : {"scipy", "compiled"}
        "scipy" (the reference) or "compiled" (numba, :func:`nonholo.compiled.simulate_compiled`:
        RK45/DOP853/RK23 and ZOH, ideal force sensor, progress reported once at the end;
        the first call for a model structure compiles, later processes load the cache).

    Returns
    -------
    SimulationResult
        Time-major records with status and message; a failed run keeps the
        samples it reached.
    """
    t_final = case.t_final if t_final is None else t_final
    if backend == "compiled":
        from ..compiled import simulate_compiled

        return simulate_compiled(case, t_final, solver=solver, sampling=sampling, record=record, force_sensor=force_sensor, progress=progress)
    if backend != "scipy":
        raise InputError(f"backend={backend!r}; expected 'scipy' (reference) or 'compiled' (numba)")
    _validate(case, t_final)
    t0 = time.perf_counter()
    sensor = force_sensor.offset if force_sensor is not None else (lambda t: 0.0)
    if sampling is None:
        out = _simulate_continuous(case, float(t_final), solver, record, progress, sensor)
    else:
        _check_sampled_force_loop(case)
        out = _simulate_zoh(case, float(t_final), sampling, record, progress, solver.stabilization, sensor)
    ts, states, status, message, stats, applied = out
    stats["wall_time_s"] = time.perf_counter() - t0
    return _build_result(case, ts, states, status, message, stats, solver, sampling, t_final, applied, sensor, force_sensor)


def _check_sampled_force_loop(case: Case) -> None:
    """Warn when the sampled force loop is unstable.

    With the λ of the previous sample, λ_c[k] = c − K_λ λ_c[k−1] + …: the
    recursion is stable only if the spectral radius of K_λ is below 1.
    """
    ctrl = case.controller
    if ctrl.force_controllable:
        rho = float(np.abs(np.linalg.eigvals(ctrl.gains.force_gain)).max())
        if rho >= 1.0:
            warnings.warn(
                f"sampled-data force loop with K_λ of spectral radius {rho:.3g} >= 1: with the λ of the previous "
                "sample the force command obeys λ_c[k] = … − K_λ λ_c[k−1] and oscillates with growing amplitude; "
                "use K_λ < 1 for sampled control or continuous simulation (sampling=None)",
                NonholoWarning,
                stacklevel=3,
            )


def _simulate_continuous(case, t_final, solver, record, progress, sensor):
    n = case.plant.n
    bound = record.divergence_bound
    stab = solver.stabilization

    def rhs(t, z):
        q, dq, beta = z[:n], z[n : 2 * n], z[2 * n :]
        _, ddq, _, rate, _, _ = closed_loop_step(case, t, q, dq, beta, stab, sensor(t))
        out = np.concatenate((dq, ddq, rate))
        if not np.all(np.isfinite(out)):
            raise _Diverged(f"non-finite right-hand side at t = {t:.6g} s")
        return out

    z = np.concatenate((case.initial.q, case.initial.dq, case.controller.initial_estimates))
    n_rec = int(round(t_final / record.interval))
    grid = np.linspace(0.0, t_final, n_rec + 1) if n_rec >= 1 else np.array([0.0, t_final])
    ts, states = [0.0], [z.copy()]
    status, message = "success", "integration reached t_final"
    nfev = nsteps = 0
    t_a = 0.0
    n_chunks = max(1, int(math.ceil(t_final / solver.chunk - 1e-9)))
    edges = np.linspace(0.0, t_final, n_chunks + 1)
    for t_b in edges[1:]:
        inner = grid[(grid > t_a + 1e-12) & (grid <= t_b + 1e-12)]
        try:
            sol = solve_ivp(
                rhs, (t_a, t_b), z, method=solver.method, rtol=solver.rtol, atol=solver.atol,
                max_step=solver.max_step, t_eval=inner if inner.size else None,
            )
        except _Diverged as exc:
            status, message = "failed", str(exc)
            break
        except np.linalg.LinAlgError as exc:
            status, message = "failed", f"singular system near t in [{t_a:.6g}, {t_b:.6g}] s: {exc}"
            break
        nfev += sol.nfev
        nsteps += len(sol.t) if inner.size == 0 else 0
        if sol.t.size:
            ts.extend(sol.t.tolist())
            states.extend(sol.y.T)
        if sol.status != 0:
            status, message = "failed", f"solver stopped at t = {sol.t[-1] if sol.t.size else t_a:.6g} s: {sol.message}"
            break
        z = sol.y[:, -1].copy()
        if np.abs(z).max() > bound:
            status, message = "failed", f"state exceeded the divergence bound {bound:g} at t = {t_b:.6g} s"
            break
        t_a = t_b
        if progress is not None:
            progress(t_b, t_final)
    stats = {"nfev": nfev, "method": solver.method, "rtol": solver.rtol, "atol": solver.atol}
    return np.array(ts), np.array(states), status, message, stats, None


def _simulate_zoh(case, t_final, sampling, record, progress, stab, sensor):
    plant = case.plant
    rt = case.controller.real_time()
    h = 1.0 / sampling.rate
    n_steps = int(round(t_final / h))
    if abs(n_steps * h - t_final) > 1e-9 * max(1.0, t_final):
        raise InputError(f"t_final={t_final} is not a whole number of control periods 1/{sampling.rate} s")
    rec_every = max(1, int(round(record.interval / h)))
    sub = int(sampling.substeps)
    dt = h / sub
    q = case.initial.q.copy()
    dq = case.initial.dq.copy()
    lam_meas = None

    def f(q_, dq_, tau_):
        ddq_, _ = constrained_dynamics(plant, q_, dq_, tau_, stab)
        return dq_, ddq_

    ts, states, taus, lcs = [], [], [], []
    status, message = "success", "integration reached t_final"
    report_every = max(1, n_steps // 20)
    for k in range(n_steps + 1):
        t = k * h
        try:
            tau = rt.update(t, q, dq, lam_meas)
        except Exception as exc:  # keep what we have
            status, message = "failed", f"controller failed at t = {t:.6g} s: {exc}"
            break
        if k % rec_every == 0 or k == n_steps:
            ts.append(t)
            states.append(np.concatenate((q, dq, rt.estimates)))
            taus.append(tau.copy())
            lcs.append(rt.last.lambda_command.copy())
        if k == n_steps:
            break
        for _ in range(sub):  # classical RK4 with τ held
            k1q, k1v = f(q, dq, tau)
            k2q, k2v = f(q + 0.5 * dt * k1q, dq + 0.5 * dt * k1v, tau)
            k3q, k3v = f(q + 0.5 * dt * k2q, dq + 0.5 * dt * k2v, tau)
            k4q, k4v = f(q + dt * k3q, dq + dt * k3v, tau)
            q = q + dt / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q)
            dq = dq + dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        _, lam_meas = constrained_dynamics(plant, q, dq, tau, stab)
        lam_meas = lam_meas + sensor(t + h)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))) or max(np.abs(q).max(), np.abs(dq).max()) > record.divergence_bound:
            status, message = "failed", f"state diverged at t = {t + h:.6g} s"
            break
        if progress is not None and (k + 1) % report_every == 0:
            progress(t + h, t_final)
    stats = {"method": "RK4-ZOH", "control_rate_hz": sampling.rate, "substeps": sub, "nfev": 4 * sub * len(ts) * rec_every}
    return np.array(ts), np.array(states), status, message, stats, {"tau": np.array(taus), "lam_command": np.array(lcs)}


def _build_result(case, ts, states, status, message, stats, solver, sampling, t_final, applied, sensor, force_sensor) -> SimulationResult:
    plant = case.plant
    ctrl = case.controller
    n, m, r = plant.n, plant.m, plant.r
    N = len(ts)
    q = states[:, :n]
    dq = states[:, n : 2 * n]
    beta = states[:, 2 * n :]
    tau = np.zeros((N, r))
    lam = np.zeros((N, m))
    lam_d = np.zeros((N, m))
    lam_c = np.zeros((N, m))
    y = np.zeros((N, n))
    xi = np.zeros((N, 2))
    V = np.zeros(N)
    res = np.zeros((N, m))
    q_d = np.zeros((N, n))
    x_d = np.zeros((N, n))
    stab = solver.stabilization
    for i in range(N):
        tau_i, _, lam_i, _, terms, lc = closed_loop_step(case, ts[i], q[i], dq[i], beta[i], stab, sensor(ts[i]))
        if applied is not None:  # the held input the sampled controller really applied
            tau_i = applied["tau"][i]
            _, lam_i = constrained_dynamics(plant, q[i], dq[i], tau_i, stab)
            lc = applied["lam_command"][i]
        tau[i], lam[i], lam_c[i] = tau_i, lam_i, lc
        lam_d[i] = ctrl.lambda_desired(ts[i])
        y[i], xi[i] = terms.y, terms.xi
        V[i] = ctrl.lyapunov(terms.y, terms.xi, q[i], beta[i], plant, terms.R2)
        res[i] = plant.constraint_matrix(q[i]) @ dq[i]
        q_d[i], x_d[i] = case.reference.position(ts[i]), terms.xd
    if N and not np.all(np.isfinite(states)):
        status = "failed"
    stats = dict(stats)
    stats["samples"] = N
    return SimulationResult(
        t=ts, q=q, dq=dq, lam=lam, lam_desired=lam_d, lam_command=lam_c, tau=tau, beta_hat=beta, y=y, xi=xi, V=V,
        constraint_residual=res, q_desired=q_d, x_desired=x_d, status=status, message=message, stats=stats,
        provenance={**provenance(case, t_final=t_final, solver=solver, sampling=sampling),
                    "force_sensor": dataclasses.asdict(force_sensor) if force_sensor is not None else None},
        case_summary=_case_summary(case), names={"q": plant.coordinate_names, "tau": plant.input_names, "beta": plant.parameter_names},
    )


def _case_summary(case) -> dict:
    syn = case.synthesis
    cert = getattr(syn, "certificate", syn)
    g = case.controller.gains
    return {
        "K": np.asarray(g.K).tolist(),
        "P": np.asarray(g.P).tolist(),
        "T": float(case.assumption.T),
        "D": float(case.assumption.D),
        "hinf_norm": float(cert.hinf_norm),
        "k1": g.k1,
        "force_controllable": bool(case.controller.force_controllable),
        "force_gain": np.asarray(g.force_gain).tolist(),
        "true_parameters": case.plant.parameter_vector().tolist(),
    }
