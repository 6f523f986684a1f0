"""A persistently exciting reference: the paper's circle with a superimposed speed variation.

On the paper's circle (constant speed and turn rate) the regressor Φ of (27) vanishes once the robot tracks
(u̇* = 0, x3 = ρ, u2 = 0), so nothing identifies β.  Varying the angle along the circle,

    φ(t) = ω t + φ0 + (ε ω / Ω)(1 − cos Ω t),   φ̇ = ω (1 + ε sin Ω t),   φ̈ = ε ω Ω cos Ω t,

and q_d = (c_x + ρ cos φ, c_y + ρ sin φ, φ), gives at the reference Φ = φ̈ [[ρ², 1], [ρ, 0]] for the paper's
robot (β = (m, I0)): a nonsingular matrix times φ̈, so ∫ Φᵀ Φ dt grows in every direction (persistent
excitation, docs/identification.md).  The speed ratio stays within 1 ± ε, so Assumption 1 holds for ε < 1
(u1d = φ̇ never vanishes); q_d(0) and q̇_d(0) are those of the circle.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..transforms.base import ChainedTransform
from .base import ReferenceKernels, TrajectoryReference, check_reference_number, kernel_functions

__all__ = ["ExcitingCircleReference", "EXCITING_CIRCLE_KERNELS", "DEFAULT_SPEED_VARIATION", "DEFAULT_VARIATION_RATE"]

#: ε of the default exciting reference: the speed varies by ±50 % about ρ ω.
DEFAULT_SPEED_VARIATION = 0.5
#: Ω of the default exciting reference, rad/s.
DEFAULT_VARIATION_RATE = 0.5


def exciting_circle_position(t, p, out):
    """q_d(t) for p = (c_x, c_y, ρ, ω, φ0, ε, Ω)."""
    phi = p[3] * t + p[4] + p[5] * p[3] / p[6] * (1.0 - math.cos(p[6] * t))
    out[0] = p[0] + p[2] * math.cos(phi)
    out[1] = p[1] + p[2] * math.sin(phi)
    out[2] = phi


def exciting_circle_velocity(t, p, out):
    """q̇_d(t): φ̇ = ω (1 + ε sin Ω t)."""
    phi = p[3] * t + p[4] + p[5] * p[3] / p[6] * (1.0 - math.cos(p[6] * t))
    dphi = p[3] * (1.0 + p[5] * math.sin(p[6] * t))
    out[0] = -p[2] * dphi * math.sin(phi)
    out[1] = p[2] * dphi * math.cos(phi)
    out[2] = dphi


def exciting_circle_acceleration(t, p, out):
    """q̈_d(t): φ̈ = ε ω Ω cos Ω t."""
    phi = p[3] * t + p[4] + p[5] * p[3] / p[6] * (1.0 - math.cos(p[6] * t))
    dphi = p[3] * (1.0 + p[5] * math.sin(p[6] * t))
    ddphi = p[5] * p[3] * p[6] * math.cos(p[6] * t)
    s = math.sin(phi)
    c = math.cos(phi)
    out[0] = -p[2] * (ddphi * s + dphi * dphi * c)
    out[1] = p[2] * (ddphi * c - dphi * dphi * s)
    out[2] = ddphi


EXCITING_CIRCLE_KERNELS = ReferenceKernels(exciting_circle_position, exciting_circle_velocity, exciting_circle_acceleration)


class ExcitingCircleReference(TrajectoryReference):
    """The circle of radius ρ whose angle advances at ω (1 + ε sin Ω t): persistently exciting (module docstring).

    Parameters
    ----------
    transform : ChainedTransform
    radius : float
        ρ, m, > 0.
    angular_rate : float
        ω, the mean turn rate, rad/s, ≠ 0.
    speed_variation : float
        ε, the relative speed variation, 0 ≤ ε < 1 (0: the paper's circle).
    variation_rate : float
        Ω, rad/s, > 0.
    center : (float, float)
        (c_x, c_y), m.
    phase : float
        φ0, rad.
    """

    kernels = EXCITING_CIRCLE_KERNELS

    def __init__(
        self,
        transform: ChainedTransform,
        radius: float = 2.0,
        angular_rate: float = 1.0,
        speed_variation: float = DEFAULT_SPEED_VARIATION,
        variation_rate: float = DEFAULT_VARIATION_RATE,
        center=(0.0, 0.0),
        phase: float = 0.0,
    ):
        values = {
            "radius": radius,
            "angular_rate": angular_rate,
            "speed_variation": speed_variation,
            "variation_rate": variation_rate,
            "phase": phase,
            "center x": center[0],
            "center y": center[1],
        }
        for label, val in values.items():
            check_reference_number(f"exciting circle {label}", val)
        if radius <= 0:
            raise InputError(f"exciting circle radius={radius!r} must be positive (m)")
        if angular_rate == 0:
            raise InputError("exciting circle angular_rate=0: the robot would stand still; give ω ≠ 0 (rad/s)")
        if not 0 <= speed_variation < 1:
            raise InputError(
                f"exciting circle speed_variation={speed_variation!r} must lie in [0, 1): the turn rate ω (1 + ε sin Ω t) "
                "must keep its sign (Assumption 1); e.g. 0.5"
            )
        if variation_rate <= 0:
            raise InputError(f"exciting circle variation_rate={variation_rate!r} must be positive (Ω, rad/s), e.g. 0.5")
        self.radius, self.angular_rate, self.phase = float(radius), float(angular_rate), float(phase)
        self.speed_variation, self.variation_rate = float(speed_variation), float(variation_rate)
        self.center = (float(center[0]), float(center[1]))
        position, velocity, acceleration = kernel_functions(self.kernels, self.kernel_parameters())
        super().__init__(transform, position, velocity, acceleration, name="exciting-circle")

    def kernel_parameters(self) -> np.ndarray:
        """p = (c_x, c_y, ρ, ω, φ0, ε, Ω)."""
        return np.array(
            [self.center[0], self.center[1], self.radius, self.angular_rate, self.phase, self.speed_variation, self.variation_rate]
        )
