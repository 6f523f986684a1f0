"""Benchmark: the paper case with a plain numpy/scipy loop, the scipy backend and the compiled core.

Run from the repository root::

    PYTHONPATH=src python benchmarks/bench_simulation.py [--quick]

Everything is measured in this one process on this machine:

* BASELINE — what a user writes: ``scipy.integrate.solve_ivp(RK45)`` on a
  self-contained numpy right-hand side (``np.array`` matrices, the KKT system
  of (q̈, λ) solved with ``np.linalg.solve``, the same control and adaptive
  law as ``CascadedAdaptiveController``), output every 0.01 s;
* the package's scipy backend, ``nonholo.simulate`` (full SimulationResult);
* the compiled backend, ``nonholo.compiled.simulate_compiled`` (warm; full
  SimulationResult with τ, λ, y, ξ, V computed in numba);
* the batch engine's runs per second at N = 1 000 and 10 000 (full paper
  controller, 20 s, RK45 rtol 1e-6, atol 1e-9, randomised initial states,
  masses and initial estimates), over all numba threads (whole ``run_batch``
  call, best of 5 / 3 repetitions, the median is printed too);
* one real-time ``update`` call from Python (``RealTimeController`` and
  ``CompiledRealTimeController``).

Single runs use the paper case (``nonholo.paper_case()``), t_final = 20 s,
RK45 with rtol = 1e-6, atol = 1e-9.  The agreement check runs both backends
at rtol = 1e-10, atol = 1e-12.  The last line printed is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
import warnings

import numpy as np
from scipy.integrate import solve_ivp

import nonholo
from nonholo.compiled import (
    CompiledRealTimeController,
    compile_case,
    perturb,
    run_batch,
)

T_FINAL = 20.0
RTOL, ATOL = 1e-6, 1e-9
TIGHT = dict(rtol=1e-10, atol=1e-12)


# ------------------------------------------------------------------ baseline
def baseline_rhs_factory(case):
    """The closed loop as a user would write it with numpy (paper robot, circle reference)."""
    prm = case.plant.params
    m, I0, rw, L = prm.m, prm.I0, prm.r, prm.L
    ctrl = case.controller
    g = ctrl.gains
    k1 = g.k1
    K = np.array(g.K[0])
    P = np.array(g.P)
    Ke = np.array(g.damping)
    Gamma_inv = np.linalg.inv(g.adaptation)
    ref = case.reference
    rho, om, ph = ref.radius, ref.angular_rate, ref.phase
    cx, cy = ref.center

    def chained(q):
        s, c = np.sin(q[2]), np.cos(q[2])
        return np.array([q[2], -q[0] * s + q[1] * c, q[0] * c + q[1] * s])

    def R2_of(q):
        s, c = np.sin(q[2]), np.cos(q[2])
        x3 = q[0] * c + q[1] * s
        return np.array([[-x3 * s, -s], [x3 * c, c], [1.0, 0.0]])

    def dR2_of(q, dq):
        s, c = np.sin(q[2]), np.cos(q[2])
        w = dq[2]
        x3 = q[0] * c + q[1] * s
        dx3 = dq[0] * c + dq[1] * s + w * (-q[0] * s + q[1] * c)
        return np.array([[-dx3 * s - x3 * c * w, -c * w], [dx3 * c - x3 * s * w, -s * w], [0.0, 0.0]])

    def rhs(t, z):
        q, dq, beta = z[:3], z[3:6], z[6:]
        # reference and its chained image
        a = om * t + ph
        qd = np.array([cx + rho * np.cos(a), cy + rho * np.sin(a), a])
        dqd = np.array([-rho * om * np.sin(a), rho * om * np.cos(a), om])
        ddqd = np.array([-rho * om**2 * np.cos(a), -rho * om**2 * np.sin(a), 0.0])
        R2d = R2_of(qd)
        xd = chained(qd)
        ud = np.linalg.solve(R2d.T @ R2d, R2d.T @ dqd)
        dud = np.linalg.solve(R2d.T @ R2d, R2d.T @ (ddqd - dR2_of(qd, dqd) @ ud))
        # measured chained state and input
        R2 = R2_of(q)
        dR2 = dR2_of(q, dq)
        x = chained(q)
        u = np.linalg.solve(R2.T @ R2, R2.T @ dq)
        y = x - xd
        Y = y[1:]
        u_star = np.array([ud[0] - k1 * y[0], ud[1] + K @ Y])
        dY = np.array([u[1] - ud[1], u[0] * x[1] - ud[0] * xd[1]])
        du_star = np.array([dud[0] - k1 * (u[0] - ud[0]), dud[1] + K @ dY])
        xi = u - u_star
        PY = P @ Y
        Nv = np.array([y[0] + PY[1] * x[1], PY[0]])
        ddq_ref = R2 @ du_star + dR2 @ u_star
        Yreg = np.array([[ddq_ref[0], 0.0], [ddq_ref[1], 0.0], [0.0, ddq_ref[2]]])
        Phi = R2.T @ Yreg
        Kd = R2.T @ Ke @ R2
        s, c = np.sin(q[2]), np.cos(q[2])
        B = np.array([[-s / rw, -s / rw], [c / rw, c / rw], [L / rw, -L / rw]])
        tau = np.linalg.solve(R2.T @ B, Phi @ beta - Nv - Kd @ xi)
        # constrained plant: joint solve of (q̈, λ)
        D = np.diag([m, m, I0])
        J = np.array([[c, s, 0.0]])
        kkt = np.block([[D, -J.T], [J, np.zeros((1, 1))]])
        drift = dq[2] * (-dq[0] * s + dq[1] * c)
        sol = np.linalg.solve(kkt, np.concatenate([B @ tau, [-drift]]))
        rate = -Gamma_inv @ (Phi.T @ xi)
        return np.concatenate([dq, sol[:3], rate])

    return rhs


def run_baseline(case, rhs):
    z0 = np.concatenate([case.initial.q, case.initial.dq, case.controller.initial_estimates])
    grid = np.linspace(0.0, T_FINAL, 2001)
    return solve_ivp(rhs, (0.0, T_FINAL), z0, method="RK45", rtol=RTOL, atol=ATOL, t_eval=grid)


# -------------------------------------------------------------------- timing
def best_of(fn, repeat):
    best = math.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def final_state(res):
    return np.concatenate([res.q[-1], res.dq[-1], res.beta_hat[-1]])


COLD_SCRIPT = """
import time, warnings
warnings.simplefilter("ignore")
import nonholo
case = nonholo.paper_case()
t0 = time.perf_counter()
nonholo.simulate(case, 20.0, backend="compiled")
print(time.perf_counter() - t0)
"""


def cold_compile_seconds() -> float:
    """The first compiled run in a fresh process with an empty cache (numba's and nonholo's), s."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "NONHOLO_CACHE_DIR": tmp}
        out = subprocess.run([sys.executable, "-c", COLD_SCRIPT], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = ap.parse_args(argv)
    rep = 1 if args.quick else 3
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        case = nonholo.paper_case()
    solver = nonholo.SolverOptions(method="RK45", rtol=RTOL, atol=ATOL)
    rows = []

    # compile (or load from the disk cache) first; not part of any timing below
    t0 = time.perf_counter()
    cc = compile_case(case, warm=("RK45", "batch_RK45", "outputs", "realtime"))
    t_compile = time.perf_counter() - t0
    from_cache = cc.from_cache

    # BASELINE
    rhs = baseline_rhs_factory(case)
    t_base, sol = best_of(lambda: run_baseline(case, rhs), rep)
    rows.append(("baseline: solve_ivp RK45 + numpy RHS", t_base, f"nfev {sol.nfev}"))

    # package scipy backend
    t_ref, ref = best_of(lambda: nonholo.simulate(case, T_FINAL, solver=solver), rep)
    rows.append(("nonholo.simulate (scipy backend)", t_ref, f"nfev {ref.stats['nfev']}"))

    # compiled backend, warm
    nonholo.simulate(cc, T_FINAL, solver=solver, backend="compiled")
    t_comp, comp = best_of(lambda: nonholo.simulate(cc, T_FINAL, solver=solver, backend="compiled"), 10 if args.quick else 30)
    t_int = min(nonholo.simulate(cc, T_FINAL, solver=solver, backend="compiled").stats["wall_time_s"] for _ in range(10))
    rows.append(("compiled simulate_compiled (full result)", t_comp, f"nfev {comp.stats['nfev']}, steps {comp.stats['steps']}"))
    rows.append(("compiled integration only", t_int, f"{t_int / comp.stats['nfev'] * 1e9:.0f} ns per RHS incl. integrator"))
    z_base = sol.y[:, -1]
    diff_base = float(np.abs(z_base - final_state(ref)).max())

    # agreement at tight tolerance
    tight = nonholo.SolverOptions(method="RK45", **TIGHT)
    ref_t = nonholo.simulate(case, T_FINAL, solver=tight)
    comp_t = nonholo.simulate(cc, T_FINAL, solver=tight, backend="compiled")
    max_diff = float(np.abs(final_state(ref_t) - final_state(comp_t)).max())
    tight8 = nonholo.SolverOptions(method="DOP853", **TIGHT)
    max_diff_853 = float(
        np.abs(
            final_state(nonholo.simulate(case, T_FINAL, solver=tight8))
            - final_state(nonholo.simulate(cc, T_FINAL, solver=tight8, backend="compiled"))
        ).max()
    )

    # batch engine
    batch = {}
    run_batch(cc, n_runs=4, solver=solver)
    for N in (1000, 10000):
        kw = perturb(case, N, seed=2024, q0=(0.5, 0.5, 0.3), dq0=0.1, plant_parameters=(0.2, 0.2, 0.0, 0.0), initial_estimates=0.2)
        times = []
        for _ in range(1 if args.quick else (5 if N <= 1000 else 3)):
            t0 = time.perf_counter()
            b = run_batch(cc, solver=solver, t_final=T_FINAL, **kw)
            times.append(time.perf_counter() - t0)
        t_b = min(times)
        batch[N] = (N / t_b, b)
        rows.append(
            (
                f"batch N={N} ({b.stats['threads']} threads)",
                t_b,
                f"{N / t_b:,.0f} runs/s (median {N / float(np.median(times)):,.0f}), failed {b.n_failed}, "
                f"mean nfev {b.metrics['nfev'].mean():.0f}",
            )
        )

    # real-time update
    rt_py = case.controller.real_time()
    rt_c = CompiledRealTimeController(cc)
    q = np.array(case.initial.q)
    dq = np.array(case.initial.dq)
    n_py, n_c = 2000, 50000
    t0 = time.perf_counter()
    for i in range(n_py):
        rt_py.update(i * 1e-3, q, dq)
    u_py = (time.perf_counter() - t0) / n_py * 1e6
    best_c = math.inf
    for _ in range(3):
        rt_c.reset()
        t0 = time.perf_counter()
        for i in range(n_c):
            rt_c.update(i * 1e-3, q, dq)
        best_c = min(best_c, (time.perf_counter() - t0) / n_c * 1e6)
    rows.append(("RealTimeController.update (Python)", u_py * 1e-6, f"{u_py:.1f} µs per call"))
    rows.append(("CompiledRealTimeController.update", best_c * 1e-6, f"{best_c:.2f} µs per call"))

    t_py, _ = best_of(lambda: nonholo.simulate(case, T_FINAL, solver=solver, execution="python"), rep)
    rows.append(("nonholo.simulate (scipy, kernels as Python)", t_py, "the same kernels, interpreted"))
    cold = cold_compile_seconds()
    rows.append(("cold compile: first compiled run, empty cache", cold, "fresh subprocess"))
    threads = batch[10000][1].stats["threads"]
    efficiency = batch[10000][0] / (threads / t_int)
    speedup = t_base / t_comp
    print(
        f"nonholo {nonholo.__version__}, numba threads {batch[1000][1].stats['threads']}, python {platform.python_version()}, "
        f"{platform.machine()}, {os.cpu_count()} CPUs"
    )
    print(
        f"paper case, t_final = {T_FINAL:g} s, RK45 rtol = {RTOL:g}, atol = {ATOL:g}; compile_case {t_compile:.2f} s "
        f"(from disk cache: {from_cache})"
    )
    print(f"{'what':46s} {'time':>12s}  notes")
    for name, t, note in rows:
        print(f"{name:46s} {t * 1e3:10.3f} ms  {note}")
    print(f"single-run speedup (baseline / compiled full result): {speedup:.0f}x; vs scipy backend: {t_ref / t_comp:.0f}x")
    print(
        f"final state: baseline vs scipy backend (rtol 1e-6): {diff_base:.2e}; compiled vs scipy backend "
        f"(rtol 1e-10, atol 1e-12): RK45 {max_diff:.2e}, DOP853 {max_diff_853:.2e}"
    )
    out = {
        "single_run_speedup": round(speedup, 1),
        "speedup_vs_scipy_backend": round(t_ref / t_comp, 1),
        "baseline_ms": round(t_base * 1e3, 3),
        "scipy_backend_ms": round(t_ref * 1e3, 3),
        "compiled_ms": round(t_comp * 1e3, 4),
        "compiled_integration_ms": round(t_int * 1e3, 4),
        "batch_runs_per_s_1000": round(batch[1000][0], 1),
        "batch_runs_per_s_10000": round(batch[10000][0], 1),
        "update_us": round(best_c, 3),
        "update_python_us": round(u_py, 2),
        "max_final_state_diff": max_diff,
        "max_final_state_diff_dop853": max_diff_853,
        "threads": batch[1000][1].stats["threads"],
        "compile_s": round(t_compile, 2),
        "from_cache": bool(from_cache),
        "scipy_backend_vs_baseline": round(t_base / t_ref, 3),
        "scipy_python_execution_ms": round(t_py * 1e3, 3),
        "batch_parallel_efficiency": round(efficiency, 3),
        "cold_compile_s": round(cold, 2),
    }
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
