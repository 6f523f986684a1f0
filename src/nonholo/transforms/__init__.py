"""Chained-form transforms x = Ψ(q), v = Ω1(q) u (Section III-A)."""

from .base import ChainedTransform, KernelTransform, TransformKernels
from .unicycle import UnicycleChainedTransform

__all__ = ["ChainedTransform", "KernelTransform", "TransformKernels", "UnicycleChainedTransform"]
