"""``nonholo export-c SCENARIO --out DIR [--precision double|float] [--prefix nh]``: the controller as C99 (docs/export_c.md).

Exit codes: 0 written, 2 bad input or a controller that cannot be exported (one line naming what and why).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .checks import _check_out, _UsageError

__all__ = ["add_export_parser", "cmd_export_c"]


def add_export_parser(command) -> argparse.ArgumentParser:
    """Declare ``nonholo export-c`` with ``command(name, help)`` (main's sub-command factory)."""
    e = command("export-c", "write a scenario's controller as dependency-free C99: header, source and README (docs/export_c.md)")
    e.add_argument("scenario", metavar="SCENARIO", help="a scenario file, or the name of a shipped scenario (nonholo scenarios)")
    e.add_argument("--out", required=True, default=argparse.SUPPRESS, help="output folder (created; must not be a file)")
    e.add_argument("--precision", choices=["double", "float"], default="double", help="the C type of every real")
    e.add_argument("--prefix", default="nh", help="prefix of the API's names: nh_update, NH_NQ, …")
    e.add_argument(
        "--allow-code", action="store_true", help="allow a scenario whose model or blocks are Python entry points (imports that code)"
    )
    return e


def cmd_export_c(args) -> int:
    """Load the scenario, export its controller (with the scenario's torque and rate limits), print what was written."""
    import warnings

    from ..errors import ForceNotControllableWarning, InputError
    from ..export.api import check_options, export_case
    from ..scenarios import ScenarioError, find_scenario, load_scenario

    try:
        check_options(args.precision, args.prefix)  # the API's own check: one rule for both
    except InputError as exc:
        raise _UsageError(f"argument --prefix: {exc}") from None
    try:
        path = find_scenario(args.scenario)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ForceNotControllableWarning)
            scenario = load_scenario(path, allow_code=args.allow_code)
    except ScenarioError as exc:
        raise _UsageError(str(exc)) from None
    made = not Path(args.out).expanduser().exists()
    out = _check_out(args.out)
    try:
        done = export_case(scenario.case, out, precision=args.precision, prefix=args.prefix, name=scenario.name)
    except InputError as exc:  # ExportError among them: a stage or a kernel the C export cannot translate
        if made and out.is_dir() and not any(out.iterdir()):
            out.rmdir()  # a refused export leaves no folder it created
        raise _UsageError(f"{scenario.name}: {exc}") from None
    print(f"wrote {done.header}, {done.source} and {done.readme}")
    print(
        f"precision {done.precision}, prefix {done.prefix}: state {done.state_bytes} bytes, stack about {done.stack_bytes} bytes (an estimate; README.md: how to measure)"
    )
    return 0
