"""Animations (nonholo.plotting.animation, `nonholo animate`): frame count, motion, the drawn robot, errors."""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import sys
import warnings
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

import nonholo
from nonholo.cli.main import main
from nonholo.errors import InputError
from nonholo.plotting.animation import (
    MAX_FRAMES,
    MissingVideoError,
    RobotAnimation,
    animate_result,
    frame_count,
    robot_geometry,
    robot_outline,
)

SMALL = {"size": 2.0, "dpi": 40}  # 80 × 80 px: fast to draw


@pytest.fixture(scope="module")
def car_result():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.NonholoWarning)
        return nonholo.simulate(nonholo.car_case(), t_final=20.0)  # the sine path, 20 m long


def _gif_frames(path) -> tuple[int, list[int], list[np.ndarray]]:
    with Image.open(path) as im:
        durations, frames = [], []
        for i in range(im.n_frames):
            im.seek(i)
            durations.append(im.info["duration"])
            frames.append(np.asarray(im.convert("RGB"), dtype=int))
        return im.n_frames, durations, frames


def _angle(segment_start, segment_end) -> float:
    d = np.asarray(segment_end) - np.asarray(segment_start)
    return math.atan2(d[1], d[0])


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def test_gif_has_fps_times_duration_over_speed_frames_and_the_robot_moves(paper_result, tmp_path):
    fps, speed = 2, 4.0
    duration = paper_result.t[-1] - paper_result.t[0]  # 20 s
    path = animate_result(paper_result, tmp_path / "paper.gif", fps=fps, speed=speed, **SMALL)
    n, durations, frames = _gif_frames(path)
    assert n == round(fps * duration / speed) == 10
    assert durations == [1000 // fps] * n  # ms per frame: the video lasts duration / speed = 5 s
    changed = [np.abs(a - b).sum() for a, b in itertools.pairwise(frames)]
    assert min(changed) > 0  # every frame differs from the one before (the robot, its trail, the clock)
    assert frame_count(duration, 5, 1.0) == 100 and frame_count(duration, 5, 2.5) == 40 and frame_count(0.01, 5, 1.0) == 2


def test_frames_follow_the_result_and_the_paper_robot_faces_its_motion(paper_result):
    anim = RobotAnimation(paper_result, fps=2, speed=4.0, **SMALL)
    res, g = paper_result, anim.geometry
    assert g.kind == "differential" and g.heading_offset == pytest.approx(math.pi / 2)  # rolls along (−sin θ, cos θ)
    assert (g.wheel_radius, g.half_track) == (0.05, 0.2)  # r, L of the plant
    assert np.allclose(anim.times, np.linspace(0.0, 20.0, 10))
    i = 4
    anim.draw(i)
    x, y, theta = (np.interp(anim.times[i], res.t, res.q[:, j]) for j in range(3))
    heading = anim.artists["heading"].get_xydata()
    assert np.allclose(heading[0], (x, y), atol=1e-12)  # the robot is where the result says
    dx, dy = (np.interp(anim.times[i], res.t, res.dq[:, j]) for j in range(2))
    assert abs(_wrap(_angle(heading[0], heading[1]) - math.atan2(dy, dx))) < 1e-3  # heading = direction of motion
    assert abs(_wrap(_angle(heading[0], heading[1]) - theta - math.pi / 2)) < 1e-12
    for patch in anim.artists["wheels"]:  # the wheels sit L either side of the axle centre, 2 r long
        corners = patch.get_xy()[:4]
        assert math.hypot(*(corners.mean(axis=0) - (x, y))) == pytest.approx(0.2, abs=1e-12)
        assert math.hypot(*(corners[1] - corners[0])) == pytest.approx(0.1, abs=1e-12)
    xd, yd = (np.interp(anim.times[i], res.t, res.q_desired[:, j]) for j in range(2))
    assert np.allclose(anim.artists["desired_point"].get_xydata()[0], (xd, yd), atol=1e-12)
    trail = anim.artists["trail"].get_xydata()
    assert np.allclose(trail[-1], (x, y)) and len(trail) > 100  # the trail is the recorded path up to now


def test_the_car_is_drawn_with_its_steering_angle(car_result):
    anim = RobotAnimation(car_result, fps=10, **SMALL)
    g = anim.geometry
    assert g.kind == "car" and g.steering_index == 3 and g.wheelbase == 0.5 and g.heading_offset == 0.0
    i = int(np.argmax(np.abs(anim.poses[:, 3])))
    x, y, theta, phi = anim.poses[i]
    assert abs(phi) > 0.05  # a frame where the car steers visibly
    assert phi == pytest.approx(np.interp(anim.times[i], car_result.t, car_result.q[:, 3]), abs=1e-12)
    anim.draw(i)
    *rear, front = (patch.get_xy()[:4] for patch in anim.artists["wheels"])
    for wheel in rear:
        assert abs(_wrap(_angle(wheel[0], wheel[1]) - theta)) < 1e-12
    assert abs(_wrap(_angle(front[0], front[1]) - theta - phi)) < 1e-12  # the steered wheel turned by φ
    assert np.allclose(front.mean(axis=0), (x + 0.5 * math.cos(theta), y + 0.5 * math.sin(theta)), atol=1e-12)  # ℓ ahead
    straight = robot_outline(g, x, y, theta, 0.0)["wheels"][-1]
    assert np.abs(straight - front).max() > 0.005  # steering changes the drawing


@pytest.mark.parametrize("which", ["paper", "car"])
def test_blitted_frames_are_the_full_drawings(paper_result, car_result, which):
    """Only the moving parts are redrawn per frame (the still ones once per view): the same pixels as full drawings."""
    anim = RobotAnimation(paper_result if which == "paper" else car_result, fps=1, speed=4.0 if which == "paper" else 1.0, **SMALL)
    fast = list(anim.frames())
    full = [anim.image(i) for i in range(anim.times.size)]
    assert len(fast) == anim.times.size and all(np.array_equal(a, b) for a, b in zip(fast, full))
    assert not all(np.array_equal(fast[0], f) for f in fast[1:])


def test_the_view_follows_a_small_robot(car_result, paper_result):
    car = RobotAnimation(car_result, fps=2, **SMALL)
    assert car.window == pytest.approx(6 * 1.5 * 0.5)  # "auto": the car is small against its 20 m path, follow it
    assert np.abs(car.poses[:, :2] - car.centres).max() <= car.window / 4  # the robot stays in the middle half
    assert len(np.unique(car.centres, axis=0)) > 5  # the view moves with it
    car.draw(25)
    (x0, x1), (y0, y1) = car.axes.get_xlim(), car.axes.get_ylim()
    assert ((x0 + x1) / 2, (y0 + y1) / 2) == pytest.approx(tuple(car.centres[25]))  # centred on the view's centre
    assert min(x1 - x0, y1 - y0) == pytest.approx(car.window)  # the window, widened to the axes' shape
    box = car.axes.get_window_extent(car.figure.canvas.get_renderer())
    assert (y1 - y0) / (x1 - x0) == pytest.approx(box.height / box.width)  # equal scales on x and y
    assert RobotAnimation(car_result, fps=2, window="path", **SMALL).window is None
    assert RobotAnimation(paper_result, fps=1, speed=10, **SMALL).window is None  # the paper robot is large enough


def _inside(points, ax) -> bool:
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    p = np.asarray(points)
    return bool(((p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)).all())


@pytest.mark.parametrize(
    ("which", "options"),
    [
        ("paper", {"window": "auto", **SMALL}),
        ("car", {"window": "auto", **SMALL}),  # the view follows the car
        ("car", {"window": "path", **SMALL}),
        ("car", {"window": "path", "size": 4.96, "dpi": 100}),  # the default size: 496 × 256 px
        ("paper", {"window": "path", "size": 2.56, "dpi": 100}),  # 256 px wide: the legend in fewer columns
    ],
)
def test_every_frame_shows_the_whole_robot_and_every_label(paper_result, car_result, which, options):
    """The drawn outline (body, wheels, heading) inside the view at every frame; the texts inside the picture."""
    anim = RobotAnimation(paper_result if which == "paper" else car_result, fps=1, speed=2.0, **options)
    fig, ax, a = anim.figure, anim.axes, anim.artists
    picture = fig.bbox.padded(0.5)  # half a pixel of rounding
    for i, _ in enumerate(anim.frames()):  # the last frame: the car at the end of its path (x = 20 m)
        for part in (a["body"], *a["wheels"]):
            assert _inside(part.get_xy(), ax), (i, part.get_xy(), ax.get_xlim(), ax.get_ylim())
        assert _inside(a["heading"].get_xydata(), ax), i
        renderer = fig.canvas.get_renderer()
        label, clock = (a[k].get_window_extent(renderer) for k in ("label", "clock"))
        for text in (label, clock, a["legend"].get_window_extent(renderer), ax.xaxis.label.get_window_extent(renderer)):
            assert picture.contains(text.x0, text.y0) and picture.contains(text.x1, text.y1), (i, text, fig.bbox)
        assert not label.overlaps(clock), (label, clock)
        around = fig.get_tightbbox(renderer)  # every drawn text (tick labels of the view, titles, legend), inches
        assert around.x0 >= -0.01 and around.y0 >= -0.01, around
        assert around.x1 <= fig.get_figwidth() + 0.01 and around.y1 <= fig.get_figheight() + 0.01, around
    assert "t = 20.00 s" in a["clock"].get_text()


def test_a_long_case_name_is_shortened_and_kept_off_the_clock(paper_result):
    long = dataclasses.replace(paper_result, provenance=dict(paper_result.provenance, case="wheeled-offset, " + "a long name " * 5))
    anim = RobotAnimation(long, fps=1, speed=4.0, size=2.56, dpi=100)  # 256 px wide
    anim.draw(anim.times.size - 1)
    anim.figure.canvas.draw()
    renderer = anim.figure.canvas.get_renderer()
    label, clock = (anim.artists[k].get_window_extent(renderer) for k in ("label", "clock"))
    assert anim.artists["label"].get_text().endswith("…\n")  # shortened, on the line above the clock
    assert label.x0 >= 0 and label.x1 <= anim.figure.bbox.width and label.y1 <= anim.figure.bbox.height
    assert label.y1 > clock.y1 + 0.8 * clock.height  # its text a line above the clock's


def test_axis_labels_are_the_results_names_and_units(paper_result):
    anim = RobotAnimation(paper_result, fps=1, speed=10, **SMALL)
    assert (anim.axes.get_xlabel(), anim.axes.get_ylabel()) == ("x [m]", "y [m]")
    named = SimpleNamespace(
        t=paper_result.t,
        q=paper_result.q,
        dq=paper_result.dq,
        q_desired=paper_result.q_desired,
        names={"q": ("east", "north", "heading"), "units": {"q": ("km", "km", "rad")}},
        provenance={},
    )
    anim = RobotAnimation(named, fps=1, speed=10, **SMALL)
    assert (anim.axes.get_xlabel(), anim.axes.get_ylabel()) == ("east [km]", "north [km]")


def test_a_saved_result_animates_like_the_result(paper_result, tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    paper_result.save(folder)
    loaded = nonholo.load_result(folder)
    a = RobotAnimation(paper_result, fps=1, speed=10, **SMALL)
    b = RobotAnimation(loaded, fps=1, speed=10, **SMALL)
    assert np.array_equal(a.poses, b.poses) and a.geometry == b.geometry


@pytest.mark.parametrize(
    ("options", "named"),
    [
        ({"fps": 0}, "fps=0 must be positive"),
        ({"fps": 2.5}, "fps=2.5 must be a whole number"),
        ({"speed": -1.0}, "speed=-1.0 must be positive"),
        ({"speed": float("nan")}, "speed=nan must be a finite number"),
        ({"window": "wide"}, "window='wide' is not valid; expected 'auto', 'path' or a width in metres"),
        ({"window": 0.0}, "window=0.0 must be positive"),
        ({"trail": -2.0}, "trail=-2.0 must be positive"),
        ({"scale": 0}, "scale=0 must be positive"),
        ({"fps": 50, "speed": 1e-3}, f"more than {MAX_FRAMES}; raise speed"),
        ({"fps": 30}, "a GIF cannot play at fps=30: it stores frame delays in whole hundredths of a second (at least 2)"),
        ({"fps": 60}, "so its fps must be one of 1, 2, 4, 5, 10, 20, 25, 50; choose one of those (e.g. fps=50), or write an .mp4"),
        ({"fps": 3}, "(e.g. fps=4)"),
        ({"fps": 100}, "a GIF cannot play at fps=100"),
        (
            {"size": 0.8, "dpi": 200},
            "a picture of 160 × 160 px (size × dpi) is too small for its labels at dpi=200; raise size or lower dpi",
        ),
        ({"size": 20.0, "dpi": 100}, "a GIF of 400 frames of 2000 × 1712 px needs 1.4 GB of memory, more than 1 GB"),
    ],
)
def test_bad_options_are_input_errors_naming_them(paper_result, tmp_path, options, named):
    with pytest.raises(InputError, match=re.escape(named)):
        animate_result(paper_result, tmp_path / "x.gif", **(SMALL | options))
    assert not (tmp_path / "x.gif").exists()


@pytest.mark.parametrize("fps", [1, 4, 25, 50, 30, 60])
def test_a_gif_plays_for_the_duration_the_command_reports(paper_result, tmp_path, capsys, fps):
    """GIF delays are whole hundredths of a second (≥ 2): the fps it can play are kept exact, the others refused."""
    folder = tmp_path / "run"
    folder.mkdir()
    paper_result.save(folder)
    out = tmp_path / "movie.gif"
    code = main(["animate", str(folder), "--out", str(out), "--fps", str(fps), "--speed", str(2.5 * fps), "--size", "2", "--dpi", "40"])
    captured = capsys.readouterr()
    if fps in (30, 60):  # 3/100 s a frame would play 10 % fast; 1/100 s is shown as 1/10 s, 6 times slow
        assert code == 2 and not out.exists()
        assert "must be one of 1, 2, 4, 5, 10, 20, 25, 50" in captured.err and "write an .mp4" in captured.err, captured.err
        assert captured.err.count("\n") == 1
        return
    assert code == 0, captured.err
    reported = re.search(r"(\d+) frames at (\d+) fps, ([\d.]+) s of video", captured.out)
    frames, _, seconds = int(reported[1]), int(reported[2]), float(reported[3])
    n, durations, _ = _gif_frames(out)
    assert n == frames == 8
    assert sum(durations) / 1000 == pytest.approx(seconds, abs=0.005)  # the GIF lasts what the command says
    assert seconds == pytest.approx(20.0 / (2.5 * fps), abs=0.005)  # duration / speed


def test_unknown_suffix_and_a_result_without_time_are_refused(paper_result, tmp_path):
    with pytest.raises(InputError, match=r"unknown suffix '\.avi'; give a file ending in \.gif or \.mp4"):
        animate_result(paper_result, tmp_path / "x.avi")
    for t in ([0.0], [1.0, 1.0], []):  # checked before anything else is read
        with pytest.raises(InputError, match="expected at least two, over a positive duration"):
            RobotAnimation(SimpleNamespace(t=np.array(t)))


def test_mp4_without_the_video_extra_names_it(paper_result, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio", None)  # import imageio now fails
    with pytest.raises(MissingVideoError, match=r"nonholo\[video\]") as info:
        animate_result(paper_result, tmp_path / "x.mp4")
    assert isinstance(info.value, InputError) and isinstance(info.value, ImportError)
    assert "write a .gif" in str(info.value)
    assert not (tmp_path / "x.mp4").exists()


def test_mp4_has_the_expected_frame_count(paper_result, tmp_path):
    pytest.importorskip("imageio_ffmpeg", reason="MP4 needs the extra nonholo[video]")
    import imageio.v2 as imageio

    path = animate_result(paper_result, tmp_path / "paper.mp4", fps=2, speed=4.0, size=2.0, dpi=80)
    reader = imageio.get_reader(path)
    try:
        assert reader.count_frames() == 10
        assert reader.get_meta_data()["fps"] == pytest.approx(2.0)
    finally:
        reader.close()


# ------------------------------------------------------------------ nonholo animate


def test_cli_animates_an_output_folder(paper_result, tmp_path, capsys):
    folder = tmp_path / "run"
    folder.mkdir()
    paper_result.save(folder)
    out = tmp_path / "movie.gif"
    code = main(["animate", str(folder), "--out", str(out), "--fps", "2", "--speed", "4", "--size", "2", "--dpi", "40"])
    assert code == 0, capsys.readouterr().err
    assert _gif_frames(out)[0] == 10
    assert f"wrote {out}: 10 frames at 2 fps, 5.00 s of video for 20 s simulated" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--out", "a.gif", "--fps", "0"], "--fps must be an integer >= 1"),
        (["--out", "a.gif", "--fps", "2.5"], "'2.5' is not an integer"),
        (["--out", "a.gif", "--speed", "-2"], "give a number > 0"),
        (
            ["--out", "a.gif", "--window", "wide"],
            "argument --window: 'wide' is not allowed: give auto, path or a width in m (a number > 0)",
        ),
        (["--out", "a.gif", "--window", "-1"], "argument --window: '-1' is not allowed: give auto, path or a width in m (a number > 0)"),
        ([], "the following arguments are required: --out"),
    ],
)
def test_cli_bad_options_exit_2_in_one_line(tmp_path, capsys, args, message):
    assert main(["animate", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_cli_missing_result_or_bad_out_exit_2(paper_result, tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["animate", str(empty), "--out", str(tmp_path / "a.gif")]) == 2
    err = capsys.readouterr().err
    assert "nonholo animate: error:" in err and "result.npz" in err and str(empty) in err, err
    assert main(["animate", str(tmp_path / "nowhere"), "--out", str(tmp_path / "a.gif")]) == 2
    assert "no result file" in capsys.readouterr().err
    paper_result.save(empty)
    assert main(["animate", str(empty), "--out", str(tmp_path / "a.avi")]) == 2
    assert "give a file ending in .gif or .mp4" in capsys.readouterr().err
    assert main(["animate", str(empty), "--out", str(tmp_path)]) == 2
    assert "is a folder; give the file to write" in capsys.readouterr().err
    assert not (tmp_path / "a.gif").exists()


def test_robot_geometry_defaults_without_sizes(paper_result):
    """A result whose provenance has no plant parameters (a user's robot): sized from its path, facing its motion."""
    bare = SimpleNamespace(names={"q": ("x", "y", "theta")}, provenance={}, q=paper_result.q, dq=paper_result.dq)
    g = robot_geometry(bare)
    extent = np.ptp(paper_result.q[:, :2], axis=0).max()
    assert g.kind == "differential" and g.half_track == pytest.approx(0.015 * extent)
    assert g.heading_offset == pytest.approx(math.pi / 2)  # read from the motion


def test_a_result_that_is_not_a_planar_robot_is_refused():
    line = SimpleNamespace(names={"q": ("x", "y")}, provenance={}, q=np.zeros((3, 2)), dq=np.zeros((3, 2)))
    with pytest.raises(InputError, match=r"q of size 2; expected a planar robot, q ⊇ \(x, y, θ\)"):
        robot_geometry(line)
