"""One tuning trial: a controller's parameters → certified gains → M draws on the batch engine → objective and constraints.

The pieces of :func:`nonholo.studies.tune.tune` that know nothing of Optuna:
the metrics a trial can be judged by, the constraints ``METRIC<=VALUE``, the
search space (the controller's and its blocks') narrowed by a scenario's
``[tune]`` table, the LMI solutions cached by (n, D, T, objective), and
:func:`evaluate`.  The draws are :mod:`nonholo.studies.tune_draws`'.
"""

from __future__ import annotations

import dataclasses
import math
import re
import time
import warnings
from dataclasses import dataclass

import numpy as np

from ..compiled.batch import run_batch
from ..compiled.core import compile_case
from ..compiled.values import VALUE_NAMES, named_values
from ..controllers.baselines import baseline_controller
from ..controllers.tuning import T_GRID_POINTS, block_space, tuned_blocks, tuned_controller, tuning_space
from ..errors import ForceNotControllableWarning, InaccurateSolveWarning, InputError, SynthesisError
from ..loop.assemble import loop_structure, pack_parameters
from ..synthesis import verify_gain
from ..synthesis.cache import cached_synthesize_gain
from .compare import CONTROLLERS
from .tune_draws import Draws, make_draws

__all__ = [
    "METRICS",
    "Constraint",
    "parse_constraint",
    "Draws",
    "make_draws",
    "resolve_space",
    "LmiCache",
    "TrialOutcome",
    "TrialContext",
    "evaluate",
    "trial_case",
]

#: The run metrics a trial is judged by (the batch engine's per-run metrics, evaluated on the record grid as a run's).
METRICS = (
    "iae",
    "rms_position_error",
    "control_energy",
    "peak_torque",
    "settling_time",
    "final_position_error",
    "final_heading_error",
    "final_chained_error",
)


def check_metric(name: str, what: str = "metric") -> str:
    """``name`` if it is one of :data:`METRICS`, else an InputError listing them."""
    if name not in METRICS:
        raise InputError(f"unknown {what} {name!r}; valid metrics: {', '.join(METRICS)}")
    return name


@dataclass(frozen=True)
class Constraint:
    """``metric <= value`` or ``metric >= value``; a trial meets it when every draw does."""

    metric: str
    op: str
    value: float

    @property
    def text(self) -> str:
        return f"{self.metric}{self.op}{self.value:g}"

    def worst(self, values: np.ndarray) -> float:
        """The draws' worst value (max for <=, min for >=; NaN of a failed draw counts as worst: ±inf)."""
        v = np.where(np.isfinite(values), values, math.inf if self.op == "<=" else -math.inf)
        return float(v.max() if self.op == "<=" else v.min())

    def violation(self, worst: float) -> float:
        """How far the worst draw misses it (<= 0: met), relative to |value| (or absolute for 0)."""
        miss = worst - self.value if self.op == "<=" else self.value - worst
        return miss / abs(self.value) if self.value else miss


_CONSTRAINT = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(<=|>=)\s*(\S+)\s*$")


def parse_constraint(text: str) -> Constraint:
    """``METRIC<=VALUE`` or ``METRIC>=VALUE`` (e.g. ``peak_torque<=0.7``), refused with the form when malformed."""
    m = _CONSTRAINT.match(text or "")
    if not m:
        raise InputError(f"constraint {text!r} is malformed; write METRIC<=VALUE or METRIC>=VALUE, e.g. peak_torque<=0.7")
    try:
        value = float(m.group(3))
    except ValueError:
        raise InputError(f"constraint {text!r}: {m.group(3)!r} is not a number; write e.g. peak_torque<=0.7") from None
    if not math.isfinite(value):
        raise InputError(f"constraint {text!r}: the bound must be a finite number")
    return Constraint(check_metric(m.group(1), "constraint metric"), m.group(2), value)


def controller_of(case, name: str):
    """The controller ``name`` of ``nonholo compare`` on ``case`` (the paper's is the case's own)."""
    if name not in CONTROLLERS or name == "kinematic":
        valid = [c for c in CONTROLLERS if c != "kinematic"]
        raise InputError(f"unknown controller {name!r} for tuning; valid names: {', '.join(valid)}")
    runs = case.info.get("baseline")
    if runs is not None and name != runs:
        raise InputError(
            f"the scenario runs {runs} (its [baseline] table); tune it with --controller {runs}, or remove [baseline] to tune {name}"
        )
    ctrl = case.memo.get(("tune-controller", name))
    if ctrl is None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ForceNotControllableWarning)
            ctrl = baseline_controller(case, name)
        case.memo[("tune-controller", name)] = ctrl
    return ctrl


def resolve_space(controller, assumption, table: dict | None, blocks=()):
    """The controller's and the blocks' space narrowed by a ``[tune]`` table: (searched parameters, fixed values).

    When a block declares parameters (:func:`~nonholo.controllers.tuning.block_space`), the default is to search
    the blocks' alone (the controller keeps its gains); ``[tune] parameters`` may add the controller's.

    ``table`` keys: ``parameters`` (names to search; default all but those held at their ``unsearched`` value), ``bounds`` ({name: [low, high]}),
    ``log`` ({name: bool}), ``fixed`` ({name: value}).
    """
    space = {p.name: p for p in tuning_space(controller, assumption)}
    own = block_space(blocks)
    clash = sorted(p.name for p in own if p.name in space)
    if clash:
        raise InputError(f"block tuning parameter(s) {clash} have the names of the controller's; rename them in the block's tuning_space()")
    space.update({p.name: p for p in own})
    table = dict(table or {})
    unknown_keys = sorted(set(table) - {"parameters", "bounds", "log", "fixed"})
    if unknown_keys:
        raise InputError(f"[tune] has unknown key(s) {unknown_keys}; valid keys: parameters, bounds, log, fixed")
    default = [p.name for p in own] if own else [n for n, p in space.items() if p.searched_by_default]
    names = list(table.get("parameters") or default)
    named = [*names, *table.get("bounds", {}), *table.get("log", {}), *table.get("fixed", {})]
    bad = sorted({n for n in named if n not in space})
    if bad:
        raise InputError(f"unknown tuning parameter(s) {bad} for this controller; valid: {', '.join(space)}")
    for name in table.get("bounds", {}):
        if space[name].categorical:
            raise InputError(
                f"[tune] bounds of {name}: it is categorical ({', '.join(space[name].choices)}); fix it in [tune.fixed] instead"
            )
    # held values (the paper law's LMI objective) only when T is searched: otherwise the scenario's K stays
    held = (
        {}
        if (own and not table.get("parameters")) or "T" not in names
        else {n: p.unsearched for n, p in space.items() if not p.searched_by_default and n not in names}
    )
    fixed = {**held, **table.get("fixed", {})}
    _refuse_unsearched(table, names, fixed)
    out = []
    for name in names:
        if name in fixed:
            continue
        p = space[name]
        if name in table.get("bounds", {}):
            b = table["bounds"][name]
            if p.categorical:
                raise InputError(f"[tune] bounds of {name}: it is categorical ({', '.join(p.choices)}); fix it in [tune.fixed] instead")
            if not (
                isinstance(b, (list, tuple)) and len(b) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in b)
            ):
                raise InputError(f"[tune] bounds of {name}: {b!r}; give two numbers [low, high]")
            p.check_bounds(float(b[0]), float(b[1]))
            step = None if p.step is None else (float(b[1]) - float(b[0])) / (T_GRID_POINTS - 1) if b[1] > b[0] else None
            p = dataclasses.replace(p, low=float(b[0]), high=float(b[1]), step=step)
        if name in table.get("log", {}):
            if p.step is not None and table["log"][name]:
                raise InputError(
                    f"[tune.log] {name} = true: {name} is searched on a grid of {T_GRID_POINTS} values (one LMI solve each); "
                    f"narrow its [tune.bounds] instead"
                )
            p = dataclasses.replace(p, log=bool(table["log"][name]), step=None if table["log"][name] else p.step)
        if p.log and p.step is None and not p.categorical and p.low <= 0:
            raise InputError(f"[tune] {name}: log scale needs a positive low bound, got {p.low:g}")
        out.append(p)
    for name, v in fixed.items():
        p = space[name]
        if p.categorical and v not in p.choices:
            raise InputError(f"[tune.fixed] {name} = {v!r}; valid: {', '.join(p.choices)}")
        if not p.categorical and not (p.valid[0] < float(v) < p.valid[1]):
            raise InputError(f"[tune.fixed] {name} = {v!r} is outside its valid range ({p.valid[0]:g}, {p.valid[1]:g})")
    return tuple(out), fixed


def _refuse_unsearched(table: dict, names: list, fixed: dict) -> None:
    """[tune.bounds] or [tune.log] of a parameter this study does not search would be ignored: say so instead."""
    for key in ("bounds", "log"):
        idle = sorted(n for n in table.get(key, {}) if n not in names or n in fixed)
        if idle:
            why = ", ".join(f"{n} ({'fixed' if n in fixed else 'not searched'})" for n in idle)
            raise InputError(
                f"[tune.{key}] names {why}: it would have no effect; add the parameter to [tune] parameters "
                f"(and out of [tune.fixed]), or remove it from [tune.{key}]"
            )


class LmiCache:
    """LMI (19) solutions by (n, D, T, objective) within a study: a trial that changes T solves again, once per value.

    ``store`` (optional) is a dict-like shared store (the study's user attributes) of solved (K, P) or the
    infeasibility reason, so that other workers and a resumed study reuse them.
    """

    def __init__(self, load=None, save=None):
        self._mem: dict = {}
        self._certs: dict = {}
        self._load, self._save = load, save

    def certify(self, K, P, n: int, D: float, T: float):
        """:func:`~nonholo.synthesis.verify_gain` of (K, P), once per solution (the H∞ norm costs ~0.1 s)."""
        k = (n, D, T, K.tobytes(), P.tobytes())
        if k not in self._certs:
            self._certs[k] = verify_gain(K, n, D, T, P)
        return self._certs[k]

    @staticmethod
    def key(n: int, D: float, T: float, objective: str) -> str:
        return f"lmi:{n}:{D!r}:{T!r}:{objective}"

    def solve(self, n: int, D: float, T: float, objective: str):
        """(K, P) or raises SynthesisError/InputError with the solver's reason (also cached)."""
        k = self.key(n, D, T, objective)
        hit = self._mem.get(k) or (self._load(k) if self._load else None)
        if hit is None:
            try:
                with warnings.catch_warnings():  # an inaccurate solve that passed verification: certified below all the same
                    warnings.simplefilter("ignore", InaccurateSolveWarning)
                    r = cached_synthesize_gain(n, D, T, objective=objective)  # on disk across studies, re-verified
                hit = {"K": np.asarray(r.K, dtype=float).ravel().tolist(), "P": np.asarray(r.P, dtype=float).tolist()}
            except (SynthesisError, InputError) as exc:
                hit = {"error": f"LMI (19) at T = {T:g}, objective {objective}: {exc}"}
            if self._save:
                self._save(k, hit)
        self._mem[k] = hit
        if "error" in hit:
            raise SynthesisError(hit["error"])
        return np.array(hit["K"]), np.array(hit["P"])


@dataclass(frozen=True)
class TrialOutcome:
    """What a trial gave: state ("complete", "infeasible", "failed"), the objective, constraint worsts, the
    nominal draw's metrics, the certified K and P with the certificate's H∞ norm, the reason and the times."""

    state: str
    value: float
    constraints: dict
    violation: float
    nominal: dict
    gains: dict
    reason: str
    engine_s: float
    total_s: float


@dataclass(frozen=True)
class _Synth:
    K: np.ndarray
    P: np.ndarray


@dataclass(frozen=True)
class TrialContext:
    """Everything a trial needs besides its parameter values (one per study and process)."""

    case: object
    controller: str
    fixed: dict
    lmi_objective: str
    lmi: LmiCache
    draws: Draws
    objective: str
    quantile: float | None
    constraints: tuple
    solver: object
    threads: int | None = None


def _synthesis(ctx: TrialContext, values: dict):
    """(synthesis or None, certificate info): K, P from the LMI at the trial's T and objective, verified by (18)."""
    a = ctx.case.assumption
    if "T" not in values and "objective" not in values:
        return None, {}
    T = float(values.get("T", a.T))
    objective = str(values.get("objective", ctx.lmi_objective))
    n = ctx.case.controller.model.n_coords
    K, P = ctx.lmi.solve(n, a.D, T, objective)
    cert = ctx.lmi.certify(K, P, n, a.D, T)
    if not cert.admissible:
        raise SynthesisError(f"K = {K.tolist()} from the LMI at T = {T:g} is not certified: {cert.message}")
    return _Synth(K, P), {"K": K.tolist(), "P": P.tolist(), "T": T, "objective": objective, "hinf_norm": cert.hinf_norm, "certified": True}


def trial_controller(ctx: TrialContext, values: dict):
    """(the trial's controller, its blocks, certificate info)."""
    merged = {**ctx.fixed, **values}
    synth, cert = _synthesis(ctx, merged)
    return tuned_controller(controller_of(ctx.case, ctx.controller), merged, synth), tuned_blocks(ctx.case.blocks, merged), cert


def trial_case(ctx: TrialContext, values: dict):
    """(the case with the trial's controller and blocks, certificate info): what the trial runs, as a Case."""
    ctrl, blocks, cert = trial_controller(ctx, values)
    return dataclasses.replace(ctx.case, controller=ctrl, blocks=blocks), cert


#: Blocks the draws set per run (run_batch's plant_parameters and seeds), never copied from a trial's packing.
_DRAWN_BLOCKS = ("PP", *(VALUE_NAMES[f"conditions.{n}"] for n in ("payload.plant_parameters", "seed", "disturbance.noise_phases")))


def _base(ctx: TrialContext):
    """The compiled case of the untuned controller (memoised on its case): every trial reuses its core."""
    base = ctx.case.memo.get(("tune-base", ctx.controller))
    if base is None:
        base = compile_case(dataclasses.replace(ctx.case, controller=controller_of(ctx.case, ctx.controller)), warm=())
        ctx.case.memo[("tune-base", ctx.controller)] = base
    return base


def _trial_blocks(cc, ctrl, blocks, n_runs: int) -> dict | None:
    """The trial's packed values (its controller's, its blocks' ``<block>.<parameter>``) that differ from the base
    case's, per run (None: another loop structure)."""
    case = cc.case
    st = loop_structure(case.plant, ctrl, cc.force_sensor, case.conditions, blocks)
    if st != cc.structure:
        return None
    cfg = pack_parameters(st, case.plant, ctrl, cc.force_sensor, case.plant_stabilization, case.conditions, case.drive, blocks)
    out = {}
    for name, (o, size) in cc.layout.cfg.items():
        if name not in _DRAWN_BLOCKS and size and not np.array_equal(cfg[o : o + size], cc.cfg[o : o + size]):
            out[name] = np.tile(cfg[o : o + size], (n_runs, 1))
    return out


def evaluate(ctx: TrialContext, values: dict) -> TrialOutcome:
    """Run one trial: its certified gains on the nominal run and the M draws (one batch); see :class:`TrialOutcome`."""
    t0 = time.perf_counter()
    try:
        ctrl, tblocks, cert = trial_controller(ctx, values)
    except (SynthesisError, InputError) as exc:
        return TrialOutcome("failed", math.nan, {}, math.inf, {}, {}, str(exc), 0.0, time.perf_counter() - t0)
    d = ctx.draws
    cc = _base(ctx)
    blocks = _trial_blocks(cc, ctrl, tblocks, d.n_runs)
    if blocks is None:  # a parameter that changes the loop's structure: its own compiled case
        cc, blocks = dataclasses.replace(ctx.case, controller=ctrl, blocks=tblocks), None
    inputs = dict(d.inputs)
    if blocks:  # the trial's values over the draws' (a [sweep] may set conditions or safeguards per run)
        inputs["values"] = {**inputs.get("values", {}), **named_values(blocks)}
    te = time.perf_counter()
    b = run_batch(
        cc,
        solver=ctx.solver,
        metrics_on="grid",
        threads=ctx.threads,
        chunk=d.n_runs,  # one chunk: a trial is short, and Ctrl-C is honoured between trials
        **inputs,
    )
    engine = time.perf_counter() - te
    return _outcome(ctx, b, cert, engine, t0)


def _outcome(ctx: TrialContext, b, cert: dict, engine: float, t0: float) -> TrialOutcome:
    per = {m: np.asarray(b.metrics[m], dtype=float) for m in METRICS}
    nominal = {m: float(per[m][0]) for m in METRICS}
    nominal["converged"] = bool(b.converged[0])
    x = per[ctx.objective][1:]
    value = float(np.mean(x)) if ctx.quantile is None else float(np.quantile(x, ctx.quantile))
    worst = {c.text: c.worst(per[c.metric][1:]) for c in ctx.constraints}
    viol = max([0.0, *(c.violation(worst[c.text]) for c in ctx.constraints)])
    conv = b.converged[1:]
    total = time.perf_counter() - t0
    M = ctx.draws.n_draws
    if not np.isfinite(x).all() or not math.isfinite(value):
        failed = int(np.count_nonzero(~b.success[1:]))
        why = f"{failed} of {M} draws failed to integrate" if failed else f"{ctx.objective} is not finite on some draws"
        return TrialOutcome("failed", math.nan, worst, math.inf, nominal, cert, why, engine, total)
    if not conv.all() or viol > 0:
        missed = [f"{c.text} (worst draw {worst[c.text]:.4g})" for c in ctx.constraints if c.violation(worst[c.text]) > 0]
        if not conv.all():
            missed.append(f"{int(np.count_nonzero(~conv))} of {M} draws did not converge")
        return TrialOutcome("infeasible", value, worst, max(viol, float(np.mean(~conv))), nominal, cert, "; ".join(missed), engine, total)
    return TrialOutcome("complete", value, worst, 0.0, nominal, cert, "", engine, total)
