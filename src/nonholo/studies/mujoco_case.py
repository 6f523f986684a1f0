"""The paper's case for a MuJoCo robot: the plant and the case with the robot's effective parameters."""

from __future__ import annotations

import warnings

from ..cases import paper_case
from ..errors import ForceNotControllableWarning, InputError

__all__ = ["FIXED_BY_THE_ROBOT", "mujoco_plant", "mujoco_case", "optional_number"]

#: Options of :func:`nonholo.paper_case` that the MuJoCo robot fixes (its parameters, its two wheel torques).
FIXED_BY_THE_ROBOT = ("m", "I0", "r", "L", "model", "actuation", "force_gain", "force_feedforward", "drive", "voltage_limit")


def mujoco_plant(mjcf=None, **options):
    """A :class:`~nonholo.plants.MujocoPlant` of ``mjcf`` (the shipped robot by default); mujoco is imported here."""
    from ..plants import MujocoPlant

    return MujocoPlant(mjcf, **options)


def mujoco_case(plant, *, t_final: float = 20.0, **overrides):
    """:func:`nonholo.paper_case` with the effective m, I0, r, L of ``plant`` (InputError for options the robot fixes)."""
    fixed = sorted(set(overrides) & set(FIXED_BY_THE_ROBOT))
    if fixed:
        raise InputError(
            f"{', '.join(fixed)}: not with the MuJoCo plant, whose m, I0, r, L come from its MJCF (MuJoCo's mass matrix) "
            "and whose inputs are the two wheel torques (motor models, if any, belong in the MJCF); change the MJCF or "
            "MujocoPlant(chassis_mass=...) instead"
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)  # stated in the summary instead
        return paper_case(t_final=t_final, **plant.effective.case_overrides(), **overrides)


def optional_number(v, spec: str = ".3g") -> str:
    """``v`` formatted with ``spec``, or ``n/a`` for a quantity a run did not give (None)."""
    return "n/a" if v is None else format(v, spec)
