"""Mechanical models of the class (1)–(2)."""

from .base import KernelModel, MechanicalModel, ModelKernels
from .wheeled import FullyActuatedWheeledRobot, WheeledRobot, WheeledRobotParameters

__all__ = ["KernelModel", "ModelKernels", "MechanicalModel", "WheeledRobot", "WheeledRobotParameters", "FullyActuatedWheeledRobot"]
