"""User controller blocks in ``nonholo compare``: ``--controllers paper,fierro-lewis,my_module:MyLaw --allow-code``.

A compared controller named ``module:Class`` is a controller block (docs/blocks.md): a
:class:`~nonholo.blocks.Block` with a kernel at the ``control`` hook, built with its default options.  It runs
on the scenario's case (its plant, reference, initial state, conditions and the paper's adaptation law and
torque split that finish every control block) with its own gains: the energy-matching rule tunes only the
built-in Kanayama-based controllers.  Importing it runs code from outside nonholo, so it needs ``allow_code``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

from ..errors import InputError
from ..scenarios.blocks import make_block
from ..scenarios.validate import ENTRY_POINT

__all__ = ["is_user_controller", "check_user_controllers", "user_controller_blocks", "user_case", "USER_TUNING"]

#: The tuning cell of a user controller's row.
USER_TUNING = "its own options (a user block: not tuned)"


def is_user_controller(name: str) -> bool:
    """Whether a compared controller's name is a Python entry point ``module:Class``."""
    return isinstance(name, str) and ":" in name


def check_user_controllers(names: Sequence[str], allow_code: bool) -> None:
    """Refuse a malformed entry point, and any entry point without ``allow_code`` (one line each time)."""
    for name in names:
        if not ENTRY_POINT.match(name):
            raise InputError(f"controller {name!r} is not module:Class; give e.g. my_laws:MyLaw (a controller block, docs/blocks.md)")
    if names and not allow_code:
        raise InputError(
            f"controller {names[0]} is a Python entry point: comparing it imports the module {names[0].split(':')[0]!r}, which "
            "runs code from outside nonholo with your permissions; allow it with --allow-code (allow_code=True), only for code you trust"
        )


def user_controller_blocks(names: Sequence[str], folders: Sequence[Path] = ()) -> dict:
    """{name: the controller block ``module:Class()``} of the user controllers among ``names`` (imported, checked)."""
    out = {}
    for name in names:
        if not is_user_controller(name):
            continue
        block = make_block(name, {}, folders)
        if "control" not in type(block).kernels:
            raise InputError(
                f"{name} has no kernel at the control hook (its hooks: {', '.join(type(block).kernels) or 'none'}); a compared "
                "controller is a controller block: kernels = {'control': ...} (docs/blocks.md)"
            )
        out[name] = block
    return out


def user_case(case, block):
    """``case`` driven by the controller block ``block`` (in place of the paper's law)."""
    return dataclasses.replace(case, blocks=(*case.blocks, block))
