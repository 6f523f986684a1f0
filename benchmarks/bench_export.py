"""Benchmark: ns per ``nh_update`` of the exported C (double, float) against the compiled real-time face's update.

Run from the repository root::

    PYTHONPATH=src python benchmarks/bench_export.py [--quick]

For the paper case, in this one process on this machine:

* ``c_double_ns`` / ``c_float_ns``: one ``nh_update`` of ``nonholo export-c`` built with the system C compiler at
  ``-std=c99 -O2``, called from a C loop (``clock_gettime`` around N calls along the reference circle, best of 5);
* ``compiled_ns``: one call of the compiled core's ``realtime_update`` (numba; what ``CompiledRealTimeController``
  runs) from a numba loop over the same inputs, best of 5, so neither side pays a call from Python;
* ``compiled_python_call_ns``: ``CompiledRealTimeController.update`` called from Python (what a Python driver pays);
* ``state_bytes_double`` / ``state_bytes_float``: ``nh_state_size()``;
* ratios ``compiled_vs_c_double`` and ``compiled_vs_c_float``: the compiled update's time over the C one (> 1: C is
  faster).

Prints a table and then one JSON line.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <time.h>
#include "nonholo_controller.h"

int main(int argc, char **argv)
{
    long n = argc > 1 ? atol_(argv[1]) : 100000, i;
    int rep, code = 0;
    double best = 1e30;
    nh_real q[NH_NQ], dq[NH_NQ], tau[NH_NU];
    static nh_state s;
    for (rep = 0; rep < 5; rep++) {
        struct timespec a, b;
        nh_init(&s);
        clock_gettime(CLOCK_MONOTONIC, &a);
        for (i = 0; i < n; i++) {
            double t = i * 1e-3;
            q[0] = (nh_real)(2.0 * cos(t) + 0.01); q[1] = (nh_real)(2.0 * sin(t)); q[2] = (nh_real)t;
            dq[0] = (nh_real)(-2.0 * sin(t)); dq[1] = (nh_real)(2.0 * cos(t)); dq[2] = (nh_real)1.0;
            code |= nh_update(&s, t, q, dq, tau);
        }
        clock_gettime(CLOCK_MONOTONIC, &b);
        double ns = ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / n;
        if (ns < best) best = ns;
    }
    printf("%.3f %d %zu %.17g\n", best, code, nh_state_size(), (double)tau[0]);
    return 0;
}
"""
HARNESS = HARNESS.replace("atol_(argv[1])", "strtol(argv[1], 0, 10)").replace("#include <time.h>", "#include <stdlib.h>\n#include <time.h>")


def c_update_ns(case, precision: str, n: int, folder: Path) -> tuple[float, int]:
    """(ns per nh_update, state bytes) of the exported controller at ``precision``."""
    from nonholo.export import export_c

    out = folder / precision
    export_c(case.controller, out, precision=precision)
    (out / "bench.c").write_text(HARNESS)
    exe = out / "bench"
    cc = shutil.which("cc") or shutil.which("gcc")
    subprocess.run(
        [cc, "-std=c99", "-O2", f"-I{out}", "-o", str(exe), str(out / "bench.c"), str(out / "nonholo_controller.c"), "-lm"], check=True
    )
    ns, code, size, _ = subprocess.run([str(exe), str(n)], capture_output=True, text=True, check=True).stdout.split()
    if int(code) != 0:
        raise RuntimeError(f"nh_update returned a nonzero code in the {precision} benchmark")
    return float(ns), int(size)


def compiled_update_ns(case, n: int) -> tuple[float, float]:
    """(ns per compiled realtime_update from a numba loop, ns per CompiledRealTimeController.update from Python)."""
    from numba import njit

    from nonholo.compiled import CompiledRealTimeController, compile_case
    from nonholo.controllers.realtime_face import new_realtime_state
    from nonholo.loop.binding import PythonBinding

    cc = compile_case(case, warm=())
    rt = CompiledRealTimeController(cc)
    update = cc.module.realtime_update
    cfg = np.ascontiguousarray(cc.cfg, dtype=np.float64)
    m, r = case.plant.n_constraints, case.plant.n_inputs

    @njit(cache=False)
    def run(n, state, cfg, tau, lam, lam_c):
        q, dq = np.empty(3), np.empty(3)
        code = 0
        for i in range(n):
            t = i * 1e-3
            q[0], q[1], q[2] = 2.0 * math.cos(t) + 0.01, 2.0 * math.sin(t), t
            dq[0], dq[1], dq[2] = -2.0 * math.sin(t), 2.0 * math.cos(t), 1.0
            code |= update(t, q, dq, lam, False, state, cfg, tau, lam_c)
        return code

    state0 = new_realtime_state(PythonBinding.of(cc.structure), case.controller)
    args = (np.zeros(r), np.zeros(m), np.zeros(m))
    run(10, state0.copy(), cfg, *args)
    best = math.inf
    for _ in range(5):
        s = state0.copy()
        t0 = time.perf_counter_ns()
        if run(n, s, cfg, *args):
            raise RuntimeError("the compiled update returned a nonzero code")
        best = min(best, (time.perf_counter_ns() - t0) / n)
    s0 = case.controller.reference.sample(0.0)
    calls = max(n // 20, 1000)
    t0 = time.perf_counter_ns()
    for i in range(calls):
        rt.update(i * 1e-3, s0.q, s0.dq)
    return best, (time.perf_counter_ns() - t0) / calls


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer calls (a smoke run)")
    args = ap.parse_args(argv)
    import nonholo

    if shutil.which("cc") is None and shutil.which("gcc") is None:
        print("no C compiler (cc or gcc): nothing to measure", file=sys.stderr)
        return {}
    n = 20_000 if args.quick else 200_000
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        case = nonholo.paper_case()
        with tempfile.TemporaryDirectory(prefix="nonholo-bench-export-") as tmp:
            c_double, bytes_double = c_update_ns(case, "double", n, Path(tmp))
            c_float, bytes_float = c_update_ns(case, "float", n, Path(tmp))
        compiled, python_call = compiled_update_ns(case, n)
    out = {
        "c_double_ns": round(c_double, 1),
        "c_float_ns": round(c_float, 1),
        "compiled_ns": round(compiled, 1),
        "compiled_python_call_ns": round(python_call, 1),
        "state_bytes_double": bytes_double,
        "state_bytes_float": bytes_float,
        "compiled_vs_c_double": round(compiled / c_double, 2),
        "compiled_vs_c_float": round(compiled / c_float, 2),
        "calls": n,
    }
    for key, value in out.items():
        print(f"{key:26s} {value}")
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
