"""Ready-made case: the car-like robot (n = 4) tracking a path in chained form.

The model is derived from its Lagrangian (:func:`nonholo.models.library.car_robot`),
the chained form is x = (x, tan φ/(ℓ cos³θ), tan θ, y)
(:func:`nonholo.transforms.car.car_chained_transform`), the reference is
built from the flat output y = f(x) with x1d = V t
(:class:`nonholo.reference.ChainedReference`: a sinusoid or a smooth lane
change), K comes from the 3 × 3 LMI (19) with D, T of Assumption 1, and the
controller is the generic :class:`~nonholo.CascadedAdaptiveController`.

The robot starts at rest, ``lateral_offset`` to the left of the reference
pose (0.3 m by default), with estimates 20–40 % off the true β.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from ..conditions import Conditions
from ..controllers.cascaded import CascadedAdaptiveController, ControllerGains
from ..errors import ForceNotControllableWarning, InputError
from ..models.library import CAR_PARAMETERS, car_robot
from ..reference.base import check_assumption1
from ..reference.chained import ChainedReference
from ..simulation.case import Case, InitialState
from ..transforms.car import car_chained_transform
from ._common import check_horizon, check_model_choice, check_plant, check_reference_constraint, merge_options, resolve_gain
from .friction import FRICTION_DEFAULTS, FRICTION_KINDS, friction_controller_options, friction_model

__all__ = ["car_case", "CAR_DEFAULTS", "CAR_PATHS", "CAR_ESTIMATE_SCALE"]

#: Paths :func:`car_case` offers.
CAR_PATHS = ("sine", "lane-change")

#: β̂(0) = CAR_ESTIMATE_SCALE · β when ``initial_estimates`` is None (20–40 % off).
CAR_ESTIMATE_SCALE = (1.4, 0.6, 1.3, 0.8)

#: Every override :func:`car_case` accepts, with its default (SI units).
CAR_DEFAULTS: dict = {
    **CAR_PARAMETERS,  # m (kg), a (m), I_c (kg·m²), I_phi (kg·m²), ell (m)
    "model": None,
    "path": "sine",
    "speed": 1.0,  # V = u1d = ẋ_d, m/s
    "amplitude": 0.5,  # sine: m
    "wavenumber": 0.5,  # sine: rad/m
    "lane_width": 1.0,  # lane change: m
    "lane_length": 1.5,  # lane change: steepness length, m
    "lane_position": 8.0,  # lane change: centre, m
    "lateral_offset": 0.3,  # initial error along y, m
    "q0": None,  # default: reference pose + lateral_offset
    "dq0": (0.0, 0.0, 0.0, 0.0),
    "initial_estimates": None,  # default: CAR_ESTIMATE_SCALE · β
    "k1": 1.0,
    "gain": "lmi",
    "objective": "min_gain",
    "T": None,  # Assumption 1: default T = |V|/2
    "damping": (5.0, 5.0, 0.5, 0.05),  # K_e: ξ damping ≈ K_e/inertia per coordinate
    "adaptation": 1.0,
    "interconnection": True,
    "t_final": 20.0,
    "conditions": None,  # a nonholo.Conditions (None: the ideal loop)
    "safeguards": None,  # a nonholo.AdaptationSafeguards (None: the paper's law)
    **FRICTION_DEFAULTS,  # adapt_friction, friction_velocity, friction_adaptation (docs/real_robot.md)
}

#: What each option of :data:`CAR_DEFAULTS` accepts where its default does not tell (see ``merge_options``).
CAR_OPTION_KINDS = {
    "conditions": None,  # checked by Case
    "safeguards": None,  # checked by the controller
    "model": "model",
    "gain": "gain",
    "T": "optional number",
    "q0": "optional array",
    "initial_estimates": "optional array",
    "damping": "numbers",
    "adaptation": "numbers",
    **FRICTION_KINDS,
}


def car_case(**overrides) -> Case:
    """The car-like robot tracking a sinusoid or a lane change.

    Parameters
    ----------
    **overrides
        Any key of :data:`CAR_DEFAULTS`.  ``m``, ``a``, ``I_c``, ``I_phi``,
        ``ell`` are the true plant parameters (kg, m, kg·m², kg·m², m);
        ``model`` replaces the plant by any model with the car's kinematics
        (q = (x, y, θ, φ), wheelbase ``ell``) or the name "car" (the built-in
        car with m, a, I_c, I_phi, ell); ``path`` is "sine" or
        "lane-change"; ``gain`` is "lmi" or an explicit K of shape (3,).
        ``adapt_friction=True`` extends β̂ by a viscous (N·s/m for the drive
        force, N·m·s/rad for the steering) and a Coulomb coefficient per input,
        from 0, projected onto F ≥ 0, with ``friction_velocity`` ω_s and
        ``friction_adaptation`` Γ_f (docs/derivation.md §13).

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
    o = merge_options("car_case", CAR_DEFAULTS, overrides, CAR_OPTION_KINDS)
    if o["path"] not in CAR_PATHS:
        raise InputError(f"path={o['path']!r}; expected one of {list(CAR_PATHS)}")
    if not (np.isfinite(o["ell"]) and o["ell"] > 0):  # a number (merge_options)
        raise InputError(f"car_case: ell={o['ell']!r} must be a positive wheelbase (m, the distance between the axles), e.g. ell=0.3")
    t_final = check_horizon("car_case", o["t_final"])  # before the reference is sampled on [0, t_final]
    build = lambda: car_robot(m=o["m"], a=o["a"], I_c=o["I_c"], I_phi=o["I_phi"], ell=o["ell"])
    if o["model"] is not None:
        plant = check_plant(check_model_choice(o["model"], {"car": build}, "car_case"), 4, "(x, y, θ, φ)")
    else:
        plant = build()
    transform = car_chained_transform(o["ell"])
    reference = _car_reference(o, transform)
    check_reference_constraint(reference, plant, t_final, samples=201, hint="; is the model's wheelbase the case's ell?")
    T = o["T"] if o["T"] is not None else 0.5 * abs(o["speed"])
    assumption = check_assumption1(reference, t_final, T=T, samples=401)
    n = transform.n

    synthesis, gain_source = resolve_gain(o["gain"], n, assumption, o["objective"])
    beta = plant.parameter_vector()
    if o["initial_estimates"] is None:
        if len(beta) != len(CAR_ESTIMATE_SCALE):
            raise InputError(f"the model has {len(beta)} unknown parameters; give initial_estimates= explicitly")
        beta0 = beta * np.asarray(CAR_ESTIMATE_SCALE)
    else:
        beta0 = np.asarray(o["initial_estimates"], dtype=float)
    plant = friction_model(o, overrides, plant, o["conditions"], reference.sample(0.0).q)  # adapt_friction: β̂ gains (F_v, F_c)
    fo = friction_controller_options(o, plant, o["adaptation"], beta0, True, o["safeguards"])
    beta0 = np.asarray(fo["initial_estimates"], dtype=float)
    gains = ControllerGains.build(
        k1=o["k1"],
        K=synthesis.K,
        P=synthesis.P,
        damping=o["damping"],
        adaptation=fo["adaptation"],
        force_gain=0.0,
        n=n,
        p=plant.n_params,
        m=plant.n_constraints,
        interconnection=o["interconnection"],
    )
    with warnings.catch_warnings():
        # the case has no force objective (λ_d = 0): λ is whatever the motion needs
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        controller = CascadedAdaptiveController(plant, transform, reference, gains, beta0, force_reference=0.0, safeguards=fo["safeguards"])
    initial = _car_initial(o, reference, n)
    info = _car_info(o, gain_source, plant, beta0)
    return Case(
        name="car",
        plant=plant,
        controller=controller,
        initial=initial,
        synthesis=synthesis,
        assumption=assumption,
        t_final=t_final,
        conditions=Conditions() if o["conditions"] is None else o["conditions"],
        info=info,
    )


def _car_reference(o: dict, transform) -> ChainedReference:
    """The chained reference of the car's ``path`` option (a sinusoid or a lane change)."""
    if o["path"] == "sine":
        return ChainedReference.sine(transform, amplitude=o["amplitude"], wavenumber=o["wavenumber"], speed=o["speed"])
    return ChainedReference.lane_change(
        transform, width=o["lane_width"], length=o["lane_length"], position=o["lane_position"], speed=o["speed"]
    )


def _car_initial(o: dict, reference, n: int) -> InitialState:
    """The initial state: ``q0`` or the reference's start moved by ``lateral_offset``; |θ| < π/2 (the chained domain)."""
    if o["q0"] is None:
        q0 = reference.sample(0.0).q.copy()
        q0[1] += float(o["lateral_offset"])
    else:
        q0 = o["q0"]
    initial = InitialState.build(q0, o["dq0"], n)
    if abs(initial.q[2]) >= 0.5 * np.pi:
        raise InputError(f"initial heading θ = {initial.q[2]:.3g} rad is outside the chained form's domain |θ| < π/2")
    return initial


def _car_info(o: dict, gain_source: str, plant, beta0: np.ndarray) -> dict:
    """The case's provenance: its options (friction defaults left out), model, plant parameters and β̂(0)."""
    return {
        "scenario": f"car-like robot, {o['path']} path",
        "gain_source": gain_source,
        "options": {
            k: (np.asarray(v).tolist() if isinstance(v, (tuple, list, np.ndarray)) else v)
            for k, v in o.items()
            if (k != "model" or isinstance(v, str)) and not (k in FRICTION_DEFAULTS and v == FRICTION_DEFAULTS[k])
        },
        "model": plant.name,
        "plant_parameters": dataclasses.asdict(plant.params) if dataclasses.is_dataclass(plant.params) else repr(plant.params),
        "initial_estimates": beta0.tolist(),
    }
