"""Generation, on-disk caching and loading of the compiled simulation core.

For one *structure* of closed loop — the kernel functions of the plant, of
the controller's model, of the two chained transforms and of the reference,
the sizes n, m, r, p and whether the force loop is active — the generator
writes a small Python module that

* imports the kernel functions by module and qualified name (the very
  functions the reference path calls, never a copy of them) and wraps them
  with ``numba.njit(inline="always")``;
* fixes the sizes, the offsets of the packed parameter vector and the
  integrator tableaux (taken from scipy) as module constants;
* defines the closed-loop right-hand side, the output row, the integrators,
  the batch loop, the sampled-data loop and the real-time update as
  module-level ``@njit(cache=True)`` functions (source in
  :mod:`nonholo.compiled._template`).

The module is written once, atomically, to the cache directory
(``$NONHOLO_CACHE_DIR/compiled`` if the variable is set, else
``~/.cache/nonholo/compiled``) under a name keyed by a hash of everything it
depends on: the generator and template sources, the numba version, the
sizes, the kernels' modules and qualified names and the source of those
modules (and of the modules of any function a kernel calls).  Because the
file never changes once written, numba's own on-disk cache (in the
``__pycache__`` folder next to it) stays valid and a second process loads the
machine code instead of compiling it.

Parameter values (masses, gains, reference radius, …) are *not* part of the
key: they are passed at run time in one float64 vector, so every case with
the same structure shares one compiled module.

Kernels that cannot be imported by name (defined in ``__main__``, inside a
function, or lambdas) are compiled in memory without the disk cache, with a
:class:`CompilationCacheWarning`.

How the hot loop stays fast (about 70–100 ns per right-hand side for the
paper robot): every intermediate is a fixed-size stack array
(:func:`~nonholo.compiled._intrinsics.stack_empty`) and the kernels are
inlined, so LLVM keeps the small matrices in registers and shares sin/cos
between kernels; the helpers of the template are ``@macro`` functions that
:func:`expand_macros` inlines at the AST level (numba's nested
``inline="always"`` is much slower to compile); the sizes are constants; the
integrator stages are unrolled with literal tableau coefficients; fastmath
is limited to flags that keep NaN/inf semantics (``nsz, arcp, contract,
reassoc``) and is not used in the error control; ``error_model="numpy"``
turns a division by zero into inf/NaN (caught as a failed run) instead of
an exception.
"""

from __future__ import annotations

import ast
import copy
import hashlib
import importlib
import importlib.util
import itertools
import json
import marshal
import math
import os
import sys
import tempfile
import threading
import types
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError, NonholoWarning
from . import _intrinsics, _template

__all__ = [
    "GENERATOR_VERSION",
    "CompilationCacheWarning",
    "CoreSpec",
    "LoadedCore",
    "cache_dir",
    "core_spec",
    "generate_source",
    "load_core",
]

#: Bump when the generated code changes in a way the template hash misses.
GENERATOR_VERSION = 1

#: fastmath flags of the right-hand side and the control law.  No ``nnan`` or
#: ``ninf`` (the finiteness checks must survive) and none on error control.
FASTMATH = ("nsz", "arcp", "contract", "reassoc")

#: (prefix, kernel field names) of each role in the generated code.
ROLES = {
    "pl": ("mass_matrix", "coriolis_matrix", "gravity", "input_matrix", "constraint_matrix", "constraint_drift"),
    "cm": ("input_matrix", "constraint_matrix", "regressor"),
    "tr": ("to_chained", "chained_input", "velocity_matrix", "velocity_matrix_rate"),
    "rt": ("to_chained", "from_chained", "chained_input", "velocity_matrix", "velocity_matrix_rate"),
    "rf": ("position", "velocity", "acceleration"),                          # ReferenceKernels (q_d, q̇_d, q̈_d)
    "rc": ("chained_state", "chained_input", "chained_input_rate"),           # ChainedReferenceKernels (x_d, u_d, u̇_d)
}

METHODS = ("RK45", "DOP853", "RK23")


class CompilationCacheWarning(NonholoWarning):
    """The compiled core could not use its on-disk cache (it still runs, compiled in memory)."""


# ------------------------------------------------------------------ the spec
@dataclass(frozen=True)
class CoreSpec:
    """The structure of a closed loop, which fixes one generated module.

    Attributes
    ----------
    n, m, r, p : int
        Coordinates, constraints, inputs and inertial parameters.
    force_controllable : bool
        Whether the force loop (orthogonal split, λ_c) is active.
    lengths : tuple of int
        Lengths of the kernel parameter vectors (plant, controller model,
        transform, reference transform, reference).
    kernels : tuple of (str, callable or None)
        ``("pl_mass_matrix", f), …``: every kernel by role (None: a role the
        structure does not use, e.g. ``rc_*`` for a trajectory reference).
    label : str
        Human-readable description (model name and sizes).
    ref_chained : bool
        The reference gives x_d, u_d, u̇_d (``ChainedReferenceKernels``)
        rather than q_d, q̇_d, q̈_d (``ReferenceKernels``).
    """

    n: int
    m: int
    r: int
    p: int
    force_controllable: bool
    lengths: tuple
    kernels: tuple
    label: str = ""
    ref_chained: bool = False

    @property
    def layout(self) -> Layout:
        return Layout.of(self)


@dataclass(frozen=True)
class Layout:
    """Offsets of the packed parameter vector (``O_*``), the output row (``W_*``) and the rhs aux row (``A_*``)."""

    cfg: dict
    ncfg: int
    row: dict
    nout: int
    aux: dict
    naux: int

    @classmethod
    def of(cls, spec: CoreSpec) -> Layout:
        n, m, r, p = spec.n, spec.m, spec.r, spec.p
        ny = n - 1
        lpp, lcp, ltp, lrtp, lrp = spec.lengths
        cfg: dict = {}
        o = 0
        for name, size in (
            ("PP", lpp), ("CP", lcp), ("TP", ltp), ("RTP", lrtp), ("RP", lrp),
            ("K1", 1), ("K", ny), ("P", ny * ny), ("KE", n * n), ("GI", p * p), ("G", p * p),
            ("KL", m * m), ("LD", m), ("LDK", 1), ("LDP", 3), ("BT", p), ("IC", 1), ("FF", 1), ("STAB", 1),
        ):
            cfg[name] = (o, size)
            o += size
        row: dict = {}
        w = 0
        for name, size in (
            ("TAU", r), ("LAM", m), ("LAMD", m), ("LAMC", m), ("Y", n), ("XI", 2), ("V", 1), ("RES", m),
            ("QD", n), ("XD", n), ("DDQ", n), ("RATE", p),
        ):
            row[name] = (w, size)
            w += size
        aux: dict = {}
        a = 0
        for name, size in (("PEAK", 1), ("PE", 1), ("TAU", r), ("LAM", m), ("LAMC", m), ("Y", n), ("XI", 2), ("QD", n), ("XD", n)):
            aux[name] = (a, size)
            a += size
        return cls(cfg=cfg, ncfg=o, row=row, nout=w, aux=aux, naux=a)


def _kernels_of(obj, what: str, kind: type, fields: tuple) -> dict:
    k = getattr(obj, "kernels", None)
    if k is None or not isinstance(k, kind):
        raise InputError(
            f"the compiled backend needs the {what} ({type(obj).__name__}) to define `kernels`, a {kind.__name__} "
            "of allocation-free module-level functions (see nonholo.models.base.ModelKernels); "
            f"{type(obj).__name__} has none, so use the scipy backend (nonholo.simulate) for this case"
        )
    if not callable(getattr(obj, "kernel_parameters", None)):
        raise InputError(f"the {what} ({type(obj).__name__}) has kernels but no kernel_parameters(); the compiled backend needs both")
    out = {}
    for f in fields:
        fn = getattr(k, f)
        if not callable(fn):
            raise InputError(f"{what} kernel {f!r} of {type(obj).__name__} is not callable")
        out[f] = getattr(fn, "py_func", fn)
    return out


def _kp_length(obj, what: str) -> int:
    kp = np.asarray(obj.kernel_parameters(), dtype=float)
    if kp.ndim != 1:
        raise InputError(f"{what} kernel_parameters() must be a 1-D array, got shape {kp.shape}")
    return int(kp.size)


def core_spec(plant, model, transform, reference, force_controllable: bool) -> CoreSpec:
    """The :class:`CoreSpec` of a closed loop, or :class:`~nonholo.errors.InputError` if a part lacks kernels.

    Parameters
    ----------
    plant : KernelModel
        The true plant.
    model : KernelModel
        The controller's model (B, J and the regressor are used).
    transform : KernelTransform
        The controller's chained transform.
    reference : TrajectoryReference with ``kernels``
        The desired trajectory (e.g. :class:`~nonholo.reference.CircleReference`).
    force_controllable : bool
        Whether the force loop is active.
    """
    from ..models.base import ModelKernels
    from ..reference.base import ReferenceKernels
    from ..reference.chained import ChainedReferenceKernels
    from ..transforms.base import TransformKernels

    rtr = getattr(reference, "transform", None)
    ref_chained = isinstance(getattr(reference, "kernels", None), ChainedReferenceKernels)
    parts = {
        "pl": _kernels_of(plant, "plant model", ModelKernels, ROLES["pl"]),
        "cm": _kernels_of(model, "controller model", ModelKernels, ROLES["cm"]),
        "tr": _kernels_of(transform, "chained transform", TransformKernels, ROLES["tr"]),
        "rt": _kernels_of(rtr, "reference's chained transform", TransformKernels, ROLES["rt"]),
    }
    if ref_chained:
        parts["rc"] = _kernels_of(reference, "reference", ChainedReferenceKernels, ROLES["rc"])
        parts["rf"] = dict.fromkeys(ROLES["rf"])
    else:
        parts["rf"] = _kernels_of(reference, "reference", ReferenceKernels, ROLES["rf"])
        parts["rc"] = dict.fromkeys(ROLES["rc"])
    n, m, r, p = int(plant.n), int(plant.m), int(plant.r), int(plant.p)
    if (model.n, model.m, model.r, model.p) != (n, m, r, p):
        raise InputError(
            f"the controller model has sizes (n, m, r, p) = {(model.n, model.m, model.r, model.p)} but the plant has "
            f"{(n, m, r, p)}; the compiled core needs them equal"
        )
    if transform.n != n or rtr.n != n:
        raise InputError(f"transform sizes ({transform.n}, {rtr.n}) differ from the model's n = {n}")
    if n < 3 or p < 1 or m < 1 or r < 1:
        raise InputError(f"the compiled core needs n ≥ 3, m ≥ 1, r ≥ 1, p ≥ 1; got n={n}, m={m}, r={r}, p={p}")
    lengths = (
        _kp_length(plant, "plant"), _kp_length(model, "controller model"), _kp_length(transform, "transform"),
        _kp_length(rtr, "reference transform"), _kp_length(reference, "reference"),
    )
    kernels = tuple((f"{prefix}_{name}", parts[prefix][name]) for prefix in ROLES for name in ROLES[prefix])
    label = (f"{getattr(plant, 'name', type(plant).__name__)} n={n} m={m} r={r} p={p} force_loop={bool(force_controllable)} "
             f"reference={'chained' if ref_chained else 'trajectory'}")
    return CoreSpec(n=n, m=m, r=r, p=p, force_controllable=bool(force_controllable), lengths=lengths, kernels=kernels,
                    label=label, ref_chained=ref_chained)


# ------------------------------------------------------------------ hashing
_DIGESTS: dict = {}


def _file_digest(path: str) -> str:
    st = os.stat(path)
    k = (path, st.st_mtime_ns, st.st_size)
    d = _DIGESTS.get(k)
    if d is None:
        with open(path, "rb") as fh:
            d = hashlib.sha256(fh.read()).hexdigest()
        _DIGESTS[k] = d
    return d


def _module_digest(modname: str) -> str | None:
    mod = sys.modules.get(modname)
    if mod is None:
        try:
            mod = importlib.import_module(modname)
        except Exception:
            return None
    path = getattr(mod, "__file__", None)
    if not path or not os.path.exists(path):
        return None
    return _file_digest(path)


def import_path(func) -> tuple[str, str] | None:
    """``(module, qualname)`` by which ``func`` can be imported again, or None."""
    mod = getattr(func, "__module__", None)
    qn = getattr(func, "__qualname__", None)
    if not mod or not qn or mod == "__main__" or "<" in qn:
        return None
    try:
        obj = importlib.import_module(mod)
        for part in qn.split("."):
            obj = getattr(obj, part)
    except Exception:
        return None
    if getattr(obj, "py_func", obj) is not func:
        return None
    if _module_digest(mod) is None:
        return None
    return mod, qn


def _function_fingerprint(func, seen: set, depth: int = 0) -> list:
    """What the compiled code of ``func`` depends on: its module source and the functions it calls."""
    func = getattr(func, "py_func", func)
    if id(func) in seen or depth > 4:
        return []
    seen.add(id(func))
    path = import_path(func)
    out: list = []
    if path is not None:
        out.append(["module", path[0], path[1], _module_digest(path[0])])
    else:
        code = getattr(func, "__code__", None)
        try:
            blob = marshal.dumps(code)
        except Exception:
            blob = repr(code).encode()
        out.append(["code", getattr(func, "__qualname__", "?"), id(func), hashlib.sha256(blob).hexdigest()])
    g = getattr(func, "__globals__", {})
    code = getattr(func, "__code__", None)
    for name in getattr(code, "co_names", ()):
        obj = g.get(name)
        target = getattr(obj, "py_func", obj)
        if isinstance(target, types.FunctionType):
            out.extend(_function_fingerprint(target, seen, depth + 1))
        elif isinstance(obj, types.ModuleType) and not obj.__name__.startswith(("math", "numpy", "numba", "cmath")):
            d = _module_digest(obj.__name__)
            out.append(["dep-module", obj.__name__, d])
    return out


def _template_digest() -> str:
    h = hashlib.sha256()
    for mod in (_template, sys.modules[__name__], _intrinsics):
        h.update(_file_digest(mod.__file__).encode())
    return h.hexdigest()


def spec_key(spec: CoreSpec) -> tuple[str, bool]:
    """(hash key, persistent) of a spec; persistent is False when a kernel is not importable."""
    import numba

    real = [(role, f) for role, f in spec.kernels if f is not None]
    persistent = all(import_path(f) is not None for _, f in real)
    kern = []
    for role, f in real:
        kern.append([role, _function_fingerprint(f, set())])
    payload = {
        "generator": GENERATOR_VERSION,
        "template": _template_digest(),
        "numba": numba.__version__,
        "numpy": np.__version__,
        "python": list(sys.version_info[:2]),
        "sizes": [spec.n, spec.m, spec.r, spec.p],
        "force_controllable": spec.force_controllable,
        "ref_chained": spec.ref_chained,
        "lengths": list(spec.lengths),
        "kernels": kern,
        "fastmath": list(FASTMATH),
    }
    key = hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:32]
    return key, persistent


# -------------------------------------------------------------- generation
def _arr(a) -> str:
    a = np.asarray(a, dtype=float)
    return "np.array(" + repr(a.tolist()) + ", dtype=np.float64)"


def _tableaux() -> str:
    from scipy.integrate._ivp import dop853_coefficients as d8
    from scipy.integrate._ivp.rk import RK23, RK45

    lines = ["SAFETY = 0.9", "MIN_FACTOR = 0.2", "MAX_FACTOR = 10.0"]
    for name, cls in (("RK45", RK45), ("RK23", RK23)):
        ns = cls.n_stages
        A = np.zeros((ns, ns))
        A[:, : cls.A.shape[1]] = cls.A
        lines += [
            f"NS_{name} = {ns}",
            f"NK_{name} = {ns + 1}",
            f"NP_{name} = {cls.P.shape[1]}",
            f"ERR_ORDER_{name} = {cls.error_estimator_order}",
            f"ERR_EXP_{name} = {-1.0 / (cls.error_estimator_order + 1)!r}",
            f"A_{name} = {_arr(A)}",
            f"B_{name} = {_arr(cls.B)}",
            f"C_{name} = {_arr(cls.C)}",
            f"E_{name} = {_arr(cls.E)}",
            f"P_{name} = {_arr(cls.P)}",
        ]
    lines += [
        f"NS_DOP853 = {d8.N_STAGES}",
        f"NK_DOP853 = {d8.N_STAGES_EXTENDED}",
        "ERR_ORDER_DOP853 = 7",
        f"ERR_EXP_DOP853 = {-1.0 / 8!r}",
        f"A_DOP853 = {_arr(d8.A)}",
        f"B_DOP853 = {_arr(d8.B)}",
        f"C_DOP853 = {_arr(d8.C)}",
        f"E3_DOP853 = {_arr(d8.E3)}",
        f"E5_DOP853 = {_arr(d8.E5)}",
        f"D_DOP853 = {_arr(d8.D)}",
    ]
    return "\n".join(lines)


def _tableau(method: str):
    """(A, B, C, E-or-(E3, E5), n_stages) of scipy's implementation of ``method``."""
    from scipy.integrate._ivp import dop853_coefficients as d8
    from scipy.integrate._ivp.rk import RK23, RK45

    if method == "DOP853":
        ns = d8.N_STAGES
        return np.asarray(d8.A), np.asarray(d8.B), np.asarray(d8.C), (np.asarray(d8.E3), np.asarray(d8.E5)), ns
    cls = {"RK45": RK45, "RK23": RK23}[method]
    ns = cls.n_stages
    A = np.zeros((ns, ns))
    A[:, : cls.A.shape[1]] = cls.A
    return A, np.asarray(cls.B), np.asarray(cls.C), np.asarray(cls.E), ns


def _lincomb(coeffs, rows) -> str:
    """``c0 * K[r0, i] + c1 * K[r1, i] + …`` over the non-zero coefficients, in order."""
    terms = [f"{float(c)!r} * K[{j}, i]" for c, j in zip(coeffs, rows) if c != 0.0]
    return " + ".join(terms) if terms else "0.0"


def _stage_code(method: str) -> tuple[str, str, dict]:
    """Unrolled stage, solution and error combinations with literal coefficients (zeros skipped)."""
    A, B, C, E, ns = _tableau(method)
    ind = " " * 12
    lines = []
    for s in range(1, ns):
        lines += [
            f"{ind}if ok:",
            f"{ind}    for i in range(NZ):",
            f"{ind}        ytmp[i] = y[i] + ({_lincomb(A[s, :s], range(s))}) * h",
            f"{ind}    ok = rhs(t + {float(C[s])!r} * h, ytmp, cfg, K[{s}], aux)",
            f"{ind}    nfev += 1",
        ]
    stages = "\n".join(lines).lstrip()
    ynew = "\n".join([
        "for i in range(NZ):",
        f"{ind}    ynew[i] = y[i] + h * ({_lincomb(B, range(ns))})",
    ])
    if method == "DOP853":
        sums = {"__E3SUM__": _lincomb(E[0], range(ns + 1)), "__E5SUM__": _lincomb(E[1], range(ns + 1))}
    else:
        sums = {"__ESUM__": _lincomb(E, range(ns + 1))}
    return stages, ynew, sums


def _integrator_source(method: str) -> str:
    T = _template
    src = T.ERK_SKELETON
    if method == "DOP853":
        dense, err = T.DENSE_DOP853, T.ERR_NORM_DOP853
    else:
        dense, err = T.DENSE_RK, T.ERR_NORM_RK
    stages, ynew, sums = _stage_code(method)
    for k, v in sums.items():
        err = err.replace(k, v)
    src = src.replace("__STAGES__", stages)
    src = src.replace("__YNEW__", ynew)
    src = src.replace("__DENSE_DECL__", dense["decl"])
    src = src.replace("            __DENSE_PREPARE__\n", dense["prepare"].lstrip("\n"))
    src = src.replace("            __ERROR_NORM__\n", err.lstrip("\n"))
    src = src.replace("                    __DENSE_EVAL_REC__\n", dense["eval"].lstrip("\n").replace("__OUT__", "rec_z[ir, i]"))
    src = src.replace("                    __DENSE_EVAL_GRID__\n", dense["eval"].lstrip("\n").replace("__OUT__", "zg[i]"))
    return src.replace("__M__", method)


class _Renamer(ast.NodeTransformer):
    def __init__(self, mapping: dict, local: set, suffix: str):
        self.mapping, self.local, self.suffix = mapping, local, suffix

    def visit_Name(self, node):
        if node.id in self.mapping:
            if not isinstance(node.ctx, ast.Load):
                raise SyntaxError(f"macro parameter {node.id!r} is assigned to")
            return copy.deepcopy(self.mapping[node.id])
        if node.id in self.local:
            node.id = node.id + self.suffix
        return node


def expand_macros(source: str) -> str:
    """Inline every ``@macro`` function of ``source`` at its call statements (AST level).

    A macro is a function whose calls are statements ``f(a, b, …)``: each call
    is replaced by the body with the parameters replaced by the argument
    expressions and the macro's own variables renamed apart.  Macros must not
    ``return`` nor assign to their parameters.  This flattens the closed loop
    into a few large functions, which numba compiles far faster than nested
    ``inline="always"`` calls (whose IR copies grow quadratically).
    """
    tree = ast.parse(source)
    macros: dict = {}
    kept = []
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and any(isinstance(d, ast.Name) and d.id == "macro" for d in node.decorator_list):
            macros[node.name] = node
        else:
            kept.append(node)
    counter = itertools.count()

    def expand(stmts):
        out = []
        for st in stmts:
            call = st.value if isinstance(st, ast.Expr) else None
            if isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and call.func.id in macros:
                out.extend(inline(macros[call.func.id], call))
                continue
            for fld in ("body", "orelse", "finalbody"):
                val = getattr(st, fld, None)
                if isinstance(val, list) and val and isinstance(val[0], ast.stmt):
                    setattr(st, fld, expand(val))
            out.append(st)
        return out

    def inline(macro, call):
        fn = copy.deepcopy(macro)
        params = [a.arg for a in fn.args.args]
        if len(call.args) != len(params) or call.keywords:
            raise SyntaxError(f"macro {fn.name} takes {len(params)} positional arguments, got {len(call.args)}")
        body = fn.body
        if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
            body = body[1:]
        body = expand(body)
        for node in (n for st in body for n in ast.walk(st)):
            if isinstance(node, ast.Return):
                raise SyntaxError(f"macro {fn.name} must not return")
        local = {n.id for st in body for n in ast.walk(st) if isinstance(n, ast.Name) and not isinstance(n.ctx, ast.Load)}
        renamer = _Renamer(dict(zip(params, call.args)), local, f"_{fn.name.strip('_')}{next(counter)}")
        return [renamer.visit(st) for st in body] or [ast.Pass()]

    for node in kept:
        if isinstance(node, ast.FunctionDef):
            node.body = expand(node.body)
    tree.body = kept
    return ast.unparse(ast.fix_missing_locations(tree))


def generate_source(spec: CoreSpec, key: str, persistent: bool) -> str:
    """The text of the generated module for ``spec``."""
    lay = spec.layout
    n, m, r, p = spec.n, spec.m, spec.r, spec.p
    lines = [
        '"""nonholo compiled simulation core — generated by nonholo.compiled.codegen, do not edit.',
        "",
        f"Structure: {spec.label}",
        f"Key: {key}",
        '"""',
        "import math",
        "from importlib import import_module as _import_module",
        "",
        "import numpy as np",
        "from numba import njit, prange",
        "",
        "from nonholo.compiled._intrinsics import stack_empty",
        "",
        f"CACHE = {bool(persistent)}",
        "FASTMATH = {" + ", ".join(repr(x) for x in sorted(FASTMATH)) + "}",
        "_KJIT = dict(inline='always', fastmath=FASTMATH, error_model='numpy')",
        "",
        "",
        "def _resolve(module, qualname):",
        "    obj = _import_module(module)",
        "    for part in qualname.split('.'):",
        "        obj = getattr(obj, part)",
        "    return getattr(obj, 'py_func', obj)",
        "",
        "",
        "@njit(**_KJIT)",
        "def _absent(a, p, out):  # a role this structure does not use",
        "    pass",
        "",
        "",
        "# kernels of the model definition, imported by module and name",
    ]
    unique: dict = {}
    for role, f in spec.kernels:
        if f is None:
            lines.append(f"{role} = _absent")
            continue
        if id(f) not in unique:
            idx = len(unique)
            unique[id(f)] = f"_k{idx}"
            if persistent:
                mod, qn = import_path(f)
                lines.append(f"_k{idx} = njit(**_KJIT)(_resolve({mod!r}, {qn!r}))")
            else:
                lines.append(f"_k{idx} = njit(**_KJIT)(_KERNELS[{role!r}])")
        lines.append(f"{role} = {unique[id(f)]}")
    lines += [
        "",
        f"N = {n}",
        f"M = {m}",
        f"R = {r}",
        f"P = {p}",
        f"NY = {n - 1}",
        f"NZ = {2 * n + p}",
        f"M1 = {m + 1}",
        f"NSTATE = {2 + 2 * p}",
        f"SQRT_NZ = {math.sqrt(2 * n + p)!r}",
        f"FC = {bool(spec.force_controllable)}",
        f"REF_CHAINED = {bool(spec.ref_chained)}",
    ]
    for nm, val in zip(("LPP", "LCP", "LTP", "LRTP", "LRP"), spec.lengths):
        lines.append(f"{nm} = {val}")
    for nm, (o, _) in lay.cfg.items():
        lines.append(f"O_{nm} = {o}")
    lines.append(f"NCFG = {lay.ncfg}")
    for nm, (o, _) in lay.row.items():
        lines.append(f"W_{nm} = {o}")
    lines.append(f"NOUT = {lay.nout}")
    for nm, (o, _) in lay.aux.items():
        lines.append(f"A_{nm} = {o}")
    lines.append(f"NAUX = {lay.naux}")
    lines.append(_template.CONSTANTS)
    lines.append(_tableaux())
    lines.append(_template.CORE)
    for meth in METHODS:
        lines.append(_integrator_source(meth))
    return expand_macros("\n".join(lines)) + "\n"


# ----------------------------------------------------------------- loading
def cache_dir() -> Path:
    """Directory of the generated modules (numba's cache goes to its ``__pycache__``).

    ``$NONHOLO_CACHE_DIR/compiled`` if the variable is set, else
    ``~/.cache/nonholo/compiled`` — the layout of the package's other
    generated code (:func:`nonholo.codegen.cache_dir`, which also falls back
    to a temporary folder, with a warning, when that is not writable).
    """
    try:
        from .. import codegen as kernel_codegen
    except ImportError:  # pragma: no cover - a package without the kernel code generator
        env = os.environ.get("NONHOLO_CACHE_DIR")
        base = Path(env).expanduser() if env else Path.home() / ".cache" / "nonholo"
        return base / "compiled"
    return kernel_codegen.cache_dir("compiled")


def _write_once(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically, never touching a file that already has it.

    An existing file is left alone (its modification time is numba's cache
    stamp); a concurrent writer of the same text is harmless.
    """
    if path.exists():
        try:
            if path.read_text(encoding="utf-8") == text:
                return
        except OSError:
            pass
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        try:
            os.link(tmp, path)  # atomic and exclusive
        except FileExistsError:
            if path.read_text(encoding="utf-8") != text:
                os.replace(tmp, path)
        except OSError:
            os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


@dataclass
class LoadedCore:
    """A loaded generated module.

    Attributes
    ----------
    module : module
        The generated module (its functions are numba dispatchers).
    key : str
        Hash key of the structure.
    path : Path or None
        The module file (None when compiled in memory).
    persistent : bool
        Whether numba's on-disk cache is used.
    spec : CoreSpec
    """

    module: types.ModuleType
    key: str
    path: Path | None
    persistent: bool
    spec: CoreSpec
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)


_LOADED: dict[str, LoadedCore] = {}
_LOAD_LOCK = threading.Lock()


def load_core(spec: CoreSpec) -> LoadedCore:
    """Generate (if needed), write and import the module of ``spec``; memoised per process."""
    key, persistent = spec_key(spec)
    with _LOAD_LOCK:
        hit = _LOADED.get(key)
        if hit is not None:
            return hit
        modname = f"nonholo_core_{key}"
        path = None
        if persistent:
            directory = cache_dir()
            path = directory / f"{modname}.py"
            src = generate_source(spec, key, True)
            try:
                _write_once(path, src)
                if not os.access(directory, os.W_OK):
                    raise OSError(f"{directory} is not writable")
            except OSError as exc:
                warnings.warn(
                    f"cannot write the compiled core to {cache_dir()} ({exc}); compiling in memory without the on-disk "
                    "cache (set NONHOLO_CACHE_DIR to a writable directory)",
                    CompilationCacheWarning,
                    stacklevel=3,
                )
                persistent, path = False, None
        if persistent:
            ispec = importlib.util.spec_from_file_location(modname, path)
            module = importlib.util.module_from_spec(ispec)
            sys.modules[modname] = module
            try:
                ispec.loader.exec_module(module)
            except Exception:
                sys.modules.pop(modname, None)
                raise
        else:
            if not all(import_path(f) is not None for _, f in spec.kernels if f is not None):
                warnings.warn(
                    f"some kernels of {spec.label} cannot be imported by name (defined in __main__, in a function, or a "
                    "lambda), so the compiled core is built in memory and not cached on disk; move them to a module "
                    "to make a second process start fast",
                    CompilationCacheWarning,
                    stacklevel=3,
                )
            src = generate_source(spec, key, False)
            module = types.ModuleType(modname)
            module.__dict__["_KERNELS"] = {k: f for k, f in spec.kernels if f is not None}
            code = compile(src, f"<nonholo-compiled-{key}>", "exec")
            exec(code, module.__dict__)
        loaded = LoadedCore(module=module, key=key, path=path, persistent=persistent, spec=spec)
        _LOADED[key] = loaded
        return loaded
