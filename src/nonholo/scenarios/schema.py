"""The scenario schema, as data: one definition read by the validator, the resolver, the resolved-file writer and the docs.

A scenario file is a TOML document made of the :data:`SECTIONS` below.  Each
:class:`Key` says what it accepts (``kind``, range, choices, length), its unit,
which case families it applies to, and where its value goes (``source``: an
option of :func:`nonholo.paper_case` / :func:`nonholo.car_case`, a field of
:class:`nonholo.Conditions`, :class:`nonholo.InputDisturbance`,
:class:`nonholo.Payload`, :class:`nonholo.AdaptationSafeguards`,
:class:`nonholo.SolverOptions` or :class:`nonholo.RecordOptions`).  Defaults
are read from those objects (:func:`default_of`), so the schema cannot
disagree with them.  TOML has no null: a key whose default is None is
simply absent, and an absent key means "off" or "derived" (see ``absent``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from ..cases import CAR_DEFAULTS, PAPER_DEFAULTS
from ..conditions import Conditions, InputDisturbance, Payload
from ..controllers import AdaptationSafeguards
from ..simulation.options import SOLVER_METHODS, RecordOptions, SolverOptions
from .schema_case import CASE_SECTIONS
from .schema_keys import (
    _DEFAULT_MODEL,
    _FROM_SOURCE,
    _N,
    BACKEND_CHOICES,
    FAMILIES,
    FAMILY_MODELS,
    KINDS,
    MODEL_FACTS,
    REQUIRED,
    Key,
    ModelFacts,
    Section,
)
from .schema_loop import LOOP_SECTIONS

__all__ = [
    "FAMILIES",
    "KINDS",
    "Key",
    "Section",
    "ModelFacts",
    "SECTIONS",
    "MODEL_FACTS",
    "FAMILY_MODELS",
    "SOLVER_METHODS",
    "BACKEND_CHOICES",
    "REQUIRED",
    "section",
    "default_of",
    "describe",
]

#: Every section of a scenario file, in order: the case's (:mod:`.schema_case`), then the loop's and the studies' (:mod:`.schema_loop`).
SECTIONS: tuple[Section, ...] = CASE_SECTIONS + LOOP_SECTIONS

_BY_PATH = {s.path: s for s in SECTIONS}

_CLASSES = {
    "conditions": Conditions,
    "disturbance": InputDisturbance,
    "payload": Payload,
    "safeguards": AdaptationSafeguards,
    "solver": SolverOptions,
    "record": RecordOptions,
}
_CASE_DEFAULTS = {"paper": PAPER_DEFAULTS, "car": CAR_DEFAULTS}


def section(path: str) -> Section | None:
    """The section at dotted ``path`` (None if there is none)."""
    return _BY_PATH.get(path)


def default_of(key: Key, family: str) -> Any:
    """The default of ``key`` for ``family``: given, or read from the object its value goes to (None: absent)."""
    if key.default is not _FROM_SOURCE:
        return key.default.get(family) if isinstance(key.default, dict) else key.default
    target, name = key.source
    if target == "case":
        return _CASE_DEFAULTS[family][name]
    field = {f.name: f for f in dataclasses.fields(_CLASSES[target])}[name]
    if field.default is not dataclasses.MISSING:
        return field.default
    return REQUIRED  # no default (Payload.time) or a mutable one (Payload.add): given with its table


def default_model(family: str) -> str:
    """The built-in model of ``family`` when ``[model] name`` is absent."""
    return _DEFAULT_MODEL[family]


def family_size(family: str) -> int:
    """n, the coordinates of every model of ``family``."""
    return _N[family]


def _bound(key: Key) -> str:
    parts = []
    if key.low is not None:
        parts.append(f"{'>' if key.low_open else '>='} {_number(key.low)}")
    if key.high is not None:
        parts.append(f"{'<' if key.high_open else '<='} {_number(key.high)}")
    return " and ".join(parts)


def _number(x: float) -> str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(float(x)) if x != int(x) or abs(x) >= 1e6 else str(int(x))


def describe(key: Key, family: str | None = None, size: int | None = None) -> str:
    """What ``key`` accepts, in words (used in error messages and in docs/scenarios.md)."""
    bound = _bound(key)
    each = f"{bound}" if bound else ""
    inf = " (inf allowed)" if key.inf else ""
    count = {"n": "coordinate", "n-1": "entry of K", "p": "unknown parameter", "r": "input", "m": "constraint"}.get(key.length or "", "")
    choices = key.choices_for(family)
    if key.kind == "string" and choices:
        return "one of " + ", ".join(f'"{c}"' for c in choices)
    if key.kind == "number":
        return f"a number {each}".rstrip() + inf
    if key.kind == "integer":
        return f"an integer {each}".rstrip()
    if key.kind == "numbers":
        many = f"{size} numbers" if size else f"one per {count}"
        return f"a number {each}".rstrip() + inf + f", or a list of {many}" + (f" {each}" if each else "")
    if key.kind == "vector":
        many = f"{size} numbers" if size else f"numbers, one per {count}"
        return f"a list of {many}"
    if key.kind == "gain":
        many = f"{size} numbers" if size else f"numbers, one per {count}"
        return " or ".join(f'"{c}"' for c in choices) + f", or a list of {many}"
    if key.kind == "model":
        return "a built-in model name (" + ", ".join(f'"{m}"' for m in _models_of(family)) + ") or 'module:function'"
    if key.kind == "table":
        return "a table of parameter names and numbers"
    if key.kind == "draw":
        return "a number, or a draw table (`{ uniform = [low, high] }`, `normal`, `lognormal`, `grid`; see docs/sweeps.md)"
    return KINDS[key.kind]


def _models_of(family: str | None) -> tuple[str, ...]:
    if family in FAMILY_MODELS:
        return FAMILY_MODELS[family]
    return tuple(MODEL_FACTS)
