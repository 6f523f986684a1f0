"""Compiled (numba) simulation core, batch engine and real-time controller.

The closed loop of any model of the class — the constrained plant with its
joint (q̈, λ) solve, the cascaded adaptive controller with its adaptive law
and, when the inputs act along Jᵀ, the exact algebraic force loop — is
the loop kernels of :mod:`nonholo.loop` — the same functions the Python path
runs — bound to the stage kernels of the case, compiled with numba and cached
on disk (see :mod:`nonholo.compiled.codegen`).

Examples
--------
>>> import nonholo
>>> from nonholo.compiled import run_batch, perturb                      # doctest: +SKIP
>>> case = nonholo.paper_case()                                         # doctest: +SKIP
>>> result = nonholo.simulate(case, backend="compiled")                  # doctest: +SKIP
>>> batch = run_batch(case, **perturb(case, 1000, seed=1, q0=0.5))      # doctest: +SKIP
>>> batch.summary()["final_position_error"]["p95"]                      # doctest: +SKIP
"""

from .child import in_disk_cache
from .codegen import CompilationCacheWarning, cache_dir
from .core import CompiledCase, compile_case, simulate_compiled

__all__ = [
    "BatchInterrupted",
    "BatchResult",
    "CompilationCacheWarning",
    "CompiledCase",
    "CompiledRealTimeController",
    "cache_dir",
    "compile_case",
    "in_disk_cache",
    "perturb",
    "run_batch",
    "simulate_compiled",
]


def __getattr__(name: str):
    """The batch engine's and the real-time controller's names, imported when first asked for (PEP 562): a single
    run needs neither, so ``import nonholo`` does not load them."""
    if name in ("batch", "BatchInterrupted", "BatchResult", "perturb", "run_batch"):
        from .batch import BatchInterrupted, BatchResult, perturb, run_batch

        globals().update(BatchInterrupted=BatchInterrupted, BatchResult=BatchResult, perturb=perturb, run_batch=run_batch)
    elif name in ("realtime", "CompiledRealTimeController"):
        from .realtime import CompiledRealTimeController

        globals()["CompiledRealTimeController"] = CompiledRealTimeController
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return globals()[name]


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
