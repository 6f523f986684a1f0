"""Checks of a scenario document against :data:`~nonholo.scenarios.schema.SECTIONS`: every problem, collected.

:func:`check_document` checks what the schema alone can tell (unknown keys,
types, choices, ranges, the family's keys, keys that need another);
:func:`check_sizes` what needs the model's sizes and parameter names (list
lengths, ``[plant]`` and ``payload.add`` names).  Both return
:class:`Problem` objects naming the file, the key path, what was found and
what is valid.
"""

from __future__ import annotations

import difflib
import math

from .schema import REQUIRED, SECTIONS, Key, ModelFacts, Section, default_of, describe, section
from .validate_values import (  # noqa: F401 - re-exported
    DRAW_KINDS,
    DRAW_OPTIONS,
    ENTRY_POINT,
    Problem,
    ScenarioError,
    _check_draw_values,
    _check_family,
    _check_integer,
    _check_list,
    _check_model,
    _check_number,
    _check_string,
    _check_table,
    _check_vary,
    _is_draw,
    _is_number,
    _join,
    _pair,
    _type_name,
    _unit,
    check_draw,
    check_value,
    family_of,
    flatten_vary,
    is_entry_point,
    toml_value,
)

__all__ = [
    "Problem",
    "ScenarioError",
    "check_document",
    "check_sizes",
    "check_builder_names",
    "toml_value",
    "family_of",
    "is_entry_point",
    "DRAW_KINDS",
    "DRAW_OPTIONS",
    "check_draw",
    "flatten_vary",
]


# ------------------------------------------------------------------ tables
def _subsections(path: str) -> dict[str, Section]:
    depth = path.count(".") + 1 if path else 0
    return {s.path.split(".")[-1]: s for s in SECTIONS if s.path and s.path.count(".") == depth and s.path.startswith(path)}


def _suggest(name: str, here: list[str], path: str) -> str:
    elsewhere = [_join(s.path, name) for s in SECTIONS if s.key(name) is not None and s.path != path]
    if elsewhere:
        return f"did you mean {elsewhere[0]}? "
    close = _closest(name, here)
    return f"did you mean {_join(path, close)}? " if close else ""


def _unknown(name: str, v, sec: Section, family: str | None, file: str) -> Problem:
    path = _join(sec.path, name)
    here = [k.name for k in sec.keys_for(family)] + list(_subsections(sec.path))
    key = sec.key(name)
    if key is not None:  # a key of another family
        return Problem(
            file,
            path,
            toml_value(v),
            f"applies to the {'/'.join(key.families)} family only, and this scenario is {family}; "
            f"valid keys of {sec.title} for {family}: {', '.join(here)}",
        )
    return Problem(file, path, toml_value(v), f"unknown key; {_suggest(name, here, sec.path)}valid keys of {sec.title}: {', '.join(here)}")


def _check_free(sec: Section, table: dict, file: str) -> list[Problem]:
    """``[plant]`` (names checked with the model) and an entry point's ``[model.parameters]``: finite numbers."""
    out = []
    for name, v in table.items():
        if not _is_number(v) or not math.isfinite(float(v)):
            what = _type_name(v) if not _is_number(v) else "not allowed"
            out.append(Problem(file, _join(sec.path, name), toml_value(v), f"{what}; expected a finite number (SI units)"))
    return out


def _check_tune(table: dict, file: str) -> list[Problem]:
    """``[tune]``: its four keys and their types (the names are the controller's: ``nonholo tune`` checks them)."""
    out = []
    for name, v in table.items():
        if name == "parameters":
            if not (isinstance(v, list) and all(isinstance(x, str) for x in v)):
                out.append(Problem(file, "tune.parameters", toml_value(v), 'expected a list of parameter names, e.g. ["k1", "T"]'))
        elif name in ("bounds", "log", "fixed"):
            if not isinstance(v, dict):
                out.append(Problem(file, f"tune.{name}", toml_value(v), f"expected a table [tune.{name}]"))
        else:
            out.append(Problem(file, f"tune.{name}", toml_value(v), "unknown key; valid keys of [tune]: parameters, bounds, log, fixed"))
    return out


def _check_section(sec: Section, table: dict, family: str | None, file: str, entry_point: bool) -> list[Problem]:
    if sec.free == "sweep":
        return _check_vary(table, file)
    if sec.free == "tune":
        return _check_tune(table, file)
    if sec.free == "plant" or (sec.free == "builder" and entry_point):
        return _check_free(sec, table, file)
    subs = _subsections(sec.path)
    out = []
    for name, v in table.items():
        key = sec.key(name)
        if name in subs:
            continue
        if key is None or (family is not None and family not in key.families):
            out.append(_unknown(name, v, sec, family, file))
        else:
            out += check_value(key, v, _join(sec.path, name), file, family)
    if sec.optional:
        out += [
            Problem(file, _join(sec.path, k.name), None, f"missing; a {sec.title} table needs it: {describe(k, family)}{_unit(k)}")
            for k in sec.keys_for(family)
            if k.name not in table and default_of(k, family or "paper") is REQUIRED
        ]
    return out


def _walk(doc: dict, path: str, family: str | None, file: str, entry_point: bool) -> list[Problem]:
    """Check the table at ``path`` and, below it, its sub-tables."""
    sec = section(path)
    out = _check_section(sec, doc, family, file, entry_point)
    for name, sub in _subsections(path).items():
        if name not in doc:
            continue
        if family is not None and family not in sub.families:
            out.append(
                Problem(
                    file,
                    sub.path,
                    toml_value(doc[name]),
                    f"applies to the {'/'.join(sub.families)} family only, and this scenario is {family}",
                )
            )
        elif not isinstance(doc[name], dict):
            out.append(Problem(file, sub.path, toml_value(doc[name]), f"{_type_name(doc[name])}; expected a table {sub.title}"))
        else:
            out += _walk(doc[name], sub.path, family, file, entry_point)
    return out


def _check_cross(doc: dict, file: str) -> list[Problem]:
    """Keys that need another: the digital controller's conditions need control_rate."""
    cond = doc.get("conditions")
    if not isinstance(cond, dict) or "control_rate" in cond:
        return []
    out = []
    digital = {
        "delay": lambda v: v > 0,
        "noise_q_std": lambda v: v > 0,
        "noise_dq_std": lambda v: v > 0,
        "torque_rate_limit": math.isfinite,
    }
    for name, on in digital.items():
        values = cond.get(name)
        values = values if isinstance(values, list) else [values]
        if any(_is_number(v) and on(float(v)) for v in values):
            out.append(
                Problem(
                    file,
                    f"conditions.{name}",
                    toml_value(cond[name]),
                    "acts on a digital controller and needs conditions.control_rate (Hz); give control_rate, e.g. 100.0, or turn it off",
                )
            )
    return out


def check_document(doc: dict, file: str) -> tuple[str | None, list[Problem]]:
    """The family and every problem the schema can tell of a parsed TOML document."""
    family = family_of(doc)
    model = doc.get("model") if isinstance(doc.get("model"), dict) else {}
    entry_point = is_entry_point(model.get("name"))
    problems = _walk(doc, "", family, file, entry_point) + _check_family(doc, file, family) + _check_cross(doc, file)
    return family, problems


# ------------------------------------------------------------------ sizes and names
def _check_length(key: Key, v, path: str, file: str, size: int) -> Problem | None:
    if not isinstance(v, list) or not all(_is_number(x) for x in v):
        return None  # a type problem, reported already (or a scalar where one is allowed)
    if len(v) == size or (key.kind == "numbers" and len(v) == 1):
        return None
    want = f"1 or {size}" if key.kind == "numbers" else f"{size}"
    return Problem(file, path, toml_value(v), f"has {len(v)} values; the model needs {want} ({describe(key, size=size)})")


def _closest(name: str, valid) -> str | None:
    """The valid name closest to ``name`` (the same but for case first), or None."""
    same = [v for v in valid if v.lower() == name.lower()]
    close = same or difflib.get_close_matches(name, list(valid), n=1, cutoff=0.6)
    return close[0] if close else None


def _check_names(table, path: str, file: str, valid: tuple[str, ...], what: str) -> list[Problem]:
    if not isinstance(table, dict):
        return []
    out = []
    for name, v in table.items():
        if name not in valid:
            close = _closest(name, valid)
            hint = f"did you mean {_join(path, close)}? " if close else ""
            out.append(Problem(file, _join(path, name), toml_value(v), f"not a parameter of {what}; {hint}valid: {', '.join(valid)}"))
    return out


def check_sizes(doc: dict, family: str, facts: ModelFacts, model_name: str, file: str) -> list[Problem]:
    """List lengths against the model's sizes, and the parameter names of ``[plant]`` and ``payload.add``."""
    out = []
    for sec in SECTIONS:
        table = _table_at(doc, sec.path)
        for key in sec.keys_for(family):
            if key.length and isinstance(table, dict) and key.name in table:
                p = _check_length(key, table[key.name], _join(sec.path, key.name), file, facts.size(key.length))
                out += [p] if p else []
    what = f"the model {model_name!r}"
    out += _check_names(doc.get("plant"), "plant", file, facts.parameters, what)
    out += _check_positive(doc.get("plant"), "plant", file, facts.positive, what)
    payload = _table_at(doc, "conditions.payload")
    if isinstance(payload, dict):
        out += _check_names(payload.get("add"), "conditions.payload.add", file, facts.parameters, what)
    return out


def _check_positive(table, path: str, file: str, positive: tuple[str, ...], what: str) -> list[Problem]:
    """The true parameters that must be positive (a mass, an inertia, a length) and are not."""
    if not isinstance(table, dict):
        return []
    return [
        Problem(file, _join(path, name), toml_value(v), f"must be positive for {what} (a mass, an inertia or a length, SI units)")
        for name, v in table.items()
        if name in positive and _is_number(v) and math.isfinite(float(v)) and not float(v) > 0
    ]


def check_builder_names(doc: dict, valid: tuple[str, ...], has_kwargs: bool, entry: str, file: str) -> list[Problem]:
    """An entry point's ``[model.parameters]`` against its keyword arguments."""
    table = _table_at(doc, "model.parameters")
    if has_kwargs or not isinstance(table, dict):
        return []
    return _check_names(table, "model.parameters", file, valid, f"{entry} (its keyword arguments)")


def _table_at(doc: dict, path: str):
    node = doc
    for part in path.split(".") if path else ():
        node = node.get(part) if isinstance(node, dict) else None
    return node
