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
to the last recorded time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from ..errors import InputError, MissingExtraError, check_number
from ..files import atomic_write
from .style import ACTUAL, DESIRED

__all__ = [
    "ANIMATION_FORMATS",
    "VIDEO_EXTRA",
    "MAX_FRAMES",
    "GIF_MAX_BYTES",
    "FOLLOW_BELOW",
    "FOLLOW_LENGTHS",
    "MissingVideoError",
    "RobotGeometry",
    "robot_geometry",
    "robot_outline",
    "frame_count",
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
        Frames per second of the video.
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
        The view: ``"path"`` the whole path, a number a square window of that width (m) that follows the
        robot (re-centred on it when it leaves the middle half), ``"auto"`` the whole path unless the robot would be drawn smaller than :data:`FOLLOW_BELOW` of it,
        then a window :data:`FOLLOW_LENGTHS` robot lengths wide.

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
    artists : dict
        The drawn objects: ``body`` (Polygon), ``wheels`` (list of Polygon), ``heading``, ``trail``,
        ``desired_path``, ``desired_point`` (Line2D), ``clock`` (Text, the right-hand title).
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
        self.window = self._window(window)
        self.centres = self._centres()
        self.figure = self._figure(result, size)
        self.artists = self._artists()

    def _poses(self, q) -> np.ndarray:
        g = self.geometry
        cols = [*g.index, g.steering_index]
        out = np.zeros((self.times.size, 4))
        for j, col in enumerate(cols):
            if col is not None:
                out[:, j] = np.interp(self.times, self._t, np.asarray(q, dtype=float)[:, col])
        return out

    def _length(self) -> float:
        """The drawn robot's length, m."""
        g = self.geometry
        return 1.5 * g.wheelbase if g.kind == "car" else 2.4 * g.half_track

    def _window(self, window) -> float | None:
        """Width of the following view (m), or None for the whole path."""
        if window == "path":
            return None
        if window == "auto":
            x0, x1, y0, y1 = self._extent()
            return None if self._length() >= FOLLOW_BELOW * max(x1 - x0, y1 - y0) else FOLLOW_LENGTHS * self._length()
        if isinstance(window, str):
            raise InputError(f"window={window!r} is not valid; expected 'auto', 'path' or a width in metres")
        return check_number("window", window, positive=True)

    def _extent(self) -> tuple[float, float, float, float]:
        """Limits (x0, x1, y0, y1) of the whole path's view, m (at least 0.4 as high as wide, and the reverse)."""
        xy = self._path
        if self._desired_path is not None:
            xy = np.vstack((xy, self._desired_path))
        xy = xy[np.isfinite(xy).all(axis=1)]
        reach = 0.75 * self._length()
        lo, hi = xy.min(axis=0) - reach, xy.max(axis=0) + reach
        span = max(float((hi - lo).max()), 1e-9)
        lo, hi = np.minimum(lo, (lo + hi) / 2 - 0.2 * span), np.maximum(hi, (lo + hi) / 2 + 0.2 * span)
        return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])

    def _centres(self) -> np.ndarray | None:
        """Centre of the following view at each frame: moved onto the robot when it leaves the middle half."""
        if self.window is None:
            return None
        centres = np.empty((self.times.size, 2))
        centre = self.poses[0, :2]
        for i, pose in enumerate(self.poses[:, :2]):
            if np.abs(pose - centre).max() > self.window / 4:
                centre = pose
            centres[i] = centre
        return centres

    def _follow(self, i: int) -> None:
        half = self.window / 2
        x, y = self.centres[i]
        self.axes.set_xlim(x - half, x + half)
        self.axes.set_ylim(y - half, y + half)

    def _figure(self, result, size: float) -> Figure:
        x0, x1, y0, y1 = self._extent() if self.window is None else (-self.window / 2, self.window / 2, -self.window / 2, self.window / 2)
        aspect = (y1 - y0) / (x1 - x0)
        width_px = 16 * max(10, round(size * self.dpi / 16))  # multiples of 16 px: what video codecs want
        height_px = 16 * max(10, round(width_px * min(max(aspect, 0.5), 1.5) / 16))
        fig = Figure(figsize=(width_px / self.dpi, height_px / self.dpi), dpi=self.dpi, layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(True, alpha=0.3, linewidth=0.6)
        ax.set_title(str((result.provenance or {}).get("case") or "nonholo"), fontsize=10, loc="left")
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
        clock = ax.set_title(" ", fontsize=10, loc="right")  # outside the axes: nothing moves under the still parts
        self.figure.legend(loc="outside lower center", ncols=3, fontsize=8, frameon=False)
        return {
            "body": body,
            "wheels": wheels,
            "heading": heading,
            "trail": trail,
            "desired_path": desired_path,
            "desired_point": desired_point,
            "clock": clock,
        }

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
        a["clock"].set_text(f"t = {self.times[i]:.2f} s" + (f"  ({self.speed:g}×)" if self.speed != 1 else ""))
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
        yield self.image(0)
        self.figure.set_layout_engine("none")  # the layout of frame 0 holds for all: not recomputed per frame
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
    duration = 1000.0 / animation.fps  # ms per frame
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
        larger than :data:`GIF_MAX_BYTES` in memory.
    MissingVideoError
        MP4 without the extra ``nonholo[video]``.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in ANIMATION_FORMATS:
        raise InputError(f"cannot write an animation to {str(path)!r}: unknown suffix {path.suffix!r}; give a file ending in .gif or .mp4")
    get_writer = _video_writer() if suffix == ".mp4" else None
    animation = RobotAnimation(result, fps=fps, speed=speed, size=size, dpi=dpi, scale=scale, trail=trail, window=window)
    if suffix == ".gif":
        _check_gif_memory(animation)
        return atomic_write(path, lambda tmp: _write_gif(animation, tmp))
    return atomic_write(path, lambda tmp: _write_mp4(animation, tmp, get_writer))
