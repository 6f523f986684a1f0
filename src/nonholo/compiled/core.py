"""Compiled closed-loop simulation of a :class:`~nonholo.simulation.Case`.

:func:`compile_case` turns a case into a :class:`CompiledCase` (the generated
numba module of its structure plus the packed parameter vector of its
values); :func:`simulate_compiled` runs it and returns the same
:class:`~nonholo.results.SimulationResult` as :func:`nonholo.simulate`.

The scipy path stays the reference backend.  The compiled integrators follow
scipy's ``RK45``, ``DOP853`` and ``RK23`` step by step (tableaux, RMS error
norm, safety 0.9, factors 0.2–10, initial step selection, FSAL, dense
output), so both backends agree within their tolerances; unlike
:func:`nonholo.simulate` the compiled path integrates [0, t_final] in one
pass (``SolverOptions.chunk`` only matters for the scipy path's progress
reports) and checks the divergence bound after every accepted step.
"""

from __future__ import annotations

import math
import threading
import time
import warnings
import weakref
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..results.simulation_result import SETTLING_THRESHOLD, SimulationResult, provenance
from ..simulation.case import Case
from ..simulation.options import RecordOptions, SolverOptions, ZeroOrderHold
from . import _template as T
from .codegen import METHODS, CoreSpec, Layout, LoadedCore, core_spec, load_core

__all__ = ["STATUS_CODES", "CompiledCase", "compile_case", "simulate_compiled", "status_message"]

#: Status codes of compiled runs (``BatchResult.status``) and their meaning.
STATUS_CODES = {
    T.STATUS_SUCCESS: "success",
    T.STATUS_NONFINITE: "non-finite right-hand side",
    T.STATUS_STEP_TOO_SMALL: "step size too small",
    T.STATUS_TOO_MANY_STEPS: "too many steps",
    T.STATUS_DIVERGED: "divergence bound exceeded",
    T.STATUS_CONTROLLER: "controller failed",
}

_RES = {name: i for i, name in enumerate(T.RES_FIELDS)}
_RT_CODES = {1: "q contains non-finite entries", 2: "dq contains non-finite entries", 3: "update times must increase"}


def status_message(code: int, t: float, *, bound: float = math.inf, max_steps: int = 0, detail: int = 0) -> str:
    """The message of a compiled run that ended with status ``code`` at time ``t``."""
    code = int(code)
    if code == T.STATUS_SUCCESS:
        return "integration reached t_final"
    if code == T.STATUS_NONFINITE:
        return f"non-finite right-hand side in the step from t = {t:.6g} s"
    if code == T.STATUS_STEP_TOO_SMALL:
        return f"solver stopped at t = {t:.6g} s: Required step size is less than spacing between numbers."
    if code == T.STATUS_TOO_MANY_STEPS:
        return f"solver stopped at t = {t:.6g} s: more than max_steps = {max_steps} steps"
    if code == T.STATUS_DIVERGED:
        return f"state exceeded the divergence bound {bound:g} at t = {t:.6g} s"
    if code == T.STATUS_CONTROLLER:
        return f"controller failed at t = {t:.6g} s: {_RT_CODES.get(int(detail), 'unknown error')}"
    return f"unknown status {code} at t = {t:.6g} s"


def _arg(a, shape=None) -> np.ndarray:
    """A C-contiguous, writable float64 array (one numba signature for every call; read-only arrays would add another)."""
    a = np.asarray(a, dtype=np.float64)
    if shape is not None:
        a = a.reshape(shape)
    if not (a.flags.c_contiguous and a.flags.writeable):
        a = np.array(a, dtype=np.float64, order="C")
    return a


# ----------------------------------------------------------------- packing
def compiled_force_reference(ctrl, spec, hint: str = ""):
    """:func:`force_reference_code`, refusing a λ_d the compiled force loop cannot run."""
    lam_d = force_reference_code(ctrl)
    if lam_d is None and spec.force_controllable:
        raise InputError(
            "with the force loop active the compiled backend needs λ_d to be a constant, a ConstantForce, a StepForce "
            f"or a SinusoidForce; this controller was given {ctrl._lambda_d!r}" + (f"; {hint}" if hint else "")
        )
    return lam_d


def force_reference_code(ctrl):
    """λ_d(t) of a controller as (kind, constant (m,), params (3,)), or None if it cannot be compiled.

    Kinds: 0 constant (a number or array given as ``force_reference``, or a
    :class:`~nonholo.reference.force.ConstantForce`), 1
    :class:`~nonholo.reference.force.StepForce` (before, after, t_step), 2
    :class:`~nonholo.reference.force.SinusoidForce` (mean, amplitude,
    frequency).  Other callables return None.
    """
    m = ctrl.model.m
    fn = getattr(ctrl, "_lambda_d", None)
    d = getattr(fn, "__defaults__", None)
    code = getattr(fn, "__code__", None)
    if d and len(d) == 1 and isinstance(d[0], np.ndarray) and code is not None and code.co_varnames[:2] == ("t", "_v"):
        return 0, np.asarray(d[0], dtype=float).reshape(m), np.zeros(3)
    try:
        from ..reference.force import ConstantForce, SinusoidForce, StepForce
    except ImportError:  # pragma: no cover - older package layout
        return None
    if type(fn) is ConstantForce:
        return 0, np.full(m, float(fn.value)), np.zeros(3)
    if m == 1 and type(fn) is StepForce:
        return 1, np.zeros(m), np.array([fn.before, fn.after, fn.t_step], dtype=float)
    if m == 1 and type(fn) is SinusoidForce:
        return 2, np.zeros(m), np.array([fn.mean, fn.amplitude, fn.frequency], dtype=float)
    return None


def _put(cfg: np.ndarray, layout: Layout, name: str, value) -> None:
    o, size = layout.cfg[name]
    v = np.asarray(value, dtype=float).ravel()
    if v.size != size:
        raise InputError(f"packed parameter {name} needs {size} numbers, got {v.size}")
    cfg[o : o + size] = v


def pack_parameters(spec: CoreSpec, *, plant, controller, stabilization: float = 0.0, force_reference=None) -> np.ndarray:
    """The float64 vector of every run-time value of a closed loop (layout ``O_*``).

    ``force_reference`` is the result of :func:`force_reference_code` (None: λ_d = 0).
    """
    lay = spec.layout
    cfg = np.zeros(lay.ncfg)
    g = controller.gains
    _put(cfg, lay, "PP", plant.kernel_parameters())
    _put(cfg, lay, "CP", controller.model.kernel_parameters())
    _put(cfg, lay, "TP", controller.transform.kernel_parameters())
    _put(cfg, lay, "RTP", controller.reference.transform.kernel_parameters())
    _put(cfg, lay, "RP", controller.reference.kernel_parameters())
    _put(cfg, lay, "K1", g.k1)
    _put(cfg, lay, "K", np.asarray(g.K)[0])
    _put(cfg, lay, "P", g.P)
    _put(cfg, lay, "KE", g.damping)
    gi = getattr(controller, "_Gamma_inv", None)
    _put(cfg, lay, "GI", np.linalg.inv(g.adaptation) if gi is None else gi)
    _put(cfg, lay, "G", g.adaptation)
    _put(cfg, lay, "KL", g.force_gain)
    kind, lam_d, ldp = force_reference if force_reference is not None else (0, np.zeros(spec.m), np.zeros(3))
    _put(cfg, lay, "LD", lam_d)
    _put(cfg, lay, "LDK", float(kind))
    _put(cfg, lay, "LDP", ldp)
    _put(cfg, lay, "BT", plant.parameter_vector())
    _put(cfg, lay, "IC", 1.0 if g.interconnection else 0.0)
    _put(cfg, lay, "FF", 1.0 if controller.force_feedforward else 0.0)
    _put(cfg, lay, "STAB", stabilization)
    return cfg


def _check_method(solver: SolverOptions) -> str:
    if not isinstance(solver, SolverOptions):
        raise InputError(f"solver must be a nonholo SolverOptions, got {type(solver).__name__}")
    if solver.method not in METHODS:
        raise InputError(
            f"the compiled backend integrates with {list(METHODS)} (explicit Runge–Kutta as scipy's); "
            f"method {solver.method!r} is only available in the scipy backend (nonholo.simulate)"
        )
    return solver.method


# ------------------------------------------------------------ CompiledCase
@dataclass(frozen=True)
class CompiledCase:
    """A case bound to its compiled simulation core.

    Attributes
    ----------
    case : Case
        The case (plant, controller, initial state).
    core : LoadedCore
        The generated module of the case's structure (shared by every case
        with the same kernels and sizes).
    cfg : ndarray
        Packed run-time values (kernel parameters, gains, λ_d, β) — read-only.
    z0 : ndarray, shape (2n + p,)
        Initial state (q, q̇, β̂).
    force_reference : tuple or None
        λ_d as compiled (see :func:`force_reference_code`), or None for a
        callable the core cannot evaluate (only allowed without the force
        loop; λ_d is then recorded in Python).
    compile_time_s : float
        Wall time of :func:`compile_case` (generation, loading, warm-up).
    """

    case: Case
    core: LoadedCore
    cfg: np.ndarray
    z0: np.ndarray
    force_reference: tuple | None
    compile_time_s: float = 0.0

    # ---------------------------------------------------------- basic facts
    @property
    def spec(self) -> CoreSpec:
        return self.core.spec

    @property
    def layout(self) -> Layout:
        return self.core.spec.layout

    @property
    def module(self):
        """The generated module (numba dispatchers ``rhs``, ``integrate_RK45``, …)."""
        return self.core.module

    @property
    def nz(self) -> int:
        """Length of the state z = (q, q̇, β̂)."""
        return 2 * self.spec.n + self.spec.p

    def function(self, name: str):
        """The numba dispatcher ``name`` of the generated module."""
        return getattr(self.core.module, name)

    def cache_report(self) -> dict:
        """For each compiled function used so far: ``"disk"`` (loaded from numba's cache) or ``"compiled"``."""
        out = {}
        for name, obj in vars(self.core.module).items():
            stats = getattr(obj, "stats", None)
            if stats is None or not hasattr(obj, "signatures") or not obj.signatures:
                continue
            if name.startswith("_k"):
                continue
            hits = sum(stats.cache_hits.values())
            misses = sum(stats.cache_misses.values())
            out[name] = "disk" if hits and not misses else "compiled"
        return out

    @property
    def from_cache(self) -> bool:
        """True when every compiled function used so far came from numba's on-disk cache."""
        rep = self.cache_report()
        return bool(rep) and all(v == "disk" for v in rep.values())

    # ------------------------------------------------------------- helpers
    def with_values(self, **kw) -> np.ndarray:
        """A copy of :attr:`cfg` with some packed blocks replaced (``PP=…, K1=…``, see Layout)."""
        cfg = self.cfg.copy()
        for k, v in kw.items():
            if k not in self.layout.cfg:
                raise InputError(f"unknown packed block {k!r}; valid blocks are {sorted(self.layout.cfg)}")
            _put(cfg, self.layout, k, v)
        return cfg

    def state(self, q=None, dq=None, beta_hat=None) -> np.ndarray:
        """z = (q, q̇, β̂), defaults from the case."""
        n, p = self.spec.n, self.spec.p
        z = self.z0.copy()
        if q is not None:
            z[:n] = np.asarray(q, dtype=float).reshape(n)
        if dq is not None:
            z[n : 2 * n] = np.asarray(dq, dtype=float).reshape(n)
        if beta_hat is not None:
            z[2 * n :] = np.asarray(beta_hat, dtype=float).reshape(p)
        return z

    def rhs(self, t: float, z, cfg=None) -> np.ndarray:
        """ż = (q̇, q̈, dβ̂/dt) of the compiled closed loop at (t, z)."""
        ts = np.array([float(t)])
        Z = _arg(z, (1, self.nz))
        DZ = np.empty_like(Z)
        AUX = np.empty((1, self.layout.naux))
        self.module.rhs_many(ts, Z, _arg(self.cfg if cfg is None else cfg), DZ, AUX)
        return DZ[0]

    def evaluate(self, ts, Z, cfg=None, tau=None) -> dict:
        """Every recorded quantity at the instants ``ts`` (N,) and states ``Z`` (N, 2n + p).

        Returns a dict of arrays ``tau, lam, lam_desired, lam_command, y, xi,
        V, constraint_residual, q_desired, x_desired, ddq, beta_rate``, each
        with a leading axis of length N.  With ``tau`` (N, r) the plant is
        driven by that input (as a sampled-data record) instead of the law.
        """
        ts = _arg(np.atleast_1d(np.asarray(ts, dtype=float)))
        Z = _arg(Z, (len(ts), self.nz))
        out = np.zeros((len(ts), self.layout.nout))
        use_tau = tau is not None
        TAU = _arg(tau, (len(ts), self.spec.r)) if use_tau else np.zeros((len(ts), self.spec.r))
        self.module.outputs_many(ts, Z, _arg(self.cfg if cfg is None else cfg), TAU, use_tau, out)
        names = {"TAU": "tau", "LAM": "lam", "LAMD": "lam_desired", "LAMC": "lam_command", "Y": "y", "XI": "xi", "V": "V",
                 "RES": "constraint_residual", "QD": "q_desired", "XD": "x_desired", "DDQ": "ddq", "RATE": "beta_rate"}
        res = {}
        for key, (o, s) in self.layout.row.items():
            res[names[key]] = out[:, o] if key == "V" else out[:, o : o + s]
        if self.force_reference is None:
            ctrl = self.case.controller
            res["lam_desired"] = np.array([ctrl.lambda_desired(t) for t in ts]).reshape(len(ts), self.spec.m)
        return res

    def warm(self, *names: str) -> None:
        """Compile (or load from the disk cache) the named parts now.

        Names: ``"RK45"``, ``"DOP853"``, ``"RK23"`` (single-run integrators),
        ``"batch_RK45"`` …, ``"outputs"``, ``"zoh"``, ``"realtime"``.
        """
        nz = self.nz
        z = self.z0.copy()
        cfg = self.cfg.copy()
        res = np.zeros(len(T.RES_FIELDS))
        empty = np.zeros(0)
        for name in names:
            if name in METHODS:
                self.module.__dict__[f"integrate_{name}"](
                    1e-3, z, cfg, 1e-3, 1e-6, math.inf, 1e-3, 10, 1e6, SETTLING_THRESHOLD, empty,
                    np.zeros((0, nz)), empty, res, np.zeros(nz),
                )
            elif name.startswith("batch_") and name[6:] in METHODS:
                self.module.__dict__[name](
                    1e-3, z.reshape(1, nz).copy(), cfg.reshape(1, -1).copy(), 1e-3, 1e-6, math.inf, 1e-3, 10, 1e6,
                    SETTLING_THRESHOLD, empty, np.zeros((1, 0, nz)), empty, np.zeros((1, len(T.RES_FIELDS))), np.zeros((1, nz)),
                )
            elif name == "outputs":
                self.evaluate(np.zeros(1), z.reshape(1, nz))
            elif name == "zoh":
                self.module.zoh(1, 1e-3, 1, 1, 1e6, z, cfg, np.zeros(2), np.zeros((2, nz)), np.zeros((2, self.spec.r)),
                                np.zeros((2, self.spec.m)), res)
            elif name == "realtime":
                n = self.spec.n
                st = np.zeros(2 + 2 * self.spec.p)
                st[2 + self.spec.p :] = z[2 * n :]
                self.module.rt_update(0.0, z[:n].copy(), z[n : 2 * n].copy(), np.zeros(self.spec.m), False, st, cfg,
                                      np.zeros(self.spec.r), np.zeros(self.spec.m))
            else:
                raise InputError(f"unknown part {name!r} to warm up")


_COMPILED: dict = {}
_COMPILED_LOCK = threading.Lock()


def _consistency_check(cc: CompiledCase) -> None:
    """Refuse a case whose Python methods disagree with its kernels (e.g. an overridden method)."""
    from ..simulation.simulate import closed_loop_step

    case = cc.case
    ctrl = case.controller
    n = cc.spec.n
    z_a = cc.z0.copy()
    s = case.reference.sample(0.37)
    z_b = cc.state(q=s.q + 0.05 * np.arange(1, n + 1) / n, dq=1.1 * s.dq + 0.02, beta_hat=1.05 * ctrl.initial_estimates)
    ts = np.array([0.0, 0.37])
    Z = np.vstack([z_a, z_b])
    got = cc.evaluate(ts, Z)
    for i in range(2):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                tau, ddq, lam, rate, _, _ = closed_loop_step(case, ts[i], Z[i, :n], Z[i, n : 2 * n], Z[i, 2 * n :], 0.0)
        except Exception:  # the reference path cannot evaluate this point; nothing to compare
            continue
        for label, a, b in (("τ", got["tau"][i], tau), ("q̈", got["ddq"][i], ddq), ("λ", got["lam"][i], lam), ("dβ̂/dt", got["beta_rate"][i], rate)):
            if not np.all(np.isfinite(b)):  # the reference cannot evaluate this point either
                continue
            scale = max(1.0, float(np.abs(b).max(initial=0.0)))
            if not np.all(np.isfinite(a)) or float(np.abs(a - b).max(initial=0.0)) > 1e-7 * scale:
                raise InputError(
                    f"the compiled core disagrees with the reference path for case {case.name!r} ({cc.spec.label}): "
                    f"{label} = {np.asarray(a).tolist()} from the kernels but {np.asarray(b).tolist()} from the Python "
                    "methods at t = {:.3g} s; a model, transform or reference whose methods are not computed by its "
                    "kernels (an overridden method?) cannot be compiled; use nonholo.simulate".format(ts[i])
                )


def compile_case(case: Case, *, warm=("RK45",), check: bool = True, stabilization: float = 0.0) -> CompiledCase:
    """Bind a case to its compiled simulation core.

    The core is generated from the kernels of the case's plant, controller
    model, transforms and reference (``ModelKernels``, ``TransformKernels``,
    ``ReferenceKernels``) and loaded from the on-disk cache when a process
    has compiled the same structure before.  Results are memoised per case
    object, so calling this again is free.

    Parameters
    ----------
    case : Case
        E.g. :func:`nonholo.paper_case`.
    warm : tuple of str
        Parts to compile (or load) now rather than on first use; see
        :meth:`CompiledCase.warm`.
    check : bool
        Compare the compiled closed loop with ``closed_loop_step`` at two
        states and refuse a case whose Python methods disagree with its
        kernels.
    stabilization : float
        Baumgarte gain α baked into :attr:`CompiledCase.cfg` (the simulate
        functions override it from their SolverOptions).

    Returns
    -------
    CompiledCase

    Raises
    ------
    InputError
        If the case is not a Case, if its model, transform or reference has
        no kernels, if λ_d is time-varying with the force loop active, or if
        the check fails.
    """
    if isinstance(case, CompiledCase):
        return case
    if not isinstance(case, Case):
        raise InputError(f"compile_case expects a nonholo Case (e.g. nonholo.paper_case()), got {type(case).__name__}")
    key = (id(case), float(stabilization))
    with _COMPILED_LOCK:
        hit = _COMPILED.get(key)
        if hit is not None and hit[0]() is case:
            cc = hit[1]
            if warm:
                cc.warm(*warm)
            return cc
    t0 = time.perf_counter()
    ctrl = case.controller
    spec = core_spec(case.plant, ctrl.model, ctrl.transform, ctrl.reference, ctrl.force_controllable)
    lam_d = compiled_force_reference(ctrl, spec, "use nonholo.simulate")
    core = load_core(spec)
    cfg = pack_parameters(spec, plant=case.plant, controller=ctrl, stabilization=stabilization, force_reference=lam_d)
    cfg.setflags(write=False)
    z0 = np.concatenate((case.initial.q, case.initial.dq, ctrl.initial_estimates)).astype(float)
    z0.setflags(write=False)
    cc = CompiledCase(case=case, core=core, cfg=cfg, z0=z0, force_reference=lam_d)
    if check:
        _consistency_check(cc)
    if warm:
        cc.warm(*warm)
    object.__setattr__(cc, "compile_time_s", time.perf_counter() - t0)
    with _COMPILED_LOCK:
        try:
            ref = weakref.ref(case, lambda _r, _k=key, _d=_COMPILED: _d.pop(_k, None))
        except TypeError:  # not weak-referenceable: do not memoise
            return cc
        _COMPILED[key] = (ref, cc)
    return cc


# --------------------------------------------------------------- simulate
def _validate_t_final(case, t_final) -> float:
    from ..simulation.simulate import _validate

    _validate(case, t_final)
    return float(t_final)


def simulate_compiled(
    case,
    t_final: float | None = None,
    *,
    solver: SolverOptions = SolverOptions(),
    sampling: ZeroOrderHold | None = None,
    record: RecordOptions = RecordOptions(),
    force_sensor=None,
    progress=None,
    max_steps: int = 10_000_000,
) -> SimulationResult:
    """Simulate the closed loop of ``case`` on [0, t_final] with the compiled core.

    The same contract as :func:`nonholo.simulate`: continuous-time control
    with an adaptive integrator (``solver.method`` one of RK45, DOP853,
    RK23, scipy's error control), or sampled-data control through the
    real-time law (``sampling``), recorded every ``record.interval`` s.

    Parameters
    ----------
    case : Case or CompiledCase
        The case (compiled on first use, see :func:`compile_case`).
    t_final : float, optional
        Horizon, s; defaults to ``case.t_final``.
    solver : SolverOptions
        Method, tolerances, max_step and Baumgarte gain.
    sampling : ZeroOrderHold, optional
        Sampled-data control at a fixed rate (RK4 substeps, τ held, the
        adaptive law integrated by the trapezoidal rule between samples,
        λ measured at the previous sample).
    record : RecordOptions
        Output sampling and divergence bound.
    force_sensor : None
        Only an ideal force sensor is compiled; a ``ForceSensor`` with bias
        or noise is refused (use :func:`nonholo.simulate`).
    progress : callable (t, t_final) -> None, optional
        Called once, when the run has finished (the compiled run is not
        interrupted for progress reports).
    max_steps : int
        Step limit of the adaptive integrator.

    Returns
    -------
    SimulationResult
        Same fields as the scipy backend's; ``stats`` has ``nfev``,
        ``steps``, ``rejected``, ``backend = "numba"`` and the wall times.
    """
    cc = compile_case(case, warm=())
    case = cc.case
    t_final = _validate_t_final(case, case.t_final if t_final is None else t_final)
    if not isinstance(record, RecordOptions):
        raise InputError(f"record must be a nonholo RecordOptions, got {type(record).__name__}")
    if sampling is not None and not isinstance(sampling, ZeroOrderHold):
        raise InputError(f"sampling must be a nonholo ZeroOrderHold or None, got {type(sampling).__name__}")
    if not isinstance(solver, SolverOptions):
        raise InputError(f"solver must be a nonholo SolverOptions, got {type(solver).__name__}")
    if int(max_steps) < 1:
        raise InputError(f"max_steps={max_steps!r} must be a positive integer")
    if force_sensor is not None and (getattr(force_sensor, "bias", 0.0) != 0.0 or getattr(force_sensor, "noise_std", 0.0) != 0.0):
        raise InputError(
            "the compiled backend models an ideal force sensor only; a ForceSensor with bias or noise needs the scipy "
            "backend (nonholo.simulate)"
        )
    cfg = cc.with_values(STAB=solver.stabilization)
    nz, r = cc.nz, cc.spec.r
    res = np.zeros(len(T.RES_FIELDS))
    t0 = time.perf_counter()
    if sampling is None:
        method = _check_method(solver)
        n_rec = int(round(t_final / record.interval))
        grid = np.linspace(0.0, t_final, n_rec + 1) if n_rec >= 1 else np.array([0.0, t_final])
        rec_z = np.empty((len(grid), nz))
        zf = np.empty(nz)
        fn = cc.function(f"integrate_{method}")
        fn(t_final, _arg(cc.z0), cfg, float(solver.rtol), float(solver.atol), float(solver.max_step), 0.0, int(max_steps),
           float(record.divergence_bound), SETTLING_THRESHOLD, grid, rec_z, np.zeros(0), res, zf)
        wall = time.perf_counter() - t0
        nrec = int(res[_RES["records"]])
        ts, states = grid[:nrec], rec_z[:nrec]
        applied = None
        stats = {"nfev": int(res[_RES["nfev"]]), "steps": int(res[_RES["steps"]]), "rejected": int(res[_RES["rejected"]]),
                 "method": method, "rtol": solver.rtol, "atol": solver.atol}
    else:
        h = 1.0 / sampling.rate
        n_steps = int(round(t_final / h))
        if abs(n_steps * h - t_final) > 1e-9 * max(1.0, t_final):
            raise InputError(f"t_final={t_final} is not a whole number of control periods 1/{sampling.rate} s")
        rec_every = max(1, int(round(record.interval / h)))
        size = n_steps // rec_every + 2
        rec_t = np.empty(size)
        rec_z = np.empty((size, nz))
        rec_tau = np.empty((size, r))
        rec_lamc = np.empty((size, cc.spec.m))
        _warn_sampled_force_loop(case)
        cc.function("zoh")(n_steps, h, int(sampling.substeps), rec_every, float(record.divergence_bound), _arg(cc.z0), cfg,
                           rec_t, rec_z, rec_tau, rec_lamc, res)
        wall = time.perf_counter() - t0
        nrec = int(res[_RES["records"]])
        ts, states, applied = rec_t[:nrec], rec_z[:nrec], {"tau": rec_tau[:nrec], "lam_command": rec_lamc[:nrec]}
        stats = {"method": "RK4-ZOH", "control_rate_hz": sampling.rate, "substeps": int(sampling.substeps),
                 "nfev": 4 * int(sampling.substeps) * nrec * rec_every}
    code = int(res[_RES["status"]])
    status = "success" if code == T.STATUS_SUCCESS else "failed"
    message = status_message(code, float(res[_RES["t_end"]]), bound=record.divergence_bound, max_steps=int(max_steps),
                             detail=int(res[_RES["detail"]]))
    stats.update(backend="numba", wall_time_s=wall, status_code=code)
    t1 = time.perf_counter()
    result = _build_result(cc, ts, states, applied, cfg, status, message, stats, solver, sampling, t_final)
    result.stats["record_time_s"] = time.perf_counter() - t1
    if force_sensor is not None:
        import dataclasses

        result.provenance["force_sensor"] = dataclasses.asdict(force_sensor)
    if progress is not None:
        progress(float(ts[-1]) if len(ts) else 0.0, t_final)
    return result


def _warn_sampled_force_loop(case) -> None:
    """The reference backend's warning for a sampled force loop with ρ(K_λ) ≥ 1 (if it has one)."""
    try:
        from ..simulation.simulate import _check_sampled_force_loop
    except ImportError:  # pragma: no cover - older reference backend
        return
    _check_sampled_force_loop(case)


def _build_result(cc, ts, states, applied, cfg, status, message, stats, solver, sampling, t_final) -> SimulationResult:
    from ..simulation.simulate import _case_summary

    case = cc.case
    plant = case.plant
    n = plant.n
    N = len(ts)
    if N:
        out = cc.evaluate(ts, states, cfg=cfg, tau=None if applied is None else applied["tau"])
        if applied is not None:  # what the sampled controller really commanded
            out["lam_command"] = applied["lam_command"].copy()
    else:
        out = {k: np.zeros((0, s)) for k, s in (("tau", plant.r), ("lam", plant.m), ("lam_desired", plant.m), ("lam_command", plant.m),
                                                ("y", n), ("xi", 2), ("constraint_residual", plant.m), ("q_desired", n), ("x_desired", n))}
        out["V"] = np.zeros(0)
    if N and not np.all(np.isfinite(states)):
        status = "failed"
    stats = dict(stats)
    stats["samples"] = N
    prov = provenance(case, t_final=t_final, solver=solver, sampling=sampling)
    prov.setdefault("force_sensor", None)
    prov["backend"] = "numba"
    prov["compiled_core"] = cc.core.key
    return SimulationResult(
        t=np.asarray(ts, dtype=float).copy(), q=states[:, :n].copy(), dq=states[:, n : 2 * n].copy(), lam=out["lam"],
        lam_desired=out["lam_desired"], lam_command=out["lam_command"], tau=out["tau"], beta_hat=states[:, 2 * n :].copy(),
        y=out["y"], xi=out["xi"], V=np.asarray(out["V"]).reshape(N), constraint_residual=out["constraint_residual"],
        q_desired=out["q_desired"], x_desired=out["x_desired"], status=status, message=message, stats=stats, provenance=prov,
        case_summary=_case_summary(case),
        names={"q": plant.coordinate_names, "tau": plant.input_names, "beta": plant.parameter_names},
    )
