"""Load a scenario file: read the TOML, check it against the schema, fill every default, build the case."""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import NonholoError
from ..simulation.case import Case
from ..simulation.options import RecordOptions, SolverOptions
from ..version import __version__
from .blocks import BLOCKS_KEY, resolved_blocks, scenario_blocks
from .build import (
    BUILDERS,
    EntryPointModel,
    build_case,
    case_options,
    entry_point_model,
    problem_of,
    raise_problems,
    run_options,
    with_baseline,
)
from .schema import MODEL_FACTS, SECTIONS, Key, ModelFacts, Section, default_model, default_of
from .sweep import SweepSpec, sweep_spec
from .validate import Problem, ScenarioError, check_document, check_sizes, flatten_vary, is_entry_point, toml_value

__all__ = ["Scenario", "load_scenario", "loads_scenario", "resolve_document", "dumps_toml"]

#: The first lines of a resolved scenario file.
RESOLVED_HEADER = (
    "# Resolved nonholo scenario: every default filled in (nonholo {version}, from {source}).\n"
    "# TOML has no null: an absent key is off (e.g. no [conditions.disturbance]).\n"
    "# Run it again with: nonholo run {name} --out DIR{code}\n\n"
)


@dataclass(frozen=True)
class Scenario:
    """A loaded scenario: the resolved document and the objects of its run.

    Attributes
    ----------
    name : str
        The scenario's name (``name``, else the file name).
    family : {"paper", "car"}
        The case builder.
    file : Path or None
        The file it was read from.
    resolved : dict
        The document with every default filled in (plain TOML types; what ``scenario.resolved.toml`` holds).
    case : Case
        The case (controller on the nominal model, plant with the true parameters, conditions, safeguards).
    solver : SolverOptions
    record : RecordOptions
    backend : {"scipy", "compiled"}
    options : dict
        The keyword arguments given to :func:`nonholo.paper_case` / :func:`nonholo.car_case`.
    provenance : dict
        File, its SHA-256, overrides, whether code was allowed, the entry point, the nonholo version.
    sweep : SweepSpec or None
        What ``[sweep]`` varies (None without a ``[sweep]`` table): see :mod:`nonholo.scenarios.sweep`.
    """

    name: str
    family: str
    file: Path | None
    resolved: dict
    case: Case = field(repr=False)
    solver: SolverOptions
    record: RecordOptions
    backend: str
    options: dict = field(repr=False)
    provenance: dict = field(default_factory=dict, repr=False)
    sweep: SweepSpec | None = field(default=None, repr=False)

    @property
    def t_final(self) -> float:
        """The horizon, s."""
        return self.case.t_final

    @property
    def simulate_options(self) -> dict:
        """Keyword arguments of :func:`nonholo.simulate` (besides the case and t_final)."""
        return {"solver": self.solver, "record": self.record, "backend": self.backend}

    def rebuild(self, **options) -> Case:
        """The case again with some builder options changed (e.g. ``force_gain=1.0``), true plant kept."""
        return with_blocks(build_case(BUILDERS[self.family], {**self.options, **options}, self.resolved.get("plant", {})), self.case.blocks)

    def to_toml(self) -> str:
        """The resolved scenario as TOML text (loads back to the same case)."""
        code = " --allow-code" if self.provenance.get("entry_point") or self.provenance.get("blocks") else ""
        source = self.provenance.get("file") or "Python"
        changed = self.provenance.get("overrides") or {}
        if changed:
            source += ", with " + ", ".join(f"{k} = {toml_value(v)}" for k, v in changed.items())
        head = RESOLVED_HEADER.format(version=__version__, source=source, name="scenario.resolved.toml", code=code)
        return head + dumps_toml(self.resolved)


#: A multi-line array of scalars as tomli-w writes it.
_ARRAY = re.compile(r"\[\n((?:    [^\n\[\]{}]+,\n)+)\]")


def dumps_toml(doc: dict) -> str:
    """``doc`` as TOML (tomli-w), with arrays of numbers on one line."""
    import tomli_w

    text = tomli_w.dumps(doc)
    short = _ARRAY.sub(lambda m: "[" + ", ".join(x.strip().rstrip(",") for x in m.group(1).splitlines()) + "]", text)
    return short if tomllib.loads(short) == tomllib.loads(text) else text


# ------------------------------------------------------------------ reading
def _read(path: Path, label: str) -> dict:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(label, [Problem(label, "", None, f"cannot read it: {exc.strerror or exc}")]) from None
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            label, [Problem(label, "", None, f"not UTF-8 text ({exc.reason} at byte {exc.start}); save it as UTF-8")]
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(label, [Problem(label, "", None, f"not valid TOML: {exc}")]) from None


def _apply_overrides(doc: dict, overrides: dict | None, label: str) -> dict:
    """``doc`` with dotted keys set (``{"simulation.t_final": 2.0}``)."""
    doc = copy.deepcopy(doc)
    for dotted, value in (overrides or {}).items():
        *tables, name = dotted.split(".")
        node = doc
        for t in tables:
            node = node.setdefault(t, {})
            if not isinstance(node, dict):
                raise ScenarioError(label, [Problem(label, t, None, f"must be a table to take the override {dotted} = {value!r}")])
        node[name] = value
    return doc


# ------------------------------------------------------------------ resolving
def _normal_draw(v):
    """A draw table (or a number) in plain TOML types: floats for its numbers (a malformed one as it is: reported later)."""
    try:
        if not isinstance(v, dict):
            return float(v)
        return {k: (x if isinstance(x, bool) else [float(y) for y in x] if isinstance(x, list) else float(x)) for k, x in v.items()}
    except (TypeError, ValueError):
        return copy.deepcopy(v)


def _normal(key: Key, v):
    """A value in plain TOML types: floats for numbers, lists for arrays."""
    if key.kind == "draw":
        return _normal_draw(v)
    if key.kind == "number":
        return float(v)
    if key.kind == "integer":
        return int(v)
    if isinstance(v, (tuple, list, np.ndarray)):
        return [float(x) for x in v]
    if key.kind == "numbers":
        return float(v)
    if key.kind == "table":
        return {k: float(x) for k, x in v.items()}
    return v


def _fits(key: Key, v, facts: ModelFacts | None) -> bool:
    """Whether a default list fits the model (the paper's two β̂(0) do not fit wheeled-offset's three: derived then)."""
    if facts is None or key.kind != "vector" or not key.length or not isinstance(v, (tuple, list)):
        return True
    return len(v) == facts.size(key.length)


def _resolve_table(sec: Section, given: dict, family: str, entry: EntryPointModel | None, facts: ModelFacts | None) -> dict:
    if sec.free == "plant":
        return {k: float(v) for k, v in given.items()}
    if sec.free == "sweep":
        return {path: _normal_draw(v) for path, v in flatten_vary(given)}
    if sec.free == "tune":
        return copy.deepcopy(given)
    if sec.free == "builder" and entry is not None:
        return {**entry.defaults, **{k: float(v) for k, v in given.items()}}
    out = {}
    for key in sec.keys_for(family):
        v = given.get(key.name, default_of(key, family))
        if v is not None and (key.name in given or _fits(key, v, facts)):
            out[key.name] = _normal(key, v)
    return out


def _table_at(doc: dict, path: str):
    node = doc
    for part in path.split(".") if path else ():
        node = node.get(part) if isinstance(node, dict) else None
    return node


def _put(out: dict, path: str, table: dict) -> None:
    if not path:
        out.update(table)
        return
    *parents, name = path.split(".")
    node = out
    for p in parents:
        node = node.setdefault(p, {})
    node[name] = table


def resolve_document(doc: dict, family: str, model_name: str, entry: EntryPointModel | None, stem: str) -> dict:
    """The document with the defaults of every key that applies to ``family`` (derived ones are added after the build)."""
    facts = entry.facts if entry is not None else MODEL_FACTS.get(model_name)
    out: dict = {}
    for sec in SECTIONS:
        given = _table_at(doc, sec.path)
        if family not in sec.families or (sec.optional and given is None):
            continue
        _put(out, sec.path, _resolve_table(sec, given or {}, family, entry, facts))
    out["name"] = out.get("name") or stem
    out["model"] = {"family": family, "name": model_name, **{k: v for k, v in out["model"].items() if k not in ("family", "name")}}
    return out


def _fill_derived(resolved: dict, case: Case) -> dict:
    """Defaults the builder derives (T, the car's q0 and β̂(0)) and every true plant parameter, from the built case."""
    out = copy.deepcopy(resolved)
    out["synthesis"].setdefault("T", float(case.assumption.T))
    out["controller"].setdefault("initial_estimates", [float(x) for x in case.controller.initial_estimates])
    out["initial"].setdefault("q0", [float(x) for x in case.initial.q])
    params = case.plant.params
    out["plant"] = {f.name: float(getattr(params, f.name)) for f in dataclasses.fields(params)}
    return out


# ------------------------------------------------------------------ loading
def _model_stage(doc: dict, family: str | None, label: str, folder: Path, allow_code: bool, prior: list[Problem]):
    """(model name, entry point model or None, problems) once the family is known."""
    if family is None:
        return None, None, []
    name = (doc.get("model") or {}).get("name", default_model(family)) if isinstance(doc.get("model"), dict) else default_model(family)
    if isinstance(name, str) and name in MODEL_FACTS:
        return name, None, check_sizes(doc, family, MODEL_FACTS[name], name, label)
    if not is_entry_point(name):
        return name, None, []
    parameters = _table_at(doc, "model.parameters") or {}
    if prior:  # never run code for a file with problems; say that code would be refused too
        return name, None, [] if allow_code else entry_point_model(name, {}, family, folder, label, False)[1]
    entry, problems = entry_point_model(name, dict(parameters), family, folder, label, allow_code)
    if entry is not None:
        problems += check_sizes(doc, family, entry.facts, name, label)
    return name, entry, problems


def with_blocks(case: Case, blocks: tuple) -> Case:
    """``case`` with ``blocks`` added after its own (validated at once: a BlockError names each)."""
    extra = tuple(b for b in blocks if b not in case.blocks)
    return dataclasses.replace(case, blocks=(*case.blocks, *extra)) if extra else case


def _build(resolved: dict, family: str, entry, label: str, blocks: tuple = (), given_baseline: dict | None = None):
    try:
        options = case_options(resolved, family, entry)
        solver, record, backend = run_options(resolved, family)
        case = build_case(BUILDERS[family], options, resolved.get("plant", {}))
        case = with_baseline(case, resolved.get("baseline"), given_baseline)
    except NonholoError as exc:
        raise ScenarioError(label, [problem_of(exc, label, family)]) from None
    try:
        case = with_blocks(case, blocks)
    except NonholoError as exc:
        raise ScenarioError(label, [Problem(label, BLOCKS_KEY, None, str(exc))]) from None
    return options, solver, record, backend, case


def load_scenario(path, *, allow_code: bool = False, overrides: dict | None = None) -> Scenario:
    """Read, check and build a scenario file.

    Parameters
    ----------
    path : path-like
        The TOML file (see docs/scenarios.md).
    allow_code : bool
        Allow ``[model] name = "module:function"``, which imports and runs that code (refused otherwise).
    overrides : dict, optional
        Dotted keys set before checking, e.g. ``{"simulation.t_final": 2.0}``.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Listing every problem found (file, key path, what was found, what is valid): unknown keys, wrong
        types, out-of-range values, wrong list lengths, refused code, a case the builder refuses.
    """
    file = Path(path)
    label = str(path)
    raw = _read(file, label)
    if not raw:  # an empty file would silently run the paper case with every default
        raise ScenarioError(
            label,
            [
                Problem(
                    label,
                    "",
                    None,
                    'the file is empty (no key, no table): it does not say what to run; write at least name = "..." and the '
                    "tables you change (docs/scenarios.md), or run the shipped paper case by name: nonholo run paper",
                )
            ],
        )
    return _load(raw, file.read_bytes(), file, label, allow_code, overrides)


def loads_scenario(text: str, *, name: str = "scenario", folder=".", allow_code: bool = False, overrides: dict | None = None) -> Scenario:
    """:func:`load_scenario` of TOML text (e.g. a resolved scenario sent to a Dask worker).

    ``name`` stands for the file name (the default scenario name, and the label of messages); ``folder`` is
    searched first for an entry point's module.
    """
    label = f"{name}.toml"
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(label, [Problem(label, "", None, f"not valid TOML: {exc}")]) from None
    return _load(doc, text.encode("utf-8"), Path(folder) / label, label, allow_code, overrides)


def _load(raw: dict, data: bytes, file: Path, label: str, allow_code: bool, overrides: dict | None) -> Scenario:
    doc = _apply_overrides(raw, overrides, label)
    given_blocks = doc.pop(BLOCKS_KEY, None)  # not a section of the schema: checked, imported and built by .blocks
    family, problems = check_document(doc, label)
    name, entry, more = _model_stage(doc, family, label, file.parent, allow_code, problems)
    blocks, block_problems = scenario_blocks(given_blocks, file.parent, label, allow_code, run=not (problems or more))
    more = more + block_problems
    # a [sweep] table's problems wait for the case, so that its other problems are reported with them
    in_sweep = [p for p in problems if p.path == "sweep" or p.path.startswith("sweep.")]
    tables = ("sweep", "sweep.vary", "sweep.pose")  # not a table: nothing to check further
    if [p for p in problems if p not in in_sweep or p.path in tables] + more:
        raise_problems(label, problems + more)  # the sweep's too: every problem at once
    resolved = resolve_document(doc, family, name, entry, file.stem)
    if given_blocks is not None:
        resolved[BLOCKS_KEY] = resolved_blocks(given_blocks)
    options, solver, record, backend, case = _build(resolved, family, entry, label, blocks, doc.get("baseline"))
    resolved = _fill_derived(resolved, case)
    facts = entry.facts if entry is not None else MODEL_FACTS[name]
    sweep = sweep_spec(resolved, family, facts, case, label, in_sweep) if "sweep" in resolved else None
    provenance = {
        "file": label,
        "sha256": hashlib.sha256(data).hexdigest(),
        "overrides": dict(overrides or {}),
        "allow_code": bool(allow_code),
        "entry_point": name if entry is not None else None,
        "blocks": [b["entry_point"] for b in resolved.get(BLOCKS_KEY, ())],
        "nonholo": __version__,
    }
    return Scenario(
        name=resolved["name"],
        family=family,
        file=file,
        resolved=resolved,
        case=case,
        solver=solver,
        record=record,
        backend=backend,
        options=options,
        provenance=provenance,
        sweep=sweep,
    )
