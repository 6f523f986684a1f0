"""Before a sweep writes: is its folder a sweep of this scenario, and do its tables fit on the disk?

``nonholo sweep --resume`` on a folder without a sweep manifest (a ``nonholo paper`` folder, say) would overwrite
its report.html, result.npz and summary.txt; and ``--samples 1000000000000`` would start writing hundreds of
terabytes. Both are refused before any run, with the reason and the figure.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from ..errors import InputError

__all__ = ["check_not_other_folder", "estimated_output_bytes", "check_output_size", "BYTES_PER_VALUE"]

#: Bytes one value of a run's row takes in (a parquet part, the merged runs.parquet, runs.csv); a string column
#: (status, verdict, message, impossible_estimates) as its mean length in the CSV. Measured on a 400-run sweep: 635 B/run
#: written, 832 B/run estimated.
BYTES_PER_VALUE = {"parquet": 5, "csv": 18, "text": 60}


def check_not_other_folder(out: Path, manifest_name: str, resume: bool) -> None:
    """Refuse ``--resume`` on a non-empty folder that holds no sweep manifest: it is not a sweep, resuming would overwrite it."""
    if not resume or not out.is_dir() or (out / manifest_name).is_file():
        return
    if any(out.iterdir()):
        raise InputError(
            f"{out} is not a sweep folder (it has no {manifest_name}) but is not empty: --resume continues an interrupted sweep "
            "of the same scenario and would overwrite these files; give that sweep's folder, or a new --out without --resume"
        )


def estimated_output_bytes(n_runs: int, columns) -> int:
    """Bytes a sweep of ``n_runs`` writes at its peak: the parquet parts, the merged runs.parquet and runs.csv."""
    numbers = sum(1 for c in columns if c.type != "string")
    texts = len(columns) - numbers
    per_run = 2 * BYTES_PER_VALUE["parquet"] * numbers + BYTES_PER_VALUE["csv"] * numbers + (2 * 4 + BYTES_PER_VALUE["text"]) * texts
    return int(n_runs) * per_run


def _size(n: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


def check_output_size(out: Path, n_runs: int, columns) -> None:
    """Refuse a sweep whose tables would not fit in the free space of ``out``'s file system, with both figures."""
    need = estimated_output_bytes(n_runs, columns)
    where = out
    while not where.exists() and where != where.parent:
        where = where.parent
    free = shutil.disk_usage(where).free
    if need > free:
        raise InputError(
            f"the sweep's {n_runs:,} runs would write about {_size(need)} (runs.parquet, its parts and runs.csv) but only "
            f"{_size(free)} are free on {where}; lower --samples (or the grid), or give an --out on a larger disk"
        )
