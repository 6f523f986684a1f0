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

from pathlib import Path

from ..errors import InputError, MissingExtraError
from ..files import atomic_write
from .animation_limits import (
    ANIMATION_FORMATS,
    FOLLOW_BELOW,
    FOLLOW_LENGTHS,
    GIF_FPS,
    GIF_MAX_BYTES,
    MAX_FRAMES,
    MAX_PICTURE_PIXELS,
    VIDEO_EXTRA,
    check_gif_fps,
    frame_count,
    picture_pixels,
)
from .animation_view import RobotAnimation
from .robot_shape import RobotGeometry, robot_geometry, robot_outline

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


class MissingVideoError(MissingExtraError):
    """MP4 needs the optional extra ``nonholo[video]`` (imageio, imageio-ffmpeg), which is not installed."""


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
