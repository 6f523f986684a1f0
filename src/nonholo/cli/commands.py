"""The commands of the ``nonholo`` command line that run one case or one comparison and write a folder.

``paper``, ``car``, ``run``, ``compare``, ``animate``, and the lists ``scenarios`` and ``models``: each takes the
parsed arguments and returns the exit code (2 bad input, 1 a failed run, 130 Ctrl-C, 3 not converged).
"""

from __future__ import annotations

import time
from pathlib import Path

from ..cases import BUILTIN_MODELS
from . import convergence
from .checks import _check_out, _check_out_file, _check_record_memory, _UsageError
from .options import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_USAGE
from .progress import _Progress, _say
from .tune import cmd_compare_tuned, tune_only_given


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
    from ..studies.compare_blocks import user_controller_blocks

    try:
        names = parse_controllers(args.controllers, allow_code=args.allow_code)
        if args.tune and any(":" in n for n in names):
            raise NonholoError("--tune tunes the built-in controllers; compare a user controller block (module:Class) without --tune")
        given = None if args.tune else tune_only_given(args)
        if given is not None:
            flag = f"--{given}"
            raise NonholoError(f"{flag} sets the tuning of --tune N, which this command does not run; add --tune N, or drop {flag}")
        overrides = {"simulation.t_final": args.t_final} if hasattr(args, "t_final") else None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ForceNotControllableWarning)
            scenario = load_scenario(find_scenario(args.scenario), allow_code=args.allow_code, overrides=overrides)
        user_controller_blocks(
            names, [Path.cwd(), *([Path(scenario.file).parent] if scenario.file else [])]
        )  # a bad module:Class refused before any run
    except (ScenarioError, NonholoError) as exc:
        raise _UsageError(str(exc)) from None
    out = _check_out(args.out)
    if args.tune:
        return cmd_compare_tuned(args, scenario, names, out)
    progress = _Progress("comparing", quiet=args.quiet)
    try:
        report = run_compare(
            scenario,
            out,
            controllers=names,
            mismatch=args.mismatch,
            seed=args.seed,
            progress=lambda i, n, name: progress.runs(i, n),
            allow_code=args.allow_code,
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
