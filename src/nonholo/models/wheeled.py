"""The paper's two-wheel mobile robot (Section IV, eq. 29 as corrected).

q = (x, y, θ); the admissible velocity is along the heading (−sin θ, cos θ),
so the constraint is ``ẋ cos θ + ẏ sin θ = 0`` and

    m ẍ  = λ cos θ − (τ1 + τ2) sin θ / r
    m ÿ  = λ sin θ + (τ1 + τ2) cos θ / r
    I0 θ̈ = L (τ1 − τ2) / r

(the printed ``P`` is the wheel radius r; the printed sign of the second row
is wrong, see errata).  D = diag(m, m, I0), C = 0, G = 0.

The numerics are module-level, allocation-free kernels of (q, q̇, p, out) with
p = (m, I0, r, L), written so that numba can compile the very same functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .base import KernelModel, ModelKernels, validate_parameters

__all__ = ["WheeledRobotParameters", "WheeledRobot", "FullyActuatedWheeledRobot", "WHEELED_KERNELS", "WHEELED_FULL_KERNELS"]


@dataclass(frozen=True)
class WheeledRobotParameters:
    """Physical parameters of the two-wheel robot (SI units).

    Attributes
    ----------
    m : float
        Mass, kg.
    I0 : float
        Moment of inertia about the vertical axis through the axle centre, kg·m².
    r : float
        Wheel radius, m (printed ``P`` in eq. 29).
    L : float
        Half the axle length, m.
    """

    m: float = field(default=0.5, metadata={"unit": "kg"})
    I0: float = field(default=0.5, metadata={"unit": "kg·m²"})
    r: float = field(default=0.05, metadata={"unit": "m"})
    L: float = field(default=0.2, metadata={"unit": "m"})

    def __post_init__(self) -> None:
        validate_parameters(self, positive=("m", "I0", "r", "L"))


# --------------------------------------------------------------------- kernels
# p = (m, I0, r, L); each kernel overwrites every entry of ``out``.


def wheeled_mass_matrix(q, p, out):
    out[:, :] = 0.0
    out[0, 0] = p[0]
    out[1, 1] = p[0]
    out[2, 2] = p[1]


def wheeled_coriolis_matrix(q, dq, p, out):
    out[:, :] = 0.0


def wheeled_gravity(q, p, out):
    out[:] = 0.0


def wheeled_input_matrix(q, p, out):
    s, c = math.sin(q[2]), math.cos(q[2])
    k = 1.0 / p[2]
    out[0, 0] = -s * k
    out[0, 1] = -s * k
    out[1, 0] = c * k
    out[1, 1] = c * k
    out[2, 0] = p[3] * k
    out[2, 1] = -p[3] * k


def wheeled_full_input_matrix(q, p, out):
    # wheels plus a lateral force acting exactly along Jᵀ = (cos θ, sin θ, 0)
    s, c = math.sin(q[2]), math.cos(q[2])
    k = 1.0 / p[2]
    out[0, 0] = -s * k
    out[0, 1] = -s * k
    out[0, 2] = c
    out[1, 0] = c * k
    out[1, 1] = c * k
    out[1, 2] = s
    out[2, 0] = p[3] * k
    out[2, 1] = -p[3] * k
    out[2, 2] = 0.0


def wheeled_constraint_matrix(q, p, out):
    out[0, 0] = math.cos(q[2])
    out[0, 1] = math.sin(q[2])
    out[0, 2] = 0.0


def wheeled_constraint_drift(q, dq, p, out):
    # d/dt [cos θ, sin θ, 0] q̇ = θ̇ (−ẋ sin θ + ẏ cos θ) = ω v
    out[0] = dq[2] * (-dq[0] * math.sin(q[2]) + dq[1] * math.cos(q[2]))


def wheeled_null_space(q, p, out):
    # columns: forward motion along the heading, rotation; v = (v, ω)
    out[:, :] = 0.0
    out[0, 0] = -math.sin(q[2])
    out[1, 0] = math.cos(q[2])
    out[2, 1] = 1.0


def wheeled_regressor(q, dq, dq_ref, ddq_ref, p, out):
    # D q̈_r = m (ẍ_r, ÿ_r, 0) + I0 (0, 0, θ̈_r); C = G = 0
    out[:, :] = 0.0
    out[0, 0] = ddq_ref[0]
    out[1, 0] = ddq_ref[1]
    out[2, 1] = ddq_ref[2]


WHEELED_KERNELS = ModelKernels(
    mass_matrix=wheeled_mass_matrix,
    coriolis_matrix=wheeled_coriolis_matrix,
    gravity=wheeled_gravity,
    input_matrix=wheeled_input_matrix,
    constraint_matrix=wheeled_constraint_matrix,
    constraint_drift=wheeled_constraint_drift,
    null_space=wheeled_null_space,
    regressor=wheeled_regressor,
)

WHEELED_FULL_KERNELS = WHEELED_KERNELS._replace(input_matrix=wheeled_full_input_matrix)


class WheeledRobot(KernelModel):
    """Two-wheel differential-drive robot of Section IV; β = (m, I0).

    Parameters
    ----------
    params : WheeledRobotParameters, optional
        Physical parameters; defaults to the paper's m = I0 = 0.5.
    """

    n = 3
    m = 1
    r = 2
    name = "wheeled"
    coordinate_names = ("x", "y", "theta")
    input_names = ("tau_right", "tau_left")
    parameter_names = ("m", "I0")
    coordinate_units = ("m", "m", "rad")
    input_units = ("N·m", "N·m")
    parameter_units = ("kg", "kg·m²")
    kernels = WHEELED_KERNELS

    def __init__(self, params: WheeledRobotParameters | None = None) -> None:
        self.params = params if params is not None else WheeledRobotParameters()
        if not isinstance(self.params, WheeledRobotParameters):
            raise TypeError(f"params must be WheeledRobotParameters, got {type(self.params).__name__}")

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other.params == self.params  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((type(self), self.params))

    def kernel_parameters(self):
        p = self.params
        return np.array([p.m, p.I0, p.r, p.L])

    def parameter_vector(self):
        return np.array([self.params.m, self.params.I0])


class FullyActuatedWheeledRobot(WheeledRobot):
    """The paper's robot with a third input acting along Jᵀ (a lateral force, N).

    ``B = [B_wheels, Jᵀ]`` so that the constraint force λ becomes assignable
    (r = n); the lateral input pushes against the non-slip contact.
    """

    r = 3
    name = "wheeled-full"
    input_names = ("tau_right", "tau_left", "f_lateral")
    input_units = ("N·m", "N·m", "N")
    kernels = WHEELED_FULL_KERNELS
