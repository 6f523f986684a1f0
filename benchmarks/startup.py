"""Start-up and cold-compile timings of ``benchmarks/bench_simulation.py``, each in fresh processes.

``startup_seconds`` (warm caches): ``import_s``, ``paper_case_warm_s``, ``first_result_warm_s`` (scipy backend) and
``startup_floor_s`` (numpy, scipy.integrate and numba imported and one cached ``@njit`` call: that run's
dependencies alone), ``first_result_compiled_warm_s`` (``backend="compiled"``, which loads no scipy.integrate) and
``startup_floor_compiled_s`` (numpy, scipy.linalg and numba and one cached call); ``cold_compile_seconds``: the first
compiled run with empty caches (``cold_compile_s``; ``cold_compile`` adds the CPU times of that process and of its
compile child, ``cold_compile_cpu_s`` and ``cold_compile_child_cpu_s``).
"""

from __future__ import annotations

import math
import os
import sys

STARTUP_SCRIPT = """
import sys, time
t0 = time.perf_counter()
import warnings
warnings.simplefilter("ignore")
import nonholo
t1 = time.perf_counter()
case = nonholo.paper_case()
t2 = time.perf_counter()
nonholo.simulate(case, 20.0, backend=sys.argv[1])
t3 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t0)
"""


FLOOR_SCRIPT = """
import sys, time
t0 = time.perf_counter()
import numpy as np
import importlib
importlib.import_module(sys.argv[1])
import numba


@numba.njit(cache=True)
def f(x):
    return np.sin(x).sum()


f(np.ones(3))
print(time.perf_counter() - t0)
"""

#: The scipy module each first result needs besides numpy and numba: the scipy backend's integrators, or for a
#: compiled result only scipy.linalg (the certificate check of ``paper_case()``).
FLOOR_SCIPY = {"scipy": "scipy.integrate", "compiled": "scipy.linalg"}


def startup_env(tmp: str) -> dict:
    """This process's environment for the start-up subprocesses, with byte-code caches as an installed package has them.

    ``pip install`` compiles a package's byte code; a checkout run with ``PYTHONDONTWRITEBYTECODE`` set (as some
    shared machines do) compiles every nonholo module from source in every new process (about 0.1 s).  Then the
    subprocesses get ``PYTHONPYCACHEPREFIX=tmp`` with writing allowed, and a first run that is not counted fills it.
    """
    env = dict(os.environ)
    if sys.flags.dont_write_bytecode or env.get("PYTHONDONTWRITEBYTECODE"):
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = os.path.join(tmp, "pycache")
    return env


def startup_seconds(repeat: int = 3) -> dict:
    """Fresh processes with this process's (warm) caches: import, paper_case, first result; the best of ``repeat``.

    The first result is timed for each backend (``first_result_warm_s``: scipy, ``first_result_compiled_warm_s``:
    compiled), each beside its floor, what any program pays for the same dependencies: a process that imports
    numpy, the scipy module that backend needs (:data:`FLOOR_SCIPY`) and numba and calls one cached ``@njit``
    function (numba's first call sets up its compiler whatever the function).
    """
    import subprocess
    import tempfile

    keys = ("import_s", "paper_case_warm_s", "first_result_warm_s", "startup_floor_s")
    best = dict.fromkeys((*keys, "first_result_compiled_warm_s", "startup_floor_compiled_s"), math.inf)
    with tempfile.TemporaryDirectory() as tmp:
        env = startup_env(tmp)
        floor = os.path.join(tmp, "floor.py")
        with open(floor, "w", encoding="utf-8") as fh:
            fh.write(FLOOR_SCRIPT)

        def run(*args) -> list[float]:
            out = subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True, check=True)
            return [float(x) for x in out.stdout.split()]

        for i in range(repeat + 1):  # the first run of each fills the byte-code and numba caches
            values = {
                **dict(zip(keys, [*run("-c", STARTUP_SCRIPT, "scipy"), *run(floor, FLOOR_SCIPY["scipy"])], strict=True)),
                "first_result_compiled_warm_s": run("-c", STARTUP_SCRIPT, "compiled")[2],
                "startup_floor_compiled_s": run(floor, FLOOR_SCIPY["compiled"])[0],
            }
            if i:
                best = {k: min(best[k], values[k]) for k in best}
    return best


COLD_SCRIPT = """
import resource, time, warnings
warnings.simplefilter("ignore")
import nonholo
case = nonholo.paper_case()
t0, c0, r0 = time.perf_counter(), time.process_time(), resource.getrusage(resource.RUSAGE_CHILDREN)
nonholo.simulate(case, 20.0, backend="compiled")
r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
child = r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime
print(time.perf_counter() - t0, time.process_time() - c0, child)
"""


def cold_compile_seconds() -> float:
    """The first compiled run in a fresh process with an empty cache (numba's and nonholo's), s (wall time)."""
    return cold_compile()["cold_compile_s"]


def cold_compile() -> dict:
    """The first compiled run in a fresh process with an empty cache: ``cold_compile_s`` (wall time),
    ``cold_compile_cpu_s`` (the CPU time of that process during the run) and ``cold_compile_child_cpu_s`` (the
    compile child's, :mod:`nonholo.compiled.child`): on a busy machine the CPU times tell what the wall time cannot."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "NONHOLO_CACHE_DIR": tmp}
        out = subprocess.run([sys.executable, "-c", COLD_SCRIPT], env=env, capture_output=True, text=True, check=True)
    wall, cpu, child = map(float, out.stdout.strip().splitlines()[-1].split())
    return {"cold_compile_s": wall, "cold_compile_cpu_s": cpu, "cold_compile_child_cpu_s": child}
