"""The ``nonholo`` command line.

Mistakes in the options are reported before anything runs, as one line on
stderr with exit code 2 (never a traceback); a run that fails exits 1; Ctrl-C
stops a command within about a second, keeps what has finished, prints one
line and exits 130; with ``--require-convergence`` a run that completed but did
not converge exits 3 (:mod:`nonholo.cli.convergence`).

The modules: :mod:`.options` (option types), :mod:`.parser` (:func:`build_parser`), :mod:`.checks` (the output
folder and memory, after parsing), :mod:`.progress` (stderr), :mod:`.commands` (one case, a comparison, animate),
:mod:`.sweeps` (sweep, study), :mod:`.tune` (tune), :mod:`.export` (export-c); this module dispatches.
"""

from __future__ import annotations

import os
import sys

from ..cases import BUILTIN_MODELS
from .checks import (  # noqa: F401 - kept importable from here
    RECORD_COLUMNS,
    RECORD_COPIES,
    RECORD_INTERVAL,
    STUDY_BYTES_PER_RUN,
    _UsageError,
    available_memory,
)
from .commands import _cmd_animate, _cmd_car, _cmd_compare, _cmd_models, _cmd_paper, _cmd_run, _cmd_scenarios
from .export import cmd_export_c
from .options import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_USAGE, _join_negative_values
from .parser import build_parser
from .progress import _announce_compiling, _Progress, _say  # noqa: F401 - _Progress kept importable from here
from .sweeps import _cmd_study, _cmd_sweep
from .tune import cmd_tune

__all__ = ["main", "build_parser", "BUILTIN_MODELS", "EXIT_USAGE", "EXIT_FAILED", "EXIT_INTERRUPTED"]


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
            "export-c": cmd_export_c,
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
