"""The scenario sections of the loop and the studies: conditions (disturbance, payload), adaptation, sweep and tune
(:data:`nonholo.scenarios.schema.SECTIONS` joins them with the case's)."""

from __future__ import annotations

from ..conditions import DISTURBANCE_KINDS
from ..simulation.options import MAX_CONTROL_RATE
from .schema_keys import (
    _NONNEG,
    _PAPER,
    _POSITIVE,
    Key,
    Section,
    _case,
    _cond,
)

__all__ = ["LOOP_SECTIONS"]

#: The sections of the loop's conditions, the adaptation's safeguards and the studies, in the order of a scenario file.
LOOP_SECTIONS: tuple[Section, ...] = (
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
