"""Loading a MuJoCo robot: the extra, the shipped MJCF, the mapping of its parts and the edits a plant makes."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError, MissingExtraError, check_number

__all__ = [
    "EXTRA",
    "DEFAULT_MODEL",
    "MissingMujocoError",
    "import_mujoco",
    "MujocoMapping",
    "load_model",
    "set_wheel_friction",
    "descends",
    "bad_qacc_count",
]

#: The optional extra that installs MuJoCo.
EXTRA = "nonholo[mujoco]"
#: The shipped MJCF: the paper's robot (m = I0 = 0.5 effective, r = 0.05 m, L = 0.2 m).
DEFAULT_MODEL = Path(__file__).resolve().parent / "assets" / "diffdrive.xml"


class MissingMujocoError(MissingExtraError):
    """mujoco is not installed: ``pip install "nonholo[mujoco]"``."""


def import_mujoco():
    """The ``mujoco`` module, or :class:`MissingMujocoError` naming the extra."""
    try:
        import mujoco
    except ImportError as exc:
        raise MissingMujocoError(
            f"nonholo.plants.MujocoPlant needs MuJoCo, the optional extra {EXTRA}: install it with "
            f'pip install "{EXTRA}" (import mujoco failed: {exc})'
        ) from None
    return mujoco


@dataclass(frozen=True)
class MujocoMapping:
    """Which parts of an MJCF are the robot nonholo controls (the defaults name those of the shipped model).

    Attributes
    ----------
    chassis_joint : str
        The chassis' free joint.
    right_wheel, left_wheel : str
        The wheels' hinge joints.  The right wheel is on the side a = (cos θ, sin θ) of the heading: the one
        nonholo's first input ``tau_right`` drives, which turns the robot to the left (θ̇ > 0).
    right_actuator, left_actuator : str
        Torque motors (``<motor>``) on those joints.  Their signs need no care: the adapter finds the hinge
        rate that rolls each wheel forward and scales ctrl by the actuator's gear.
    heading_offset : float
        θ = yaw + heading_offset, rad, yaw being the angle of the chassis body's x axis: nonholo's robot
        travels along (−sin θ, cos θ), so −π/2 when the MJCF's forward axis is +x (the shipped model), 0 when
        it is +y.
    axle_site : str or None
        A site on the chassis at the axle centre (the point nonholo's q describes); None: the chassis body's
        origin is the axle centre.
    """

    chassis_joint: str = "chassis"
    right_wheel: str = "right_wheel"
    left_wheel: str = "left_wheel"
    right_actuator: str = "right_motor"
    left_actuator: str = "left_motor"
    heading_offset: float = -math.pi / 2
    axle_site: str | None = "axle"

    def __post_init__(self) -> None:
        for name in ("chassis_joint", "right_wheel", "left_wheel", "right_actuator", "left_actuator"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value:
                raise InputError(f"MujocoMapping.{name}={value!r} must be the non-empty name of an MJCF element")
        if self.axle_site is not None and (not isinstance(self.axle_site, str) or not self.axle_site):
            raise InputError(f"MujocoMapping.axle_site={self.axle_site!r} must be a site name or None")
        object.__setattr__(self, "heading_offset", check_number("MujocoMapping.heading_offset", self.heading_offset))


def load_model(mj, model):
    """An MjModel (a copy, so edits stay local) from a path, an MJCF string or an MjModel."""
    if isinstance(model, mj.MjModel):
        return copy.deepcopy(model)
    if isinstance(model, str) and model.lstrip().startswith("<"):
        loader, source = mj.MjModel.from_xml_string, model
    else:
        path = Path(model).expanduser()
        if not path.is_file():
            raise InputError(f"MujocoPlant: the MJCF {str(model)!r} is not a file; give a path, an MJCF string or an mujoco.MjModel")
        loader, source = mj.MjModel.from_xml_path, str(path)
    try:
        return loader(source)
    except ValueError as exc:
        raise InputError(f"MujocoPlant: MuJoCo could not load the MJCF: {exc}") from None


def set_wheel_friction(model, idx, mu: float) -> None:
    """Sliding friction μ on every colliding geom of the wheels (MuJoCo uses the larger of a pair's coefficients)."""
    for g in range(model.ngeom):
        body = int(model.geom_bodyid[g])
        on_wheel = any(body == wb or descends(model, body, wb) for wb in idx.wheel_bodies)
        if on_wheel and (model.geom_contype[g] or model.geom_conaffinity[g]):
            model.geom_friction[g, 0] = mu


def descends(model, body: int, ancestor: int) -> bool:
    while body > ancestor:
        body = int(model.body_parentid[body])
    return body == ancestor


def bad_qacc_count(mj, data) -> int:
    return int(data.warning[mj.mjtWarning.mjWARN_BADQACC].number)
