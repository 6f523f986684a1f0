"""Where and how a result was made: the command line and the nonholo source's git commit (for provenance)."""

from __future__ import annotations

import functools
import shlex
import subprocess
import sys
from pathlib import Path

__all__ = ["command_line", "source_commit", "run_context"]


def command_line() -> str:
    """The command that runs this process, shell-quoted (``nonholo paper --t-final 5 …``; the script's name, not its path)."""
    argv = list(sys.argv) or [sys.executable]
    head = Path(argv[0]).name or argv[0]
    if head == "-c":
        return "python -c …"
    if head in ("__main__.py", "-m"):
        head = "python -m nonholo" if "nonholo" in argv[0] else f"python {argv[0]}"
        return " ".join([head, *map(shlex.quote, argv[1:])])
    return shlex.join([head, *argv[1:]])


@functools.lru_cache(maxsize=1)
def source_commit() -> dict | None:
    """``{"commit": sha, "dirty": bool}`` of the git work tree holding nonholo's source, None outside one (or without git)."""
    here = Path(__file__).resolve().parents[1]  # the nonholo package

    def git(*args: str) -> str:
        done = subprocess.run(["git", "-C", str(here), *args], capture_output=True, text=True, timeout=5, check=True)
        return done.stdout.strip()

    try:
        git("ls-files", "--error-unmatch", "version.py")  # the package is tracked there (not a venv inside another repo)
        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no", "--", "."))
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "dirty": dirty}


def run_context() -> dict:
    """``{"command_line": ..., "git": {...} or None}``: the provenance entries of the running process."""
    return {"command_line": command_line(), "git": source_commit()}
