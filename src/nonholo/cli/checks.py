"""Checks of the ``nonholo`` command line made after parsing, before anything runs: the output folder and memory.

A mistake found here is a :class:`_UsageError`: one line on stderr and exit code 2.
"""

from __future__ import annotations

import os
from pathlib import Path

#: Recording interval of ``nonholo paper`` / ``nonholo car`` (s, the default RecordOptions) and the recorded columns
#: (state z = (q, q̇, β̂) and the recorder's outputs) used to estimate their memory.
RECORD_INTERVAL = 0.01
RECORD_COLUMNS = {"paper": 32, "paper-electric": 47, "car": 45}
#: The memory a recorded sample takes while the outputs are written (CSV, figures), as a multiple of its columns.
RECORD_COPIES = 4
#: Memory one run of ``nonholo study`` needs (inputs, results, its CSV row), bytes (an upper estimate).
STUDY_BYTES_PER_RUN = 2048


class _UsageError(Exception):
    """A mistake in the command line found after parsing (one line, exit 2)."""


def _check_out(text: str) -> Path:
    """The output folder: refuse an empty name, a file, a path under a file or an unwritable place (creates the folder)."""
    if not text.strip():
        raise _UsageError("argument --out: '' is empty; give the folder to write into (created if missing)")
    out = Path(text).expanduser()
    if out.exists() and not out.is_dir():
        raise _UsageError(f"argument --out: {text!r} is an existing file; give a folder (created if missing)")
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise _UsageError(f"argument --out: {text!r} lies under the file {str(parent)!r}; give a folder that is not inside a file")
            break
    reason = _unwritable(out)
    if reason:
        raise _UsageError(f"argument --out: cannot write into {text!r} ({reason}); give a folder you can write to")
    return out


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (MemAvailable on Linux), or None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return None


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB"


def _check_record_memory(command: str, t_final: float, source: str = "argument --t-final") -> None:
    """Refuse a horizon whose recorded time series would not fit in memory; ``source`` names where t_final was given."""
    avail = available_memory()
    if avail is None:
        return
    samples = t_final / RECORD_INTERVAL + 1
    cols = RECORD_COLUMNS[command]
    need = samples * cols * 8
    if need * RECORD_COPIES > avail:
        t_max = (avail / (RECORD_COPIES * cols * 8) - 1) * RECORD_INTERVAL
        raise _UsageError(
            f"{source}: {t_final:g} s is too long: recording {samples:.3g} samples (one every {RECORD_INTERVAL:g} s) "
            f"x {cols} columns x 8 bytes = {_gb(need)}, about {_gb(need * RECORD_COPIES)} while the outputs are written, "
            f"more than the {_gb(avail)} of memory available; use {'--t-final' if source.startswith('argument') else 't_final'} <= {t_max:.3g}, or simulate in Python with "
            "nonholo.simulate(..., record=nonholo.RecordOptions(interval=...)) to record less often"
        )


def _check_study_memory(runs: int) -> None:
    avail = available_memory()
    if avail is not None and runs * STUDY_BYTES_PER_RUN > avail:
        raise _UsageError(
            f"argument --runs: {runs} runs need about {_gb(runs * STUDY_BYTES_PER_RUN)} of memory for their inputs, results "
            f"and CSV rows, more than the {_gb(avail)} available; use --runs <= {avail // STUDY_BYTES_PER_RUN}, or several "
            "studies with different --seed"
        )


def _check_out_file(text: str, out: Path) -> None:
    """A file to write (``nonholo animate --out``): refuse, before any work, a place under a file or a folder that
    cannot be written."""
    folder = out.parent
    for parent in (folder, *folder.parents):
        if parent.exists():
            if not parent.is_dir():
                raise _UsageError(f"argument --out: {text!r} lies under the file {str(parent)!r}; give a file in a folder")
            break
    reason = _unwritable(folder)
    if reason:
        raise _UsageError(
            f"argument --out: cannot write into the folder {str(folder)!r} of {text!r} ({reason}); give a file in a folder you can write to"
        )


def _unwritable(folder: Path) -> str | None:
    """Why ``folder`` (created if missing) cannot be written into, or None: a probe file is made and removed."""
    import tempfile

    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".nonholo-write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        return exc.strerror or str(exc)
    return None
