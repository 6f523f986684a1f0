"""Compiled closed-loop simulation of a :class:`~nonholo.simulation.Case`.

:func:`compile_case` binds a case to the compiled module of its loop
structure (:mod:`nonholo.compiled.codegen`) and packs its values;
:func:`simulate_compiled` runs it with the compiled integrators (scipy's
RK45, DOP853 and RK23 step for step) or the compiled sampled-data loop and
returns the same :class:`~nonholo.results.SimulationResult` as the scipy
backend, built by the same recorder kernel.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..loop.assemble import loop_structure, pack_parameters
from ..loop.binding import loop_constants
from ..loop.structure import Layout, LoopStructure
from ..results.simulation_result import SETTLING_THRESHOLD
from ..sensors import ForceSensor
from ..simulation.case import Case, initial_vector
from ..simulation.executor import RESULT_INDEX, split_records
from ..simulation.options import ProgressOptions, RecordOptions, SolverOptions, ZeroOrderHold
from ..simulation.records import build_result
from ..simulation.scipy_backend import finite_horizon, record_grid, run_sampled
from ..status import RunStatus
from .child import compile_in_child, compile_lock, in_disk_cache, spare_core
from .codegen import METHODS, LoadedCore, load_core
from .values import with_values

__all__ = ["CompiledCase", "compile_case", "simulate_compiled", "arg", "check_method"]


def arg(a, shape=None) -> np.ndarray:
    """A C-contiguous, writable float64 array (one numba signature for every call)."""
    a = np.asarray(a, dtype=np.float64)
    if shape is not None:
        a = a.reshape(shape)
    if not (a.flags.c_contiguous and a.flags.writeable):
        a = np.array(a, dtype=np.float64, order="C")
    return a


def check_method(solver: SolverOptions) -> str:
    """The compiled integrator of ``solver.method``, or InputError for a method only scipy has."""
    if not isinstance(solver, SolverOptions):
        raise InputError(f"solver must be a nonholo SolverOptions, got {type(solver).__name__}")
    if solver.method not in METHODS:
        raise InputError(
            f"the compiled backend integrates with {list(METHODS)} (explicit Runge–Kutta as scipy's); "
            f"method {solver.method!r} is only available in the scipy backend (backend='scipy')"
        )
    return solver.method


@dataclass(frozen=True)
class CompiledCase:
    """A case bound to its compiled simulation core; also an executor of the scipy backend.

    Attributes
    ----------
    case : Case
    core : LoadedCore
        The generated module of the case's structure (shared by every case with the same kernels and sizes).
    cfg : ndarray
        Packed run-time values (stage parameters, gains, β of the plant) — read-only.
    z0 : ndarray, shape (NZ,)
        Initial state (q, q̇, β̂) (NZ = 2n + p), continued for an electric drive by (i, i_f, β̂_e)
        (NZ = 2n + p + 5r; :func:`nonholo.simulation.case.initial_vector`).
    force_sensor : ForceSensor
        The force sensor stage packed into cfg.
    compile_time_s : float
        Wall time of :func:`compile_case` (generation, loading, warm-up).
    """

    case: Case
    core: LoadedCore
    cfg: np.ndarray
    z0: np.ndarray
    force_sensor: ForceSensor
    compile_time_s: float = 0.0
    execution: str = "compiled"

    @property
    def structure(self) -> LoopStructure:
        return self.core.structure

    @property
    def layout(self) -> Layout:
        return self.core.structure.layout

    @property
    def module(self):
        """The generated module (numba dispatchers ``rhs``, ``integrate_RK45``, …)."""
        return self.core.module

    @property
    def nz(self) -> int:
        """Length of the state z: 2n + p for (q, q̇, β̂), 2n + p + 5r with an electric drive."""
        return int(self.z0.shape[0])

    def function(self, name: str):
        """The numba dispatcher ``name`` of the generated module."""
        return getattr(self.core.module, name)

    def cache_report(self) -> dict:
        """For each compiled function used so far: ``"disk"`` (loaded from numba's cache) or ``"compiled"``."""
        out = {}
        for name, obj in vars(self.core.module).items():
            stats = getattr(obj, "stats", None)
            if stats is None or not getattr(obj, "signatures", None) or name.startswith("_k"):
                continue
            hits, misses = sum(stats.cache_hits.values()), sum(stats.cache_misses.values())
            out[name] = "disk" if hits and not misses else "compiled"
        return out

    @property
    def from_cache(self) -> bool:
        """True when every compiled function used so far came from numba's on-disk cache."""
        rep = self.cache_report()
        return bool(rep) and all(v == "disk" for v in rep.values())

    def with_values(self, values: Mapping | None = None, /, **blocks) -> np.ndarray:
        """A copy of :attr:`cfg` with some packed values replaced, by option name.

        ``values`` maps option names (:data:`nonholo.compiled.values.VALUE_NAMES`: ``{"gains.k1": 0.3,
        "conditions.torque_limit": [0.2, 0.2]}``) or a block's ``<block>.<parameter>`` to their packed values.
        The old codes as keywords (``K1=…, PP=…``) still work, with a DeprecationWarning.

        The plant's kernel parameters (``plant.kernel_parameters``) and its β (``plant.beta``, used by V)
        describe one plant: give both (``plant.kernel_parameters()``, ``plant.parameter_vector()``) or neither.
        """
        return with_values(self.cfg, self.layout.cfg, values, blocks)

    def state(self, q=None, dq=None, beta_hat=None) -> np.ndarray:
        """z with the given q, q̇, β̂ (the rest, and the electric states, from the case's z0)."""
        n, p = self.structure.n, self.structure.p
        z = self.z0.copy()
        for sl, v, size in ((slice(0, n), q, n), (slice(n, 2 * n), dq, n), (slice(2 * n, 2 * n + p), beta_hat, p)):
            if v is not None:
                z[sl] = np.asarray(v, dtype=float).reshape(size)
        return z

    # ------------------------------------------------------------ executor
    def derivative(self, t: float, z, dz, aux) -> bool:
        """ż at (t, z) into dz (the scipy backend's right-hand side); False when not finite."""
        return bool(self.core.module.rhs(float(t), z, self._cfg_arg, dz, aux))

    @property
    def _cfg_arg(self) -> np.ndarray:
        return self.__dict__["_cfg_writable"]

    def rhs(self, t: float, z, cfg=None) -> np.ndarray:
        """ż = (q̇, q̈, dβ̂/dt) of the compiled closed loop at (t, z)."""
        dz = np.empty(self.nz)
        aux = np.empty(self.layout.naux)
        self.core.module.rhs(float(t), arg(z, (self.nz,)), arg(self.cfg if cfg is None else cfg), dz, aux)
        return dz

    def outputs(self, ts, Z, tau=None, cfg=None) -> dict:
        """Every recorded quantity at the instants ``ts`` (N,) and states ``Z`` (N, 2n + p) (the recorder kernel).

        With ``tau`` (N, r) the plant is driven by that input (a sampled-data record) instead of the law.
        """
        ts = arg(np.atleast_1d(np.asarray(ts, dtype=float)))
        Z = arg(Z, (len(ts), self.nz))
        out = np.zeros((len(ts), self.layout.nout))
        cfg = arg(self.cfg if cfg is None else cfg)
        if tau is None:
            self.core.module.outputs_many(ts, Z, cfg, out)
        else:
            self.core.module.held_outputs_many(ts, Z, cfg, arg(tau, (len(ts), self.structure.r)), out)
        return split_records(self.structure, out)

    #: The former name of :meth:`outputs`.
    evaluate = outputs

    def zoh(self, n_steps, h, substeps, rec_every, bound, thr, lag, phase, z0, buf, rec_t, rec_z, rec_tau, rec_lamc, res, zf) -> int:
        """The sampled-data loop (see :func:`nonholo.loop.sampled.zoh`)."""
        return int(
            self.core.module.zoh(
                int(n_steps),
                float(h),
                int(substeps),
                int(rec_every),
                float(bound),
                float(thr),
                int(lag),
                float(phase),
                arg(z0),
                self._cfg_arg,
                buf,
                rec_t,
                rec_z,
                rec_tau,
                rec_lamc,
                res,
                zf,
            )
        )

    def warm(self, *names: str, parallel: bool = True) -> int:
        """Compile (or load from the disk cache) the named parts now: RK45, DOP853, RK23, batch_RK45, …, outputs, held_outputs, zoh, realtime.

        With a cold cache and more than one part to compile, the parts after the first are compiled in a child
        process (:mod:`nonholo.compiled.child`) while this one compiles the first, and then read from the
        cache: on two cores that hides the recorder's compilation behind the integrator's (``parallel=False``
        compiles everything here).  A process that compiled the integrator itself can differ from one that read
        it from the cache in the last bit of a result (1e-15 m after a 5 s run: the kernels it calls resolve to this
        process's own compilation); :mod:`nonholo.studies.sweep` therefore runs its chunks from cached code only.
        Processes warming the same cold core at once take turns (:func:`~nonholo.compiled.child.compile_lock`):
        the one that waited reads what the other compiled instead of compiling it again.
        Returns how many of the calls were not in the disk cache when asked (a wait for another process compiling them counts).
        """
        # parts this process already holds need nothing: no look into the cache folder, no warm-up call
        calls = [call for name in names for call in self._warm_calls(name) if not self.function(call[0]).signatures]
        cold = self._cold(calls)
        if cold and self.core.persistent:
            with compile_lock(self.core.path):
                # what another process compiled while this one waited is read, not compiled
                self._compile(self._cold(calls), parallel)
        for fname, args in calls:
            self.function(fname)(*args)
        return len(cold)  # counted when asked: time spent waiting for another process is compile time too

    def _cold(self, calls: list) -> list:
        return [call for call in calls if not in_disk_cache(self.function(call[0]))]

    def _compile(self, cold: list, parallel: bool) -> None:
        """Compile the ``cold`` calls into the disk cache, all but the first in a child process when a core is spare."""
        child = compile_in_child(self.core, cold[1:]) if parallel and len(cold) > 1 and spare_core() else None
        for fname, args in cold[:1] if child is not None else cold:
            self.function(fname)(*args)
        if child is not None:
            child.wait()

    def _warm_calls(self, name: str) -> list:
        """The calls ``(function name, arguments)`` that compile the part ``name`` (tiny arguments of the run-time types)."""
        nz, st = self.nz, self.structure
        z, cfg = self.z0.copy(), self.cfg.copy()
        res, empty = np.zeros(len(RESULT_INDEX)), np.zeros(0)
        lim = (1e-3, 1e-6, math.inf, 1e-3, 10, 1e6, SETTLING_THRESHOLD)
        if name in METHODS:
            return [(f"integrate_{name}", (1e-3, z, cfg, *lim, empty, np.zeros((0, nz)), empty, res, np.zeros(nz)))]
        if name.startswith("batch_") and name[6:] in METHODS:
            zs, cfgs = z.reshape(1, nz).copy(), cfg.reshape(1, -1).copy()
            return [(name, (1e-3, zs, cfgs, *lim, empty, np.zeros((1, 0, nz)), empty, np.zeros((1, len(res))), np.zeros((1, nz))))]
        if name == "outputs":
            return [("outputs_many", (np.zeros(1), z.reshape(1, nz).copy(), cfg, np.zeros((1, self.layout.nout))))]
        if name == "held_outputs":
            tau = np.zeros((1, st.r))
            return [("held_outputs_many", (np.zeros(1), z.reshape(1, nz).copy(), cfg, tau, np.zeros((1, self.layout.nout))))]
        if name == "rhs":
            return [("rhs", (0.0, z, cfg, np.empty(nz), np.empty(self.layout.naux)))]
        if name == "zoh":
            rec = (np.zeros(2), np.zeros((2, nz)), np.zeros((2, st.r)), np.zeros((2, st.m)))
            return [("zoh", (1, 1e-3, 1, 1, 1e6, SETTLING_THRESHOLD, 0, 0.0, z, cfg, np.zeros((2, st.r)), *rec, res, np.zeros(nz)))]
        if name == "realtime":
            nstate = loop_constants(st)["NSTATE"]
            state = np.zeros(nstate)
            state[2 + st.p : 2 + 2 * st.p] = z[2 * st.n : 2 * st.n + st.p]
            q, dq = z[: st.n].copy(), z[st.n : 2 * st.n].copy()
            if st.electric:
                args = (0.0, q, dq, np.zeros(st.r), np.zeros(st.m), False, state, cfg, np.zeros(st.r), np.zeros(st.m))
                return [("realtime_update_electric", args)]
            return [("realtime_update", (0.0, q, dq, np.zeros(st.m), False, state, cfg, np.zeros(st.r), np.zeros(st.m)))]
        raise InputError(f"unknown part {name!r} to warm up")


_COMPILED_LOCK = threading.Lock()


def compile_case(case: Case, *, force_sensor: ForceSensor | None = None, warm=("RK45",)) -> CompiledCase:
    """Bind a case (and a force sensor) to its compiled simulation core; memoised per case object.

    Raises
    ------
    InputError
        If the case is not a Case, or a stage has no compilable kernels (the reasons are named).
    """
    if isinstance(case, CompiledCase):
        if force_sensor is None or force_sensor == case.force_sensor:
            return case
        case = case.case  # the same case with another force sensor: its own packed values
    if not isinstance(case, Case):
        raise InputError(f"compile_case expects a nonholo Case (e.g. nonholo.paper_case()), got {type(case).__name__}")
    sensor = ForceSensor() if force_sensor is None else force_sensor
    key = ("compiled-case", sensor)
    with _COMPILED_LOCK:
        cc = case.memo.get(key)
    if cc is None:
        t0 = time.perf_counter()
        ctrl = case.controller
        st = loop_structure(case.plant, ctrl, sensor, case.conditions, case.blocks)
        core = load_core(st)
        cfg = pack_parameters(st, case.plant, ctrl, sensor, case.plant_stabilization, case.conditions, case.drive, case.blocks)
        cfg.setflags(write=False)
        z0 = initial_vector(case)
        z0.setflags(write=False)
        cc = CompiledCase(case=case, core=core, cfg=cfg, z0=z0, force_sensor=sensor)
        cc.__dict__["_cfg_writable"] = np.array(cfg, order="C")
        object.__setattr__(cc, "compile_time_s", time.perf_counter() - t0)
        with _COMPILED_LOCK:
            case.memo[key] = cc
    if warm:
        t0 = time.perf_counter()
        cc.warm(*warm)
        object.__setattr__(cc, "compile_time_s", cc.compile_time_s + time.perf_counter() - t0)
    return cc


def _integrate(cc: CompiledCase, t_final: float, solver: SolverOptions, record: RecordOptions):
    method = check_method(solver)
    grid = record_grid(t_final, record)
    rec_z, zf, res = np.empty((len(grid), cc.nz)), np.empty(cc.nz), np.zeros(len(RESULT_INDEX))
    cc.function(f"integrate_{method}")(
        t_final,
        arg(cc.z0),
        cc._cfg_arg,
        float(solver.rtol),
        float(solver.atol),
        float(solver.max_step),
        0.0,
        int(solver.max_steps),
        float(record.divergence_bound),
        SETTLING_THRESHOLD,
        grid,
        rec_z,
        np.zeros(0),
        res,
        zf,
    )
    nrec = int(res[RESULT_INDEX["records"]])
    status = RunStatus.from_code(int(res[RESULT_INDEX["status"]]))
    t_end = float(res[RESULT_INDEX["t_end"]])
    detail = {
        RunStatus.TOO_MANY_STEPS: f"more than max_steps = {solver.max_steps} steps",
        RunStatus.DIVERGED: f"|z| > {record.divergence_bound:g}",
    }.get(status, "")
    message = status.summary if status.ok else status.describe(t_end, detail)
    stats = {
        "nfev": int(res[RESULT_INDEX["nfev"]]),
        "steps": int(res[RESULT_INDEX["steps"]]),
        "rejected": int(res[RESULT_INDEX["rejected"]]),
        "method": method,
        "rtol": solver.rtol,
        "atol": solver.atol,
    }
    return grid[:nrec], rec_z[:nrec], status, message, stats


def simulate_compiled(
    case,
    t_final: float,
    *,
    solver: SolverOptions,
    sampling: ZeroOrderHold | None,
    record: RecordOptions,
    force_sensor: ForceSensor | None,
    progress: ProgressOptions,
):
    """Simulate the closed loop of ``case`` on [0, t_final] with the compiled core (see :func:`nonholo.simulate`)."""
    t_final = finite_horizon(t_final)
    cc = compile_case(case, force_sensor=force_sensor, warm=())
    t0 = time.perf_counter()
    if cc.warm(*((check_method(solver), "outputs") if sampling is None else ("zoh", "held_outputs"))):
        object.__setattr__(cc, "compile_time_s", cc.compile_time_s + time.perf_counter() - t0)
    case = cc.case
    t0 = time.perf_counter()
    if sampling is None:
        ts, states, status, message, stats = _integrate(cc, t_final, solver, record)
        applied = None
    else:
        ts, states, applied, status, message, stats = run_sampled(cc, cc.z0, t_final, sampling, record)
    stats.update(backend="compiled", execution="compiled", wall_time_s=time.perf_counter() - t0, compile_time_s=cc.compile_time_s)
    result = build_result(
        case,
        cc,
        ts,
        states,
        applied,
        status,
        message,
        stats,
        t_final=t_final,
        solver=solver,
        sampling=sampling,
        force_sensor=cc.force_sensor,
    )
    result.provenance["compiled_core"] = cc.core.key
    if progress.callback is not None:
        progress.callback(float(ts[-1]) if len(ts) else 0.0, t_final)
    return result
