"""The vocabulary of the scenario schema: key kinds, :class:`Key`, :class:`Section`, the built-in models' facts."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..cases import PAPER_MODELS
from ..controllers.baselines import BASELINES

__all__ = [
    "FAMILIES",
    "KINDS",
    "Key",
    "Section",
    "ModelFacts",
    "MODEL_FACTS",
    "FAMILY_MODELS",
    "BACKEND_CHOICES",
    "BASELINE_LAWS",
    "REQUIRED",
]

#: The case families: the builder a scenario goes through (:func:`nonholo.paper_case`, :func:`nonholo.car_case`).
FAMILIES = ("paper", "car")

#: What each kind of key accepts (TOML types).
KINDS = {
    "number": "a number",
    "integer": "an integer",
    "string": "a string",
    "bool": "true or false",
    "numbers": "a number, or a list of numbers",
    "vector": "a list of numbers",
    "gain": "a string or a list of numbers",
    "model": "a built-in model name or a Python entry point 'module:function'",
    "table": "a table of numbers",
    "draw": "a number, or a draw table such as { uniform = [low, high] }",
}


#: Backends of :func:`nonholo.simulate`.
BACKEND_CHOICES = ("scipy", "compiled")


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: The default of a key that must be given when its table is present.
REQUIRED = _Required()
_FROM_SOURCE = object()


@dataclass(frozen=True)
class Key:
    """One key of a scenario section.

    Attributes
    ----------
    name : str
        The TOML key.
    kind : str
        One of :data:`KINDS`.
    doc : str
        What it means (one sentence, SI units).
    unit : str
        SI unit of the value ("" for none).
    families : tuple of str
        The case families it applies to.
    source : (str, str) or None
        Where the value goes: ("case", option), ("conditions", field), ("disturbance", field),
        ("payload", field), ("safeguards", field), ("solver", field), ("record", field), ("run", name).
    default : object
        The default; unless given it is read from ``source`` (per family for case options).
    choices : tuple, dict or None
        Allowed strings (a dict gives them per family).
    low, high : float or None
        Bounds of a number (of each entry of a list).
    low_open, high_open : bool
        Whether the bound itself is excluded.
    inf : bool
        Whether ±inf is allowed (written ``inf`` in TOML).
    length : str or None
        Entries of a list: "n" (coordinates), "n-1" (the gain K), "p" (unknown parameters), "r" (inputs),
        "m" (constraints).  A "numbers" key takes one number for all or that many.
    absent : str
        What an absent key means when its default is None or derived.
    """

    name: str
    kind: str
    doc: str
    unit: str = ""
    families: tuple[str, ...] = FAMILIES
    source: tuple[str, str] | None = None
    default: Any = _FROM_SOURCE
    choices: tuple | dict | None = None
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    inf: bool = False
    length: str | None = None
    absent: str = ""

    def choices_for(self, family: str | None) -> tuple | None:
        """The allowed strings for ``family`` (all families' when None)."""
        if isinstance(self.choices, dict):
            if family is None:
                return tuple(dict.fromkeys(c for cs in self.choices.values() for c in cs))
            return self.choices.get(family, ())
        return self.choices


@dataclass(frozen=True)
class Section:
    """A TOML table of a scenario.

    Attributes
    ----------
    path : str
        Dotted table name ("" for the top level, "conditions.disturbance").
    doc : str
        What the table describes.
    keys : tuple of Key
    families : tuple of str
        The families it applies to.
    free : str
        "" for a table of fixed keys; "plant" for the true plant parameters (the model's parameter names),
        "builder" for the model builder's parameters (fixed keys for a built-in model, the entry point's
        keyword arguments otherwise), "tune" for ``[tune]`` (checked by ``nonholo tune`` against the controller's space).
    optional : bool
        A sub-table that is off when absent (the disturbance, the payload).
    """

    path: str
    doc: str
    keys: tuple[Key, ...] = ()
    families: tuple[str, ...] = FAMILIES
    free: str = ""
    optional: bool = False

    @property
    def title(self) -> str:
        return f"[{self.path}]" if self.path else "top level"

    def key(self, name: str) -> Key | None:
        for k in self.keys:
            if k.name == name:
                return k
        return None

    def keys_for(self, family: str | None) -> tuple[Key, ...]:
        return tuple(k for k in self.keys if family is None or family in k.families)


@dataclass(frozen=True)
class ModelFacts:
    """Sizes and parameter names of a model (a test checks them against the built-in models)."""

    family: str
    n: int
    constraints: int
    inputs: int
    unknowns: tuple[str, ...]
    parameters: tuple[str, ...]
    #: The parameters that must be positive (masses, inertias, lengths; a first moment m·d may have either sign).
    positive: tuple[str, ...] = ()

    def size(self, length: str) -> int:
        return {"n": self.n, "n-1": self.n - 1, "p": len(self.unknowns), "r": self.inputs, "m": self.constraints}[length]


_WHEELED = ("m", "I0", "r", "L")

#: The built-in models a scenario can name, with their sizes and the parameter names ``[plant]`` takes.
MODEL_FACTS = {
    "wheeled": ModelFacts("paper", 3, 1, 2, ("m", "I0"), _WHEELED, _WHEELED),
    "wheeled-full": ModelFacts("paper", 3, 1, 3, ("m", "I0"), _WHEELED, _WHEELED),
    "wheeled-lagrangian": ModelFacts("paper", 3, 1, 2, ("m", "I0"), _WHEELED, _WHEELED),
    "wheeled-offset": ModelFacts("paper", 3, 1, 2, ("m", "m_d", "I_a"), ("m", "m_d", "I_a", "r", "L"), ("m", "I_a", "r", "L")),
    "car": ModelFacts(
        "car", 4, 2, 2, ("m", "m_a", "I_r", "I_phi"), ("m", "m_a", "I_r", "I_phi", "ell"), ("m", "m_a", "I_r", "I_phi", "ell")
    ),
}

#: The built-in model names of each family, and the default.
FAMILY_MODELS = {"paper": tuple(PAPER_MODELS), "car": ("car",)}
_DEFAULT_MODEL = {"paper": "wheeled", "car": "car"}
_N = {"paper": 3, "car": 4}


def _case(name, kind, doc, unit="", **kw) -> Key:
    return Key(name, kind, doc, unit, source=("case", kw.pop("option", name)), **kw)


def _cond(name, kind, doc, unit="", **kw) -> Key:
    return Key(name, kind, doc, unit, source=(kw.pop("target", "conditions"), kw.pop("field", name)), **kw)


_PAPER, _CAR = ("paper",), ("car",)

#: The laws ``[baseline] controller`` names (``nonholo compare``'s but the paper's own and the kinematic ideal).
BASELINE_LAWS = tuple(n for n in BASELINES if n not in ("paper", "kinematic"))
_POSITIVE = {"low": 0.0, "low_open": True}
_NONNEG = {"low": 0.0}
