"""The sweep commands of the ``nonholo`` command line: ``sweep`` and ``study`` (local or on a Dask cluster)."""

from __future__ import annotations

from pathlib import Path

from . import convergence
from .checks import _check_out, _check_study_memory, _UsageError
from .options import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_USAGE
from .progress import _Progress, _say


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
