"""Compiled (numba) simulation core, batch engine and real-time controller.

The closed loop of any model of the class — the constrained plant with its
joint (q̈, λ) solve, the cascaded adaptive controller with its adaptive law
and, when the inputs act along Jᵀ, the exact algebraic force loop — is
generated from the same kernel functions the reference path calls
(:class:`~nonholo.models.base.ModelKernels`,
:class:`~nonholo.transforms.base.TransformKernels`,
:class:`~nonholo.reference.base.ReferenceKernels`), compiled with numba and
cached on disk (see :mod:`nonholo.compiled.codegen`).

>>> import nonholo
>>> from nonholo.compiled import simulate_compiled, run_batch, perturb   # doctest: +SKIP
>>> case = nonholo.paper_case()                                         # doctest: +SKIP
>>> result = simulate_compiled(case)                                    # doctest: +SKIP
>>> batch = run_batch(case, **perturb(case, 1000, seed=1, q0=0.5))      # doctest: +SKIP
>>> batch.summary()["final_position_error"]["p95"]                      # doctest: +SKIP
"""

from .batch import BatchResult, perturb, run_batch
from .codegen import CompilationCacheWarning, cache_dir
from .core import (
    STATUS_CODES,
    CompiledCase,
    compile_case,
    simulate_compiled,
    status_message,
)
from .realtime import CompiledRealTimeController

__all__ = [
    "STATUS_CODES",
    "BatchResult",
    "CompilationCacheWarning",
    "CompiledCase",
    "CompiledRealTimeController",
    "cache_dir",
    "compile_case",
    "perturb",
    "run_batch",
    "simulate_compiled",
    "status_message",
]
