"""The limits of an animation, checked before anything is drawn: frame count, picture size, a GIF's frame rates."""

from __future__ import annotations

import math

from ..errors import InputError, check_number

__all__ = [
    "ANIMATION_FORMATS",
    "VIDEO_EXTRA",
    "MAX_FRAMES",
    "MAX_PICTURE_PIXELS",
    "GIF_MAX_BYTES",
    "GIF_FPS",
    "FOLLOW_BELOW",
    "FOLLOW_LENGTHS",
    "frame_count",
    "picture_pixels",
    "check_gif_fps",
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
