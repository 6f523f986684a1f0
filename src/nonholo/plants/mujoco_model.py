"""The MuJoCo side of :class:`~nonholo.plants.MujocoPlant`: names to indices, the rolling map, inertias, contacts.

Every function takes the ``mujoco`` module (``mj``), an ``MjModel`` and, where the state matters, an
``MjData``; nothing here imports mujoco itself (the plant does, lazily).

Conventions (docs/mujoco.md):

* nonholo's q = (x, y, θ) is the axle centre (a site on the chassis, or the chassis body's origin) and its
  heading θ = yaw + ``heading_offset``, yaw the angle of the chassis body's x axis in the floor plane; the
  robot rolls along f = (−sin θ, cos θ) and the constraint direction is a = (cos θ, sin θ) (J of the paper's
  robot, the robot's right);
* a free joint's qvel is (linear velocity of the body origin in the world frame, angular velocity in the
  body frame);
* the planar velocity map S (nv × 2) gives the generalised velocity of a rolling motion with forward speed
  v and yaw rate ω: qvel = v S[:, 0] + ω S[:, 1].  Its chassis part is exact; the other degrees of freedom
  (wheels, casters) solve the no-slip conditions at every contact with the floor in the least-squares sense,
  and what those leave free (a ball caster's spin about the vertical) takes the least kinetic energy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = [
    "RobotIndex",
    "robot_index",
    "mass_matrix",
    "chassis_pose",
    "planar_velocity_map",
    "robot_contacts",
]

#: Singular values of the contact Jacobian below this fraction of the largest are treated as zero.
NULL_SPACE_RTOL = 1e-9
#: A contact whose friction coefficient is below this slides freely in the rolling map (MuJoCo clamps a friction of
#: 0 to 1e-5).
FRICTIONLESS = 1e-3


@dataclass(frozen=True)
class RobotIndex:
    """MuJoCo indices of the parts a :class:`~nonholo.plants.MujocoMapping` names.

    Attributes
    ----------
    chassis_body, free_qpos, free_dof : int
        The chassis body and the qpos / qvel addresses of its free joint.
    wheel_bodies, wheel_joints, wheel_dofs, actuators : tuple of int
        (right, left), in nonholo's input order (tau_right, tau_left).
    actuator_gain : tuple of float
        Joint torque per unit ctrl of each actuator (gear × gain), N·m.
    site : int
        The axle site, or −1 when the chassis body's origin is the axle centre.
    site_offset : ndarray, shape (3,)
        The axle centre in the chassis body frame, m.
    robot_body : ndarray of bool, shape (nbody,)
        The chassis and its descendants.
    robot_dofs : ndarray of int
        The robot's degrees of freedom other than the free joint's six.
    """

    chassis_body: int
    free_qpos: int
    free_dof: int
    wheel_bodies: tuple[int, int]
    wheel_joints: tuple[int, int]
    wheel_dofs: tuple[int, int]
    actuators: tuple[int, int]
    actuator_gain: tuple[float, float]
    site: int
    site_offset: np.ndarray
    robot_body: np.ndarray
    robot_dofs: np.ndarray


def _names(mj, model, objtype, count: int) -> list[str]:
    return [mj.mj_id2name(model, objtype, i) or f"<unnamed {i}>" for i in range(count)]


def _lookup(mj, model, objtype, count: int, name: str, field: str, what: str) -> int:
    """The id of ``name`` or an InputError listing the names the model has."""
    i = mj.mj_name2id(model, objtype, str(name))
    if i < 0:
        names = ", ".join(repr(n) for n in _names(mj, model, objtype, count))
        raise InputError(f"MujocoMapping.{field}={name!r}: the MJCF has no {what} of that name; its {what}s are: {names}")
    return i


def _subtree(model, root: int) -> np.ndarray:
    inside = np.zeros(model.nbody, dtype=bool)
    inside[root] = True
    for b in range(root + 1, model.nbody):  # MuJoCo numbers a parent before its children
        inside[b] = inside[model.body_parentid[b]]
    return inside


def _free_joint(mj, model, name: str):
    j = _lookup(mj, model, mj.mjtObj.mjOBJ_JOINT, model.njnt, name, "chassis_joint", "joint")
    if model.jnt_type[j] != mj.mjtJoint.mjJNT_FREE:
        raise InputError(
            f"MujocoMapping.chassis_joint={name!r} is a {mj.mjtJoint(model.jnt_type[j]).name} joint; it must be the chassis' free joint"
        )
    return j, int(model.jnt_bodyid[j])


def _wheel_joint(mj, model, name: str, field: str, robot: np.ndarray) -> int:
    j = _lookup(mj, model, mj.mjtObj.mjOBJ_JOINT, model.njnt, name, field, "joint")
    if model.jnt_type[j] != mj.mjtJoint.mjJNT_HINGE:
        raise InputError(f"MujocoMapping.{field}={name!r} is a {mj.mjtJoint(model.jnt_type[j]).name} joint; a wheel turns on a hinge")
    if not robot[model.jnt_bodyid[j]]:
        raise InputError(f"MujocoMapping.{field}={name!r} does not belong to the chassis' subtree")
    return j


def _motor(mj, model, name: str, field: str, joint: int) -> tuple[int, float]:
    """The actuator id and its torque per unit ctrl; refuses anything but a direct torque on ``joint``."""
    a = _lookup(mj, model, mj.mjtObj.mjOBJ_ACTUATOR, model.nu, name, field, "actuator")
    direct = (
        model.actuator_trntype[a] == mj.mjtTrn.mjTRN_JOINT
        and model.actuator_dyntype[a] == mj.mjtDyn.mjDYN_NONE
        and model.actuator_gaintype[a] == mj.mjtGain.mjGAIN_FIXED
        and model.actuator_biastype[a] == mj.mjtBias.mjBIAS_NONE
    )
    if not direct:
        raise InputError(
            f"MujocoMapping.{field}={name!r} is not a torque motor (ctrl = torque); use <motor joint=...> "
            "(transmission joint, no dynamics, fixed gain, no bias)"
        )
    if model.actuator_trnid[a, 0] != joint:
        target = mj.mj_id2name(model, mj.mjtObj.mjOBJ_JOINT, int(model.actuator_trnid[a, 0]))
        raise InputError(
            f"MujocoMapping.{field}={name!r} drives the joint {target!r}, not the wheel {mj.mj_id2name(model, mj.mjtObj.mjOBJ_JOINT, joint)!r}"
        )
    gain = float(model.actuator_gear[a, 0] * model.actuator_gainprm[a, 0])
    if gain == 0.0:
        raise InputError(f"MujocoMapping.{field}={name!r} has zero gear × gain: its ctrl moves nothing")
    return a, gain


def _axle_site(mj, model, name, body: int) -> tuple[int, np.ndarray]:
    if name is None:
        return -1, np.zeros(3)
    s = _lookup(mj, model, mj.mjtObj.mjOBJ_SITE, model.nsite, name, "axle_site", "site")
    if model.site_bodyid[s] != body:
        raise InputError(f"MujocoMapping.axle_site={name!r} is not on the chassis body; put the axle-centre site on the chassis")
    return s, np.array(model.site_pos[s], dtype=float)


def robot_index(mj, model, mapping) -> RobotIndex:
    """Resolve a :class:`~nonholo.plants.MujocoMapping` against ``model``; InputError names what does not fit."""
    j_free, body = _free_joint(mj, model, mapping.chassis_joint)
    robot = _subtree(model, body)
    joints = tuple(_wheel_joint(mj, model, getattr(mapping, f), f, robot) for f in ("right_wheel", "left_wheel"))
    if joints[0] == joints[1]:
        raise InputError(f"MujocoMapping: right_wheel and left_wheel are the same joint {mapping.right_wheel!r}")
    motors = [_motor(mj, model, getattr(mapping, f), f, j) for f, j in zip(("right_actuator", "left_actuator"), joints)]
    site, offset = _axle_site(mj, model, mapping.axle_site, body)
    free_dof = int(model.jnt_dofadr[j_free])
    dofs = np.array([d for d in range(model.nv) if robot[model.dof_bodyid[d]] and not free_dof <= d < free_dof + 6], dtype=int)
    return RobotIndex(
        chassis_body=body,
        free_qpos=int(model.jnt_qposadr[j_free]),
        free_dof=free_dof,
        wheel_bodies=tuple(int(model.jnt_bodyid[j]) for j in joints),
        wheel_joints=joints,
        wheel_dofs=tuple(int(model.jnt_dofadr[j]) for j in joints),
        actuators=tuple(a for a, _ in motors),
        actuator_gain=tuple(g for _, g in motors),
        site=site,
        site_offset=offset,
        robot_body=robot,
        robot_dofs=dofs,
    )


def mass_matrix(mj, model, data) -> np.ndarray:
    """MuJoCo's joint-space inertia M(q), (nv, nv), kg / kg·m², column by column with ``mj_mulM``."""
    M = np.zeros((model.nv, model.nv))
    e, col = np.zeros(model.nv), np.zeros(model.nv)
    for j in range(model.nv):
        e[:] = 0.0
        e[j] = 1.0
        mj.mj_mulM(model, data, col, e)
        M[:, j] = col
    return 0.5 * (M + M.T)


def _quat_rotation(quat) -> np.ndarray:
    w, x, y, z = quat
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def chassis_pose(data, idx: RobotIndex, heading_offset: float):
    """(R, axle centre (3,), its velocity (3,), world angular velocity (3,), θ mod 2π) from qpos and qvel.

    Read from the free joint's qpos / qvel (not from ``xpos``, which ``mj_step`` leaves at the state before
    its integration step).
    """
    a, d = idx.free_qpos, idx.free_dof
    R = _quat_rotation(data.qpos[a + 3 : a + 7])
    arm = R @ idx.site_offset
    omega = R @ data.qvel[d + 3 : d + 6]
    point = data.qpos[a : a + 3] + arm
    velocity = data.qvel[d : d + 3] + _cross(omega, arm)
    theta = math.atan2(R[1, 0], R[0, 0]) + heading_offset
    return R, point, velocity, omega, theta


def _cross(u, w) -> np.ndarray:
    """u × w for 3-vectors (np.cross costs tens of µs per call; this runs at every control instant)."""
    return np.array([u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]])


def robot_contacts(mj, model, data, idx: RobotIndex):
    """(contact index, robot body, sign): contacts between the robot and anything else; sign +1 if the robot is geom2."""
    out = []
    for i in range(data.ncon):
        g1, g2 = int(data.contact.geom1[i]), int(data.contact.geom2[i])
        b1, b2 = int(model.geom_bodyid[g1]), int(model.geom_bodyid[g2])
        r1, r2 = bool(idx.robot_body[b1]), bool(idx.robot_body[b2])
        if r1 != r2:
            out.append((i, b2 if r2 else b1, 1.0 if r2 else -1.0))
    return out


def _contact_jacobian(mj, model, data, idx: RobotIndex) -> np.ndarray:
    """Rows of the velocity of the robot's material point at each floor contact that the contact constrains, m/s per qvel.

    Three rows (no slip, no penetration) for a contact with friction, one (along the normal) for a frictionless one
    (condim 1, or a friction below :data:`FRICTIONLESS`: a caster that slides freely constrains only the height).
    """
    rows = []
    jacp = np.zeros((3, model.nv))
    for i, body, _ in robot_contacts(mj, model, data, idx):
        mj.mj_jac(model, data, jacp, None, data.contact.pos[i], body)
        sliding = int(data.contact.dim[i]) > 1 and float(data.contact.friction[i][0]) > FRICTIONLESS
        rows.append(jacp.copy() if sliding else data.contact.frame[i][:3] @ jacp)
    if not rows:
        raise InputError("the robot does not touch the floor at its rest pose (no contact): check the MJCF's heights and geoms")
    return np.vstack([np.atleast_2d(r) for r in rows])


def _chassis_velocity(R, theta: float, arm, v: float, w: float) -> np.ndarray:
    """Free-joint qvel (6,) of a rolling motion: the axle centre at v along f, yaw rate w."""
    f = np.array([-math.sin(theta), math.cos(theta), 0.0])
    omega = np.array([0.0, 0.0, w])
    out = np.empty(6)
    out[:3] = v * f - _cross(omega, arm)  # the body origin's velocity (arm: origin → axle centre)
    out[3:] = R.T @ omega
    return out


def _least_energy(A, b, M_oo, M_of, s_free) -> np.ndarray:
    """x with A x ≈ b (least squares) and, within A's null space, the least kinetic energy."""
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    _, sv, vt = np.linalg.svd(A)
    rank = int(np.sum(sv > NULL_SPACE_RTOL * (sv[0] if sv.size else 1.0)))
    N = vt[rank:].T
    if N.shape[1]:
        z = -np.linalg.solve(N.T @ M_oo @ N, N.T @ (M_oo @ x + M_of @ s_free))
        x = x + N @ z
    return x


def planar_velocity_map(mj, model, data, idx: RobotIndex, heading_offset: float, M=None):
    """S (nv, 2) at the current state (contacts from the last ``mj_forward``) and the no-slip residuals.

    Returns
    -------
    S : ndarray, shape (nv, 2)
        Columns: qvel per unit forward speed v (m/s), per unit yaw rate ω (rad/s).
    residual : ndarray, shape (2,)
        ‖velocity of the contact points‖ left by each column (m/s per unit): 0 for an exact rolling map;
        a wheel that touches the floor along a line cannot turn without scrubbing.
    """
    M = mass_matrix(mj, model, data) if M is None else M
    R, _, _, _, theta = chassis_pose(data, idx, heading_offset)
    arm = R @ idx.site_offset
    Jc = _contact_jacobian(mj, model, data, idx)
    free = np.arange(idx.free_dof, idx.free_dof + 6)
    other = idx.robot_dofs
    S = np.zeros((model.nv, 2))
    residual = np.zeros(2)
    for k, (v, w) in enumerate(((1.0, 0.0), (0.0, 1.0))):
        s_free = _chassis_velocity(R, theta, arm, v, w)
        S[free, k] = s_free
        if other.size:
            S[other, k] = _least_energy(Jc[:, other], -Jc[:, free] @ s_free, M[np.ix_(other, other)], M[np.ix_(other, free)], s_free)
        residual[k] = float(np.linalg.norm(Jc @ S[:, k]))
    return S, residual
