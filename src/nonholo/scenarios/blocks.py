"""Blocks named in a scenario file by a Python entry point (docs/blocks.md, "Blocks in scenario files").

A scenario lists its own blocks as an array of tables::

    [[blocks]]
    entry_point = "custom_block:TorqueBias"   # module:Class, the module searched in the scenario's folder first
    bias = 0.05                               # the block's options (its dataclass fields), N·m

Using such a file imports that module, which runs code from outside nonholo: it is refused unless code is
allowed (``--allow-code``, ``load_scenario(path, allow_code=True)``).  :func:`import_block` is also what
``nonholo compare --controllers …,module:Class`` uses for a user controller block.
"""

from __future__ import annotations

import dataclasses
import importlib
import sys
from collections.abc import Sequence
from pathlib import Path

from ..blocks import Block
from ..errors import InputError
from .validate import ENTRY_POINT, Problem, toml_value

__all__ = [
    "BLOCKS_KEY",
    "BlockEntryError",
    "import_block",
    "make_block",
    "check_blocks",
    "scenario_blocks",
    "resolved_blocks",
    "changed_options",
]

#: The top-level key of a scenario's blocks (an array of tables).
BLOCKS_KEY = "blocks"


class BlockEntryError(InputError):
    """A block's entry point ``module:Class`` cannot be used: the message says why and what to give instead."""


def _import(module_name: str, folders: Sequence[Path]):
    added = [str(f) for f in folders if str(f) not in sys.path]
    sys.path[:0] = added
    try:
        return importlib.import_module(module_name)
    finally:
        for f in added:
            sys.path.remove(f)


def import_block(name: str, folders: Sequence[Path] = ()) -> type:
    """The :class:`~nonholo.blocks.Block` subclass named ``module:Class`` (the module searched in ``folders``, then sys.path).

    Raises
    ------
    BlockEntryError
        Not ``module:Class``, a module that cannot be imported (with the reason), no such class in it, or a class
        that is not a Block subclass.
    """
    if not isinstance(name, str) or not ENTRY_POINT.match(name):
        raise BlockEntryError(f"{name!r} is not a Python entry point; give module:Class, e.g. my_blocks:TorqueBias")
    module_name, cls_name = name.split(":")
    where = ", ".join(str(Path(f).resolve()) for f in folders)
    try:
        module = _import(module_name, folders)
    except Exception as exc:  # any failure of foreign code is reported in one line, never a traceback
        searched = f"searched {where}, then sys.path" if where else "searched sys.path"
        raise BlockEntryError(f"{name}: cannot import the module {module_name!r} ({type(exc).__name__}: {exc}; {searched})") from None
    cls = getattr(module, cls_name, None)
    if cls is None:
        found = sorted(n for n, v in vars(module).items() if isinstance(v, type) and issubclass(v, Block) and v is not Block)
        hint = f"its Block classes: {', '.join(found)}" if found else "it defines no Block class"
        raise BlockEntryError(f"{name}: the module {module_name!r} ({getattr(module, '__file__', '?')}) has no {cls_name!r}; {hint}")
    if not (isinstance(cls, type) and issubclass(cls, Block)) or cls is Block:
        what = f"a {type(cls).__name__}" if not isinstance(cls, type) else f"the class {cls.__name__}"
        raise BlockEntryError(
            f"{name} is {what}, not a block; give a subclass of nonholo.blocks.Block written as a frozen dataclass (docs/blocks.md)"
        )
    return cls


def _option(v):
    return tuple(_option(x) for x in v) if isinstance(v, list) else v


def make_block(name: str, options: dict, folders: Sequence[Path] = ()) -> Block:
    """``module:Class(**options)`` (TOML arrays become tuples); :class:`BlockEntryError` naming a bad option."""
    cls = import_block(name, folders)
    fields = [f.name for f in dataclasses.fields(cls)] if dataclasses.is_dataclass(cls) else []
    unknown = [k for k in options if k not in fields]
    if unknown:
        valid = ", ".join(fields) or "none"
        raise BlockEntryError(f"{name}: {', '.join(map(repr, unknown))} is not an option of {cls.__name__}; its options: {valid}")
    try:
        return cls(**{k: _option(v) for k, v in options.items()})
    except Exception as exc:
        raise BlockEntryError(f"{name}: building {cls.__name__} from its options failed: {type(exc).__name__}: {exc}") from None


def _refusal(name: str) -> str:
    module = name.split(":")[0] if isinstance(name, str) else "?"
    return (
        f"a block from a Python entry point: using this scenario imports the module {module!r}, which runs code from outside "
        "nonholo with your permissions; it is refused unless you allow code (--allow-code, or load_scenario(path, "
        "allow_code=True)) — allow it only for a file you trust"
    )


def check_blocks(value, file: str) -> list[Problem]:
    """What the schema can tell of ``blocks``: an array of tables, each with an ``entry_point = "module:Class"``."""
    if not isinstance(value, list):
        return [
            Problem(file, BLOCKS_KEY, toml_value(value), 'expected an array of tables [[blocks]], each with entry_point = "module:Class"')
        ]
    out = []
    for i, item in enumerate(value):
        path = f"{BLOCKS_KEY}[{i}]"
        if not isinstance(item, dict):
            out.append(Problem(file, path, toml_value(item), 'expected a table with entry_point = "module:Class" and the block\'s options'))
        elif "entry_point" not in item:
            out.append(
                Problem(file, f"{path}.entry_point", None, 'missing; name the block\'s class, e.g. entry_point = "my_blocks:TorqueBias"')
            )
        elif not (isinstance(item["entry_point"], str) and ENTRY_POINT.match(item["entry_point"])):
            out.append(Problem(file, f"{path}.entry_point", toml_value(item["entry_point"]), "not module:Class; e.g. my_blocks:TorqueBias"))
    return out


def scenario_blocks(value, folder: Path, file: str, allow_code: bool, run: bool = True) -> tuple[tuple[Block, ...], list[Problem]]:
    """(the blocks, problems) of a checked ``blocks`` array; code runs only when ``allow_code`` and ``run``."""
    if value is None:
        return (), []
    problems = check_blocks(value, file)
    if problems:
        return (), problems
    if not allow_code:
        return (), [
            Problem(file, f"{BLOCKS_KEY}[{i}].entry_point", toml_value(b["entry_point"]), _refusal(b["entry_point"]))
            for i, b in enumerate(value)
        ]
    if not run:
        return (), []
    blocks, problems = [], []
    for i, item in enumerate(value):
        options = {k: v for k, v in item.items() if k != "entry_point"}
        try:
            blocks.append(make_block(item["entry_point"], options, [folder]))
        except BlockEntryError as exc:
            problems.append(Problem(file, f"{BLOCKS_KEY}[{i}]", toml_value(item["entry_point"]), str(exc)))
    return tuple(blocks), problems


def resolved_blocks(value) -> list[dict]:
    """The ``blocks`` array as the resolved scenario holds it (a copy, entry point first)."""
    return [{"entry_point": b["entry_point"], **{k: v for k, v in b.items() if k != "entry_point"}} for b in value or ()]


def _toml_option(v):
    """A block option as TOML holds it: a dataclass as a table, a tuple or array as a list, numpy scalars as numbers."""
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return {f.name: _toml_option(getattr(v, f.name)) for f in dataclasses.fields(v)}
    if isinstance(v, (tuple, list)) or (hasattr(v, "tolist") and getattr(v, "ndim", 0) > 0):
        return [_toml_option(x) for x in list(v)]
    return v.item() if hasattr(v, "item") else v


def changed_options(before: Block, after: Block) -> dict:
    """The options of ``after`` that differ from ``before``'s, as a ``[[blocks]]`` table gives them (``nonholo tune``'s
    tuned.toml); a block that takes a dataclass option from TOML must accept it as a table (a dict)."""
    out = {}
    for f in dataclasses.fields(after):
        if f.name in (getattr(after, "kernels", {}) or {}) or not f.init:
            continue
        a = getattr(after, f.name)
        if _toml_option(a) != _toml_option(getattr(before, f.name)):
            out[f.name] = _toml_option(a)
    return out
