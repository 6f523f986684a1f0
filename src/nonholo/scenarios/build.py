"""From a resolved scenario to the objects of a run: the model, the case, the conditions and the simulate options."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import re
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

from ..cases import car_case, paper_case
from ..conditions import Conditions, InputDisturbance, Payload
from ..controllers import AdaptationSafeguards
from ..controllers.composite import CompositeAdaptation
from ..errors import ForceNotControllableWarning, InputError, NonholoError
from ..models.base import MechanicalModel
from ..simulation.case import Case
from ..simulation.options import RecordOptions, SolverOptions
from .schema import SECTIONS, ModelFacts, family_size
from .validate import Problem, ScenarioError, toml_value

__all__ = ["EntryPointModel", "import_entry_point", "entry_point_model", "case_options", "run_options", "build_case", "BUILDERS"]

#: The case builder of each family.
BUILDERS: dict[str, Callable[..., Case]] = {"paper": paper_case, "car": car_case}

#: Where an error of an object's own checks points in the scenario (by the prefix of its message).
_PREFIXES = (
    ("AdaptationSafeguards", "adaptation"),
    ("KanayamaGains", "baseline"),
    ("paper-nonadaptive takes", "baseline"),
    ("InputDisturbance", "conditions.disturbance"),
    ("Payload", "conditions.payload"),
    ("Conditions", "conditions"),
    ("SolverOptions", "simulation"),
    ("RecordOptions", "simulation"),
)


@dataclasses.dataclass(frozen=True)
class EntryPointModel:
    """A model built by a Python entry point: the object, the facts the validator needs, its keyword defaults."""

    model: MechanicalModel
    facts: ModelFacts
    defaults: dict


def _refusal(name: str) -> str:
    module, function = name.split(":")
    return (
        f"a Python entry point: using this scenario imports the module {module!r} and calls {function}(), which runs code "
        "from outside nonholo with your permissions; it is refused unless you allow code (nonholo run --allow-code, "
        "or load_scenario(path, allow_code=True)) — allow it only for a file you trust"
    )


def import_entry_point(name: str, folder: Path) -> Callable:
    """The function of ``module:function``, importing the module with ``folder`` (the scenario's) first on sys.path."""
    module_name, function = name.split(":")
    sys.path.insert(0, str(folder))
    try:
        module = importlib.import_module(module_name)
    finally:
        sys.path.remove(str(folder))
    fn = getattr(module, function, None)
    if not callable(fn):
        raise AttributeError(f"module {module_name!r} ({getattr(module, '__file__', '?')}) has no function {function!r}")
    return fn


def _keyword_defaults(fn: Callable) -> tuple[dict, tuple[str, ...], bool]:
    """(numeric keyword defaults, every keyword name, whether it takes **kwargs) of ``fn``."""
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return {}, (), True
    names = tuple(p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY))
    defaults = {
        p.name: float(p.default)
        for p in params
        if p.name in names and isinstance(p.default, (int, float)) and not isinstance(p.default, bool)
    }
    return defaults, names, any(p.kind is p.VAR_KEYWORD for p in params)


def _facts_of(model: MechanicalModel, family: str) -> ModelFacts:
    params = getattr(model.params, "__dataclass_fields__", {})
    return ModelFacts(family, model.n_coords, model.n_constraints, model.n_inputs, tuple(model.parameter_names), tuple(params))


def entry_point_model(
    name: str, parameters: dict, family: str, folder: Path, file: str, allow_code: bool
) -> tuple[EntryPointModel | None, list]:
    """Import and call an entry point (only with ``allow_code``); (the model, problems)."""
    path, found = "model.name", toml_value(name)
    if not allow_code:
        return None, [Problem(file, path, found, _refusal(name))]
    try:
        fn = import_entry_point(name, folder)
    except Exception as exc:  # any failure of foreign code is reported, never a traceback
        return None, [
            Problem(file, path, found, f"cannot import it: {type(exc).__name__}: {exc} (searched the scenario's folder, then sys.path)")
        ]
    defaults, names, kwargs = _keyword_defaults(fn)
    unknown = [k for k in parameters if k not in names and not kwargs]
    if unknown:
        return None, [
            Problem(
                file, f"model.parameters.{k}", toml_value(parameters[k]), f"not a keyword argument of {name}; valid: {', '.join(names)}"
            )
            for k in unknown
        ]
    try:
        model = fn(**parameters)
    except Exception as exc:
        return None, [Problem(file, path, found, f"calling it with [model.parameters] failed: {type(exc).__name__}: {exc}")]
    if not isinstance(model, MechanicalModel):
        return None, [Problem(file, path, found, f"returned {type(model).__name__}; it must return a nonholo MechanicalModel")]
    n = family_size(family)
    if model.n_coords != n:
        return None, [Problem(file, path, found, f"returned a model with n = {model.n_coords} coordinates; family {family} needs n = {n}")]
    return EntryPointModel(model, _facts_of(model, family), defaults), []


# ------------------------------------------------------------------ objects
def _table(resolved: dict, path: str) -> dict:
    node = resolved
    for part in path.split(".") if path else ():
        node = node.get(part, {})
    return node


def _sourced(resolved: dict, target: str, family: str) -> dict:
    """{field: value} of every resolved key whose value goes to ``target``."""
    out = {}
    for sec in SECTIONS:
        table = _table(resolved, sec.path)
        for key in sec.keys_for(family):
            if key.source and key.source[0] == target and key.name in table:
                out[key.source[1]] = table[key.name]
    return out


def _tuple(v):
    return tuple(v) if isinstance(v, list) else v


def conditions_of(resolved: dict, family: str) -> Conditions:
    """The :class:`~nonholo.Conditions` of a resolved scenario."""
    cond = {k: _tuple(v) for k, v in _sourced(resolved, "conditions", family).items()}
    sub = resolved.get("conditions", {})
    if "disturbance" in sub:
        cond["disturbance"] = InputDisturbance(**{k: _tuple(v) for k, v in _sourced(resolved, "disturbance", family).items()})
    if "payload" in sub:
        cond["payload"] = Payload(**_sourced(resolved, "payload", family))
    return Conditions(**cond)


def safeguards_of(resolved: dict, family: str) -> AdaptationSafeguards | None:
    """The safeguards of a resolved scenario (None when none is on: the paper's law)."""
    sg = AdaptationSafeguards(**{k: _tuple(v) for k, v in _sourced(resolved, "safeguards", family).items()})
    return sg if sg.active else None


def case_options(resolved: dict, family: str, entry: EntryPointModel | None) -> dict:
    """The keyword arguments of :func:`nonholo.paper_case` / :func:`nonholo.car_case` for a resolved scenario."""
    options = {k: _tuple(v) for k, v in _sourced(resolved, "case", family).items()}
    if entry is not None:
        for name in resolved["model"].get("parameters", {}):
            options.pop(name, None)  # the entry point's arguments, not the built-in model's
        options["model"] = entry.model
        if family == "car" and hasattr(entry.model.params, "ell"):
            options["ell"] = float(entry.model.params.ell)  # the chained transform's wheelbase
    else:
        options["model"] = resolved["model"]["name"]
    options["conditions"] = conditions_of(resolved, family)
    options["safeguards"] = safeguards_of(resolved, family)
    composite = {k: v for k, v in _sourced(resolved, "composite", family).items() if v is not None}
    if composite:
        if options.get("composite") is not True:
            raise InputError("[controller] composite_bandwidth shapes the composite filter; add `composite = true` (or drop it)")
        options["composite"] = CompositeAdaptation(**composite)
    return options


def run_options(resolved: dict, family: str) -> tuple[SolverOptions, RecordOptions, str]:
    """(solver, record, backend) of a resolved scenario."""
    return (
        SolverOptions(**_sourced(resolved, "solver", family)),
        RecordOptions(**_sourced(resolved, "record", family)),
        _sourced(resolved, "run", family)["backend"],
    )


def with_true_plant(case: Case, true: dict) -> Case:
    """``case`` with its plant replaced by ``model.replace(**true)`` where a true parameter differs from the nominal one."""
    params = case.plant.params
    changes = {k: float(v) for k, v in true.items() if float(getattr(params, k)) != float(v)}
    if not changes:
        return case
    plant = case.plant.replace(**changes)
    info = {**case.info, "nominal_parameters": case.info.get("plant_parameters"), "plant_parameters": dataclasses.asdict(plant.params)}
    return dataclasses.replace(case, plant=plant, info=info)


#: The ``[baseline]`` keys of the Kanayama laws (``paper-nonadaptive`` takes none).
KANAYAMA_KEYS = ("kx", "ky", "ktheta", "velocity")


def with_baseline(case: Case, table: dict | None, given: dict | None = None) -> Case:
    """``case`` running the ``[baseline]`` law (``nonholo compare``'s, :func:`~nonholo.controllers.baseline_case`), if any.

    ``given`` is the table as written: a Kanayama gain given to ``paper-nonadaptive`` is refused.
    """
    if not table:
        return case
    from ..controllers.baselines import KanayamaGains, baseline_case

    name = table["controller"]
    if name == "paper-nonadaptive":
        extra = [k for k in KANAYAMA_KEYS if k in (given or {})]
        if extra:
            raise InputError(f"paper-nonadaptive takes no Kanayama gain, but {', '.join(extra)} is given; remove it or pick a Kanayama law")
        gains = None
    else:
        gains = KanayamaGains(**{k: _tuple(table[k]) for k in KANAYAMA_KEYS})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)  # the paper controller it is built from already warned
        out = baseline_case(case, name, gains=gains)
    return dataclasses.replace(out, info={**out.info, "baseline": name})


class TruePlantError(InputError):
    """``[plant]`` gave a value the model refuses; ``key`` is its path (``plant.m``)."""

    def __init__(self, message: str, key: str):
        super().__init__(message)
        self.key = key


def build_case(builder: Callable[..., Case], options: dict, true: dict) -> Case:
    """The case from its builder options, with the true plant parameters applied (a refused one: :class:`TruePlantError`)."""
    try:
        case = builder(**options)
    except InputError as exc:
        named = re.match(r"parameter (\w+)=", str(exc))
        payload = getattr(options.get("conditions"), "payload", None)
        if named and payload is not None and named.group(1) in (payload.add or {}):  # the payload made it impossible
            raise TruePlantError(str(exc), f"conditions.payload.add.{named.group(1)}") from None
        raise
    try:
        return with_true_plant(case, true)
    except InputError as exc:
        named = re.match(r"parameter (\w+)=", str(exc))
        raise TruePlantError(str(exc), f"plant.{named.group(1)}" if named and named.group(1) in true else "plant") from None


def problem_of(exc: NonholoError, file: str, family: str) -> Problem:
    """An error of a builder or an object's own check, as a Problem pointing at the likeliest key."""
    text = str(exc)
    if isinstance(exc, TruePlantError):
        return Problem(file, exc.key, None, text)
    for prefix, path in _PREFIXES:
        if text.startswith(prefix):
            return Problem(file, path, None, text)
    for sec in SECTIONS:
        for key in sec.keys_for(family):
            if not (key.source and key.source[0] == "case"):
                continue
            for name in {key.name, key.source[1]}:
                follows = r"\s*=" if len(name) == 1 else r"(\s*=|\s)"  # "m" alone is too common a word
                if re.search(rf"(?<![\w.]){re.escape(name)}{follows}", text):
                    return Problem(file, f"{sec.path}.{key.name}", None, text)
    return Problem(file, "(the case)", None, text)


def raise_problems(file: str, problems: list[Problem]) -> None:
    """Raise one ScenarioError listing ``problems`` (if any)."""
    if problems:
        raise ScenarioError(file, problems)
