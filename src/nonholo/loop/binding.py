"""The binding ``k`` of the loop kernels: the structure's constants (sizes, flags, offsets, tableaus) and kernels.

:func:`loop_constants` and :func:`erk_constants` are the names every loop kernel reads from ``k``;
:class:`PythonBinding` binds them (and the stage kernels by role) for the Python path, and
:mod:`nonholo.compiled.codegen` binds the same names in the generated module.
"""

from __future__ import annotations

import types

import numpy as np

from ..errors import InputError
from ..status import RunStatus
from .block_states import block_offsets
from .hooks import HOOKS, hook_flag, hook_function
from .structure import RESULT_FIELDS, LoopStructure, electric_sizes, prediction_sizes, python_kernel

__all__ = ["loop_constants", "erk_constants", "PythonBinding", "check_sizes"]


def loop_constants(st: LoopStructure) -> dict:
    """Every size, flag and offset the loop kernels read from the binding (``N``, ``O_K1``, ``S_DIVERGED``, …)."""
    lay = st.layout
    n, m, r, p = st.n, st.m, st.r, st.p
    c = {
        "N": n,
        "M": m,
        "R": r,
        "P": p,
        "PM": p - 2 * r if st.friction else p,
        "FA": bool(st.friction),
        "NFR": 2 * r,
        "NY": n - 1,
        "M1": m + 1,
        "NPHI": 2 * p,
        "S_BETA": 2 + p,  # β̂ in the real-time state (has_last, t_last, rate (p), β̂ (p), …)
        **electric_sizes(st),
        "EL": bool(st.electric),
        "FC": bool(st.force_loop),
        "SG": bool(st.safeguards),
        "KT": bool(st.known_terms),
        "PR": bool(st.prediction),
        "REF_CHAINED": bool(st.ref_chained),
        "NCFG": lay.ncfg,
        "NOUT": lay.nout,
        "NAUX": lay.naux,
        "NRES": len(RESULT_FIELDS),
    }
    c.update(prediction_sizes(st, c["NSTATE"]))
    c.update(block_offsets(st.blocks, c["NZ"], c["NSTATE"]))  # the blocks' states follow the loop's own
    for name, size in st.lengths:
        c["L" + name] = size
    for prefix, table in (("O_", lay.cfg), ("W_", lay.row), ("A_", lay.aux)):
        for name, (o, _) in table.items():
            c[prefix + name] = o
    for i, name in enumerate(RESULT_FIELDS):
        c["RES_" + name.upper()] = i
    for status in RunStatus:
        c["S_" + status.name] = status.code
    c["S_CONTROLLER"] = RunStatus.CONTROLLER_FAILED.code
    for hook in HOOKS:
        c[hook_flag(hook)] = any(h == hook for b in st.blocks for h, _ in b.kernels)
    for b in st.blocks:
        for pname, size in b.parameters:
            c[f"{b.name}__O_{pname}"] = lay.cfg[f"{b.name}.{pname}"][0]
            c[f"{b.name}__L_{pname}"] = int(size)
        for rec, size in b.records:
            c[f"{b.name}__W_{rec}"] = lay.row[f"{b.name}.{rec}"][0]
            c[f"{b.name}__L_{rec}"] = int(size)
    return c


def erk_constants(method: str) -> dict:
    """The tableau of scipy's ``method`` (RK45, RK23 or DOP853) as the ``ERK_*`` names of :mod:`nonholo.loop.integrate`."""
    from scipy.integrate._ivp import dop853_coefficients as d8
    from scipy.integrate._ivp.rk import RK23, RK45

    common = {"ERK_SAFETY": 0.9, "ERK_MIN_FACTOR": 0.2, "ERK_MAX_FACTOR": 10.0}
    if method == "DOP853":
        ns = d8.N_STAGES
        return {
            **common,
            "ERK_DOP853": True,
            "ERK_NS": ns,
            "ERK_NK": d8.N_STAGES_EXTENDED,
            "ERK_ORDER": 7,
            "ERK_EXP": -1.0 / 8,
            "ERK_A": np.asarray(d8.A, float),
            "ERK_B": np.asarray(d8.B, float),
            "ERK_C": np.asarray(d8.C, float),
            "ERK_E": np.zeros(ns + 1),
            "ERK_E3": np.asarray(d8.E3, float),
            "ERK_E5": np.asarray(d8.E5, float),
            "ERK_D": np.asarray(d8.D, float),
            "ERK_P": np.zeros((1, 1)),
            "ERK_NP": 1,
            "ERK_NQ": 7,
        }
    if method not in ("RK45", "RK23"):
        raise InputError(f"no explicit Runge–Kutta tableau for method {method!r}; expected RK45, RK23 or DOP853")
    cls = {"RK45": RK45, "RK23": RK23}[method]
    ns = cls.n_stages
    A = np.zeros((ns, ns))
    A[:, : cls.A.shape[1]] = cls.A
    return {
        **common,
        "ERK_DOP853": False,
        "ERK_NS": ns,
        "ERK_NK": ns + 1,
        "ERK_ORDER": cls.error_estimator_order,
        "ERK_EXP": -1.0 / (cls.error_estimator_order + 1),
        "ERK_A": A,
        "ERK_B": np.asarray(cls.B, float),
        "ERK_C": np.asarray(cls.C, float),
        "ERK_E": np.asarray(cls.E, float),
        "ERK_E3": np.zeros(ns + 1),
        "ERK_E5": np.zeros(ns + 1),
        "ERK_D": np.zeros((4, ns + 1)),
        "ERK_P": np.asarray(cls.P, float),
        "ERK_NP": cls.P.shape[1],
        "ERK_NQ": cls.P.shape[1],
    }


class PythonBinding(types.SimpleNamespace):
    """The binding ``k`` of the Python path: sizes, offsets and the stages' kernels as plain Python functions."""

    @classmethod
    def of(cls, st: LoopStructure, method: str | None = None) -> PythonBinding:
        values = loop_constants(st)
        for name, fn in st.kernels:
            values[name] = python_kernel(fn) if fn is not None else _absent
        if method is not None:
            values.update(erk_constants(method))
        k = cls(**values)
        for hook in HOOKS:
            setattr(k, hook_function(hook), _hook_dispatcher(k, st.blocks, hook))
        return k


def _hook_dispatcher(k, blocks, hook: str):
    """The Python path's ``k.hk_<hook>``: every block's kernel at ``hook`` with the block's own binding, in order."""
    calls = []
    for b in blocks:
        local = {name: getattr(k, full) for name, full in b.local_names().items()}
        for h, fn in b.kernels:
            if h == hook:
                calls.append((python_kernel(fn), types.SimpleNamespace(**{**vars(k), **local})))
    if not calls:
        return _absent

    def dispatch(*args):
        for fn, kb in calls:
            fn(kb, *args)

    return dispatch


def _absent(*args):  # a role this structure does not use
    raise InputError("a kernel of an unused role was called")


def check_sizes(n: int, m: int, r: int, p: int) -> None:
    """The loop needs n ≥ 3, m ≥ 1, r ≥ 1, p ≥ 1."""
    if n < 3 or p < 1 or m < 1 or r < 1:
        raise InputError(f"the closed loop needs n ≥ 3, m ≥ 1, r ≥ 1, p ≥ 1; got n={n}, m={m}, r={r}, p={p}")
    if not all(isinstance(v, int) for v in (n, m, r, p)):
        raise InputError("model sizes must be integers")
