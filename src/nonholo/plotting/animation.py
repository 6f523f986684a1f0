"""Animations of a result: the robot (body, wheels, heading), its desired point and its trail, as GIF or MP4.

The robot is drawn from the result alone (a saved result, ``nonholo.load_result``, works as well as one just
simulated): the planar pose (x, y, θ) is read from q by name (``result.names["q"]``), the sizes from the plant's
parameters in ``result.provenance["plant_parameters"]`` — the wheel radius ``r`` and half axle length ``L`` of a
two-wheel robot, the wheelbase ``ell`` of the car, whose steering angle ``phi`` turns its front wheel — and the
direction the robot faces from its motion (the paper's robot rolls along (−sin θ, cos θ), the car along
(cos θ, sin θ)). A result without those parameters gets a robot sized from its path.

GIF is written with pillow (:class:`matplotlib.animation.PillowWriter`, always available); MP4 needs the optional
extra ``nonholo[video]`` (imageio and imageio-ffmpeg, which ships an ffmpeg binary). The video lasts
``duration / speed`` seconds at ``fps`` frames per second: ``round(fps · duration / speed)`` frames, from the first
to the last recorded time. A GIF stores each frame's delay in whole hundredths of a second, and browsers slow delays
under 2/100 s to 1/10 s: a GIF plays exactly only at the frame rates :data:`GIF_FPS` (1/fps a whole number of
hundredths, at least 2), and is refused at any other (an MP4 plays any).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from matplotlib.transforms import Bbox

from ..errors import InputError, MissingExtraError, check_number
from ..files import atomic_write
from .style import ACTUAL, DESIRED, label, names_of, pretty, units_of

__all__ = [
    "ANIMATION_FORMATS",
    "VIDEO_EXTRA",
    "MAX_FRAMES",
    "MAX_PICTURE_PIXELS",
    "GIF_MAX_BYTES",
    "GIF_FPS",
    "FOLLOW_BELOW",
    "FOLLOW_LENGTHS",
    "MissingVideoError",
    "RobotGeometry",
    "robot_geometry",
    "robot_outline",
    "frame_count",
    "picture_pixels",
    "check_gif_fps",
    "RobotAnimation",
    "animate_result",
]

#: The file suffixes :func:`animate_result` writes (GIF with pillow; MP4 with the extra :data:`VIDEO_EXTRA`).
ANIMATION_FORMATS = (".gif", ".mp4")
#: The optional extra that writes MP4 (imageio, imageio-ffmpeg).
VIDEO_EXTRA = "nonholo[video]"
#: The most frames one animation may have: raise ``speed`` or lower ``fps`` beyond.
MAX_FRAMES = 3000
#: The most memory a GIF's frames may take (bytes; one byte a pixel, the GIF is built in memory): 400 frames of
#: the default 496 × 496 px take 0.1 GB.
GIF_MAX_BYTES = 1_000_000_000
#: The largest picture a frame may be (pixels, width × height): 8K UHD, 7680 × 4320.  Checked before any drawing
#: (a larger canvas fails deep inside matplotlib's renderer with a MemoryError).
MAX_PICTURE_PIXELS = 7680 * 4320
#: The frame rates a GIF plays exactly: its frame delays are whole hundredths of a second, at least 2 (browsers
#: show shorter delays as 1/10 s), so 100/fps must be a whole number ≥ 2.
GIF_FPS = tuple(fps for fps in range(1, 51) if 100 % fps == 0)

#: ``window="auto"`` follows the robot when it would be drawn smaller than this fraction of the whole path's view,
#: with a window this many robot lengths wide.
FOLLOW_BELOW, FOLLOW_LENGTHS = 0.05, 6.0

#: Colours of the drawing: the robot and its trail (the figures' actual style), the desired point and path (their
#: desired style: dashed, on top), the wheels.
_ROBOT, _DESIRED, _WHEEL = ACTUAL["color"], DESIRED["color"], "0.15"


class MissingVideoError(MissingExtraError):
    """MP4 needs the optional extra ``nonholo[video]`` (imageio, imageio-ffmpeg), which is not installed."""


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


def picture_pixels(size: float, dpi: int, aspect: float) -> tuple[int, int]:
    """(width, height) in pixels of a frame ``size`` inches wide at ``dpi``, for a view of ``aspect`` = height/width.

    Multiples of 16 px (what video codecs want), at least 160 px, the height between 0.5 and 1.5 times the width;
    :class:`InputError` if more than :data:`MAX_PICTURE_PIXELS` (checked before anything is drawn).
    """
    width = 16 * max(10, round(size * dpi / 16))
    height = 16 * max(10, round(width * min(max(aspect, 0.5), 1.5) / 16))
    if width * height > MAX_PICTURE_PIXELS:
        most = math.sqrt(MAX_PICTURE_PIXELS / (height / width))  # the widest picture of this shape within the budget
        raise InputError(
            f"a picture of {width} × {height} px (size {size:g} in × dpi {dpi}) has {width * height:.3g} pixels, more than "
            f"the {MAX_PICTURE_PIXELS:.3g} allowed (7680 × 4320, 8K); lower size or dpi so that size × dpi <= {most:.0f} px"
        )
    return width, height


def frame_count(duration: float, fps: int, speed: float) -> int:
    """Frames of an animation of ``duration`` s of simulated time at ``fps`` frames/s, ``speed`` × real time.

    ``round(fps · duration / speed)``, at least 2; :class:`~nonholo.errors.InputError` beyond :data:`MAX_FRAMES`.
    """
    fps = check_number("fps", fps, positive=True, integer=True)
    speed = check_number("speed", speed, positive=True)
    n = max(2, round(fps * duration / speed))
    if n > MAX_FRAMES:
        raise InputError(
            f"an animation of {duration:g} s at fps={fps}, speed={speed:g} has {n} frames, more than {MAX_FRAMES}; "
            f"raise speed (e.g. speed={math.ceil(fps * duration / MAX_FRAMES)}) or lower fps"
        )
    return n


def check_gif_fps(fps) -> int:
    """``fps`` if a GIF plays it exactly (one of :data:`GIF_FPS`), else :class:`~nonholo.errors.InputError` naming those.

    A GIF stores each frame's delay in whole hundredths of a second, and browsers show delays under 2/100 s as
    1/10 s: at fps=30 a frame would last 3/100 s (the video 10 % fast), at fps=60 1/100 s (shown 6 times slower).
    """
    fps = check_number("fps", fps, positive=True, integer=True)
    if fps not in GIF_FPS:
        nearest = min(GIF_FPS, key=lambda allowed: (abs(allowed - fps), -allowed))
        raise InputError(
            f"a GIF cannot play at fps={fps}: it stores frame delays in whole hundredths of a second (at least 2), "
            f"so its fps must be one of {', '.join(map(str, GIF_FPS))}; choose one of those (e.g. fps={nearest}), "
            f"or write an .mp4, which plays any fps"
        )
    return fps


def _check_result(result) -> None:
    t = np.asarray(getattr(result, "t", ()), dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.isfinite(t[[0, -1]]).all() or not t[-1] > t[0]:
        raise InputError(f"cannot animate a result with {t.size} recorded times; expected at least two, over a positive duration")


class RobotAnimation:
    """The figure of an animation and its frames: ``draw(i)`` shows frame i (the robot at ``times[i]``).

    Parameters
    ----------
    result : SimulationResult
        What to animate (q, q_d over t).
    fps : int
        Frames per second of the video (a GIF plays only :data:`GIF_FPS` exactly: :func:`animate_result`
        refuses others for a GIF).
    speed : float
        Simulated seconds per video second (2: twice as fast as real time).
    size : float
        Width of the figure, inches (the height follows the path's aspect).
    dpi : int
        Pixels per inch.
    scale : float
        The robot drawn this many times larger than its true size (1: to scale).
    trail : float or None
        Seconds of path kept behind the robot (None: all of it).
    window : {"auto", "path"} or float
        The view: ``"path"`` the whole path (and the robot drawn at every frame), a number a window at least
        that wide (m) that follows the robot (re-centred on it when it leaves the middle half, or sooner so
        that the drawn robot stays whole), ``"auto"`` the whole path unless the robot would be drawn smaller
        than :data:`FOLLOW_BELOW` of it, then a window :data:`FOLLOW_LENGTHS` robot lengths wide. Both are
        widened to the axes' shape (equal scales).

    Notes
    -----
    The figure is laid out once (:meth:`_layout`) for all frames: the legend, the case's name, the clock at its
    widest and the tick labels of every view inside the picture; the axis labels are the result's names and
    units of x and y (``result.names``).

    Attributes
    ----------
    figure : matplotlib.figure.Figure
        The figure (an Agg canvas; never shown).
    times : ndarray, shape (F,)
        Simulated time of each frame, s.
    poses : ndarray, shape (F, 4)
        (x, y, θ, φ) of the robot at each frame (φ = 0 without steering), m, m, rad, rad.
    centres : ndarray, shape (F, 2), or None
        Centre of the following view at each frame, m (None for the whole path's view).
    geometry : RobotGeometry
        How the robot is drawn (at ``scale``).
    reach : float
        The farthest any part of the drawn robot gets from its reference point (x, y), m: the views keep it
        whole (the whole path's view is sized from the drawn outlines of every frame).
    artists : dict
        The drawn objects: ``body`` (Polygon), ``wheels`` (list of Polygon), ``heading``, ``trail``,
        ``desired_path``, ``desired_point`` (Line2D), ``clock`` (Text, the right-hand title), ``label`` (Text,
        the case's name, the left-hand title), ``legend``.

    Raises
    ------
    InputError
        A bad option, or a picture too small (``size`` · ``dpi``) for its labels.
    """

    def __init__(
        self, result, *, fps: int = 20, speed: float = 1.0, size: float = 5.0, dpi: int = 100, scale: float = 1.0, trail=None, window="auto"
    ):
        _check_result(result)
        size = check_number("size", size, positive=True)
        dpi = check_number("dpi", dpi, positive=True, integer=True)
        scale = check_number("scale", scale, positive=True)
        self.trail = None if trail is None else check_number("trail", trail, positive=True)
        t = np.asarray(result.t, dtype=float)
        self.times = np.linspace(t[0], t[-1], frame_count(t[-1] - t[0], fps, speed))
        self.fps, self.speed, self.dpi = fps, speed, dpi
        self.geometry = robot_geometry(result).scaled(scale)
        self._t = t
        self.poses = self._poses(result.q)
        desired = np.asarray(result.q_desired, dtype=float) if result.q_desired is not None else np.full_like(result.q, np.nan)
        self._desired_path = desired[:, list(self.geometry.index[:2])] if desired.ndim == 2 and desired.shape[0] == t.size else None
        self.desired = self._poses(desired)[:, :2] if self._desired_path is not None else np.full((self.times.size, 2), np.nan)
        self._path = np.asarray(result.q, dtype=float)[:, list(self.geometry.index[:2])]
        self._outline, self.reach = self._outlines()
        self._whole = self._extent()
        self.window = self._window(window)
        self.centres = self._centres()
        self.figure = self._figure(result, size)
        self.artists = self._artists()
        self._layout()

    def _poses(self, q) -> np.ndarray:
        g = self.geometry
        cols = [*g.index, g.steering_index]
        out = np.zeros((self.times.size, 4))
        for j, col in enumerate(cols):
            if col is not None:
                out[:, j] = np.interp(self.times, self._t, np.asarray(q, dtype=float)[:, col])
        return out

    def _outlines(self) -> tuple[np.ndarray, float]:
        """Every vertex of the drawn robot (body, wheels, heading) at every frame, shape (k, 2), m; and its reach."""
        points, reach = [], 0.0
        for x, y, theta, phi in self.poses:
            if not np.isfinite((x, y, theta, phi)).all():
                continue
            outline = robot_outline(self.geometry, x, y, theta, phi)
            drawn = np.vstack((outline["body"], *outline["wheels"], outline["heading"]))
            points.append(drawn)
            reach = max(reach, float(np.hypot(drawn[:, 0] - x, drawn[:, 1] - y).max()))
        return (np.vstack(points) if points else np.empty((0, 2))), reach

    def _length(self) -> float:
        """The drawn robot's length, m."""
        g = self.geometry
        return 1.5 * g.wheelbase if g.kind == "car" else 2.4 * g.half_track

    def _window(self, window) -> float | None:
        """Width of the following view (m), or None for the whole path."""
        if window == "path":
            return None
        if window == "auto":
            x0, x1, y0, y1 = self._whole
            return None if self._length() >= FOLLOW_BELOW * max(x1 - x0, y1 - y0) else FOLLOW_LENGTHS * self._length()
        if isinstance(window, str):
            raise InputError(f"window={window!r} is not valid; expected 'auto', 'path' or a width in metres")
        return check_number("window", window, positive=True)

    def _extent(self) -> tuple[float, float, float, float]:
        """Limits (x0, x1, y0, y1) of the whole path's view, m: the paths and the robot drawn at every frame, with
        3 % of room, at least 0.4 as high as wide (and the reverse)."""
        xy = self._path
        if self._desired_path is not None:
            xy = np.vstack((xy, self._desired_path))
        xy = np.vstack((xy, self._outline))  # the robot drawn at every frame, whole
        xy = xy[np.isfinite(xy).all(axis=1)]
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        pad = 0.03 * max(float((hi - lo).max()), 1e-9)  # a little room between the drawing and the frame
        lo, hi = lo - pad, hi + pad
        span = max(float((hi - lo).max()), 1e-9)
        lo, hi = np.minimum(lo, (lo + hi) / 2 - 0.2 * span), np.maximum(hi, (lo + hi) / 2 + 0.2 * span)
        return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])

    def _centres(self) -> np.ndarray | None:
        """Centre of the following view at each frame: moved onto the robot when it leaves the middle half (or
        nearer the middle, so that the drawn robot stays whole, when it is longer than a quarter of the view)."""
        if self.window is None:
            return None
        centres = np.empty((self.times.size, 2))
        centre = self.poses[0, :2]
        leave = max(0.0, min(self.window / 4, self.window / 2 - 1.02 * self.reach))
        for i, pose in enumerate(self.poses[:, :2]):
            if np.abs(pose - centre).max() > leave:
                centre = pose
            centres[i] = centre
        return centres

    def _fit(self, x0: float, x1: float, y0: float, y1: float) -> tuple[float, float, float, float]:
        """The limits widened about their middle to the axes' shape: equal scales on x and y."""
        ratio = self._ratio
        if (y1 - y0) < ratio * (x1 - x0):
            half, mid = ratio * (x1 - x0) / 2, (y0 + y1) / 2
            return x0, x1, mid - half, mid + half
        half, mid = (y1 - y0) / ratio / 2, (x0 + x1) / 2
        return mid - half, mid + half, y0, y1

    def _view(self, i: int) -> tuple[float, float, float, float]:
        """The limits (x0, x1, y0, y1) of frame i's view, m, with equal scales."""
        if self.window is None:
            return self._fit(*self._whole)
        half = self.window / 2
        x, y = self.centres[i]
        return self._fit(x - half, x + half, y - half, y + half)

    def _set_view(self, i: int) -> None:
        x0, x1, y0, y1 = self._view(i)
        self.axes.set_xlim(x0, x1)
        self.axes.set_ylim(y0, y1)

    def _follow(self, i: int) -> None:
        self._set_view(i)

    def _figure(self, result, size: float) -> Figure:
        x0, x1, y0, y1 = self._whole if self.window is None else (-self.window / 2, self.window / 2, -self.window / 2, self.window / 2)
        width_px, height_px = picture_pixels(size, self.dpi, (y1 - y0) / (x1 - x0))
        fig = Figure(figsize=(width_px / self.dpi, height_px / self.dpi), dpi=self.dpi, layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        n, (ix, iy) = np.asarray(result.q).shape[1], self.geometry.index[:2]
        names, units = names_of(result, "q", n), units_of(result, "q", n)
        ax.set_xlabel(label(pretty(names[ix]), units[ix]))  # as the figures label them: x [m]
        ax.set_ylabel(label(pretty(names[iy]), units[iy]))
        ax.grid(True, alpha=0.3, linewidth=0.6)
        self._case = str((result.provenance or {}).get("case") or "nonholo")
        self.axes = ax
        return fig

    def _artists(self) -> dict:
        ax = self.axes
        path = self._desired_path if self._desired_path is not None else np.empty((0, 2))
        # the desired path dashed on top of the robot's (both stay visible where they coincide), the robot above both;
        # every moving part above the still ones (the spines: 2.5), so that blitting draws them in the same order
        desired_path = ax.plot(*path.T, **(DESIRED | {"linewidth": 1.2, "zorder": 2.8}), label="desired path")[0]
        trail = ax.plot([], [], **(ACTUAL | {"zorder": 2.7}), label="robot's path")[0]
        body = ax.add_patch(Polygon(np.zeros((5, 2)), closed=True, facecolor=_ROBOT, alpha=0.35, edgecolor=_ROBOT, zorder=3))
        n_wheels = 3 if self.geometry.kind == "car" else 2
        wheels = [
            ax.add_patch(Polygon(np.zeros((4, 2)), closed=True, facecolor=_WHEEL, edgecolor=_WHEEL, zorder=4)) for _ in range(n_wheels)
        ]
        heading = ax.plot([], [], color=_WHEEL, linewidth=1.5, marker="o", markevery=[0], markersize=3, zorder=3.5)[0]
        desired_point = ax.plot([], [], "o", color=_DESIRED, markersize=6, markerfacecolor="none", markeredgewidth=2, zorder=6)[0]
        desired_point.set_label("desired point")
        case = ax.set_title(self._case, fontsize=10, loc="left")
        clock = ax.set_title(" ", fontsize=10, loc="right")  # outside the axes: nothing moves under the still parts
        legend = self._legend(3)
        return {
            "body": body,
            "wheels": wheels,
            "heading": heading,
            "trail": trail,
            "desired_path": desired_path,
            "desired_point": desired_point,
            "clock": clock,
            "label": case,
            "legend": legend,
        }

    def _legend(self, ncols: int):
        return self.figure.legend(loc="outside lower center", ncols=ncols, fontsize=8, frameon=False)

    def _clock(self, now: float) -> str:
        return f"t = {now:.2f} s" + (f"  ({self.speed:g}×)" if self.speed != 1 else "")

    def _decorations(self, renderer):
        """The box (px) around everything drawn around the axes over every view: tick labels, axis labels, titles.

        A following view of fixed width has the same tick spacing everywhere: its widest tick labels (most digits,
        a minus sign) are those of the views farthest left, right, down and up, which are measured with the first.
        """
        views = [0]
        if self.centres is not None:
            views += sorted({int(np.argmin(self.centres[:, j])) for j in (0, 1)} | {int(np.argmax(self.centres[:, j])) for j in (0, 1)})
        boxes = []
        for i in views:
            self._set_view(i)
            boxes.append(self.axes.get_tightbbox(renderer))
        return Bbox.union(boxes)

    def _layout(self) -> None:
        """Lay the figure out once for every frame: the widest clock, every view's tick labels, all inside the picture.

        A first layout (matplotlib's constrained one, without fixed aspect, which it handles badly) places the
        legend (fewer columns when three do not fit) and the axes; then the axes are moved in until the
        decorations of every view (a following view's tick labels change) fit, twice (the limits follow the
        axes' shape: equal scales). A case label that would run into the clock goes one line up.
        """
        fig, ax, a = self.figure, self.axes, self.artists
        width, height = fig.bbox.width, fig.bbox.height
        a["clock"].set_text(max((self._clock(t) for t in self.times[[0, -1]]), key=len))
        renderer = fig.canvas.get_renderer()
        with warnings.catch_warnings():  # a picture too small for matplotlib's layout is reported below
            warnings.filterwarnings("ignore", "constrained_layout not applied", UserWarning)
            for ncols in (3, 2, 1):
                if ncols != 3:  # a legend is arranged when made: make it again
                    a["legend"].remove()
                    a["legend"] = self._legend(ncols)
                fig.canvas.draw()
                if a["legend"].get_window_extent(renderer).width <= width:
                    break
            above = "\n" if a["label"].get_window_extent(renderer).x1 > a["clock"].get_window_extent(renderer).x0 - 4 else ""
            a["label"].set_text(self._case + above)  # "\n": one line above the clock
            case = self._case
            while len(case) > 1 and a["label"].get_window_extent(renderer).x1 > width - 4:  # too long for the picture
                case = case[:-1]
                a["label"].set_text(case.rstrip() + "…" + above)
            fig.canvas.draw()
        fig.set_layout_engine("none")  # this layout holds for every frame
        pad = 4 * self.dpi / 72
        legend_top = a["legend"].get_window_extent(renderer).y1
        margins = np.zeros(4)  # room for the decorations left, below, right, above the axes, px: only ever grown
        for _ in range(6):
            box = ax.get_window_extent(renderer)
            self._ratio = box.height / box.width
            around = self._decorations(renderer)
            fits = fig.bbox.padded(0.5).contains(around.x0, around.y0) and fig.bbox.padded(0.5).contains(around.x1, around.y1)
            if fits and around.y0 >= legend_top:
                break
            margins = np.maximum(margins, (box.x0 - around.x0, box.y0 - around.y0, around.x1 - box.x1, around.y1 - box.y1))
            x0, y0 = margins[0] + pad, legend_top + margins[1] + pad
            x1, y1 = width - margins[2] - pad, height - margins[3] - pad
            if not (x1 - x0 > 10 and y1 - y0 > 10):
                fits = False
                break
            ax.set_position([x0 / width, y0 / height, (x1 - x0) / width, (y1 - y0) / height])
        if not fits:
            raise InputError(
                f"a picture of {width:.0f} × {height:.0f} px (size × dpi) is too small for its labels at dpi={self.dpi}; "
                f"raise size or lower dpi"
            )
        self._set_view(0)

    def draw(self, i: int) -> None:
        """Show frame ``i`` (0 ≤ i < len(times)): the robot, its trail and the desired point at ``times[i]``."""
        x, y, theta, phi = self.poses[i]
        outline = robot_outline(self.geometry, x, y, theta, phi)
        a = self.artists
        a["body"].set_xy(outline["body"])
        for patch, wheel in zip(a["wheels"], outline["wheels"]):
            patch.set_xy(wheel)
        a["heading"].set_data(*outline["heading"].T)
        now = self.times[i]
        shown = (self._t <= now) & (self._t >= (-np.inf if self.trail is None else now - self.trail))
        a["trail"].set_data(np.append(self._path[shown, 0], x), np.append(self._path[shown, 1], y))
        a["desired_point"].set_data(self.desired[i, :1], self.desired[i, 1:2])
        a["clock"].set_text(self._clock(self.times[i]))
        if self.window is not None:
            self._follow(i)

    def _moving(self) -> list:
        a = self.artists
        moving = [a["trail"], a["desired_path"], a["body"], *a["wheels"], a["heading"], a["desired_point"], a["clock"]]
        return sorted(moving, key=lambda artist: artist.get_zorder())  # the order a full draw uses

    def image(self, i: int) -> np.ndarray:
        """Frame ``i`` drawn in full, as an RGB image, shape (H, W, 3), uint8."""
        self.draw(i)
        self.figure.canvas.draw()
        return np.asarray(self.figure.canvas.buffer_rgba())[:, :, :3].copy()

    def frames(self, blit: bool = True):
        """Draw every frame in turn and yield each as an RGB image, shape (H, W, 3), uint8.

        With ``blit`` the still parts (axes, grid, legend) are drawn once per view and only the moving ones per
        frame: the same pixels as :meth:`image`, several times faster.
        """
        canvas = self.figure.canvas
        yield self.image(0)  # the layout (made once, see _layout) holds for every frame
        if not blit:
            for i in range(1, self.times.size):
                yield self.image(i)
            return
        moving = self._moving()
        for artist in moving:
            artist.set_animated(True)
        try:
            background = None
            for i in range(1, self.times.size):
                self.draw(i)
                if background is None or (self.centres is not None and not np.array_equal(self.centres[i], self.centres[i - 1])):
                    canvas.draw()  # the still parts of this view
                    background = canvas.copy_from_bbox(self.figure.bbox)
                canvas.restore_region(background)
                for artist in moving:
                    self.figure.draw_artist(artist)
                yield np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
        finally:
            for artist in moving:
                artist.set_animated(False)


def _video_writer():
    """imageio's writer factory for MP4, or :class:`MissingVideoError` naming the extra."""
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401  (the ffmpeg binary imageio uses)
    except ImportError as exc:
        raise MissingVideoError(
            f"writing MP4 needs the optional extra {VIDEO_EXTRA} (imageio, imageio-ffmpeg; {exc}); install it with "
            f"python -m pip install '{VIDEO_EXTRA}', or write a .gif (pillow, always available)"
        ) from None
    return imageio.get_writer


def _check_gif_memory(animation: RobotAnimation) -> None:
    width, height = animation.figure.canvas.get_width_height()
    frames = animation.times.size
    need = frames * width * height
    if need > GIF_MAX_BYTES:
        raise InputError(
            f"a GIF of {frames} frames of {width} × {height} px needs {need / 1e9:.1f} GB of memory, more than "
            f"{GIF_MAX_BYTES / 1e9:g} GB; lower size or dpi, lower fps or raise speed, or write an .mp4 (streamed to disk)"
        )


def _write_gif(animation: RobotAnimation, tmp: str) -> None:
    from PIL import Image

    images = [Image.fromarray(frame).quantize(colors=255, method=Image.Quantize.FASTOCTREE) for frame in animation.frames()]
    duration = 10 * (100 // check_gif_fps(animation.fps))  # ms per frame, a whole number of hundredths (pillow's unit is ms)
    images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0, disposal=1)


def _write_mp4(animation: RobotAnimation, tmp: str, get_writer) -> None:
    writer = get_writer(tmp, format="FFMPEG", mode="I", fps=animation.fps, codec="libx264", quality=7, macro_block_size=16)
    try:
        for frame in animation.frames():
            writer.append_data(frame)
    finally:
        writer.close()


def animate_result(
    result, path, *, fps: int = 20, speed: float = 1.0, size: float = 5.0, dpi: int = 100, scale: float = 1.0, trail=None, window="auto"
) -> Path:
    """Write an animation of ``result`` to ``path`` (``.gif`` or ``.mp4``), atomically; returns the path.

    Parameters
    ----------
    result : SimulationResult
        The run to animate (e.g. ``nonholo.simulate(...)`` or ``nonholo.load_result(folder)``).
    path : path-like
        Destination; its suffix chooses the format (:data:`ANIMATION_FORMATS`).
    fps, speed, size, dpi, scale, trail, window
        As :class:`RobotAnimation`: frames per second, simulated seconds per video second, figure width
        (inches), pixels per inch, the robot's drawing scale, seconds of trail (None: all), the view.

    Returns
    -------
    Path
        ``path``: ``round(fps · duration / speed)`` frames (at least 2), ``1/fps`` s each.

    Raises
    ------
    InputError
        A bad option (named, with what is valid), an unknown suffix, a result with fewer than two times, a GIF
        at a frame rate it cannot play exactly (not one of :data:`GIF_FPS`), a GIF larger than
        :data:`GIF_MAX_BYTES` in memory, a picture too small for its labels.
    MissingVideoError
        MP4 without the extra ``nonholo[video]``.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in ANIMATION_FORMATS:
        raise InputError(f"cannot write an animation to {str(path)!r}: unknown suffix {path.suffix!r}; give a file ending in .gif or .mp4")
    get_writer = _video_writer() if suffix == ".mp4" else None
    if suffix == ".gif":
        check_gif_fps(fps)
    animation = RobotAnimation(result, fps=fps, speed=speed, size=size, dpi=dpi, scale=scale, trail=trail, window=window)
    if suffix == ".gif":
        _check_gif_memory(animation)
        return atomic_write(path, lambda tmp: _write_gif(animation, tmp))
    return atomic_write(path, lambda tmp: _write_mp4(animation, tmp, get_writer))
