"""The scenario sections of the case: name, model and its parameters, plant, reference, gains, synthesis, controller,
drive, baseline, initial state and simulation (:data:`nonholo.scenarios.schema.SECTIONS` joins them with the loop's)."""

from __future__ import annotations

from ..controllers.baselines import KanayamaGains
from ..simulation.options import SOLVER_METHODS
from ..synthesis import OBJECTIVES
from .schema_keys import (
    _CAR,
    _PAPER,
    _POSITIVE,
    BACKEND_CHOICES,
    BASELINE_LAWS,
    FAMILIES,
    REQUIRED,
    Key,
    Section,
    _case,
)

__all__ = ["CASE_SECTIONS"]

#: The sections of the case, in the order of a scenario file.
CASE_SECTIONS: tuple[Section, ...] = (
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
            Key(
                "composite_bandwidth",
                "number",
                "a of the composite filter a/(s + a): a lower a lets less velocity noise into the filtered dynamics "
                "(docs/real_robot.md §4); needs `composite = true`",
                "1/s",
                families=_PAPER,
                source=("composite", "bandwidth"),
                default=None,
                absent="5 (CompositeAdaptation's default)",
                **_POSITIVE,
            ),
            _case(
                "delay_prediction",
                "bool",
                "evaluate the law at the state predicted over the conditions' delay by the controller's model "
                "(docs/derivation.md §16); needs [conditions] control_rate and delay",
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
)
