"""How a robot is drawn in an animation: its kind and sizes from a result, and its outline at a pose."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["RobotGeometry", "robot_geometry", "robot_outline"]


@dataclass(frozen=True)
class RobotGeometry:
    """How a robot is drawn: its kind, sizes (m) and where its coordinates are in q.

    Attributes
    ----------
    kind : str
        ``"differential"`` (two wheels on one axle, q is the axle centre) or ``"car"`` (rear axle centre q,
        a steered front wheel ``wheelbase`` ahead).
    wheel_radius : float
        Wheel radius, m (a wheel is drawn 2 r long).
    half_track : float
        Half the distance between the two wheels of an axle, m.
    wheelbase : float
        Distance from the rear axle to the steered wheel, m (0 for a differential robot).
    heading_offset : float
        The robot faces θ + ``heading_offset`` (rad): π/2 for the paper's robot, 0 for the car.
    index : tuple of int
        Indices of x, y, θ in q.
    steering_index : int or None
        Index of the steering angle φ in q (the car), else None.
    """

    kind: str
    wheel_radius: float
    half_track: float
    wheelbase: float = 0.0
    heading_offset: float = 0.0
    index: tuple[int, int, int] = (0, 1, 2)
    steering_index: int | None = None

    def scaled(self, scale: float) -> RobotGeometry:
        """The same robot drawn ``scale`` times larger (sizes only)."""
        return RobotGeometry(
            self.kind,
            self.wheel_radius * scale,
            self.half_track * scale,
            self.wheelbase * scale,
            self.heading_offset,
            self.index,
            self.steering_index,
        )


def _q_index(names, name: str, default: int | None) -> int | None:
    return names.index(name) if name in names else default


def _facing(result, index, prior: float) -> float:
    """θ + offset is the direction of motion: the offset (a multiple of π/2) from the speed-weighted mean, else ``prior``."""
    q, dq = np.asarray(result.q, dtype=float), np.asarray(result.dq, dtype=float)
    ix, iy, ith = index
    if q.shape[0] == 0 or q.shape[1] <= ith:
        return prior
    speed = np.hypot(dq[:, ix], dq[:, iy])
    ok = np.isfinite(speed) & np.isfinite(q[:, ith]) & (speed > 0)
    if not ok.any():
        return prior
    relative = np.arctan2(dq[ok, iy], dq[ok, ix]) - q[ok, ith]
    mean = np.sum(speed[ok] * np.exp(1j * relative)) / np.sum(speed[ok])
    if abs(mean) < 0.5:  # no clear direction of travel (turning on the spot, back and forth)
        return prior
    return (math.pi / 2) * round(float(np.angle(mean)) / (math.pi / 2))


def robot_geometry(result) -> RobotGeometry:
    """The :class:`RobotGeometry` of a result, from its q names and plant parameters (sensible defaults otherwise).

    A car (q holds ``phi``, the plant has a wheelbase ``ell``) is drawn with its track 0.35 ℓ and wheel radius
    0.15 ℓ (the model has neither); a robot with ``r`` and ``L`` (the paper's, the off-axle one) with those; any
    other robot as a two-wheel robot 3 % of its path's extent wide.
    """
    names = list((result.names or {}).get("q") or ())
    params = (result.provenance or {}).get("plant_parameters") or {}
    index = (_q_index(names, "x", 0), _q_index(names, "y", 1), _q_index(names, "theta", 2))
    if result.q.shape[1] < 3:
        raise InputError(f"cannot animate a result with q of size {result.q.shape[1]}; expected a planar robot, q ⊇ (x, y, θ)")
    phi = _q_index(names, "phi", None)
    if phi is not None and "ell" in params:
        ell = float(params["ell"])
        return RobotGeometry("car", 0.15 * ell, 0.35 * ell, ell, _facing(result, index, 0.0), index, phi)
    if "r" in params and "L" in params:
        return RobotGeometry("differential", float(params["r"]), float(params["L"]), 0.0, _facing(result, index, math.pi / 2), index)
    xy = np.asarray(result.q, dtype=float)[:, index[:2]]
    xy = xy[np.isfinite(xy).all(axis=1)]
    extent = float(np.ptp(xy, axis=0).max()) if xy.size else 1.0
    half = 0.015 * extent if extent > 0 else 0.1
    return RobotGeometry("differential", 0.5 * half, half, 0.0, _facing(result, index, 0.0), index)


def _place(points, x: float, y: float, angle: float) -> np.ndarray:
    """Body-frame points (forward, left), shape (k, 2), rotated by ``angle`` and moved to (x, y)."""
    c, s = math.cos(angle), math.sin(angle)
    pts = np.asarray(points, dtype=float)
    return np.column_stack((x + c * pts[:, 0] - s * pts[:, 1], y + s * pts[:, 0] + c * pts[:, 1]))


def _rectangle(forward: float, left: float, length: float, width: float, angle: float = 0.0) -> np.ndarray:
    """Corners of a length × width rectangle centred at (forward, left) of the body frame, turned by ``angle``."""
    corners = _place([(-length / 2, -width / 2), (length / 2, -width / 2), (length / 2, width / 2), (-length / 2, width / 2)], 0, 0, angle)
    return corners + (forward, left)


def robot_outline(geometry: RobotGeometry, x: float, y: float, theta: float, phi: float = 0.0) -> dict:
    """The drawing of the robot at pose (x, y, θ) (and steering angle φ for a car), in world coordinates (m).

    Returns
    -------
    dict
        ``"body"``: (k, 2) polygon; ``"wheels"``: list of (4, 2) rectangles, each with its long side along the
        wheel's rolling direction (a car's last wheel is the steered one, turned by φ from the body);
        ``"heading"``: (2, 2) segment from the reference point (x, y) to the nose.
    """
    g = geometry
    r, w = g.wheel_radius, g.half_track
    facing = theta + g.heading_offset
    if g.kind == "car":
        ell = g.wheelbase
        body = [(-0.25 * ell, -1.15 * w), (1.1 * ell, -0.8 * w), (1.25 * ell, 0.0), (1.1 * ell, 0.8 * w), (-0.25 * ell, 1.15 * w)]
        wheels = [_rectangle(0.0, side * w, 2 * r, 0.6 * r) for side in (-1, 1)]
        wheels.append(_rectangle(ell, 0.0, 2 * r, 0.6 * r, phi))
        tip = 1.25 * ell  # the nose
    else:
        body = [(-1.0 * w, -1.2 * w), (0.9 * w, -1.2 * w), (1.4 * w, 0.0), (0.9 * w, 1.2 * w), (-1.0 * w, 1.2 * w)]
        wheels = [_rectangle(0.0, side * w, 2 * r, 0.6 * r) for side in (-1, 1)]
        tip = 1.4 * w  # the nose
    return {
        "body": _place(body, x, y, facing),
        "wheels": [_place(wheel, x, y, facing) for wheel in wheels],
        "heading": _place([(0.0, 0.0), (tip, 0.0)], x, y, facing),
    }
