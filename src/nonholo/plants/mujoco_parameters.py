"""The effective (reduced) parameters of a MuJoCo robot: what nonholo's model of it should be, from its inertias."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..errors import InputError
from .mujoco_model import RobotIndex, mass_matrix, planar_velocity_map

__all__ = ["EffectiveParameters", "effective_parameters"]


@dataclass(frozen=True)
class EffectiveParameters:
    """The nonholo parameters of a MuJoCo robot, from MuJoCo's mass matrix along the rolling motions.

    With S = [s_v, s_ω] the planar velocity map (:func:`planar_velocity_map`) and M MuJoCo's joint-space
    inertia, the kinetic energy of a rolling motion is ½ (v, ω) Sᵀ M S (v, ω)ᵀ, so

        m = s_vᵀ M s_v,     I0 = s_ωᵀ M s_ω,     cross = s_vᵀ M s_ω  (0 when the centre of mass is on the
                                                                       line through the axle centre along f);

    every body enters: the wheels' spin adds (spin inertia) / r² to m and (spin inertia) (L / r)² to I0,
    a rolling ball caster its rolling inertia, each body its mass at its distance from the axle centre.
    The wheel radii and half-axles are read from the same map: φ̇ = ±v / r ± L ω / r.

    Attributes
    ----------
    m, I0 : float
        Effective mass (kg) and inertia about the vertical through the axle centre (kg·m²).
    r, L : float
        Mean rolling radius of the wheels and mean half-axle (m).
    cross : float
        s_vᵀ M s_ω, kg·m.
    total_mass : float
        Sum of the robot's body masses, kg.
    wheel_radii, half_axles : tuple of float
        (right, left), m.
    wheel_signs : tuple of float
        ±1: the sign of the hinge rate that rolls each wheel forward.
    rolling_residual, turning_residual : float
        Contact-point speed the map leaves for v = 1 m/s and for ω = 1 rad/s (m/s): 0 when the wheels can
        roll without scrubbing.
    """

    m: float
    I0: float
    r: float
    L: float
    cross: float
    total_mass: float
    wheel_radii: tuple[float, float]
    half_axles: tuple[float, float]
    wheel_signs: tuple[float, float]
    rolling_residual: float
    turning_residual: float

    def case_overrides(self) -> dict:
        """``{"m", "I0", "r", "L"}`` for :func:`nonholo.paper_case` (the true-parameter bookkeeping of a case)."""
        return {"m": self.m, "I0": self.I0, "r": self.r, "L": self.L}

    def to_dict(self) -> dict:
        """JSON-serialisable fields."""
        return {k: (list(v) if isinstance(v, tuple) else float(v)) for k, v in asdict(self).items()}


def _wheel_geometry(S, idx: RobotIndex, mapping):
    """Signs, radii and half-axles of the wheels from the wheel columns of S; InputError if they do not fit."""
    kv = np.array([S[d, 0] for d in idx.wheel_dofs])
    kw = np.array([S[d, 1] for d in idx.wheel_dofs])
    if np.any(np.abs(kv) < 1e-9):
        raise InputError(
            "a wheel does not turn when the robot rolls forward: the chassis cannot roll along the heading that "
            f"MujocoMapping.heading_offset={mapping.heading_offset!r} gives (−π/2 if the MJCF's forward axis is +x, 0 if it is +y)"
        )
    signs = np.sign(kv)
    radii = 1.0 / np.abs(kv)
    half = np.array([1.0, -1.0]) * kw * signs * radii  # right: φ̇ = (v + L ω) / r, left: (v − L ω) / r
    if np.any(half <= 0):
        raise InputError(
            f"MujocoMapping: the joint {mapping.right_wheel!r} given as right_wheel turns slower than "
            f"{mapping.left_wheel!r} when the robot turns left: the wheels look swapped (the right wheel is on the "
            "side (cos θ, sin θ), to the right of the heading)"
        )
    return signs, radii, half


def effective_parameters(mj, model, data, idx: RobotIndex, mapping) -> tuple[EffectiveParameters, np.ndarray]:
    """(EffectiveParameters, S) at the current state (after ``mj_forward``)."""
    M = mass_matrix(mj, model, data)
    S, residual = planar_velocity_map(mj, model, data, idx, mapping.heading_offset, M)
    if residual[0] > 1e-3:
        raise InputError(
            f"the robot cannot roll along its heading without its contacts slipping ({residual[0]:.3g} m/s per m/s): "
            f"MujocoMapping.heading_offset={mapping.heading_offset!r} is probably wrong (−π/2 if the MJCF's forward "
            "axis is +x, 0 if it is +y), or a geom other than the wheels drags on the floor"
        )
    signs, radii, half = _wheel_geometry(S, idx, mapping)
    sv, sw = S[:, 0], S[:, 1]
    params = EffectiveParameters(
        m=float(sv @ M @ sv),
        I0=float(sw @ M @ sw),
        r=float(np.mean(radii)),
        L=float(np.mean(half)),
        cross=float(sv @ M @ sw),
        total_mass=float(np.sum(model.body_mass[idx.robot_body])),
        wheel_radii=tuple(float(x) for x in radii),
        half_axles=tuple(float(x) for x in half),
        wheel_signs=tuple(float(x) for x in signs),
        rolling_residual=float(residual[0]),
        turning_residual=float(residual[1]),
    )
    return params, S
