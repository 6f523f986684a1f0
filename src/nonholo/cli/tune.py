"""``nonholo tune SCENARIO --out DIR …``: certified gains tuned on Optuna (docs/tuning.md).

Exit codes: 0 done, 1 when no trial met the constraints (the closest trial is named), 2 bad input (one line),
130 on Ctrl-C (the study is kept: continue it with ``--resume``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from . import convergence
from .options import _integer, _number, _seed

__all__ = ["add_tune_parser", "cmd_tune", "add_compare_tune_options", "cmd_compare_tuned", "tune_only_given"]


def _positive_int(text: str) -> int:
    return _integer(text, 1, "give a whole number >= 1")


def _fraction(text: str) -> float:
    v = _number(text)
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"{v:g} is not in [0, 1] (0.5: the median over the draws)")
    return v


def _seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text}: give a positive number of seconds")
    return v


def add_tune_parser(command) -> argparse.ArgumentParser:
    """Declare ``nonholo tune`` with ``command(name, help)`` (main's sub-command factory)."""
    from ..studies.tune import SAMPLERS

    t = command("tune", "tune a controller's certified gains for an objective and constraints on Optuna (docs/tuning.md)")
    t.add_argument("scenario", metavar="SCENARIO", help="a paper-family scenario file, or the name of a shipped one")
    t.add_argument("--out", required=True, default=argparse.SUPPRESS, help="output folder (created; holds study.db)")
    t.add_argument("--controller", default="paper", help="the controller to tune (a nonholo compare name; default paper)")
    t.add_argument("--trials", type=_positive_int, default=100, help="trials to evaluate (a resumed study runs until it has them)")
    t.add_argument("--objective", default="iae", help="run metric to minimise: its mean over the draws (default iae)")
    t.add_argument("--quantile", type=_fraction, default=None, help="minimise this quantile over the draws instead of the mean")
    t.add_argument(
        "--constraint", action="append", default=[], metavar="EXPR", help="METRIC<=VALUE or METRIC>=VALUE, met by every draw (repeatable)"
    )
    t.add_argument("--draws", type=_positive_int, default=64, help="draws per trial (masses and inertias ±50 %%, q(0) perturbed)")
    t.add_argument("--sampler", choices=SAMPLERS, default="tpe", help="Optuna sampler")
    t.add_argument("--seed", type=_seed, default=0, help="seed of the draws and the sampler")
    t.add_argument("--storage", default=None, help="RDB URL (sqlite:///…, postgresql://…) or journal:PATH (default DIR/study.db)")
    t.add_argument("--workers", type=_positive_int, default=1, help="processes working on the study")
    t.add_argument("--resume", action="store_true", help="continue the study in the storage")
    t.add_argument("--timeout", type=_seconds, default=None, help="stop starting trials after this many seconds")
    t.add_argument("--allow-code", action="store_true", help="allow a scenario whose model is a Python entry point")
    t.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return t


class _Bar:
    """A progress line on stderr: trials done, rate, time left."""

    def __init__(self, quiet: bool):
        self.quiet, self.t0, self.tty = quiet, time.perf_counter(), sys.stderr.isatty()
        self.first = None

    def __call__(self, done: int, total: int) -> None:
        if self.quiet:
            return
        now = time.perf_counter()
        self.first = self.first or (now, done)
        rate = (done - self.first[1]) / (now - self.first[0]) if now > self.first[0] and done > self.first[1] else 0.0
        width = 30
        bar = "#" * int(width * done / total) + "-" * (width - int(width * done / total))
        text = f"tuning [{bar}] {done}/{total} trials" + (f", {rate:.2f}/s, about {(total - done) / rate:.0f} s left" if rate else "")
        sys.stderr.write(("\r  " + text + "\x1b[K") if self.tty else ("  " + text + "\n"))
        if self.tty and done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _say(text: str) -> None:
    sys.stderr.write(text + "\n")
    sys.stderr.flush()


def _one_line(exc) -> str:
    """An error's text on one line (a scenario's list of problems joined)."""
    return " ".join(line.strip() for line in str(exc).splitlines() if line.strip())


def _summary(r) -> str:
    b, d = r.best, r.default
    lines = [f"nonholo tune: {r.controller}, {r.counts['trials']} trials ({r.counts}), study {r.study_name} in {r.storage}"]
    if b is not None:
        imp = b.get("improvement")
        if d["state"] != "complete":  # the scenario's gains miss the constraints: no like-for-like improvement
            how = f", which miss the constraints ({d['reason']})"
        else:
            how = "" if imp is None else f" ({100 * abs(imp):.1f} % {'lower' if imp >= 0 else 'higher'})"
        lines.append(f"  best {r.objective} {b['value']:.6g} (trial {b['number']}) against {d['value']:.6g} with the scenario's gains{how}")
        lines.append(f"  parameters: {b['params']}")
    elif r.closest is not None:
        c = r.closest
        lines.append(
            f"  no trial met the constraints: closest trial {c['number']} has {r.objective} {c['value']:.6g}; the scenario's gains {d['value']:.6g}"
        )
    lines.append(
        f"  {r.stats['tune_trials_per_s']:.3g} trials/s, {100 * r.stats['outside_engine_fraction']:.0f} % of the trial loop outside the batch engine"
    )
    return "\n".join(lines)


def cmd_tune(args) -> int:
    """Run ``nonholo tune``; returns the exit code."""
    import warnings

    from ..errors import ForceNotControllableWarning, NonholoError
    from ..scenarios import ScenarioError, find_scenario, load_scenario
    from ..studies.tune import TuneInterrupted, tune

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ForceNotControllableWarning)
            scenario = load_scenario(find_scenario(args.scenario), allow_code=args.allow_code)
    except (ScenarioError, NonholoError) as exc:
        _say(f"nonholo tune: error: {_one_line(exc)}")
        return 2
    options = {k: getattr(args, k) for k in ("controller", "trials", "objective", "quantile", "draws", "sampler", "seed", "storage")}
    options.update(workers=args.workers, resume=args.resume, timeout=args.timeout, constraints=tuple(args.constraint))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ForceNotControllableWarning)
            r = tune(scenario, args.out, progress=_Bar(args.quiet), **options)
    except NonholoError as exc:
        _say(f"nonholo tune: error: {_one_line(exc)}")
        return 2
    except TuneInterrupted as exc:
        _say(f"\nnonholo tune: interrupted after {exc.result.counts['trials']} trials; the study is kept: add --resume to continue it")
        return 130
    print(_summary(r))
    print(f"  wrote {len(r.files)} files to {args.out}")
    if r.best is None and r.closest is not None:
        c = r.closest
        _say(f"nonholo tune: no trial met the constraints; closest trial {c['number']} ({c['params']}) missed: {c['reason']}")
        return 1
    if r.best is None:
        _say("nonholo tune: no trial completed (every trial failed; see the reasons in trials.csv)")
        return 1
    return 0


def add_compare_tune_options(k: argparse.ArgumentParser) -> None:
    """``nonholo compare --tune N`` and the tuning options every controller shares."""
    k.add_argument("--tune", type=_positive_int, default=0, metavar="N", help="tune every controller with N trials first (docs/tuning.md)")
    k.add_argument("--objective", default=None, help="with --tune: the run metric minimised (default iae, the mean over the draws)")
    k.add_argument(
        "--quantile", type=_fraction, default=None, help="with --tune: minimise this quantile over the draws instead of the mean"
    )
    k.add_argument("--constraint", action="append", default=[], metavar="EXPR", help="with --tune: METRIC<=VALUE or METRIC>=VALUE")
    k.add_argument("--draws", type=_positive_int, default=None, help="with --tune: draws per trial (default 64; with --mismatch M: M)")
    k.add_argument("--workers", type=_positive_int, default=None, help="with --tune: processes working on each study")


#: The options only ``--tune`` reads (given without it, they would be ignored: refused instead).
TUNE_ONLY = ("objective", "quantile", "constraint", "draws", "workers")


def tune_only_given(args) -> str | None:
    """The first tuning option given to ``nonholo compare`` without ``--tune`` (None: none)."""
    for name in TUNE_ONLY:
        if getattr(args, name) not in (None, []):
            return name
    return None


def cmd_compare_tuned(args, scenario, names, out) -> int:
    """``nonholo compare SCENARIO --tune N``: the studies, then the comparison of the tuned controllers."""
    from ..errors import NonholoError
    from ..studies.compare_tune import run_compare_tuned
    from ..studies.tune import TuneInterrupted

    bar = _Bar(args.quiet)
    try:
        report = run_compare_tuned(
            scenario,
            out,
            trials=args.tune,
            controllers=names,
            objective=args.objective or "iae",
            quantile=args.quantile,
            constraints=tuple(args.constraint),
            draws=args.draws,
            mismatch=args.mismatch,
            seed=args.seed,
            workers=args.workers or 1,
            progress=lambda i, n, name: bar(i, n),
        )
    except NonholoError as exc:
        _say(f"nonholo compare: error: {_one_line(exc)}")
        return 2
    except TuneInterrupted:
        _say("\nnonholo compare: interrupted; the studies are kept in DIR/tune/<controller>/ (nonholo tune --resume continues one)")
        return 130
    print(report.summary)
    print(f"  wrote {len(report.files)} files to {report.out_dir}")
    return convergence.require(args, "compare", convergence.compare_not_converged(report.comparison.rows, report.robustness), _say)
