"""The figure of an animation and its frames: the robot, its trail, the desired point and path, the view."""

from __future__ import annotations

import warnings

import matplotlib

matplotlib.use("Agg", force=False)
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from matplotlib.transforms import Bbox

from ..errors import InputError, check_number
from .animation_limits import FOLLOW_BELOW, FOLLOW_LENGTHS, frame_count, picture_pixels
from .robot_shape import robot_geometry, robot_outline
from .style import ACTUAL, DESIRED, label, names_of, pretty, units_of

__all__ = ["RobotAnimation"]

#: Colours of the drawing: the robot and its trail (the figures' actual style), the desired point and path (their
#: desired style: dashed, on top), the wheels.
_ROBOT, _DESIRED, _WHEEL = ACTUAL["color"], DESIRED["color"], "0.15"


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
