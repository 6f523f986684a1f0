"""The ``[sweep]`` table of a scenario: which keys vary, how they are drawn, and the draws of every run.

A sweep is the scenario's case run many times with some numeric keys changed per run:

.. code-block:: toml

    [sweep]
    samples = 1000            # random draws per grid point
    seed = 0                  # of the draws
    chunk = 2000              # runs per chunk (part file, Dask task, unit of --resume)

    [sweep.vary]
    "plant.m" = { uniform = [0.8, 1.2], relative = true }      # the true mass, ±20 %
    "controller.initial_estimates[0]" = { normal = [0.5, 0.1], low = 0.05 }
    "gains.k1" = { grid = [0.05, 0.1, 0.2] }

    [sweep.pose]              # initial pose around the reference circle (paper family)
    angle = { uniform = [-0.5, 0.5] }

The runs are the grid points (the Cartesian product of the ``grid`` keys, the first key varying slowest) times
``samples`` random draws; run ``i`` is grid point ``i // samples``, sample ``i % samples``.  Every grid point
sees the same random draws (common random numbers).  A draw is a counter-based function of (``seed``, the
key path, the sample index) — a SplitMix64 hash made uniform and mapped through the inverse distribution
function — so a run's inputs depend on nothing else: not on the chunk size, the threads, the machine or
which runs were computed before (resume, Dask).

Only keys that the batch engine can change per run, without another compiled structure or another batch
call, can vary (:data:`PER_RUN`); the others are refused with the reason (:func:`why_not_per_run`).
"""

from __future__ import annotations

import dataclasses
import math

from ..simulation.case import Case
from .schema import ModelFacts, section
from .sweep_draws import Pose, SweepSpec, Variable, uniforms
from .sweep_keys import (
    _PATH,
    DEFAULT_SAMPLES,
    NEEDS,
    PER_RUN,
    REFUSED,
    PerRun,
    _base_has,
    _lookup,
    _per_run_target,
    _split,
    why_not_per_run,
)
from .validate import DRAW_KINDS, Problem, ScenarioError, check_draw, toml_value

__all__ = [
    "Variable",
    "Pose",
    "SweepSpec",
    "PerRun",
    "PER_RUN",
    "REFUSED",
    "NEEDS",
    "DEFAULT_SAMPLES",
    "sweep_spec",
    "why_not_per_run",
    "uniforms",
    "run_values",
    "run_document",
]


class _Checker:
    """Turns ``[sweep]`` entries into Variables, collecting problems."""

    def __init__(self, resolved: dict, family: str, facts: ModelFacts, case: Case, file: str):
        self.resolved, self.family, self.facts, self.case, self.file = resolved, family, facts, case, file
        self.problems: list[Problem] = []

    def problem(self, path: str, found, message: str) -> None:
        self.problems.append(Problem(self.file, path, None if found is None else toml_value(found), message))

    def _key_facts(self, name: str, index: int | None, where: str):
        """(the schema Key or None for free keys, the base value) of a per-run key, or None after a problem."""
        sec, key, sub = _split(name)
        if sec == "plant" or (sec == "conditions.payload" and key == "add"):
            pname = key if sec == "plant" else sub
            if pname not in self.facts.parameters or (sub and sec == "plant"):
                self.problem(where, None, f"not a parameter of the model; valid: {', '.join(self.facts.parameters)}")
                return None
            if index is not None:
                self.problem(where, None, "a parameter is one number: no index")
                return None
            return None, float(_lookup(self.resolved, sec, key, sub) or 0.0)
        k = section(sec).key(key)
        if k is None or self.family not in k.families:
            self.problem(where, None, f"not a key of [{sec}] for the {self.family} family")
            return None
        value = _lookup(self.resolved, sec, key, "")
        size = self.facts.size(k.length) if k.length else None
        if k.kind in ("number", "integer") and index is not None:
            self.problem(where, None, f"{sec}.{key} is one number: no index")
            return None
        if k.kind == "vector" and index is None:
            self.problem(where, None, f"{sec}.{key} is a list: vary one entry, e.g. {name}[0]")
            return None
        if index is not None and index >= size:
            self.problem(where, None, f"index {index} is out of range: {sec}.{key} has {size} entries (0 … {size - 1})")
            return None
        if isinstance(value, list):
            value = value[index if index is not None else 0] if index is not None or len(set(value)) == 1 else None
            if value is None:
                self.problem(where, None, f"its entries differ in the base scenario; vary each, e.g. {name}[0]")
                return None
        return k, float(value)

    def _check_range(self, k, var: Variable, where: str) -> None:
        """Every value a run can get lies in the key's valid range (a plant parameter keeps the sign of its base value)."""
        s_lo, s_hi = var.support()
        if k is not None:
            lo, hi, low_open, high_open = k.low, k.high, k.low_open, k.high_open
        elif var.target == "plant" and var.base != 0:
            lo, hi, low_open, high_open = (0.0, None, True, False) if var.base > 0 else (None, 0.0, False, True)
        else:
            lo = hi = None
            low_open = high_open = False
        bad = not (math.isfinite(s_lo) and math.isfinite(s_hi))
        bad |= lo is not None and (s_lo < lo or (low_open and s_lo <= lo))
        bad |= hi is not None and (s_hi > hi or (high_open and s_hi >= hi))
        if bad:
            want = [
                f"{'>' if low_open else '>='} {lo:g}" if lo is not None else "",
                f"{'<' if high_open else '<='} {hi:g}" if hi is not None else "",
            ]
            self.problem(
                where,
                None,
                f"its draws span [{s_lo:g}, {s_hi:g}], outside the valid values ({' and '.join(w for w in want if w) or 'finite'}); "
                "bound the draw (low = …, high = …) or narrow it",
            )
        elif var.target == "plant":
            self._check_plant(var, (s_lo, s_hi), where)

    def _check_plant(self, var: Variable, ends: tuple[float, float], where: str) -> None:
        """The model accepts the extreme values of a true plant parameter."""
        from ..errors import NonholoError

        name = var.path.split(".", 1)[1]
        for x in ends:
            try:
                self.case.plant.replace(**{name: float(x)})
            except NonholoError as exc:
                self.problem(where, None, f"its draws reach {x:g}, which the model refuses: {exc}")
                return

    def _exists(self, name: str) -> bool:
        sec, key, sub = _split(name)
        if sec in ("plant",) or (sec == "conditions.payload" and key == "add"):
            return bool(key)
        found = section(sec) is not None and section(sec).key(key) is not None
        return found and not sub

    def variable(self, path: str, draw) -> Variable | None:
        where = f"sweep.vary.{_quoted(path)}"
        m = _PATH.match(path)
        if m is None:
            self.problem(where, None, "not a key path; write section.key or section.key[index], e.g. plant.m, initial.q0[2]")
            return None
        name, index = m.group("name"), None if m.group("index") is None else int(m.group("index"))
        if not self._exists(name):
            valid = ", ".join([*PER_RUN, "plant.<name>", "conditions.payload.add.<name>"])
            self.problem(where, None, f"not a key of the scenario schema; keys that can vary per run: {valid}")
            return None
        why = why_not_per_run(name)
        if why is not None:
            self.problem(where, None, f"cannot vary per run: {why}")
            return None
        rule = _per_run_target(name)
        if not _base_has(rule.needs, self.case):
            self.problem(where, None, f"cannot vary in this sweep: {name} {NEEDS[rule.needs]}")
            return None
        facts = self._key_facts(name, index, where)
        if facts is None:
            return None
        k, base = facts
        integer = k is not None and k.kind == "integer"
        size = self.facts.size(k.length) if k is not None and k.length else 0
        var = dataclasses.replace(_make(path, draw, base, integer, rule.target), size=size)
        if integer and var.kind not in ("grid", "uniform"):
            self.problem(where, None, f"{name} is an integer: draw it from a grid or a uniform range")
            return None
        if integer and not all(float(x).is_integer() for x in (var.grid_values() if var.kind == "grid" else var.values)):
            self.problem(where, None, f"{name} is an integer: give integer values")
            return None
        if var.relative and base == 0:
            self.problem(where, None, "relative = true multiplies the base value, which is 0 here; give absolute values")
            return None
        self._check_range(k, var, where)
        if rule.target == "estimates":
            self._check_box(var, index, where)
        return var

    def _check_box(self, var: Variable, index: int | None, where: str) -> None:
        """β̂(0) draws inside the projection box of the base scenario's safeguards (the batch engine refuses others)."""
        table = self.resolved.get("adaptation", {})
        lo_hi = []
        for key, default in (("projection_lower", -math.inf), ("projection_upper", math.inf)):
            v = table.get(key, default)
            lo_hi.append(float(v[index] if isinstance(v, list) else v))
        s_lo, s_hi = var.support()
        if s_lo < lo_hi[0] or s_hi > lo_hi[1]:
            self.problem(
                where,
                None,
                f"its draws span [{s_lo:g}, {s_hi:g}], outside the projection box [{lo_hi[0]:g}, {lo_hi[1]:g}] of [adaptation]; "
                "β̂(0) must start inside it: narrow the draw or widen the bounds",
            )

    def pose(self, table: dict) -> Pose | None:
        ref = self.case.controller.reference
        if not all(hasattr(ref, a) for a in ("center", "radius", "phase")):
            self.problem("sweep.pose", None, f"needs a circle reference; this scenario's reference is {getattr(ref, 'name', '?')}")
            return None
        base = {"radius": ref.radius, "angle": ref.phase, "heading": 0.0}
        parts = {}
        for name, default in base.items():
            v = table.get(name, default)
            parts[name] = _make(f"sweep.pose.{name}", v, default, False, "pose") if isinstance(v, dict) else float(v)
            if isinstance(parts[name], Variable) and parts[name].relative and default == 0:
                self.problem(f"sweep.pose.{name}", None, "relative = true multiplies the base value, which is 0 here; give absolute values")
        radius = parts["radius"]
        lo = radius.support()[0] if isinstance(radius, Variable) else radius
        if not lo > 0:
            self.problem("sweep.pose.radius", None, f"its draws reach {lo:g} m; the distance from the centre must be > 0 (bound the draw)")
        return Pose(parts["radius"], parts["angle"], parts["heading"], tuple(ref.center))


def _quoted(path: str) -> str:
    return f'"{path}"' if "." in path or "[" in path else path


def _make(path: str, draw: dict, base: float, integer: bool, target: str) -> Variable:
    kind = next(k for k in DRAW_KINDS if k in draw)
    low, high = float(draw.get("low", -math.inf)), float(draw.get("high", math.inf))
    if kind == "lognormal":
        low = max(low, 0.0)
    return Variable(
        path=path,
        kind=kind,
        values=tuple(float(x) for x in draw[kind]),
        low=low,
        high=high,
        relative=bool(draw.get("relative", False)),
        base=float(base),
        integer=integer,
        target=target,
    )


def _conflicts(variables: list[Variable], pose: Pose | None, file: str) -> list[Problem]:
    """A key and one of its entries both varied, or initial.q0 with [sweep.pose]."""
    out = []
    names = {v.path.split("[")[0] for v in variables if "[" in v.path}
    for v in variables:
        if "[" not in v.path and v.path in names:
            out.append(Problem(file, f"sweep.vary.{_quoted(v.path)}", None, "varied both whole and by entry; give one or the other"))
        if pose is not None and v.path.startswith("initial.q0"):
            out.append(Problem(file, f"sweep.vary.{_quoted(v.path)}", None, "[sweep.pose] sets initial.q0; remove one of them"))
    return out


def sweep_spec(resolved: dict, family: str, facts: ModelFacts, case: Case, file: str, prior: list[Problem] = ()) -> SweepSpec:
    """The :class:`SweepSpec` of a resolved scenario's ``[sweep]`` table.

    ``prior`` are the problems the schema found in the table (malformed draws); they are reported with these.

    Raises
    ------
    ScenarioError
        Listing every problem: a key that cannot vary per run (and why), a key the model does not have, an index
        out of range, draws that leave the key's valid range, a pose without a circle reference.
    """
    table = resolved["sweep"]
    check = _Checker(resolved, family, facts, case, file)
    well_formed = {path: draw for path, draw in table.get("vary", {}).items() if not check_draw(draw, path, file)}
    variables = [v for path, draw in well_formed.items() if (v := check.variable(path, draw)) is not None]
    pose_table = table.get("pose", {})
    pose_ok = not any(check_draw(v, k, file, number_ok=True) for k, v in pose_table.items())
    pose = check.pose(pose_table) if "pose" in table and pose_ok else None
    if pose is not None:
        variables += [v for v in (pose.radius, pose.angle, pose.heading) if isinstance(v, Variable)]
    check.problems += _conflicts(variables, pose, file)
    if check.problems or prior:
        raise ScenarioError(file, [*prior, *check.problems])
    random = any(v.random for v in variables)
    samples = int(table.get("samples", DEFAULT_SAMPLES if random else 1))
    return SweepSpec(
        variables=tuple(variables),
        samples=samples,
        seed=int(table["seed"]),
        chunk=int(table["chunk"]),
        envelope_runs=int(table["envelope_runs"]),
        pose=pose,
        base_seed=int(case.conditions.seed),
    )


# ------------------------------------------------------------------ one run as a scenario
def run_values(spec: SweepSpec, run: int) -> dict:
    """The inputs of run ``run`` by key path (as :meth:`SweepSpec.draws`, plain Python numbers)."""
    if not 0 <= int(run) < spec.n_runs:
        raise ScenarioError("sweep", [Problem("sweep", "", None, f"run {run} is not in this sweep (runs 0 … {spec.n_runs - 1})")])
    d = spec.draws(int(run), int(run) + 1)
    return {k: v[0].item() for k, v in d.items() if k not in ("run", "grid_point", "sample")}


def run_document(resolved: dict, spec: SweepSpec, run: int) -> dict:
    """The resolved document of run ``run`` alone: its inputs set, ``[sweep]`` removed (``nonholo run`` reruns it)."""
    import copy

    doc = copy.deepcopy(resolved)
    doc.pop("sweep", None)
    for path, value in run_values(spec, run).items():
        if path.startswith("sweep.pose."):
            continue
        m = _PATH.match(path)
        sec, key, sub = _split(m.group("name"))
        node = doc
        for part in sec.split(".") if sec else ():
            node = node.setdefault(part, {})
        if sub:
            node.setdefault(key, {})[sub] = float(value)
        elif m.group("index") is not None:
            i = int(m.group("index"))
            current = node.get(key)
            size = next((v.size for v in spec.variables if v.path == path), 0) or 3  # 3: q0 from the pose
            lst = list(current) if isinstance(current, list) else [current] * size
            lst[i] = float(value)
            node[key] = lst
        else:
            node[key] = value if isinstance(value, int) and not isinstance(value, bool) and key == "seed" else float(value)
    return doc
