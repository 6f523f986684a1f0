"""The option types of the ``nonholo`` command line: the parser class, value types and shared option groups.

A value that is wrong is refused by argparse as one line on stderr with exit code 2 (:class:`_Parser`).
"""

from __future__ import annotations

import argparse
import math
import re

#: Exit codes: a mistake in the command line, a run that failed, Ctrl-C (128 + SIGINT).
EXIT_USAGE, EXIT_FAILED, EXIT_INTERRUPTED = 2, 1, 130


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose mistakes are one line on stderr (no usage block) and exit code 2."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows every default in --help."""


# ---------------------------------------------------------------- option types
def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def _horizon(text: str) -> float:
    v = _number(text)
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: the horizon must be a finite number of seconds > 0")
    return v


def _tolerance(text: str) -> float:
    v = _number(text)
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: a tolerance must be a finite number > 0")
    return v


def _std(text: str) -> float:
    v = _number(text)
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: a standard deviation must be a finite number >= 0")
    return v


def _voltage(text: str) -> float:
    v = _number(text)
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: a voltage limit must be a finite number of volts > 0")
    return v


def _finite(text: str) -> float:
    v = _number(text)
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: give a finite number")
    return v


def _integer(text: str, minimum: int, what: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer; {what}") from None
    if v < minimum:
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed; {what}")
    return v


def _figure_formats(text: str) -> tuple[str, ...]:
    from ..plotting.output import parse_formats

    try:
        return parse_formats(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _format_option(parser: argparse.ArgumentParser) -> None:
    """``--format``: the file formats of the figures a command writes."""
    parser.add_argument(
        "--format",
        dest="figure_format",
        type=_figure_formats,
        default="png",  # a str default goes through type= too (argparse), so --help shows "(default: png)"
        metavar="png|svg|pdf",
        help="file format of the figures; a comma list writes each, e.g. png,pdf",
    )


def _runs(text: str) -> int:
    return _integer(text, 1, "the number of runs must be an integer >= 1")


def _seed(text: str) -> int:
    return _integer(text, 0, "the seed must be an integer >= 0")


def _q0_std(text: str) -> tuple[float, ...]:
    parts = text.split(",")
    try:
        values = tuple(float(v) for v in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of numbers; give 'sx,sy,stheta' or one number") from None
    if len(values) not in (1, 3):
        raise argparse.ArgumentTypeError(f"{text!r} has {len(values)} values; give 3 (x, y, theta in m, m, rad) or 1 for all")
    if not all(math.isfinite(v) and v >= 0 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: standard deviations must be finite numbers >= 0")
    return values


def _gain(text: str):
    if text in ("lmi", "paper"):
        return text
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 2 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} is not 'lmi', 'paper' or two finite numbers 'k1,k2' (e.g. -1.1388,-1.5583)")
    return values


#: A value that starts with '-' but is a number or a list of numbers (-1.5, -1e3, -inf, -1.1,-1.5).
_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


def _join_negative_values(argv: list[str]) -> list[str]:
    """``--gain -1.1,-1.5`` → ``--gain=-1.1,-1.5``: argparse would take a value starting with '-' for an option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a.startswith("--") and "=" not in a and len(a) > 2 and i + 1 < len(argv) and _NEGATIVE_VALUE.match(argv[i + 1]):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def _study_defaults() -> dict:
    """The shipped robustness scenario's runs, seed, horizon and tolerances (shown by nonholo study --help)."""
    import tomllib

    from ..scenarios import shipped_scenarios

    out = {"samples": "the scenario's", "seed": 0, "t_final": 20.0, "rtol": 1e-8, "atol": 1e-10}
    try:
        doc = tomllib.loads(shipped_scenarios()["robustness"].read_text(encoding="utf-8"))
    except (KeyError, OSError, ValueError):
        return out
    out.update({k: v for k, v in doc.get("sweep", {}).items() if k in ("samples", "seed")})
    out.update({k: v for k, v in doc.get("simulation", {}).items() if k in ("t_final", "rtol", "atol")})
    return out


def _threads(text: str) -> int:
    return _integer(text, 1, "the number of threads must be an integer >= 1")


def _cluster_options(p: argparse.ArgumentParser) -> None:
    """--scheduler, --security and --resume of the sweep commands."""
    p.add_argument(
        "--scheduler",
        default=argparse.SUPPRESS,
        metavar="ADDRESS",
        help="Dask scheduler to run the chunks on, tcp://HOST:PORT or tls://HOST:PORT (default: none, run locally: no cluster, no port)",
    )
    p.add_argument(
        "--security",
        default=argparse.SUPPRESS,
        metavar="FILE",
        help="TOML file of distributed.security.Security arguments (TLS certificates) for --scheduler (default: Dask's configuration)",
    )
    p.add_argument("--resume", action="store_true", help="continue the sweep in --out: keep its finished chunks, run the others")


def _mismatch(text: str) -> int:
    return _integer(text, 0, "the number of mismatch draws must be an integer >= 0 (0: no mismatch study)")


# ---------------------------------------------------------------- nonholo animate
def _positive(text: str) -> float:
    v = _finite(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: give a number > 0")
    return v


def _view(text: str):
    if text in ("auto", "path"):
        return text
    try:
        return _positive(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: give auto, path or a width in m (a number > 0)") from None


def _animate_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("dir", metavar="DIR", help="an output folder of a nonholo command (its result.npz), or a result file")
    p.add_argument("--out", required=True, default=argparse.SUPPRESS, help="the file to write: .gif, or .mp4 (extra nonholo[video])")
    p.add_argument(
        "--fps",
        type=lambda s: _integer(s, 1, "--fps must be an integer >= 1"),
        default=20,
        help="frames per second (a GIF: 1, 2, 4, 5, 10, 20, 25 or 50; an MP4: any)",
    )
    p.add_argument("--speed", type=_positive, default=1.0, help="simulated seconds per second of video (2: twice real time)")
    p.add_argument("--window", type=_view, default="auto", help="'path' (the whole path), a width in m that follows the robot, or 'auto'")
    p.add_argument("--trail", type=_positive, default=None, help="seconds of path shown behind the robot (None: all of it)")
    p.add_argument("--scale", type=_positive, default=1.0, help="the robot drawn this many times its true size")
    p.add_argument("--size", type=_positive, default=5.0, help="width of the picture, inches")
    p.add_argument("--dpi", type=lambda s: _integer(s, 10, "--dpi must be an integer >= 10"), default=100, help="pixels per inch")
