"""What a block owns beyond its parameters: states in z, real-time state and record columns (docs/blocks.md).

A block declares, for the sizes of a case,

* :meth:`~nonholo.blocks.Block.states` — slices of the continuous state z, local name → :class:`State` (initial
  values, units, labels); its kernel at the ``derive`` hook writes their derivative at ``dz[k.Z_<name> + i]``;
* :meth:`~nonholo.blocks.Block.realtime_states` — slices of the real-time state (a digital controller's filter
  states, held rates), local name → :class:`State`; its kernel at the ``update`` hook keeps them at
  ``state[k.S_<name> + i]``;
* :meth:`~nonholo.blocks.Block.records` — record columns, local name → :class:`Record` (size, units, labels),
  filled by its kernel at the ``record`` hook at ``row[k.W_<name> + i]``;
* :meth:`~nonholo.blocks.Block.workspace` — named scratch, local name → size, at ``ws[k.X_<name> + i]`` in one
  evaluation of the loop (its ``adapt`` and ``derive`` kernels share it).

Every local name of a block (parameters, states, real-time states, records, workspaces) is one namespace: ``k.L_<name>``
is the length of each.  The offsets are derived from the list of blocks by :func:`block_offsets`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["State", "Record", "state_problems", "record_problems", "workspace_problems", "block_offsets"]


@dataclass(frozen=True)
class State:
    """A slice of state a block owns (of z, or of the real-time state).

    Attributes
    ----------
    initial : array_like
        Its initial values: a non-empty 1-D vector of finite numbers (its length is the slice's).
    unit : str or tuple of str
        The unit of every component, or one per component.
    labels : tuple of str
        One label per component for the records (default ``<name>[i]``, or ``<name>`` for one component).
    """

    initial: object
    unit: object = ""
    labels: tuple = ()


@dataclass(frozen=True)
class Record:
    """Record columns a block fills at the ``record`` hook.

    Attributes
    ----------
    size : int
        The number of columns (≥ 1).
    unit : str or tuple of str
        The unit of every column, or one per column.
    labels : tuple of str
        One label per column (default ``<name>[i]``, or ``<name>`` for one column).
    """

    size: int
    unit: object = ""
    labels: tuple = ()


def _names(what: str, size: int, unit, labels, problems: list) -> tuple[tuple, tuple] | None:
    units = (unit,) * size if isinstance(unit, str) else tuple(unit) if isinstance(unit, (tuple, list)) else None
    if units is None or len(units) != size or not all(isinstance(u, str) for u in units):
        problems.append(f"{what}: unit={unit!r} must be a string or {size} strings (one per component)")
        return None
    labels = tuple(labels) if isinstance(labels, (tuple, list)) else None
    if labels is None or (labels and (len(labels) != size or not all(isinstance(s, str) and s for s in labels))):
        problems.append(f"{what}: labels must be () or {size} non-empty strings (one per component)")
        return None
    return units, labels


def state_problems(block_name: str, kind: str, name, decl, problems: list) -> dict | None:
    """The normalized declaration of one state (``initial``, ``units``, ``labels``), or None with its problems."""
    what = f"block {block_name!r}: {kind} {name!r}"
    if not (isinstance(name, str) and name.isidentifier()):
        problems.append(f"block {block_name!r}: {kind} name {name!r} must be an identifier")
        return None
    if not isinstance(decl, State):
        problems.append(
            f"{what} is {type(decl).__name__}, not a nonholo.blocks.State: declare it with its initial values, "
            f"State(initial=[...], unit=...)"
        )
        return None
    try:
        v = np.asarray(decl.initial, dtype=float)
    except (TypeError, ValueError):
        v = None
    if v is None or decl.initial is None or v.ndim != 1 or v.size == 0 or not np.isfinite(v).all():
        problems.append(
            f"{what} has no valid initial values (initial={decl.initial!r}): give State(initial=...) a non-empty 1-D "
            "vector of finite numbers, one per component"
        )
        return None
    named = _names(what, v.size, decl.unit, decl.labels, problems)
    if named is None:
        return None
    labels = named[1] or _default_labels(name, v.size)
    return {"initial": np.ascontiguousarray(v), "units": named[0], "labels": labels}


def record_problems(block_name: str, name, decl, problems: list) -> dict | None:
    """The normalized declaration of one record (``size``, ``units``, ``labels``), or None with its problems."""
    what = f"block {block_name!r}: record {name!r}"
    if not (isinstance(name, str) and name.isidentifier()):
        problems.append(f"block {block_name!r}: record name {name!r} must be an identifier")
        return None
    size = getattr(decl, "size", None)
    if not isinstance(decl, Record) or isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 1:
        problems.append(f"{what} must be a nonholo.blocks.Record(size=…, unit=…) with size ≥ 1, got {decl!r}")
        return None
    named = _names(what, int(size), decl.unit, decl.labels, problems)
    if named is None:
        return None
    return {"size": int(size), "units": named[0], "labels": named[1] or _default_labels(name, int(size))}


def workspace_problems(block_name: str, name, size, problems: list) -> int | None:
    """The size of one named workspace (an int ≥ 1), or None with its problem."""
    if not (isinstance(name, str) and name.isidentifier()) or isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 1:
        problems.append(f"block {block_name!r}: workspace {name!r} must be named by an identifier with a size ≥ 1 (an int), got {size!r}")
        return None
    return int(size)


def _default_labels(name: str, size: int) -> tuple:
    return (name,) if size == 1 else tuple(f"{name}[{i}]" for i in range(size))


def block_offsets(blocks, nz: int, nstate: int) -> dict:
    """The binding's names of the blocks' states, after the ``nz`` states of z and the ``nstate`` of the real-time
    state the loop has without them: ``<block>__Z_<name>``, ``<block>__S_<name>`` and their lengths
    ``<block>__L_<name>``, the first block state ``Z_BLK`` (``S_BLK``), their count ``NZB`` (``NSB``) and the totals
    ``NZ``, ``NSTATE``; the workspaces' offsets ``<block>__X_<name>`` and their total ``NWS`` (at least 1)."""
    c = {"Z_BLK": nz, "S_BLK": nstate}
    nws = 0
    for b in blocks:
        for name, size in b.workspace:
            c[f"{b.name}__X_{name}"] = nws
            c[f"{b.name}__L_{name}"] = int(size)
            nws += int(size)
    c["NWS"] = max(1, nws)
    for b in blocks:
        for name, size in b.states:
            c[f"{b.name}__Z_{name}"] = nz
            c[f"{b.name}__L_{name}"] = int(size)
            nz += int(size)
        for name, size in b.realtime_states:
            c[f"{b.name}__S_{name}"] = nstate
            c[f"{b.name}__L_{name}"] = int(size)
            nstate += int(size)
    c.update(NZ=nz, NSTATE=nstate, NZB=nz - c["Z_BLK"], NSB=nstate - c["S_BLK"])
    return c
