"""Stills of the animations of docs/animation.md: one frame of the paper's robot and one of the car.

    python examples/animation_stills.py --out docs/images

writes ``animation_paper.png`` (the paper's case at t = 3 s, the whole path in view) and ``animation_car.png``
(the car on its sine path at the frame where it steers most, the view following it), and with ``--gif`` the two whole animations
(``animation_paper.gif``, ``animation_car.gif``) as ``nonholo animate`` writes them. About 15 s on 2 cores
with a warm compilation cache.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np

import nonholo
from nonholo.plotting.animation import RobotAnimation, animate_result
from nonholo.plotting.output import save_figure

#: (name, case factory, time of the still in s; None: the frame of the largest steering angle |φ|)
STILLS = (("paper", nonholo.paper_case, 3.0), ("car", nonholo.car_case, None))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="animation_out", help="output folder (created)")
    parser.add_argument("--gif", action="store_true", help="also write the whole animations as GIF")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, make_case, t in STILLS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", nonholo.NonholoWarning)  # the paper's λ_d is not assignable: known
            result = nonholo.simulate(make_case(), t_final=20.0)
        animation = RobotAnimation(result)
        frame = np.argmax(np.abs(animation.poses[:, 3])) if t is None else np.argmin(np.abs(animation.times - t))
        animation.draw(int(frame))
        for path in save_figure(animation.figure, out / f"animation_{name}", "png", dpi=animation.dpi, close=False):
            print(f"wrote {path}")
        if args.gif:
            print(f"wrote {animate_result(result, out / f'animation_{name}.gif')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
