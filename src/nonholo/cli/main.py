"""The ``nonholo`` command line.

Mistakes in the options are reported before anything runs, as one line on
stderr with exit code 2 (never a traceback); a run that fails exits 1; Ctrl-C
stops a command within about a second, keeps what has finished, prints one
line and exits 130; with ``--require-convergence`` a run that completed but did
not converge exits 3 (:mod:`nonholo.cli.convergence`).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import time
from pathlib import Path

from ..cases import BUILTIN_MODELS
from ..controllers.baselines import BASELINES
from ..version import __version__
from . import convergence
from .tune import add_compare_tune_options, add_tune_parser, cmd_compare_tuned, cmd_tune

#: The controllers of nonholo compare (nonholo.studies.compare.CONTROLLERS).
_CONTROLLER_NAMES = (*BASELINES, "kinematic")

__all__ = ["main", "build_parser", "BUILTIN_MODELS", "EXIT_USAGE", "EXIT_FAILED", "EXIT_INTERRUPTED"]

#: Exit codes: a mistake in the command line, a run that failed, Ctrl-C (128 + SIGINT).
EXIT_USAGE, EXIT_FAILED, EXIT_INTERRUPTED = 2, 1, 130

#: Recording interval of ``nonholo paper`` / ``nonholo car`` (s, the default RecordOptions) and the recorded columns
#: (state z = (q, q̇, β̂) and the recorder's outputs) used to estimate their memory.
RECORD_INTERVAL = 0.01
RECORD_COLUMNS = {"paper": 32, "paper-electric": 47, "car": 45}
#: The memory a recorded sample takes while the outputs are written (CSV, figures), as a multiple of its columns.
RECORD_COPIES = 4
#: Memory one run of ``nonholo study`` needs (inputs, results, its CSV row), bytes (an upper estimate).
STUDY_BYTES_PER_RUN = 2048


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


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="nonholo", description="Motion/force tracking control of nonholonomic mechanical systems.", formatter_class=_Formatter
    )
    parser.add_argument("--version", action="version", version=f"nonholo {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="{paper,car,run,compare,scenarios,sweep,study,animate,models,tune}")

    def command(name: str, help: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help, description=help, formatter_class=_Formatter)

    p = command("paper", "reproduce Section IV of the paper into an output folder")
    p.add_argument("--out", required=True, default=argparse.SUPPRESS, help="output folder (created; must not be a file)")
    p.add_argument("--t-final", type=_horizon, default=20.0, help="horizon in s")
    p.add_argument(
        "--gain", type=_gain, default="lmi", help="'lmi' (solve (19)), 'paper' (printed K) or 'k1,k2' (e.g. --gain -1.1388,-1.5583)"
    )
    p.add_argument("--objective", default="min_gain", choices=["min_gain", "feasibility", "max_decay"], help="LMI objective")
    p.add_argument(
        "--model",
        choices=list(BUILTIN_MODELS),
        default=argparse.SUPPRESS,
        help="plant model, a name of 'nonholo models' (default: 'wheeled', or 'wheeled-full' with --actuation full)",
    )
    p.add_argument(
        "--actuation",
        choices=["wheels", "full"],
        default=argparse.SUPPRESS,
        help="two wheel torques, or with an input along J^T (default: wheels, or what --model has)",
    )
    p.add_argument("--force-gain", type=_finite, default=argparse.SUPPRESS, help="force feedback gain K_lambda (default: 0.36)")
    p.add_argument(
        "--drive",
        choices=["torque", "electric"],
        default=argparse.SUPPRESS,
        help="torque inputs (the paper's), or DC motors driven by voltages (docs/electric.md; adds currents, voltages, a comparison) (default: torque)",
    )
    p.add_argument(
        "--voltage-limit",
        type=_voltage,
        default=argparse.SUPPRESS,
        help="supply voltage of the motors in V, with --drive electric (default: none)",
    )
    p.add_argument("--rtol", type=_tolerance, default=1e-8, help="relative tolerance of the integrator")
    p.add_argument("--atol", type=_tolerance, default=1e-10, help="absolute tolerance of the integrator")
    p.add_argument(
        "--backend", default="scipy", choices=["scipy", "compiled"], help="simulation backend (compiled: numba, cached after the first run)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument(
        "--plant",
        choices=["ideal", "mujoco"],
        default="ideal",
        help="the ideal-constraint simulation, or a MuJoCo robot beside it (needs nonholo[mujoco]; docs/mujoco.md)",
    )

    c = command("car", "simulate the car-like robot (4-D chained form) into an output folder")
    c.add_argument("--out", required=True, default=argparse.SUPPRESS, help="output folder (created; must not be a file)")
    c.add_argument("--t-final", type=_horizon, default=20.0, help="horizon in s")
    c.add_argument("--path", default="sine", choices=["sine", "lane-change"], help="reference path y = f(x)")
    c.add_argument("--quiet", action="store_true", help="no progress on stderr")

    add_tune_parser(command)  # nonholo tune: cli/tune.py

    k = command("compare", "the paper's controller against the baselines under a scenario's conditions (docs/baselines.md)")
    k.add_argument("scenario", metavar="SCENARIO", help="a paper-family scenario file, or the name of a shipped one")
    k.add_argument("--out", required=True, default=argparse.SUPPRESS, help="output folder (created; must not be a file)")
    k.add_argument("--controllers", default=None, help="comma-separated names (default: all): " + ", ".join(_CONTROLLER_NAMES))
    k.add_argument(
        "--mismatch", type=_mismatch, default=0, help="draws of the mismatch study (±50 %% in m and I0, perturbed q(0)); 0: none"
    )
    k.add_argument("--seed", type=_seed, default=0, help="seed of the mismatch draws (>= 0)")
    k.add_argument("--t-final", type=_horizon, default=argparse.SUPPRESS, help="horizon in s (default: the scenario's)")
    k.add_argument("--allow-code", action="store_true", help="allow a scenario whose model is a Python entry point")
    k.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_compare_tune_options(k)  # compare --tune N: cli/tune.py

    s = command("run", "run a scenario file (TOML, see docs/scenarios.md) into an output folder")
    s.add_argument("scenario", metavar="SCENARIO", help="a scenario file, or the name of a shipped scenario (nonholo scenarios)")
    s.add_argument("--out", required=True, default=argparse.SUPPRESS, help="output folder (created; must not be a file)")
    s.add_argument(
        "--allow-code",
        action="store_true",
        help="allow a scenario whose model is a Python entry point 'module:function' (imports and runs that code; default: refused)",
    )
    s.add_argument(
        "--backend",
        choices=["scipy", "compiled"],
        default=argparse.SUPPRESS,
        help="simulation backend (default: the scenario's simulation.backend)",
    )
    s.add_argument("--t-final", type=_horizon, default=argparse.SUPPRESS, help="horizon in s (default: the scenario's simulation.t_final)")
    s.add_argument("--quiet", action="store_true", help="no progress on stderr")

    command("scenarios", "list the shipped scenarios (the names nonholo run accepts)")

    w = command("sweep", "run the [sweep] of a scenario (docs/sweeps.md): many runs on the batch engine, locally or on Dask, resumable")
    w.add_argument("scenario", metavar="SCENARIO", help="a scenario file with a [sweep] table, or a shipped name (e.g. robustness)")
    w.add_argument("--out", required=True, default=argparse.SUPPRESS, help="output folder (created; must not be a file)")
    w.add_argument(
        "--samples", type=_runs, default=argparse.SUPPRESS, help="random draws per grid point (default: the scenario's sweep.samples)"
    )
    w.add_argument("--seed", type=_seed, default=argparse.SUPPRESS, help="seed of the draws (default: the scenario's sweep.seed)")
    w.add_argument("--t-final", type=_horizon, default=argparse.SUPPRESS, help="horizon in s (default: the scenario's simulation.t_final)")
    _cluster_options(w)
    w.add_argument(
        "--threads", type=_threads, default=argparse.SUPPRESS, help="numba threads of a local sweep (default: numba's setting, all cores)"
    )
    w.add_argument(
        "--allow-code",
        action="store_true",
        help="allow a scenario whose model is a Python entry point 'module:function' (imports and runs that code)",
    )
    w.add_argument("--no-figures", action="store_true", help="skip the figures and the envelope runs")
    w.add_argument("--quiet", action="store_true", help="no progress on stderr")

    d = _study_defaults()
    for figures in (p, c, k, s, w):
        _format_option(figures)
    for one in (p, c, s):
        convergence.add_require_convergence(one)
    convergence.add_require_convergence(k, "any controller's run (or any mismatch draw)")
    convergence.add_require_convergence(w, "any run of the sweep")
    b = command("study", "robustness study: the sweep of the shipped scenario 'robustness' (scenarios/robustness.toml, docs/sweeps.md)")
    _format_option(b)
    b.add_argument("--out", required=True, default=argparse.SUPPRESS, help="output folder (created; must not be a file)")
    b.add_argument(
        "--runs", type=_runs, default=argparse.SUPPRESS, help=f"number of runs, the scenario's sweep.samples (default: {d['samples']})"
    )
    b.add_argument(
        "--seed", type=_seed, default=argparse.SUPPRESS, help=f"seed of the draws, the scenario's sweep.seed (default: {d['seed']})"
    )
    b.add_argument(
        "--q0-std",
        type=_q0_std,
        default=argparse.SUPPRESS,
        help="normal q(0) offsets x,y,theta (m, m, rad), >= 0, instead of the scenario's poses (default: the poses of [sweep.pose])",
    )
    b.add_argument(
        "--parameter-std",
        type=_std,
        default=argparse.SUPPRESS,
        help="relative (log-normal) std of the true m, I0, r, L instead of the scenario's ±20 %% (default: the scenario's draws)",
    )
    b.add_argument(
        "--estimate-std",
        type=_std,
        default=argparse.SUPPRESS,
        help="relative (log-normal) std of the initial estimates instead of the scenario's ±50 %% (default: the scenario's draws)",
    )
    b.add_argument("--t-final", type=_horizon, default=argparse.SUPPRESS, help=f"horizon in s (default: {d['t_final']})")
    b.add_argument("--rtol", type=_tolerance, default=argparse.SUPPRESS, help=f"relative tolerance (default: {d['rtol']})")
    b.add_argument("--atol", type=_tolerance, default=argparse.SUPPRESS, help=f"absolute tolerance (default: {d['atol']})")
    _cluster_options(b)
    convergence.add_require_convergence(b, "any run of the study")
    b.add_argument("--quiet", action="store_true", help="no progress on stderr")

    _animate_options(command("animate", "animate a saved result: the robot (body, wheels, heading), its desired point and trail"))
    command("models", "list the built-in models (the names --model and model= accept)")
    return parser


# ---------------------------------------------------------------- checks before running
class _UsageError(Exception):
    """A mistake in the command line found after parsing (one line, exit 2)."""


def _check_out(text: str) -> Path:
    """The output folder: refuse an empty name, a file, a path under a file or an unwritable place (creates the folder)."""
    if not text.strip():
        raise _UsageError("argument --out: '' is empty; give the folder to write into (created if missing)")
    out = Path(text).expanduser()
    if out.exists() and not out.is_dir():
        raise _UsageError(f"argument --out: {text!r} is an existing file; give a folder (created if missing)")
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise _UsageError(f"argument --out: {text!r} lies under the file {str(parent)!r}; give a folder that is not inside a file")
            break
    try:
        out.mkdir(parents=True, exist_ok=True)
        import tempfile

        fd, probe = tempfile.mkstemp(dir=out, prefix=".nonholo-write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise _UsageError(f"argument --out: cannot write into {text!r} ({reason}); give a folder you can write to") from None
    return out


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (MemAvailable on Linux), or None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return None


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB"


def _check_record_memory(command: str, t_final: float, source: str = "argument --t-final") -> None:
    """Refuse a horizon whose recorded time series would not fit in memory; ``source`` names where t_final was given."""
    avail = available_memory()
    if avail is None:
        return
    samples = t_final / RECORD_INTERVAL + 1
    cols = RECORD_COLUMNS[command]
    need = samples * cols * 8
    if need * RECORD_COPIES > avail:
        t_max = (avail / (RECORD_COPIES * cols * 8) - 1) * RECORD_INTERVAL
        raise _UsageError(
            f"{source}: {t_final:g} s is too long: recording {samples:.3g} samples (one every {RECORD_INTERVAL:g} s) "
            f"x {cols} columns x 8 bytes = {_gb(need)}, about {_gb(need * RECORD_COPIES)} while the outputs are written, "
            f"more than the {_gb(avail)} of memory available; use {'--t-final' if source.startswith('argument') else 't_final'} <= {t_max:.3g}, or simulate in Python with "
            "nonholo.simulate(..., record=nonholo.RecordOptions(interval=...)) to record less often"
        )


def _check_study_memory(runs: int) -> None:
    avail = available_memory()
    if avail is not None and runs * STUDY_BYTES_PER_RUN > avail:
        raise _UsageError(
            f"argument --runs: {runs} runs need about {_gb(runs * STUDY_BYTES_PER_RUN)} of memory for their inputs, results "
            f"and CSV rows, more than the {_gb(avail)} available; use --runs <= {avail // STUDY_BYTES_PER_RUN}, or several "
            "studies with different --seed"
        )


# ---------------------------------------------------------------- progress
class _Progress:
    """Progress on stderr: a live line (carriage returns) on a terminal, at most about ten plain lines otherwise."""

    def __init__(self, label: str, quiet: bool = False, stream=None):
        self.label, self.quiet = label, quiet
        self.stream = sys.stderr if stream is None else stream
        try:
            self.tty = bool(self.stream.isatty())
        except (AttributeError, ValueError):
            self.tty = False
        self.started = False
        self.value = None
        self.t_start = time.perf_counter()
        self._next_fraction = 0.0
        self._last_draw = -math.inf
        self._open_line = False
        self._finished = False

    def _write(self, text: str) -> None:
        self.stream.write(text)
        self.stream.flush()

    def _report(self, fraction: float, text: str, final: bool) -> None:
        if self.quiet or self._finished:
            return
        self._finished = final
        if self.tty:
            now = time.perf_counter()
            if final or now - self._last_draw >= 0.1:
                self._last_draw = now
                self._write(f"\r  {text}\x1b[K" + ("\n" if final else ""))
                self._open_line = not final
        elif final or fraction >= self._next_fraction:
            self._write(f"  {text}\n")
            self._next_fraction = math.floor(fraction * 10 + 1e-9) / 10 + 0.1

    def time(self, t: float, t_final: float) -> None:
        """Callback of a simulation: t of t_final s."""
        self.started, self.value = True, t
        frac = t / t_final if t_final > 0 else 1.0
        self._report(frac, f"{self.label}: t = {t:6.2f} / {t_final:g} s", final=t >= t_final)

    def runs(self, done: int, total: int) -> None:
        """Callback of a batch: runs done of total."""
        now = time.perf_counter()
        if not self.started:  # the speed is measured from the first report (after loading or compiling)
            self._first = (now, done)
        self.started, self.value = True, done
        t1, d1 = self._first
        text = f"{self.label}: {done:,} / {total:,} runs ({100 * done / total:.0f} %)"
        if now > t1 and done > d1:
            rate = (done - d1) / (now - t1)
            text += f", {rate:,.0f} runs/s" + (f", about {(total - done) / rate:.0f} s left" if done < total else "")
        self._report(done / total, text, final=done >= total)

    def end_line(self) -> None:
        """End a live line (before another message)."""
        if self._open_line:
            self._write("\n")
            self._open_line = False


def _announce_compiling() -> None:
    """Say on stderr, before it starts, that a first use compiles (nonholo.compiled logs it)."""
    import logging

    log = logging.getLogger("nonholo.compiled")
    if not log.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("  %(message)s"))
        log.addHandler(handler)
        log.propagate = False


def _say(text: str) -> None:
    sys.stderr.write(text + "\n")
    sys.stderr.flush()


# ---------------------------------------------------------------- commands
def _progress_options(progress: _Progress, t_final: float):
    from ..simulation.options import ProgressOptions

    return ProgressOptions(callback=progress.time, every=t_final / 200)


def _cmd_paper(args) -> int:
    if getattr(args, "plant", "ideal") == "mujoco":
        return _cmd_paper_mujoco(args)
    from ..simulation.options import SolverOptions
    from ..studies.paper import reproduce_paper

    _check_record_memory("paper-electric" if getattr(args, "drive", "torque") == "electric" else "paper", args.t_final)
    out = _check_out(args.out)
    overrides = {"objective": args.objective, "gain": args.gain}
    for key in ("actuation", "model", "force_gain", "drive", "voltage_limit"):
        if hasattr(args, key):
            overrides[key] = getattr(args, key)
    progress = _Progress("simulating", quiet=args.quiet)
    return _run_case_report(
        "paper",
        args,
        out,
        progress,
        lambda: reproduce_paper(
            out,
            t_final=args.t_final,
            solver=SolverOptions(rtol=args.rtol, atol=args.atol),
            progress=_progress_options(progress, args.t_final),
            backend=args.backend,
            **overrides,
        ),
    )


def _cmd_paper_mujoco(args) -> int:
    """``nonholo paper --plant mujoco``: the paper's case on the MuJoCo robot beside the ideal simulation (docs/mujoco.md)."""
    from ..studies.mujoco import run_mujoco_paper

    _check_record_memory("paper", args.t_final)
    out = _check_out(args.out)
    overrides = {"objective": args.objective, "gain": args.gain}
    for key in ("actuation", "model", "force_gain", "drive", "voltage_limit"):
        if hasattr(args, key):
            overrides[key] = getattr(args, key)  # refused with the reason: the MuJoCo robot fixes them
    progress = _Progress("simulating in MuJoCo", quiet=args.quiet)
    run = lambda: run_mujoco_paper(
        out, t_final=args.t_final, progress=_progress_options(progress, args.t_final), backend=args.backend, **overrides
    )
    return _run_case_report("paper", args, out, progress, run)


def _cmd_car(args) -> int:
    from ..studies.car import run_car

    _check_record_memory("car", args.t_final)
    out = _check_out(args.out)
    progress = _Progress("simulating", quiet=args.quiet)
    return _run_case_report(
        "car",
        args,
        out,
        progress,
        lambda: run_car(out, t_final=args.t_final, path=args.path, progress=_progress_options(progress, args.t_final)),
    )


def _cmd_run(args) -> int:
    import warnings

    from ..errors import ForceNotControllableWarning
    from ..scenarios import ScenarioError, find_scenario, load_scenario
    from ..studies.scenario import run_scenario

    overrides = {f"simulation.{key}": getattr(args, key) for key in ("t_final", "backend") if hasattr(args, key)}
    try:
        path = find_scenario(args.scenario)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ForceNotControllableWarning)  # stated in the summary instead
            scenario = load_scenario(path, allow_code=args.allow_code, overrides=overrides)
    except ScenarioError as exc:
        raise _UsageError(str(exc)) from None
    given = "argument --t-final" if "simulation.t_final" in overrides else f"{args.scenario}: simulation.t_final"
    args.t_final = scenario.t_final
    _check_record_memory(scenario.family, scenario.t_final, given)
    out = _check_out(args.out)
    progress = _Progress("simulating", quiet=args.quiet)
    return _run_case_report(
        "run", args, out, progress, lambda: run_scenario(scenario, out, progress=_progress_options(progress, scenario.t_final))
    )


def _cmd_compare(args) -> int:
    import warnings

    from ..errors import ForceNotControllableWarning, NonholoError
    from ..scenarios import ScenarioError, find_scenario, load_scenario
    from ..studies.compare import parse_controllers, run_compare

    try:
        names = parse_controllers(args.controllers)
        overrides = {"simulation.t_final": args.t_final} if hasattr(args, "t_final") else None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ForceNotControllableWarning)
            scenario = load_scenario(find_scenario(args.scenario), allow_code=args.allow_code, overrides=overrides)
    except (ScenarioError, NonholoError) as exc:
        raise _UsageError(str(exc)) from None
    out = _check_out(args.out)
    if args.tune:
        return cmd_compare_tuned(args, scenario, names, out)
    progress = _Progress("comparing", quiet=args.quiet)
    try:
        report = run_compare(
            scenario, out, controllers=names, mismatch=args.mismatch, seed=args.seed, progress=lambda i, n, name: progress.runs(i, n)
        )
    except NonholoError as exc:
        progress.end_line()
        raise _UsageError(str(exc)) from None
    except KeyboardInterrupt as exc:
        progress.end_line()
        kept = getattr(exc, "report", None)  # studies.compare.ComparisonInterrupted: the finished rows were written
        _say(kept.summary if kept is not None else "nonholo compare: interrupted")
        return EXIT_INTERRUPTED
    progress.end_line()
    print(report.summary)
    print(f"  wrote {len(report.files)} files to {report.out_dir}")
    return convergence.require(args, "compare", convergence.compare_not_converged(report.comparison.rows, report.robustness), _say)


def _mismatch(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of draws (>= 0)") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"{v} draws: give 0 (no mismatch study) or more")
    return v


def _cmd_scenarios(args) -> int:
    from ..scenarios import describe_shipped

    shipped = describe_shipped()
    width = max(len(name) for name in shipped)
    for name, text in shipped.items():
        print(f"{name:{width}s}  {text}")
    return 0


def _run_case_report(command: str, args, out: Path, progress: _Progress, run) -> int:
    """Run a case that writes a folder; 2 on bad input, 1 if the simulation failed, 130 on Ctrl-C.

    A failed run has written its partial time series and a metrics.json with status "failed": the
    summary goes to stdout as usual, and the error (the time and the cause) to stderr.
    """
    from ..errors import NonholoError, SimulationError

    started = time.time()
    try:
        report = run()
    except KeyboardInterrupt as exc:
        progress.end_line()
        kept = getattr(exc, "report", None)  # studies.paper.CaseInterrupted: the partial run was written
        _say(f"nonholo {command}: {kept.summary}" if kept is not None else _interrupted_case(command, args, out, progress, started))
        return EXIT_INTERRUPTED
    except SimulationError as exc:
        progress.end_line()
        _say(f"nonholo {command}: error: {exc}")
        return EXIT_FAILED
    except NonholoError as exc:
        progress.end_line()
        _say(f"nonholo {command}: error: {exc}")
        return EXIT_USAGE
    progress.end_line()
    print(report.summary)
    print(f"  wrote {len(report.files)} files to {report.out_dir}")
    if getattr(report, "error", None):
        _say(
            f"nonholo {command}: error: {report.error}; wrote the partial time series and metrics.json (status failed) to {report.out_dir}"
        )
        return EXIT_FAILED
    if report.status != "success":  # RunStatus compares equal to its value
        return EXIT_FAILED
    return convergence.require(args, command, convergence.case_not_converged(report.metrics), _say)


def _interrupted_case(command: str, args, out: Path, progress: _Progress, started: float) -> str:
    """After Ctrl-C in paper/car: metrics.json with status interrupted once the simulation had started; the line to print."""
    import json

    from ..files import atomic_write_json

    if not progress.started:
        return f"nonholo {command}: interrupted before the simulation started; nothing written to {out}"
    path = out / "metrics.json"
    t = progress.value
    try:
        fresh = path.is_file() and path.stat().st_mtime >= started - 1.0
        if fresh:  # the simulation finished and its metrics were written: the folder is incomplete, say so
            metrics = json.loads(path.read_text(encoding="utf-8"))
            metrics["simulation_status"] = metrics.get("status")
            metrics["status"] = "interrupted"
            metrics["interrupted_while"] = "writing the outputs (figures, CSV or summary may be missing)"
            where = "while writing the outputs"
        else:
            if t >= args.t_final:
                what = f"after the simulation reached t_final = {args.t_final:g} s, before its metrics were written"
            else:
                what = f"at t = {t:.6g} s of {args.t_final:g} s"
            metrics = {
                "status": "interrupted",
                "message": f"interrupted by the user (SIGINT) {what}; no metric was computed",
                "t_reached": t,
                "t_final": args.t_final,
                "command": f"nonholo {command}",
                "options": {k: v for k, v in vars(args).items() if k != "command"},
            }
            where = what
        atomic_write_json(path, metrics)
    except (OSError, ValueError) as exc:
        return f"nonholo {command}: interrupted; could not write {path}: {exc}"
    return f"nonholo {command}: interrupted {where}; wrote {path} with status interrupted"


def _cmd_models(args) -> int:
    width = max(len(name) for name in BUILTIN_MODELS)
    for name, text in BUILTIN_MODELS.items():
        print(f"{name:{width}s}  {text}")
    return 0


def _sweep_options(args) -> dict:
    """run_sweep's keyword arguments from --scheduler, --security, --resume (security checked before anything runs)."""
    scheduler, security = getattr(args, "scheduler", None), getattr(args, "security", None)
    if security is not None and scheduler is None:
        raise _UsageError("argument --security: it applies to --scheduler; give the scheduler's address too")
    if security is not None and not Path(security).expanduser().is_file():
        raise _UsageError(f"argument --security: {security!r} is not a file; give the TOML file of the TLS settings (docs/sweeps.md)")
    return {"scheduler": scheduler, "security": security, "resume": args.resume}


def _run_sweep_command(command: str, progress: _Progress, run, on_interrupt=None, args=None) -> int:
    """Run a sweep: 0 when complete, 2 on bad input (a missing extra too), 1 if the cluster failed, 130 on Ctrl-C."""
    from ..errors import NonholoError
    from ..studies.sweep import SweepInterrupted

    try:
        report = run()
    except SweepInterrupted as exc:
        progress.end_line()
        _say(on_interrupt(exc) if on_interrupt is not None else exc.text)
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        progress.end_line()
        _say(f"nonholo {command}: interrupted before any chunk finished")
        return EXIT_INTERRUPTED
    except NonholoError as exc:
        progress.end_line()
        _say(f"nonholo {command}: error: {exc}")
        return EXIT_USAGE
    except RuntimeError as exc:  # a task failed on the cluster
        progress.end_line()
        _say(f"nonholo {command}: error: {exc}; the finished chunks are kept: fix it and continue with --resume")
        return EXIT_FAILED
    progress.end_line()
    print(report.text)
    return convergence.require(args, command, convergence.batch_not_converged(report.summary), _say)


def _cmd_sweep(args) -> int:
    from ..scenarios import ScenarioError
    from ..studies.sweep import load_sweep, run_sweep

    options = _sweep_options(args)
    overrides = {"simulation.t_final": args.t_final} if hasattr(args, "t_final") else {}
    try:
        scenario = load_sweep(
            args.scenario,
            samples=getattr(args, "samples", None),
            seed=getattr(args, "seed", None),
            overrides=overrides,
            allow_code=args.allow_code,
        )
    except ScenarioError as exc:
        raise _UsageError(str(exc)) from None
    out = _check_out(args.out)
    progress = _Progress("running", quiet=args.quiet)
    if not args.quiet:
        spec = scenario.sweep
        where = f"on the Dask scheduler {options['scheduler']}" if options["scheduler"] else "locally"
        _say(f"  nonholo sweep {scenario.name}: {spec.n_runs:,} runs in {spec.n_chunks:,} chunks {where} (a first use compiles first)")
    return _run_sweep_command(
        "sweep",
        progress,
        lambda: run_sweep(
            scenario, out, threads=getattr(args, "threads", None), progress=progress.runs, figures=not args.no_figures, **options
        ),
        args=args,
    )


def _cmd_study(args) -> int:
    from ..studies.robustness import StudyInterrupted, robustness_study
    from ..studies.sweep import SweepInterrupted

    options = _sweep_options(args)
    if hasattr(args, "runs"):
        _check_study_memory(args.runs)
    legacy = {
        name: getattr(args, name) for name in ("q0_std", "parameter_std", "estimate_std", "t_final", "rtol", "atol") if hasattr(args, name)
    }
    if "q0_std" in legacy and len(legacy["q0_std"]) == 1:
        legacy["q0_std"] = legacy["q0_std"] * 3
    out = _check_out(args.out)
    progress = _Progress("running", quiet=args.quiet)
    if not args.quiet:
        _say("  nonholo study: the robustness sweep of the paper case (a first use compiles first)")

    def interrupted(exc: SweepInterrupted) -> str:
        return exc.report.text if isinstance(exc, StudyInterrupted) else exc.text

    return _run_sweep_command(
        "study",
        progress,
        lambda: robustness_study(
            out, n_runs=getattr(args, "runs", None), seed=getattr(args, "seed", None), progress=progress.runs, **legacy, **options
        ),
        on_interrupt=interrupted,
        args=args,
    )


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


def _check_out_file(text: str, out: Path) -> None:
    """The animation's file: refuse, before any work, a place under a file or a folder that cannot be written."""
    folder = out.parent
    for parent in (folder, *folder.parents):
        if parent.exists():
            if not parent.is_dir():
                raise _UsageError(f"argument --out: {text!r} lies under the file {str(parent)!r}; give a file in a folder")
            break
    try:
        import tempfile

        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".nonholo-write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise _UsageError(
            f"argument --out: cannot write into the folder {str(folder)!r} of {text!r} ({reason}); give a file in a folder you can write to"
        ) from None


def _cmd_animate(args) -> int:
    from ..errors import InputError, NonholoError
    from ..plotting.animation import animate_result, frame_count
    from ..results import load_result

    out = Path(args.out).expanduser()
    if out.is_dir():
        raise _UsageError(f"argument --out: {args.out!r} is a folder; give the file to write, e.g. {str(out / 'animation.gif')!r}")
    _check_out_file(args.out, out)
    try:
        result = load_result(Path(args.dir).expanduser())
        options = {k: getattr(args, k) for k in ("fps", "speed", "size", "dpi", "scale", "trail", "window")}
        path = animate_result(result, out, **options)
    except InputError as exc:
        raise _UsageError(str(exc)) from None
    except NonholoError as exc:
        _say(f"nonholo animate: error: {exc}")
        return EXIT_FAILED
    except OSError as exc:  # e.g. the disk filled while writing: say what could not be written, not a bare errno
        _say(f"nonholo animate: error: cannot write the animation {args.out!r} ({exc.strerror or exc}); nothing was written")
        return EXIT_FAILED
    duration = float(result.t[-1] - result.t[0])
    frames = frame_count(duration, args.fps, args.speed)
    print(f"wrote {path}: {frames} frames at {args.fps} fps, {frames / args.fps:.2f} s of video for {duration:g} s simulated")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``nonholo`` console script; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    try:
        args = parser.parse_args(_join_negative_values(argv))
    except SystemExit as exc:  # --help, --version (0) or a mistake (2, already reported in one line)
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_USAGE
    _announce_compiling()
    try:
        commands = {
            "paper": _cmd_paper,
            "car": _cmd_car,
            "run": _cmd_run,
            "compare": _cmd_compare,
            "scenarios": _cmd_scenarios,
            "sweep": _cmd_sweep,
            "study": _cmd_study,
            "models": _cmd_models,
            "animate": _cmd_animate,
            "tune": cmd_tune,
        }
        from ..plotting.output import figure_formats

        with figure_formats(getattr(args, "figure_format", None) or ("png",)):
            return commands[args.command](args)
    except _UsageError as exc:
        _say(f"nonholo {args.command}: error: {exc}")
        return EXIT_USAGE
    except KeyboardInterrupt:
        _say(f"nonholo {args.command}: interrupted")
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # output piped into e.g. `head`: the files are written, stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:
        _say(f"nonholo {args.command}: error: {exc}")
        return EXIT_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
