"""Contacts of a MuJoCo robot with the floor, read for the records: the constraint force, wheel loads and slip."""

from __future__ import annotations

import math

import numpy as np

from .mujoco_load import descends
from .mujoco_model import RobotIndex, robot_contacts
from .mujoco_parameters import EffectiveParameters

__all__ = ["contact_forces", "wheel_slip"]


def contact_forces(mj, model, data, idx: RobotIndex, theta: float):
    """Forces of the floor on the robot at the current state (after ``mj_forward``).

    Returns
    -------
    lateral : float
        Sum of every contact force along a = (cos θ, sin θ, 0), N: nonholo's λ (the constraint force along
        Jᵀ, positive towards the robot's right).
    normal, traction : ndarray, shape (2,)
        Per wheel (right, left): the vertical force and the magnitude of the horizontal force, N.
    """
    a = np.array([math.cos(theta), math.sin(theta), 0.0])
    lateral = 0.0
    wheel = np.zeros((2, 3))
    f6 = np.zeros(6)
    for i, body, sign in robot_contacts(mj, model, data, idx):
        mj.mj_contactForce(model, data, i, f6)
        force = sign * (data.contact.frame[i].reshape(3, 3).T @ f6[:3])
        lateral += float(force @ a)
        for k, wb in enumerate(idx.wheel_bodies):
            if descends(model, body, wb):
                wheel[k] += force
    return lateral, wheel[:, 2].copy(), np.hypot(wheel[:, 0], wheel[:, 1])


def wheel_slip(mj, model, data, idx: RobotIndex, params: EffectiveParameters, theta: float) -> np.ndarray:
    """Longitudinal slip of each wheel (right, left), m/s: its rim speed minus the ground speed of its centre along f.

    The rim speed is r ω · (ẑ × f), ω the wheel's angular velocity in the world frame (its hinge rate plus the
    chassis' pitching), r its rolling radius: the speed of the contact point backwards relative to the floor.
    Positive: the wheel spins faster than it travels (traction slip); negative: it skids.
    """
    f = np.array([-math.sin(theta), math.cos(theta), 0.0])
    axis = np.array([-f[1], f[0], 0.0])  # ẑ × f: the spin axis that rolls a wheel forward
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    out = np.empty(2)
    for k in range(2):
        mj.mj_jac(model, data, jacp, jacr, data.xanchor[idx.wheel_joints[k]], idx.wheel_bodies[k])
        out[k] = params.wheel_radii[k] * float(axis @ (jacr @ data.qvel)) - float(f @ (jacp @ data.qvel))
    return out
