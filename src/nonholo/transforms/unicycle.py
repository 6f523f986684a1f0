"""Chained form of the paper's two-wheel robot (errata, "Chained form").

    x1 = θ,  x2 = −x sin θ + y cos θ,  x3 = x cos θ + y sin θ,
    ω = u1,  v = u2 + x3 u1    (v forward speed along (−sin θ, cos θ)).

It is a global diffeomorphism (a rotation of the plane and θ itself), so the
transform is nowhere singular: R2ᵀR2 has determinant 1.
"""

from __future__ import annotations

import math

import numpy as np

from .base import KernelTransform, TransformKernels

__all__ = ["UnicycleChainedTransform", "UNICYCLE_KERNELS"]


def unicycle_to_chained(q, p):
    s, c = math.sin(q[2]), math.cos(q[2])
    x = np.empty(3)
    x[0] = q[2]
    x[1] = -q[0] * s + q[1] * c
    x[2] = q[0] * c + q[1] * s
    return x


def unicycle_from_chained(x, p):
    s, c = math.sin(x[0]), math.cos(x[0])
    q = np.empty(3)
    q[0] = x[2] * c - x[1] * s
    q[1] = x[2] * s + x[1] * c
    q[2] = x[0]
    return q


def unicycle_velocity_matrix(q, p):
    s, c = math.sin(q[2]), math.cos(q[2])
    x3 = q[0] * c + q[1] * s
    R2 = np.zeros((3, 2))
    R2[0, 0] = -x3 * s
    R2[0, 1] = -s
    R2[1, 0] = x3 * c
    R2[1, 1] = c
    R2[2, 0] = 1.0
    return R2


def unicycle_velocity_matrix_rate(q, dq, p):
    s, c = math.sin(q[2]), math.cos(q[2])
    w = dq[2]
    x3 = q[0] * c + q[1] * s
    dx3 = dq[0] * c + dq[1] * s + w * (-q[0] * s + q[1] * c)
    dR2 = np.zeros((3, 2))
    dR2[0, 0] = -dx3 * s - x3 * c * w
    dR2[0, 1] = -c * w
    dR2[1, 0] = dx3 * c - x3 * s * w
    dR2[1, 1] = -s * w
    return dR2


def unicycle_chained_input(q, dq, p):
    s, c = math.sin(q[2]), math.cos(q[2])
    x3 = q[0] * c + q[1] * s
    u = np.empty(2)
    u[0] = dq[2]
    u[1] = -dq[0] * s + dq[1] * c - x3 * dq[2]
    return u


UNICYCLE_KERNELS = TransformKernels(
    to_chained=unicycle_to_chained,
    from_chained=unicycle_from_chained,
    velocity_matrix=unicycle_velocity_matrix,
    velocity_matrix_rate=unicycle_velocity_matrix_rate,
    chained_input=unicycle_chained_input,
)


class UnicycleChainedTransform(KernelTransform):
    """Ψ, Ψ⁻¹, R2 and the input maps for q = (x, y, θ) with forward axis (−sin θ, cos θ)."""

    n = 3
    name = "unicycle"
    kernels = UNICYCLE_KERNELS

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self)

    def __hash__(self) -> int:
        return hash(type(self))

    def independent_velocity_map(self, q):
        s, c = math.sin(q[2]), math.cos(q[2])
        x3 = q[0] * c + q[1] * s
        # (v, ω) = Ω1 (u1, u2) for R(q) = [[−s, 0], [c, 0], [0, 1]]
        return np.array([[x3, 1.0], [1.0, 0.0]])

    def singularity_margin(self, q):
        s, c = math.sin(q[2]), math.cos(q[2])
        x3 = q[0] * c + q[1] * s
        # R2ᵀR2 = [[x3² + 1, x3], [x3, 1]] has unit determinant
        tr = x3 * x3 + 2.0
        lam_max = 0.5 * (tr + math.sqrt(tr * tr - 4.0))
        return math.sqrt(1.0 / lam_max)
