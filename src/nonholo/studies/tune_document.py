"""The scenario with a tuning trial's values: ``tuned.toml`` of ``nonholo tune`` (docs/tuning.md, "The output folder")."""

from __future__ import annotations

import copy

import numpy as np

__all__ = ["tuned_document"]

#: Trial parameter → scenario key (``[gains]``, ``[synthesis]``, the Kanayama laws' ``[baseline]``, the current loop's ``[drive]``).
_KEYS = {
    "k1": ("gains", "k1"),
    "T": ("synthesis", "T"),
    "objective": ("synthesis", "objective"),
    "kx": ("baseline", "kx"),
    "ky": ("baseline", "ky"),
    "ktheta": ("baseline", "ktheta"),
    "current_gain": ("drive", "current_gain"),
    "filter_time_constant": ("drive", "current_filter"),
}

#: Trial parameter prefix → (table, key) of a diagonal given as a list (``damping_2`` is ``[gains] damping[1]``).
_DIAGONALS = {"damping": ("gains", "damping"), "adaptation": ("gains", "adaptation"), "velocity": ("baseline", "velocity")}


def _set_entry(table: dict, key: str, index: int, value: float) -> None:
    """``table[key][index] = value``, a one-number key first spread to a list long enough."""
    current = np.atleast_1d(table[key])
    items = [float(x) for x in np.broadcast_to(current, (max(index + 1, current.size),))]
    items[index] = float(value)
    table[key] = items


def tuned_document(scenario, values: dict, controller: str = "paper") -> dict:
    """The resolved scenario with a trial's values: the paper law's ``[gains]``/``[synthesis]`` (K from the LMI at the
    tuned T and objective), and for another controller a ``[baseline]`` table naming it (with its Kanayama gains)."""
    doc = copy.deepcopy(scenario.resolved)
    if controller != "paper":
        from ..scenarios.build import KANAYAMA_KEYS
        from ..scenarios.schema import section

        keys = KANAYAMA_KEYS if controller != "paper-nonadaptive" else ()
        defaults = {k.name: k.default for k in section("baseline").keys if k.name in keys}
        doc["baseline"] = {"controller": controller, **defaults, **{k: v for k, v in doc.get("baseline", {}).items() if k in keys}}
    from ..controllers.tuning import block_space

    of_blocks = {p.name for p in block_space(scenario.case.blocks)}  # written into [[blocks]] below
    for name, v in values.items():
        prefix, _, i = name.rpartition("_")
        if name in of_blocks:
            continue
        if name in _KEYS:
            table, key = _KEYS[name]
            doc[table][key] = v
        elif prefix in _DIAGONALS and i.isdigit():
            table, key = _DIAGONALS[prefix]
            _set_entry(doc[table], key, int(i) - 1, v)
    if "T" in values or "objective" in values:
        doc["gains"]["K"] = "lmi"
    _tuned_blocks(doc, scenario.case.blocks, values)
    doc.pop("tune", None)
    return doc


def _tuned_blocks(doc: dict, blocks: tuple, values: dict) -> None:
    """The ``[[blocks]]`` tables (the case's last blocks, in order) with the options a trial's values changed."""
    from ..controllers.tuning import tuned_blocks
    from ..scenarios.blocks import BLOCKS_KEY, changed_options

    tables = doc.get(BLOCKS_KEY) or []
    mine = blocks[len(blocks) - len(tables) :] if tables else ()
    for table, before, after in zip(tables, mine, tuned_blocks(mine, values)):
        if after is not before:
            table.update(changed_options(before, after))
