"""Reference trajectories and the checks of Assumption 1 and constraint (2)."""

from .base import (
    CIRCLE_KERNELS,
    Assumption1,
    CircleReference,
    Reference,
    ReferenceKernels,
    ReferenceSample,
    TrajectoryReference,
    check_assumption1,
    constraint_residual,
)
from .chained import ChainedReference, ChainedReferenceKernels
from .excitation import ExcitingCircleReference
from .force import ConstantForce, SinusoidForce, StepForce

__all__ = [
    "ConstantForce",
    "SinusoidForce",
    "StepForce",
    "CIRCLE_KERNELS",
    "ReferenceKernels",
    "Assumption1",
    "CircleReference",
    "Reference",
    "ReferenceSample",
    "TrajectoryReference",
    "check_assumption1",
    "constraint_residual",
    "ChainedReference",
    "ChainedReferenceKernels",
    "ExcitingCircleReference",
]
