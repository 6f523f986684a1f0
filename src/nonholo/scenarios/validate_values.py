"""The values of a scenario document checked against the schema: :class:`Problem`, :class:`ScenarioError`, one
key's value, the family, draws (see :mod:`nonholo.scenarios.validate`)."""

from __future__ import annotations

import datetime
import difflib
import json
import math
import re
from dataclasses import dataclass

from ..errors import InputError
from .schema import FAMILIES, FAMILY_MODELS, MODEL_FACTS, Key, describe

#: How a sweep draws a value: the key of a draw table that names its distribution.
DRAW_KINDS = ("grid", "uniform", "normal", "lognormal")
#: The other keys of a draw table.
DRAW_OPTIONS = ("low", "high", "relative")

#: ``module:function`` (dotted module, one function name).
ENTRY_POINT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*:[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class Problem:
    """One problem of a scenario file.

    Attributes
    ----------
    file : str
        The scenario file.
    path : str
        Key path, e.g. ``conditions.torque_limit`` ("" for the whole file).
    found : str or None
        What was found, as TOML (None when the key is missing).
    message : str
        What is wrong and what is valid.
    """

    file: str
    path: str
    found: str | None
    message: str

    def __str__(self) -> str:
        where = f"{self.file}: {self.path}" if self.path else self.file
        return f"{where}{f' = {self.found}' if self.found is not None else ''}: {self.message}"


class ScenarioError(InputError):
    """A scenario file that cannot be used; ``problems`` lists every problem found (all reported at once)."""

    def __init__(self, file: str, problems: list[Problem]):
        self.file = file
        self.problems = list(problems)
        head = "1 problem" if len(self.problems) == 1 else f"{len(self.problems)} problems"
        super().__init__(f"{head} in the scenario {file}:\n" + "\n".join(f"  - {p}" for p in self.problems))


# ------------------------------------------------------------------ values
def toml_value(v) -> str:
    """``v`` written as TOML (for messages)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, float):
        return ("inf" if v > 0 else "-inf") if math.isinf(v) else ("nan" if math.isnan(v) else repr(v))
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }" if v else "{}"
    if isinstance(v, (datetime.date, datetime.time)):
        return v.isoformat()
    return repr(v)


def _type_name(v) -> str:
    for kind, name in (
        (bool, "a boolean"),
        (str, "a string"),
        (int, "an integer"),
        (float, "a float"),
        (list, "an array"),
        (dict, "a table"),
    ):
        if isinstance(v, kind):
            return name
    return "a date/time" if isinstance(v, (datetime.date, datetime.time)) else type(v).__name__


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def is_entry_point(name) -> bool:
    """Whether a model name is a Python entry point ``module:function``."""
    return isinstance(name, str) and bool(ENTRY_POINT.match(name))


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _unit(key: Key) -> str:
    return f", in {key.unit}" if key.unit else ""


# ------------------------------------------------------------------ the family
def family_of(doc: dict) -> str | None:
    """The case family a document asks for: ``model.family``, else inferred from ``model.name`` (paper by default).

    None when it cannot be told (a bad family, an entry point without one); :func:`check_document` says why.
    """
    model = doc.get("model") if isinstance(doc.get("model"), dict) else {}
    family, name = model.get("family"), model.get("name")
    if family is not None:
        return family if family in FAMILIES else None
    if name is None:
        return "paper"
    if isinstance(name, str) and name in MODEL_FACTS:
        return MODEL_FACTS[name].family
    return None


def _check_family(doc: dict, file: str, family: str | None) -> list[Problem]:
    model = doc.get("model") if isinstance(doc.get("model"), dict) else {}
    name = model.get("name")
    if "family" not in model and is_entry_point(name):
        return [Problem(file, "model.family", None, f'missing; a model given by an entry point ({name}) needs family = "paper" or "car"')]
    if family is not None and isinstance(name, str) and name in MODEL_FACTS and name not in FAMILY_MODELS[family]:
        valid = ", ".join(f'"{m}"' for m in FAMILY_MODELS[family])
        return [Problem(file, "model.name", toml_value(name), f"is a {MODEL_FACTS[name].family} model; family {family} takes {valid}")]
    return []


# ------------------------------------------------------------------ one value
def _check_number(key: Key, v, path: str, file: str) -> Problem | None:
    if not _is_number(v):
        return Problem(file, path, toml_value(v), f"{_type_name(v)}; expected {describe(key)}{_unit(key)}")
    x = float(v)
    if math.isnan(x) or (math.isinf(x) and not key.inf):
        return Problem(file, path, toml_value(v), f"not allowed; expected {describe(key)}{_unit(key)}")
    low_bad = key.low is not None and (x < key.low or (key.low_open and x == key.low))
    high_bad = key.high is not None and (x > key.high or (key.high_open and x == key.high))
    if low_bad or high_bad:
        return Problem(file, path, toml_value(v), f"out of range; expected {describe(key)}{_unit(key)}")
    return None


def _check_integer(key: Key, v, path: str, file: str) -> Problem | None:
    if not (isinstance(v, int) and not isinstance(v, bool)):
        return Problem(file, path, toml_value(v), f"{_type_name(v)}; expected {describe(key)}")
    return _check_number(key, v, path, file)


def _check_list(key: Key, v, path: str, file: str, *, scalar_ok: bool) -> list[Problem]:
    if scalar_ok and not isinstance(v, list):
        p = _check_number(key, v, path, file)
        return [] if p is None else [p]
    if not isinstance(v, list) or not v:
        what = "an empty array" if isinstance(v, list) else _type_name(v)
        return [Problem(file, path, toml_value(v), f"{what}; expected {describe(key)}{_unit(key)}")]
    out = []
    for i, x in enumerate(v):
        p = _check_number(key, x, f"{path}[{i}]", file)
        if p is not None:
            out.append(p)
    return out


def _check_string(key: Key, v, path: str, file: str, family: str | None) -> Problem | None:
    if not isinstance(v, str):
        return Problem(file, path, toml_value(v), f"{_type_name(v)}; expected {describe(key, family)}")
    choices = key.choices_for(family)
    if choices and v not in choices:
        close = difflib.get_close_matches(v, choices, n=1)
        hint = f' (did you mean "{close[0]}"?)' if close else ""
        return Problem(file, path, toml_value(v), f"not a valid choice{hint}; expected {describe(key, family)}")
    return None


def _check_model(key: Key, v, path: str, file: str, family: str | None) -> Problem | None:
    if not isinstance(v, str):
        return Problem(file, path, toml_value(v), f"{_type_name(v)}; expected {describe(key, family)}")
    if v in MODEL_FACTS or is_entry_point(v):
        return None
    close = difflib.get_close_matches(v, list(MODEL_FACTS), n=1)
    hint = f'did you mean "{close[0]}"? ' if close else ""
    return Problem(
        file,
        path,
        toml_value(v),
        f"not a built-in model (`nonholo models` lists them) nor 'module:function'; {hint}expected {describe(key, family)}",
    )


def _check_table(key: Key, v, path: str, file: str) -> list[Problem]:
    if not isinstance(v, dict):
        return [Problem(file, path, toml_value(v), f"{_type_name(v)}; expected {describe(key)}")]
    number = Key(key.name, "number", key.doc)
    return [p for name, x in v.items() if (p := _check_number(number, x, f"{path}.{name}", file)) is not None]


# ------------------------------------------------------------------ draw tables (sweeps)
def _pair(v, path: str, file: str, what: str) -> list[Problem]:
    if not (isinstance(v, list) and len(v) == 2 and all(_is_number(x) and math.isfinite(float(x)) for x in v)):
        return [Problem(file, path, toml_value(v), f"expected [{what}], two finite numbers")]
    return []


def _check_draw_values(kind: str, v, path: str, file: str) -> list[Problem]:
    if kind == "grid":
        if not isinstance(v, list) or not v or not all(_is_number(x) and math.isfinite(float(x)) for x in v):
            return [Problem(file, path, toml_value(v), "expected a non-empty list of finite numbers (the grid values)")]
        return []
    what = {"uniform": "low, high", "normal": "mean, standard deviation", "lognormal": "median, standard deviation of the log"}[kind]
    out = _pair(v, path, file, what)
    if out:
        return out
    a, b = (float(x) for x in v)
    if kind == "uniform" and not a < b:
        return [Problem(file, path, toml_value(v), "expected low < high")]
    if kind != "uniform" and b <= 0:
        return [Problem(file, path, toml_value(v), "the standard deviation must be > 0")]
    if kind == "lognormal" and a <= 0:
        return [Problem(file, path, toml_value(v), "the median of a log-normal draw must be > 0")]
    return []


def check_draw(v, path: str, file: str, *, number_ok: bool = False) -> list[Problem]:
    """The problems of a draw table (``{ uniform = [a, b] }``, ``normal``, ``lognormal``, ``grid``; ``low``, ``high``, ``relative``)."""
    if number_ok and _is_number(v):
        return [] if math.isfinite(float(v)) else [Problem(file, path, toml_value(v), "expected a finite number or a draw table")]
    if not isinstance(v, dict):
        return [Problem(file, path, toml_value(v), f"{_type_name(v)}; expected a draw table such as {{ uniform = [low, high] }}")]
    kinds = [k for k in DRAW_KINDS if k in v]
    valid = ", ".join((*DRAW_KINDS, *DRAW_OPTIONS))
    out = [
        Problem(file, f"{path}.{k}", toml_value(x), f"unknown key of a draw table; valid: {valid}") for k, x in v.items() if k not in valid
    ]
    if len(kinds) != 1:
        found = "none" if not kinds else ", ".join(kinds)
        return out + [Problem(file, path, toml_value(v), f"names {found}; a draw table names exactly one of {', '.join(DRAW_KINDS)}")]
    kind = kinds[0]
    out += _check_draw_values(kind, v[kind], f"{path}.{kind}", file)
    for bound in ("low", "high"):
        if bound in v:
            if kind in ("grid", "uniform"):
                out.append(
                    Problem(file, f"{path}.{bound}", toml_value(v[bound]), f"bounds apply to normal and lognormal draws, not {kind}")
                )
            elif not _is_number(v[bound]):
                out.append(Problem(file, f"{path}.{bound}", toml_value(v[bound]), f"{_type_name(v[bound])}; expected a number"))
    if _is_number(v.get("low")) and _is_number(v.get("high")) and not float(v["low"]) < float(v["high"]):
        out.append(Problem(file, path, toml_value(v), "expected low < high"))
    if "relative" in v and not isinstance(v["relative"], bool):
        out.append(Problem(file, f"{path}.relative", toml_value(v["relative"]), "expected true or false"))
    return out


def _is_draw(v) -> bool:
    return isinstance(v, dict) and any(k in v for k in DRAW_KINDS)


def flatten_vary(table: dict, prefix: str = "") -> list[tuple[str, object]]:
    """``[sweep.vary]`` as (key path, draw) pairs: ``plant.m = {...}`` (nested tables) and ``"plant.m" = {...}`` alike."""
    out = []
    for name, v in table.items():
        path = f"{prefix}.{name}" if prefix else name
        if isinstance(v, dict) and v and not _is_draw(v):
            out += flatten_vary(v, path)
        else:
            out.append((path, v))
    return out


def _check_vary(table: dict, file: str) -> list[Problem]:
    """``[sweep.vary]``: every entry a draw table (its key path is checked with the model, see nonholo.scenarios.sweep)."""
    out = []
    for path, v in flatten_vary(table):
        out += check_draw(v, f"sweep.vary.{json.dumps(path) if '.' in path or '[' in path else path}", file)
    return out


def check_value(key: Key, v, path: str, file: str, family: str | None) -> list[Problem]:
    """The problems of one value (type, choices, range; not the sizes)."""
    if key.kind == "draw":
        return check_draw(v, path, file, number_ok=True)
    if key.kind == "number":
        return [p] if (p := _check_number(key, v, path, file)) else []
    if key.kind == "integer":
        return [p] if (p := _check_integer(key, v, path, file)) else []
    if key.kind == "bool":
        return [] if isinstance(v, bool) else [Problem(file, path, toml_value(v), f"{_type_name(v)}; expected true or false")]
    if key.kind == "string":
        return [p] if (p := _check_string(key, v, path, file, family)) else []
    if key.kind == "model":
        return [p] if (p := _check_model(key, v, path, file, family)) else []
    if key.kind in ("numbers", "vector"):
        return _check_list(key, v, path, file, scalar_ok=key.kind == "numbers")
    if key.kind == "gain":
        if isinstance(v, str):
            return [p] if (p := _check_string(key, v, path, file, family)) else []
        return _check_list(key, v, path, file, scalar_ok=False)
    return _check_table(key, v, path, file)
