"""Chained-form transforms x = Ψ(q), v = Ω1(q) u (Section III-A)."""

from .base import ChainedTransform, KernelTransform, TransformKernels
from .car import car_chained_transform
from .check import ChainedFormCheck, check_chained_form
from .symbolic import SymbolicChainedTransform
from .unicycle import UnicycleChainedTransform

__all__ = [
    "ChainedTransform",
    "KernelTransform",
    "TransformKernels",
    "UnicycleChainedTransform",
    "SymbolicChainedTransform",
    "ChainedFormCheck",
    "check_chained_form",
    "car_chained_transform",
]
