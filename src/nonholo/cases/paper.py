"""Ready-made cases: the paper's Section IV wheeled robot.

Section IV-B data (interpretation of the seed, see docs/derivation.md):
true m = I0 = 0.5, initial estimates (m̂, Î0)(0) = (0.767, 0.475), k1 = 0.1,
K_e = diag(5, 5, 5) (ξ damping Kd = R2ᵀ K_e R2), Γ = 0.36 I = diag(0.36, 0.36) (the
printed 3×3 Γ has one entry per unknown too many), K_λ = 0.36 (the printed
K̄), λ_d = 10 N, q(0) = (3, 0, 0.5), q̇(0) = 0, q_d = (2 cos t, 2 sin t, t).
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from ..conditions import Conditions
from ..controllers.cascaded import CascadedAdaptiveController, ControllerGains
from ..controllers.composite import CompositeAdaptation
from ..errors import InputError
from ..models.library import lagrangian_wheeled_robot, offset_wheeled_robot
from ..models.wheeled import FullyActuatedWheeledRobot, WheeledRobot, WheeledRobotParameters
from ..motors import DEFAULT_ELECTRICAL_ADAPTATION, DEFAULT_MOTOR, CurrentLoop, ElectricDrive, nominal_motor
from ..reference.base import CircleReference, check_assumption1
from ..reference.excitation import DEFAULT_SPEED_VARIATION, DEFAULT_VARIATION_RATE, ExcitingCircleReference
from ..simulation.case import Case, InitialState
from ..synthesis.error_system import PAPER_GAIN
from ..transforms.unicycle import UnicycleChainedTransform
from ._common import check_horizon, check_model_choice, check_plant, check_reference_constraint, merge_options, resolve_gain
from .friction import FRICTION_DEFAULTS, FRICTION_KINDS, friction_controller_options, friction_model

__all__ = ["paper_case", "PAPER_GAIN", "PAPER_DEFAULTS", "PAPER_MODELS", "OFFSET_DISTANCE", "ELECTRIC_OPTIONS"]

#: The gain printed in Section IV-B (MATLAB's LMI solver).

#: Every override :func:`paper_case` accepts, with its default.
PAPER_DEFAULTS: dict = {
    "m": 0.5,
    "I0": 0.5,
    "r": 0.05,
    "L": 0.2,
    "model": None,
    "actuation": "wheels",
    "initial_estimates": (0.767, 0.475),
    "k1": 0.1,
    "gain": "lmi",
    "objective": "min_gain",
    "T": None,
    "damping": (5.0, 5.0, 5.0),
    "adaptation": 0.36,
    "force_gain": 0.36,
    "force_feedforward": False,
    "lambda_desired": 10.0,
    "interconnection": True,
    "q0": (3.0, 0.0, 0.5),
    "dq0": (0.0, 0.0, 0.0),
    "radius": 2.0,
    "angular_rate": 1.0,
    "reference": "circle",  # "circle" (the paper's) or "exciting" (the circle with a speed variation, docs/identification.md)
    "speed_variation": DEFAULT_SPEED_VARIATION,  # ε of reference="exciting"
    "variation_rate": DEFAULT_VARIATION_RATE,  # Ω of reference="exciting", rad/s
    "adapt": True,  # True, False or the names of the adapted parameters (the others fixed at their nominal values)
    "composite": None,  # None (the paper's (27)), True (the default CompositeAdaptation) or a CompositeAdaptation
    "delay_prediction": False,  # True: the law at the state predicted over the conditions' delay (docs/derivation.md §16)
    "t_final": 20.0,
    "conditions": None,  # a nonholo.Conditions (None: the ideal loop)
    "safeguards": None,  # a nonholo.AdaptationSafeguards (None: the paper's law)
    "drive": "torque",  # "torque" (the paper's inputs) or "electric" (DC motors, docs/electric.md)
    "motor": None,  # the true motors: a MotorParameters or one per wheel (None: DEFAULT_MOTOR)
    "motor_nominal": None,  # the controller's nominal motors (None: nominal_motor(motor))
    "voltage_limit": None,  # V, the supply (None: unlimited)
    "current_gain": None,  # K_i, V/A (None: the nominal R)
    "electrical_adaptation": None,  # Γ_e for (L, R, k_b) (None: DEFAULT_ELECTRICAL_ADAPTATION)
    "current_filter": None,  # T_f, s (None: 4 L/R of the nominal motor)
    "initial_current": 0.0,  # i(0), A
    **FRICTION_DEFAULTS,  # adapt_friction, friction_velocity, friction_adaptation (docs/real_robot.md)
}

#: The options that only an electric drive takes.
ELECTRIC_OPTIONS = ("motor", "motor_nominal", "voltage_limit", "current_gain", "electrical_adaptation", "current_filter", "initial_current")

#: What each option of :data:`PAPER_DEFAULTS` accepts where its default does not tell (see ``merge_options``).
PAPER_OPTION_KINDS = {
    "conditions": None,  # checked by Case
    "safeguards": None,  # checked by the controller
    "model": "model",
    "gain": "gain",
    "T": "optional number",
    "damping": "numbers",
    "adaptation": "numbers",
    "force_gain": "numbers",
    "lambda_desired": None,  # a number, an array, a force stage or a callable: checked by the controller
    "motor": None,  # checked by the drive
    "motor_nominal": None,  # checked by the current loop
    "voltage_limit": None,  # None, a number or one per wheel: checked by the current loop
    "current_gain": None,
    "electrical_adaptation": None,
    "current_filter": "optional number",
    "initial_current": "numbers",
    "adapt": None,  # checked by the controller
    "composite": None,  # checked below
    **FRICTION_KINDS,
}

#: The references :func:`paper_case` accepts for ``reference=``.
PAPER_REFERENCES = ("circle", "exciting")

#: Built-in model names :func:`paper_case` accepts for ``model=``.
PAPER_MODELS = ("wheeled", "wheeled-full", "wheeled-lagrangian", "wheeled-offset")

#: Distance d (m) of the centre of mass ahead of the axle for ``model="wheeled-offset"`` (I_c = I0 − m d², so the
#: inertia about the axle centre stays I0).
OFFSET_DISTANCE = 0.1


def _named_model(name: str, o: dict):
    m, I0, r, L = o["m"], o["I0"], o["r"], o["L"]
    if name == "wheeled-offset":
        I_c = I0 - m * OFFSET_DISTANCE**2
        if not I_c > 0:
            raise InputError(
                f"model='wheeled-offset' with m={m:g}, I0={I0:g}: I_c = I0 - m d^2 = {I_c:.3g} (d = {OFFSET_DISTANCE} m) must be positive; "
                "raise I0 or give a model built by nonholo.models.offset_wheeled_robot"
            )
        return offset_wheeled_robot(m=m, d=OFFSET_DISTANCE, I_c=I_c, r=r, L=L)
    if name == "wheeled-lagrangian":
        return lagrangian_wheeled_robot(m=m, I0=I0, r=r, L=L)
    params = WheeledRobotParameters(m=m, I0=I0, r=r, L=L)
    return (FullyActuatedWheeledRobot if name == "wheeled-full" else WheeledRobot)(params)


def _describe(value):
    """A JSON-friendly description of an option value (repr for objects)."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (tuple, list, np.ndarray)):
        try:
            return np.asarray(value, dtype=float).tolist()
        except (TypeError, ValueError):
            return repr(value)
    return repr(value)


def paper_case(*, blocks=(), **overrides) -> Case:
    """The Section IV case: model, reference, certified gains, controller, initial state.

    Parameters
    ----------
    blocks : sequence of nonholo.blocks.Block
        Blocks of the loop (docs/blocks.md): the package's or your own, e.g. a torque at the actuator hook or
        a controller block in place of the paper's law.
    **overrides
        Any key of :data:`PAPER_DEFAULTS`.  The true plant parameters are
        ``m`` (kg), ``I0`` (kg·m²), ``r`` (m), ``L`` (m); ``model`` replaces the
        plant by any model with the robot's kinematics (then m, I0, r, L are
        ignored); ``actuation`` is "wheels" (the paper's two torques) or "full"
        (a third input along Jᵀ, so λ is assignable); ``gain`` is "lmi" (solve
        (19) with ``objective``), "paper" (the printed K, verified) or an
        explicit K of shape (2,).  ``model`` may also be a name of
        :data:`PAPER_MODELS` (as ``nonholo models`` lists them), built with
        m, I0, r, L ("wheeled-full" is the fully actuated variant; for
        "wheeled-offset" the centre of mass is :data:`OFFSET_DISTANCE` ahead
        of the axle, with the same inertia I0 about the axle centre, and
        β̂(0) = (m̂, m̂ d, Î0) from ``initial_estimates`` unless given).
        ``drive="electric"`` drives the wheels by DC motors through the
        current loop of docs/electric.md: ``motor`` (the true motors, a
        :class:`~nonholo.MotorParameters` or one per wheel; default
        :data:`~nonholo.motors.DEFAULT_MOTOR`), ``motor_nominal`` (the
        controller's, default :func:`~nonholo.motors.nominal_motor` of
        ``motor``: L +25 %, R −20 %, k_b +10 %), ``voltage_limit`` (V; None:
        unlimited), ``current_gain`` (K_i, V/A), ``electrical_adaptation``
        (Γ_e for L, R, k_b), ``current_filter`` (T_f, s) and
        ``initial_current`` (A) go with it.
        ``reference="exciting"`` replaces the circle by the persistently exciting circle with a speed variation
        (``speed_variation`` ε, ``variation_rate`` Ω; :class:`~nonholo.reference.ExcitingCircleReference`). ``adapt``
        names the adapted parameters (e.g. ``("m",)``; True all, False none): the others are fixed at the plant's true
        values (or at ``initial_estimates`` when given).  ``composite=True`` (or a
        :class:`~nonholo.controllers.composite.CompositeAdaptation`) adds the prediction error of the filtered
        dynamics to the adaptation (docs/identification.md).  ``adapt_friction=True`` extends β̂ by a viscous and a
        Coulomb friction coefficient per wheel (regressor columns B ω and B tanh(ω/ω_s) on ω = Bᵀq̇;
        ``friction_velocity`` ω_s in rad/s, default the conditions'; ``friction_adaptation`` Γ_f; estimates start at 0
        and are projected onto F ≥ 0; docs/derivation.md §13). ``delay_prediction=True`` compensates the conditions'
        input delay (the law at the state predicted over it; docs/derivation.md §16).

    Returns
    -------
    Case

    Raises
    ------
    InputError
        On an unknown key (the valid keys are listed), a value of the wrong
        type (naming the option) or a bad value.
    SynthesisError
        If a user-given K is not admissible for the case's D and T.
    """
    o = merge_options("paper_case", PAPER_DEFAULTS, overrides, PAPER_OPTION_KINDS)
    current_loop, drive = _electric_drive(o, overrides)
    plant = _paper_plant(o, overrides)
    t_final = check_horizon("paper_case", o["t_final"])  # before the reference is sampled on [0, t_final]
    transform = UnicycleChainedTransform()
    reference = _reference(o, overrides, transform)
    check_reference_constraint(reference, plant, t_final)
    assumption = check_assumption1(reference, t_final, T=o["T"])
    n = transform.n

    synthesis, gain_source = resolve_gain(o["gain"], n, assumption, o["objective"], {"paper": (PAPER_GAIN, "paper (Section IV-B)")})
    K, P = synthesis.K, synthesis.P

    o["initial_estimates"] = _fixed_at_true_values(o, overrides, plant, _initial_estimates(o, overrides, plant))
    plant = friction_model(o, overrides, plant, o["conditions"], o["q0"])  # adapt_friction: β̂ gains (F_v, F_c)
    fo = friction_controller_options(o, plant, o["adaptation"], o["initial_estimates"], o["adapt"], o["safeguards"])
    gains = ControllerGains.build(
        k1=o["k1"],
        K=K,
        P=P,
        damping=o["damping"],
        adaptation=fo["adaptation"],
        force_gain=o["force_gain"],
        n=n,
        p=plant.n_params,
        m=plant.n_constraints,
        interconnection=o["interconnection"],
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        controller = CascadedAdaptiveController(
            plant,
            transform,
            reference,
            gains,
            fo["initial_estimates"],
            force_reference=o["lambda_desired"],
            force_feedforward=o["force_feedforward"],
            safeguards=fo["safeguards"],
            current_loop=current_loop,
            adapt=fo["adapt"],
            composite=_composite(o["composite"]),
            delay_prediction=o["delay_prediction"],
        )
    for w in caught:  # re-emit at the caller of paper_case
        warnings.warn(w.message, w.category, stacklevel=2)
    initial = InitialState.build(o["q0"], o["dq0"], n)
    return Case(
        name="paper",
        plant=plant,
        controller=controller,
        initial=initial,
        synthesis=synthesis,
        assumption=assumption,
        t_final=t_final,
        conditions=Conditions() if o["conditions"] is None else o["conditions"],
        info=_paper_info(o, plant, gain_source),
        drive=drive,
        blocks=blocks,
    )


def _paper_plant(o: dict, overrides: dict):
    """The true plant: a model given by object or name (``actuation`` then follows its inputs), or the paper's robot
    with m, I0, r, L and ``actuation``."""
    if o["actuation"] not in ("wheels", "full"):
        raise InputError(f"actuation={o['actuation']!r}; expected 'wheels' (two wheel torques) or 'full' (adds a force along Jᵀ)")
    if o["model"] is None:
        params = WheeledRobotParameters(m=o["m"], I0=o["I0"], r=o["r"], L=o["L"])
        return (FullyActuatedWheeledRobot if o["actuation"] == "full" else WheeledRobot)(params)
    builders = {name: (lambda name=name: _named_model(name, o)) for name in PAPER_MODELS}
    plant = check_plant(check_model_choice(o["model"], builders, "paper_case"), 3, "(x, y, θ)")
    full = plant.n_inputs >= plant.n_coords
    if "actuation" in overrides and (o["actuation"] == "full") != full:
        raise InputError(
            f"actuation={o['actuation']!r} but the model {plant.name!r} has {plant.n_inputs} inputs; "
            "'full' needs an input along Jᵀ (e.g. model='wheeled-full'), 'wheels' the two wheel torques; omit actuation"
        )
    o["actuation"] = "full" if full else "wheels"
    return plant


def _initial_estimates(o: dict, overrides: dict, plant) -> tuple:
    """β̂(0) as given, the paper's (m̂, Î0), or for ``model="wheeled-offset"`` (m̂, m̂ d, Î0); a model with other
    unknowns must be given its ``initial_estimates``."""
    if "initial_estimates" in overrides or plant.n_params == len(PAPER_DEFAULTS["initial_estimates"]):
        return o["initial_estimates"]
    if o["model"] != "wheeled-offset":
        raise InputError(
            f"the model {plant.name!r} has {plant.n_params} unknown parameters {list(plant.parameter_names)}; "
            f"give initial_estimates= with {plant.n_params} values"
        )
    m_hat, I_hat = PAPER_DEFAULTS["initial_estimates"]
    return (m_hat, m_hat * OFFSET_DISTANCE, I_hat)  # β = (m, m d, I_a): the paper's m̂, Î0


def _paper_info(o: dict, plant, gain_source: str) -> dict:
    """The case's provenance: the options that shaped it (defaults of unused features left out) and the plant."""
    return {
        "scenario": "paper Section IV",
        "gain_source": gain_source,
        "options": {
            k: _describe(v)
            for k, v in o.items()
            if (k != "model" or isinstance(v, str)) and not _electric_default(k, o) and not _identification_default(k, o)
        },
        "model": plant.name,
        "plant_parameters": dataclasses.asdict(plant.params) if dataclasses.is_dataclass(plant.params) else repr(plant.params),
    }


def _reference(o: dict, overrides: dict, transform):
    """The paper's circle, or with ``reference="exciting"`` the circle with a speed variation (ε, Ω)."""
    if o["reference"] not in PAPER_REFERENCES:
        raise InputError(f"reference={o['reference']!r}; expected one of {list(PAPER_REFERENCES)}")
    if o["reference"] == "circle":
        given = [key for key in ("speed_variation", "variation_rate") if key in overrides and overrides[key] != PAPER_DEFAULTS[key]]
        if given:
            raise InputError(f"paper_case: {given} shape the exciting reference; add reference='exciting'")
        return CircleReference(transform, radius=o["radius"], angular_rate=o["angular_rate"])
    return ExcitingCircleReference(
        transform,
        radius=o["radius"],
        angular_rate=o["angular_rate"],
        speed_variation=o["speed_variation"],
        variation_rate=o["variation_rate"],
    )


def _fixed_at_true_values(o: dict, overrides: dict, plant, estimates) -> tuple:
    """β̂(0) = ``estimates`` with the parameters that ``adapt`` fixes at the plant's true values (they are known),
    unless ``initial_estimates`` was given (its values are then the nominal ones)."""
    adapt = o["adapt"]
    if "initial_estimates" in overrides or isinstance(adapt, bool) or not isinstance(adapt, (tuple, list)):
        return estimates
    beta0 = np.array(estimates, dtype=float)
    if beta0.shape != (plant.n_params,):
        return estimates  # the controller names the shape error
    true = plant.parameter_vector()
    for j, name in enumerate(plant.parameter_names):
        if name not in adapt:
            beta0[j] = true[j]
    return tuple(beta0)


def _composite(value):
    """``composite=``: None, True (the default CompositeAdaptation) or a CompositeAdaptation."""
    if value is None or value is False:
        return None
    if value is True:
        return CompositeAdaptation()
    if isinstance(value, CompositeAdaptation):
        return value
    raise InputError(f"composite={value!r} must be None, True or a nonholo CompositeAdaptation(bandwidth=…, weight=…)")


#: The options of docs/identification.md, left out of a case's provenance while at their defaults (it stays as before).
IDENTIFICATION_OPTIONS = ("reference", "speed_variation", "variation_rate", "adapt", "composite", *FRICTION_DEFAULTS)


def _identification_default(key: str, o: dict) -> bool:
    """An identification option at its default (with the paper's circle, ε and Ω do not apply)."""
    if key not in IDENTIFICATION_OPTIONS:
        return False
    if key in ("speed_variation", "variation_rate"):
        return o["reference"] == "circle"
    return o[key] is PAPER_DEFAULTS[key] or o[key] == PAPER_DEFAULTS[key]


def _electric_default(key: str, o: dict) -> bool:
    """Electric-only options of a torque-driven case are left out of its provenance (it stays as before)."""
    return o["drive"] == "torque" and (key == "drive" or key in ELECTRIC_OPTIONS)


def _electric_drive(o: dict, overrides: dict):
    """(CurrentLoop, ElectricDrive) of ``drive="electric"``, (None, None) for ``drive="torque"``."""
    if o["drive"] not in ("torque", "electric"):
        raise InputError(f"drive={o['drive']!r}; expected 'torque' (the paper's torque inputs) or 'electric' (DC motors, docs/electric.md)")
    if o["drive"] == "torque":
        given = [key for key in ELECTRIC_OPTIONS if key in overrides]
        if given:
            raise InputError(
                f"paper_case: {given} set the motors of an electric drive; add drive='electric' (in a scenario, [drive].kind = \"electric\"; "
                "the default drive is 'torque')"
            )
        return None, None
    motor = DEFAULT_MOTOR if o["motor"] is None else o["motor"]
    drive = ElectricDrive(motors=motor, initial_current=o["initial_current"])
    nominal = o["motor_nominal"]
    if nominal is None:
        nominal = tuple(nominal_motor(m) for m in drive.motors)
    loop = CurrentLoop(
        motors=nominal,
        current_gain=o["current_gain"],
        adaptation=DEFAULT_ELECTRICAL_ADAPTATION if o["electrical_adaptation"] is None else o["electrical_adaptation"],
        filter_time_constant=o["current_filter"],
        voltage_limit=math.inf if o["voltage_limit"] is None else o["voltage_limit"],
    )
    return loop, drive
