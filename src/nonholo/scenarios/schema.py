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
from dataclasses import dataclass
from typing import Any

from ..cases import CAR_DEFAULTS, PAPER_DEFAULTS, PAPER_MODELS
from ..conditions import DISTURBANCE_KINDS, Conditions, InputDisturbance, Payload
from ..controllers import AdaptationSafeguards
from ..controllers.baselines import BASELINES, KanayamaGains
from ..simulation.options import MAX_CONTROL_RATE, SOLVER_METHODS, RecordOptions, SolverOptions
from ..synthesis import OBJECTIVES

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

SECTIONS: tuple[Section, ...] = (
    Section(
        "",
        "Name and description of the scenario.",
        (
            Key("name", "string", "name of the scenario", default=None, absent="the file name without .toml"),
            Key("description", "string", "one line on what the scenario shows (listed by `nonholo scenarios`)", default=""),
        ),
    ),
    Section(
        "model",
        "The model of the controller (its nominal parameters are `[model.parameters]`) and the case family.",
        (
            Key(
                "family",
                "string",
                "the case builder: `paper` (nonholo.paper_case) or `car` (nonholo.car_case)",
                choices=FAMILIES,
                default=None,
                absent="inferred from `name` (paper for the wheeled models, car for `car`); required with an entry point",
            ),
            Key(
                "name",
                "model",
                "a name `nonholo models` prints, or `module:function` returning a nonholo MechanicalModel "
                "(called with `[model.parameters]` as keyword arguments; needs `--allow-code`)",
                default={"paper": "wheeled", "car": "car"},
            ),
        ),
    ),
    Section(
        "model.parameters",
        "Nominal parameters: the arguments of the model builder. They are the controller's model; the simulated plant "
        "has them too unless `[plant]` says otherwise. With an entry point the keys are its keyword arguments.",
        (
            _case("m", "number", "mass", "kg", **_POSITIVE),
            _case(
                "I0", "number", "moment of inertia about the vertical axis through the axle centre", "kg·m²", families=_PAPER, **_POSITIVE
            ),
            _case("r", "number", "wheel radius", "m", families=_PAPER, **_POSITIVE),
            _case("L", "number", "half the axle length", "m", families=_PAPER, **_POSITIVE),
            _case("a", "number", "distance of the centre of mass ahead of the rear axle", "m", families=_CAR),
            _case("I_c", "number", "moment of inertia about the centre of mass", "kg·m²", families=_CAR, **_POSITIVE),
            _case("I_phi", "number", "moment of inertia of the steered wheel", "kg·m²", families=_CAR, **_POSITIVE),
            _case("ell", "number", "wheelbase", "m", families=_CAR, **_POSITIVE),
        ),
        free="builder",
    ),
    Section(
        "plant",
        "True parameters of the simulated plant where they differ from the nominal model (`model.replace(**plant)`); "
        "the keys are the model's parameter names (see the models below), in SI units. Absent: the nominal value.",
        free="plant",
    ),
    Section(
        "reference",
        "The desired motion q_d(t) and constraint force λ_d.",
        (
            _case("radius", "number", "radius of the reference circle", "m", families=_PAPER, **_POSITIVE),
            _case("angular_rate", "number", "angular rate θ̇_d of the reference (nonzero, Assumption 1)", "rad/s", families=_PAPER),
            _case(
                "kind",
                "string",
                "`circle` (the paper's) or `exciting` (the circle at the rate ω (1 + ε sin Ω t): persistently exciting, "
                "docs/identification.md)",
                option="reference",
                families=_PAPER,
                choices=("circle", "exciting"),
            ),
            _case("speed_variation", "number", "exciting reference: ε, the relative speed variation, in [0, 1)", families=_PAPER),
            _case("variation_rate", "number", "exciting reference: Ω", "rad/s", families=_PAPER, **_POSITIVE),
            _case("lambda_desired", "numbers", "desired constraint force λ_d, one per constraint", "N", families=_PAPER, length="m"),
            _case("path", "string", "reference path y = f(x)", families=_CAR, choices=("sine", "lane-change")),
            _case("speed", "number", "forward speed V = ẋ_d (nonzero, Assumption 1)", "m/s", families=_CAR),
            _case("amplitude", "number", "sine path: amplitude", "m", families=_CAR),
            _case("wavenumber", "number", "sine path: wavenumber", "rad/m", families=_CAR),
            _case("lane_width", "number", "lane change: lateral displacement", "m", families=_CAR),
            _case("lane_length", "number", "lane change: steepness length", "m", families=_CAR, **_POSITIVE),
            _case("lane_position", "number", "lane change: x of its centre", "m", families=_CAR),
        ),
    ),
    Section(
        "gains",
        "Gains of the kinematic and dynamic controllers.",
        (
            _case(
                "K",
                "gain",
                "kinematic gain: `lmi` solves the LMI (19) with `[synthesis]`, `paper` is the printed K (verified), or an explicit K",
                option="gain",
                length="n-1",
                choices={"paper": ("lmi", "paper"), "car": ("lmi",)},
            ),
            _case("k1", "number", "gain of the first chained input (eq. 15)", "1/s", **_POSITIVE),
            _case("damping", "numbers", "K_e: ξ damping (Kd = R2ᵀ K_e R2), one per coordinate", length="n", **_POSITIVE),
            _case("adaptation", "numbers", "Γ: adaptation gain, one per unknown parameter", length="p", **_POSITIVE),
            _case(
                "force_gain",
                "numbers",
                "K_λ: force feedback gain, one per constraint",
                families=_PAPER,
                length="m",
                low=-1.0,
                low_open=True,
            ),
        ),
    ),
    Section(
        "synthesis",
        "Settings of the gain synthesis (LMI (19)) and Assumption 1.",
        (
            _case("objective", "string", "LMI objective", choices=OBJECTIVES),
            _case(
                "T",
                "number",
                "uncertainty bound T of Assumption 1 (half-range of u1d < T < |D|)",
                **_POSITIVE,
                absent="derived from the reference: (half-range + |D|)/2 for the paper, |V|/2 for the car",
            ),
        ),
    ),
    Section(
        "controller",
        "Controller options and initial estimates.",
        (
            _case(
                "initial_estimates",
                "vector",
                "β̂(0), one per unknown parameter (units of each)",
                length="p",
                absent="the paper's (0.767, 0.475) (wheeled-offset: (m̂, m̂ d, Î0) from them); for the car (1.4, 0.6, 1.3, 0.8)·β (20–40 % off)",
            ),
            _case("force_feedforward", "bool", "feed forward the estimated natural force", families=_PAPER),
            _case("interconnection", "bool", "keep the interconnection term of the backstepping law"),
            _case(
                "composite",
                "bool",
                "composite adaptation: add the prediction error of the filtered dynamics (docs/identification.md)",
                families=_PAPER,
                default=False,
            ),
        ),
    ),
    Section(
        "drive",
        "The wheels' drive: absent, the paper's torque inputs; `kind = \"electric\"`, DC motors (the default motor) driven "
        "by the controller's voltage law through a current loop (docs/electric.md). `nonholo tune` searches the current "
        "loop's `current_gain` and `filter_time_constant` (docs/tuning.md).",
        (
            _case(
                "kind",
                "string",
                "`torque` (the paper's torque inputs) or `electric` (DC motors and the current loop)",
                option="drive",
                families=_PAPER,
                choices=("torque", "electric"),
            ),
            _case(
                "current_gain",
                "number",
                "K_i of the voltage law (electric)",
                "V/A",
                families=_PAPER,
                default=None,
                absent="twice the least gain with which V_e decreases along the reference (docs/electric.md §4)",
                **_POSITIVE,
            ),
            _case(
                "current_filter",
                "number",
                "T_f, the time constant of the current command filter (electric)",
                "s",
                families=_PAPER,
                default=None,
                absent="4 L/R of the nominal motor, at most 2 ms",
                **_POSITIVE,
            ),
            _case(
                "voltage_limit",
                "number",
                "supply voltage of the output stage: the voltages are clipped to ± it (electric)",
                "V",
                families=_PAPER,
                default=None,
                absent="unlimited",
                inf=True,
                **_POSITIVE,
            ),
        ),
        families=_PAPER,
        optional=True,
    ),
    Section(
        "baseline",
        "Run a baseline law of `nonholo compare` (docs/baselines.md) instead of the paper's, built from this case as "
        "`nonholo compare` builds it: `[gains]` adaptation is Γ of `fukao`, and `paper-nonadaptive` is the paper's law with `[gains]` and no adaptation (it takes no Kanayama "
        "gain). `nonholo tune --controller NAME` writes this table into tuned.toml; `nonholo compare` and `nonholo tune` on such a file "
        "take only this law (`--controllers NAME`, `--controller NAME`). Absent: the paper's law.",
        (
            Key("controller", "string", "the law", default=REQUIRED, choices=BASELINE_LAWS),
            Key("kx", "number", "K_x, along-track gain of the Kanayama laws", "1/s", default=KanayamaGains.kx, **_POSITIVE),
            Key("ky", "number", "K_y, cross-track gain of the Kanayama laws", "1/m²", default=KanayamaGains.ky, **_POSITIVE),
            Key("ktheta", "number", "K_θ, heading gain of the Kanayama laws", "1/m", default=KanayamaGains.ktheta, **_POSITIVE),
            Key(
                "velocity",
                "numbers",
                "K_4: velocity-loop damping of the Kanayama laws on ξ = w − w_c, one per input",
                default=KanayamaGains.velocity,
                length="r",
                **_POSITIVE,
            ),
        ),
        families=_PAPER,
        optional=True,
    ),
    Section(
        "initial",
        "Initial state of the plant.",
        (
            _case(
                "q0", "vector", "q(0)", "m, m, rad(, rad)", length="n", absent="for the car: the reference pose shifted by `lateral_offset`"
            ),
            _case("dq0", "vector", "q̇(0)", "m/s, m/s, rad/s(, rad/s)", length="n"),
            _case("lateral_offset", "number", "initial error along y when q0 is absent", "m", families=_CAR),
        ),
    ),
    Section(
        "simulation",
        "Horizon, integrator, recording and backend of `nonholo.simulate`.",
        (
            _case("t_final", "number", "horizon", "s", **_POSITIVE),
            Key("method", "string", "integrator (continuous control)", source=("solver", "method"), choices=SOLVER_METHODS),
            Key("rtol", "number", "relative tolerance", source=("solver", "rtol"), low=1e-14, high=1.0, high_open=True),
            Key("atol", "number", "absolute tolerance", source=("solver", "atol"), **_POSITIVE),
            Key("max_step", "number", "largest step", "s", source=("solver", "max_step"), inf=True, **_POSITIVE),
            Key(
                "max_steps",
                "integer",
                "largest number of accepted steps (the run fails beyond it)",
                source=("solver", "max_steps"),
                low=1.0,
            ),
            Key(
                "record_interval",
                "number",
                "sampling interval of the recorded time series",
                "s",
                source=("record", "interval"),
                **_POSITIVE,
            ),
            Key(
                "divergence_bound",
                "number",
                "a state beyond this magnitude stops the run (failed)",
                source=("record", "divergence_bound"),
                inf=True,
                **_POSITIVE,
            ),
            Key(
                "backend",
                "string",
                "simulation backend (`nonholo run --backend` overrides it)",
                source=("run", "backend"),
                default="scipy",
                choices=BACKEND_CHOICES,
            ),
        ),
    ),
    Section(
        "conditions",
        "Realistic conditions of the loop (nonholo.Conditions); every one is off by default. Per-input keys take one number "
        "for all inputs or a list with one per input; per-coordinate keys one per coordinate.",
        (
            _cond(
                "control_rate",
                "number",
                "rate of the digital controller (zero-order hold); needed by delay, noise and torque_rate_limit",
                "Hz",
                high=MAX_CONTROL_RATE,
                absent="continuous control",
                **_POSITIVE,
            ),
            _cond("control_substeps", "integer", "classical Runge–Kutta steps of the plant per control period", low=1.0),
            _cond("delay", "number", "computation and transport delay of the digital controller", "s", **_NONNEG),
            _cond("torque_limit", "numbers", "symmetric saturation of each input (inf: none)", "N·m", length="r", inf=True, **_POSITIVE),
            _cond("torque_rate_limit", "numbers", "slew-rate limit of each input (inf: none)", "N·m/s", length="r", inf=True, **_POSITIVE),
            _cond("noise_q_std", "numbers", "standard deviation of the measured q, per coordinate", "m or rad", length="n", **_NONNEG),
            _cond("noise_dq_std", "numbers", "standard deviation of the measured q̇, per coordinate", "m/s or rad/s", length="n", **_NONNEG),
            _cond("friction_viscous", "numbers", "viscous friction f_v of each input", "N·m·s/rad", length="r", **_NONNEG),
            _cond(
                "friction_coulomb", "numbers", "Coulomb friction f_c of each input (smooth: f_c tanh(ω/ω_s))", "N·m", length="r", **_NONNEG
            ),
            _cond("friction_velocity", "number", "ω_s of the smooth Coulomb model", "rad/s", **_POSITIVE),
            _cond("seed", "integer", "seed of the sensor noise and of the noise disturbance", low=0.0),
        ),
    ),
    Section(
        "conditions.disturbance",
        "An input disturbance d(t) added to τ (nonholo.InputDisturbance). Absent: none.",
        (
            _cond(
                "kind",
                "string",
                "constant: d = amplitude; sinusoid: amplitude·sin(2π frequency t + phase); noise: seeded "
                "band-limited noise of standard deviation amplitude",
                target="disturbance",
                choices=DISTURBANCE_KINDS,
            ),
            _cond(
                "amplitude",
                "numbers",
                "amplitude (standard deviation for noise, >= 0 unless constant), per input",
                "N·m",
                target="disturbance",
                length="r",
            ),
            _cond("frequency", "number", "sinusoid: frequency", "Hz", target="disturbance", **_POSITIVE),
            _cond("phase", "number", "sinusoid: phase", "rad", target="disturbance"),
            _cond("bandwidth", "number", "noise: highest frequency", "Hz", target="disturbance", **_POSITIVE),
        ),
        optional=True,
    ),
    Section(
        "conditions.payload",
        "A payload picked up at `time`: the true plant parameters named in `add` step by the given increments "
        "(nonholo.Payload); the controller is not told. Absent: none.",
        (
            _cond("time", "number", "time of the pick-up", "s", target="payload", **_NONNEG),
            _cond(
                "add", "table", "increment of each named plant parameter, e.g. `{ m = 0.3, I0 = 0.05 }` (units of each)", target="payload"
            ),
        ),
        optional=True,
    ),
    Section(
        "adaptation",
        "Safeguards of the adaptive law (nonholo.AdaptationSafeguards): projection of β̂ onto a box and σ-leakage; off by default.",
        (
            _cond(
                "projection_lower",
                "numbers",
                "lower bounds of β̂, one for all or one per unknown parameter (-inf: none)",
                target="safeguards",
                length="p",
                inf=True,
                absent="no lower bound",
            ),
            _cond(
                "projection_upper",
                "numbers",
                "upper bounds of β̂ (inf: none)",
                target="safeguards",
                length="p",
                inf=True,
                absent="no upper bound",
            ),
            _cond("leakage", "number", "σ of the leakage term −σ (β̂ − β̂(0))", "1/s", target="safeguards", **_NONNEG),
            _cond(
                "saturation_aware",
                "bool",
                "freeze the adaptation while an input is at its torque limit (needs `[conditions] torque_limit`; docs/derivation.md §15)",
                target="safeguards",
                default=False,
            ),
            _case(
                "friction",
                "bool",
                "adapt the input friction: β̂ gains F_v and F_c per input, regressor ω and tanh(ω/ω_s) on ω = Bᵀq̇, "
                "from 0, projected onto F ≥ 0 (docs/real_robot.md)",
                option="adapt_friction",
                default=False,
            ),
            _case(
                "friction_velocity",
                "number",
                "ω_s of the adapted Coulomb column tanh(ω/ω_s)",
                "rad/s",
                **_POSITIVE,
                absent="the conditions' friction_velocity",
            ),
            _case(
                "friction_adaptation",
                "numbers",
                "Γ_f of the friction estimates: (viscous, Coulomb) or one per coefficient (2r)",
                **_POSITIVE,
                absent="(1e5, 1e3)",
            ),
        ),
    ),
    Section(
        "sweep",
        "What `nonholo sweep` varies and how many runs it makes (docs/sweeps.md); `nonholo run` ignores it. "
        "Absent: the scenario is one run.",
        (
            Key(
                "samples",
                "integer",
                "random draws per grid point (`nonholo sweep --samples`)",
                default=None,
                low=1.0,
                absent="1000 when a variable is drawn at random, else 1",
            ),
            Key("seed", "integer", "seed of the random draws (`nonholo sweep --seed`)", default=0, low=0.0),
            Key(
                "chunk",
                "integer",
                "runs per chunk: the unit of work, of a part file, of a Dask task and of --resume",
                default=2000,
                low=1.0,
            ),
            Key(
                "envelope_runs",
                "integer",
                "runs drawn at random (from `seed`) and simulated alone for the error-envelope figure (0: none)",
                default=10,
                low=0.0,
            ),
        ),
        optional=True,
    ),
    Section(
        "sweep.vary",
        'The varied keys: each entry is a scenario key path (quoted: `"plant.m"`, `"initial.q0[2]"`) and its draw table.',
        free="sweep",
        optional=True,
    ),
    Section(
        "sweep.pose",
        "The initial pose drawn around the reference circle: the position at polar angle `angle` and distance `radius` from the "
        "circle's centre, the heading the reference has at that angle plus `heading`; it replaces `initial.q0`. Absent: q0 as given.",
        (
            Key(
                "radius",
                "draw",
                "distance of the start position from the circle's centre",
                "m",
                default=None,
                absent="the reference radius",
            ),
            Key(
                "angle",
                "draw",
                "polar angle of the start position about the centre",
                "rad",
                default=None,
                absent="the reference's start angle",
            ),
            Key("heading", "draw", "heading offset from the reference heading at that angle", "rad", default=None, absent="0.0"),
        ),
        families=_PAPER,
        optional=True,
    ),
    Section(
        "tune",
        "What `nonholo tune` searches (docs/tuning.md); `nonholo run` ignores it. `parameters`: the names searched (default: "
        "every parameter of the controller's space but the paper law's LMI `objective`, held at `max_decay` unless listed); `[tune.bounds]`: `name = [low, high]`; `[tune.log]`: `name = true/false`; "
        "`[tune.fixed]`: `name = value` (not searched). Names and ranges are checked by `nonholo tune` against the controller's space.",
        free="tune",
        optional=True,
    ),
)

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
