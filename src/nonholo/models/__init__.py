"""Mechanical models of the class (1)–(2)."""

from .base import KernelModel, MechanicalModel, ModelKernels
from .friction import FrictionAdaptiveModel
from .lagrangian import LagrangianModel, LagrangianSymbolic, from_lagrangian
from .library import car_robot, lagrangian_wheeled_robot, offset_wheeled_robot
from .wheeled import FullyActuatedWheeledRobot, WheeledRobot, WheeledRobotParameters

__all__ = [
    "KernelModel",
    "ModelKernels",
    "MechanicalModel",
    "WheeledRobot",
    "WheeledRobotParameters",
    "FullyActuatedWheeledRobot",
    "from_lagrangian",
    "LagrangianModel",
    "LagrangianSymbolic",
    "car_robot",
    "lagrangian_wheeled_robot",
    "offset_wheeled_robot",
    "FrictionAdaptiveModel",
]
