"""Benchmark: the paper case with a plain numpy/scipy loop, the scipy backend and the compiled core.

Run from the repository root::

    PYTHONPATH=src python benchmarks/bench_simulation.py [--quick]

Everything is measured in this one process on this machine:

* the baselines of ``benchmarks/baselines.py``, the same closed loop written by
  hand (each checked against nonholo's final state by
  ``tests/test_benchmark_baselines.py``): ``baseline_naive`` (``solve_ivp``
  RK45 on numpy matrices with ``np.linalg.solve`` and a KKT ``np.block``, output
  every 0.01 s), ``baseline_careful`` (``solve_ivp`` on Python floats with
  closed-form 2×2 solves), ``baseline_njit_rhs`` (``solve_ivp`` on the careful
  right-hand side compiled by numba) and ``handwritten_numba`` (a straight
  ``@njit`` loop of scipy's RK45 around it, final state only: the practical
  limit);
* the package's scipy backend, ``nonholo.simulate`` (full SimulationResult);
* the compiled backend, ``nonholo.compiled.simulate_compiled`` (warm; full
  SimulationResult with τ, λ, y, ξ, V computed in numba);
* the batch engine's runs per second at N = 1 000 and 10 000 (full paper
  controller, 20 s, RK45 rtol 1e-6, atol 1e-9, randomised initial states,
  masses and initial estimates), over all numba threads (whole ``run_batch``
  call, best of 5 / 3 repetitions, the median is printed too);
* one real-time ``update`` call from Python (``RealTimeController`` and
  ``CompiledRealTimeController``);
* start-up in fresh processes with warm caches: ``import_s`` (``import
  nonholo``), ``paper_case_warm_s`` (``paper_case()`` with the LMI solution on
  disk), ``first_result_warm_s`` (process start to the first simulated result
  of the paper case, scipy backend; byte code cached as an installed package
  has it, see ``startup_env`` in ``benchmarks/startup.py``), ``startup_floor_s`` (what that run's
  dependencies cost any program: numpy, scipy.integrate and numba imported and
  one cached ``@njit`` function called), ``first_result_compiled_warm_s`` (the
  same with ``backend="compiled"``, which needs no scipy.integrate),
  ``startup_floor_compiled_s`` (its dependencies alone: numpy, scipy.linalg,
  which the certificate check of ``paper_case()`` uses, and numba imported and
  one cached ``@njit`` function called), and ``cold_compile_s`` (the first
  compiled run with empty caches; ``cold_compile_cpu_s`` and
  ``cold_compile_child_cpu_s`` the CPU time of its process and of the compile
  child during it);
* ``batch_bytes_per_run``: the peak memory ``run_batch`` allocates (tracemalloc)
  beyond the arrays it returns, per run, at N = 10 000.

Ratios are time ratios "baseline over nonholo" (> 1: nonholo is faster):
``scipy_backend_vs_careful``, ``scipy_backend_vs_baseline`` (the naive one),
``compiled_vs_njit_rhs`` (njit-RHS ``solve_ivp`` over the compiled full
result), ``compiled_vs_handwritten`` (the straight numba loop over the compiled
integration alone, both final state only); ``batch_parallel_efficiency`` is the
runs/s of one ``run_batch`` call on 2 threads over twice its runs/s on 1 thread.

``compiled_vs_handwritten`` compares like with like: the same 1934 evaluations
and steps (scipy's step control in both), each side from inputs prepared
once outside the clock (the hand loop's constants read from the case by
``handwritten_inputs``, about 35 µs, as ``compile_case`` packs nonholo's
parameter row once; ``handwritten_from_case_ms`` is the hand loop reading
them in every call), both returning the final state only (the compiled
run records t = 0 and t_final alone: ``RecordOptions(interval=t_final)``),
and both timed alike, best of 30 calls back to back (the compiled side is
what ``simulate`` runs between its checks and the result: grid, arrays, the
compiled integrator, status).  ``stats["wall_time_s"]`` of a ``simulate``
call reads about 20 µs more for the same work (``compiled_integration_wall_ms``:
the checks before it leave the caches cooler).
Until 2026-12 the compiled side recorded the dense output at all 2001
instants of the 10 ms grid, about 45 µs of work the hand loop does not do
(``compiled_integration_recorded_ms`` keeps that figure).  What remains is
nonholo's, and ``handwritten_around_nonholo_rhs_ms`` (the hand loop of
``benchmarks/dopri5_around.py`` calling nonholo's compiled ``rhs``) splits it:
over the hand loop, the generic right-hand side of the loop kernels (the hand
loop's is the paper case's closed forms; measured 0.29 against 0.21 ms, about
40 ns an evaluation); over that, nonholo's integrator with its run metrics
(called directly, within 3 % of it) and about 20 µs of Python around the call.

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

import nonholo
from nonholo.compiled import (
    CompiledRealTimeController,
    compile_case,
    perturb,
    run_batch,
)

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import baselines  # benchmarks/baselines.py, beside this file
import dopri5_around  # benchmarks/dopri5_around.py
from startup import cold_compile, startup_seconds  # benchmarks/startup.py

T_FINAL = 20.0
RTOL, ATOL = 1e-6, 1e-9
TIGHT = dict(rtol=1e-10, atol=1e-12)


def run_baseline(case, rhs):
    grid = np.linspace(0.0, T_FINAL, 2001)
    return baselines.solve_with(rhs, baselines.initial_state(case), T_FINAL, RTOL, ATOL, t_eval=grid)


# -------------------------------------------------------------------- timing
def best_of(fn, repeat):
    best = math.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def batch_bytes_per_run(cc, case, solver, n: int) -> float:
    """Peak bytes ``run_batch`` allocates beyond the results asked for, per run (tracemalloc; 1 s runs, N = ``n``)."""
    import tracemalloc

    kw = perturb(case, n, seed=11, q0=(0.5, 0.5, 0.3), initial_estimates=0.2)
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    res = run_batch(cc, solver=solver, t_final=1.0, **kw)
    peak = tracemalloc.get_traced_memory()[1] - base
    tracemalloc.stop()
    # what the caller asked for: metrics, status, verdicts, final states and messages (not the per-run inputs)
    kept = sum(np.asarray(v).nbytes for v in res.metrics.values()) + res.status.nbytes + res.final_state.nbytes
    kept += np.asarray(res.verdict).nbytes + sum(sys.getsizeof(m) for m in res.messages)
    return (peak - kept) / n


def compiled_integration(cc, t_final: float, solver, record):
    """What ``simulate(cc, backend="compiled")`` runs between its checks and the result: the record grid, the arrays,
    the compiled integrator and its status (``nonholo.compiled.core._integrate``, private: there is no public face for
    the integration alone)."""
    from nonholo.compiled.core import _integrate

    return _integrate(cc, t_final, solver, record)


def final_state(res):
    return np.concatenate([res.q[-1], res.dq[-1], res.beta_hat[-1]])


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

    # BASELINES (benchmarks/baselines.py)
    t_base, sol = best_of(lambda: run_baseline(case, baselines.naive_rhs(case)), rep)
    rows.append(("baseline_naive: solve_ivp + numpy matrices", t_base, f"nfev {sol.nfev}"))
    t_careful, sol_c = best_of(lambda: run_baseline(case, baselines.careful_rhs(case)), rep)
    rows.append(("baseline_careful: solve_ivp + float RHS", t_careful, f"nfev {sol_c.nfev}"))
    njit = baselines.njit_rhs(case)
    njit(0.0, baselines.initial_state(case))  # compile outside the clock
    t_njit, sol_n = best_of(lambda: run_baseline(case, njit), rep)
    rows.append(("baseline_njit_rhs: solve_ivp + numba RHS", t_njit, f"nfev {sol_n.nfev}"))
    baselines.handwritten_dopri5(case, 1e-3, RTOL, ATOL)  # compile outside the clock
    hand_inputs = baselines.handwritten_inputs(case)  # read from the case once, as compile_case packs nonholo's row once
    t_hand, (z_hand, nfev_hand) = best_of(lambda: baselines.handwritten_loop(*hand_inputs, T_FINAL, RTOL, ATOL), 10 if args.quick else 30)
    t_hand_case, _ = best_of(lambda: baselines.handwritten_dopri5(case, T_FINAL, RTOL, ATOL), 10 if args.quick else 30)
    rows.append(("handwritten_numba: @njit DOPRI5 loop", t_hand, f"nfev {nfev_hand}, final state only"))
    rows.append(("  the same, reading the case's constants", t_hand_case, "paper_constants(case) in every call"))

    # package scipy backend
    t_ref, ref = best_of(lambda: nonholo.simulate(case, T_FINAL, solver=solver), rep)
    rows.append(("nonholo.simulate (scipy backend)", t_ref, f"nfev {ref.stats['nfev']}"))

    # compiled backend, warm
    nonholo.simulate(cc, T_FINAL, solver=solver, backend="compiled")
    t_comp, comp = best_of(lambda: nonholo.simulate(cc, T_FINAL, solver=solver, backend="compiled"), 10 if args.quick else 30)
    final_only = nonholo.RecordOptions(interval=T_FINAL)  # records t = 0 and t_final alone: the final state, as the hand loop
    # the compiled integration as simulate runs it (grid, arrays, the compiled integrator, status), timed as the hand loop is
    t_int, _ = best_of(lambda: compiled_integration(cc, T_FINAL, solver, final_only), 10 if args.quick else 30)
    t_int_rec, _ = best_of(lambda: compiled_integration(cc, T_FINAL, solver, nonholo.RecordOptions()), 10)
    t_int_wall = min(
        nonholo.simulate(cc, T_FINAL, solver=solver, backend="compiled", record=final_only).stats["wall_time_s"] for _ in range(10)
    )
    rows.append(("compiled simulate_compiled (full result)", t_comp, f"nfev {comp.stats['nfev']}, steps {comp.stats['steps']}"))
    rows.append(("compiled integration only, final state", t_int, f"{t_int / comp.stats['nfev'] * 1e9:.0f} ns per RHS incl. integrator"))
    rows.append(("compiled integration, 2001 records", t_int_rec, "the dense output at every 10 ms instant"))
    rows.append(("  final state, stats['wall_time_s']", t_int_wall, "inside simulate, after its checks"))
    dopri5_around.loop_around(cc, 1e-3, RTOL, ATOL)  # compile outside the clock
    t_around, (z_around, nfev_around) = best_of(lambda: dopri5_around.loop_around(cc, T_FINAL, RTOL, ATOL), 10 if args.quick else 30)
    rows.append(("hand DOPRI5 loop around nonholo's rhs", t_around, f"nfev {nfev_around}: the right-hand side's share"))
    diff_base = max(float(np.abs(z - final_state(ref)).max()) for z in (sol.y[:, -1], sol_c.y[:, -1], sol_n.y[:, -1], z_hand, z_around))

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

    # parallel efficiency: the same call on 1 thread and on all threads
    kw = perturb(case, 2000, seed=7, q0=(0.5, 0.5, 0.3), dq0=0.1, plant_parameters=(0.2, 0.2, 0.0, 0.0), initial_estimates=0.2)
    per_thread = {}
    for threads in (1, batch[1000][1].stats["threads"]):
        per_thread[threads] = min(
            _timed(lambda th=threads: run_batch(cc, solver=solver, t_final=T_FINAL, threads=th, **kw)) for _ in range(rep)
        )
    n_thr = max(per_thread)
    efficiency = per_thread[1] / (n_thr * per_thread[n_thr])
    bytes_per_run = batch_bytes_per_run(cc, case, solver, 10000)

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
    cold_times = cold_compile()
    cold = cold_times["cold_compile_s"]
    rows.append(("cold compile: first compiled run, empty cache", cold, "fresh subprocess"))
    startup = startup_seconds()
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
    print(f"single-run speedup (naive baseline / compiled full result): {speedup:.0f}x; vs scipy backend: {t_ref / t_comp:.0f}x")
    print(
        f"scipy backend vs careful baseline: {t_careful / t_ref:.2f}x; compiled vs njit-RHS solve_ivp: {t_njit / t_comp:.1f}x; "
        f"compiled integration vs handwritten numba loop: {t_hand / t_int:.2f}x; batch parallel efficiency {efficiency:.2f}; "
        f"run_batch {bytes_per_run:.0f} B per run beyond its results"
    )
    print(
        f"start-up (fresh processes, warm caches): import {startup['import_s']:.2f} s, paper_case {startup['paper_case_warm_s']:.2f} s, "
        f"first result {startup['first_result_warm_s']:.2f} s (numpy + scipy.integrate + numba and a first cached call alone: "
        f"{startup['startup_floor_s']:.2f} s), compiled {startup['first_result_compiled_warm_s']:.2f} s (numpy + scipy.linalg + "
        f"numba and a first cached call alone: {startup['startup_floor_compiled_s']:.2f} s); cold compile {cold:.2f} s"
    )
    print(
        f"final state: baselines vs scipy backend (rtol 1e-6): {diff_base:.2e}; compiled vs scipy backend "
        f"(rtol 1e-10, atol 1e-12): RK45 {max_diff:.2e}, DOP853 {max_diff_853:.2e}"
    )
    out = {
        "single_run_speedup": round(speedup, 1),
        "speedup_vs_scipy_backend": round(t_ref / t_comp, 1),
        "baseline_ms": round(t_base * 1e3, 3),
        "baseline_naive_ms": round(t_base * 1e3, 3),
        "baseline_careful_ms": round(t_careful * 1e3, 3),
        "baseline_njit_rhs_ms": round(t_njit * 1e3, 3),
        "handwritten_numba_ms": round(t_hand * 1e3, 4),
        "scipy_backend_vs_careful": round(t_careful / t_ref, 3),
        "compiled_vs_njit_rhs": round(t_njit / t_comp, 2),
        "compiled_vs_handwritten": round(t_hand / t_int, 3),
        "max_baseline_diff": diff_base,
        "scipy_backend_ms": round(t_ref * 1e3, 3),
        "compiled_ms": round(t_comp * 1e3, 4),
        "compiled_integration_ms": round(t_int * 1e3, 4),
        "compiled_integration_recorded_ms": round(t_int_rec * 1e3, 4),
        "compiled_integration_wall_ms": round(t_int_wall * 1e3, 4),
        "handwritten_from_case_ms": round(t_hand_case * 1e3, 4),
        "handwritten_around_nonholo_rhs_ms": round(t_around * 1e3, 4),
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
        "cold_compile_cpu_s": round(cold_times["cold_compile_cpu_s"], 2),
        "cold_compile_child_cpu_s": round(cold_times["cold_compile_child_cpu_s"], 2),
        "import_s": round(startup["import_s"], 3),
        "paper_case_warm_s": round(startup["paper_case_warm_s"], 3),
        "first_result_warm_s": round(startup["first_result_warm_s"], 3),
        "startup_floor_s": round(startup["startup_floor_s"], 3),
        "first_result_compiled_warm_s": round(startup["first_result_compiled_warm_s"], 3),
        "startup_floor_compiled_s": round(startup["startup_floor_compiled_s"], 3),
        "batch_bytes_per_run": round(bytes_per_run, 1),
    }
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
