"""The scenarios shipped with nonholo (``scenarios/`` of the repository, installed inside the package)."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

from .validate import Problem, ScenarioError

__all__ = ["SHIPPED_FOLDER", "shipped_folder", "shipped_scenarios", "find_scenario", "describe_shipped"]

#: The package folder that holds the installed copies (a test checks that they equal the repository's scenarios/).
SHIPPED_FOLDER = "shipped"


def shipped_folder() -> Path:
    """The folder of the installed scenario files."""
    return Path(str(resources.files(__package__).joinpath(SHIPPED_FOLDER)))


def shipped_scenarios() -> dict[str, Path]:
    """{name: file} of the shipped scenarios, sorted by name."""
    return {p.stem: p for p in sorted(shipped_folder().glob("*.toml"), key=lambda p: p.stem)}  # by name: realistic < realistic-adaptive


def describe_shipped() -> dict[str, str]:
    """{name: description} of the shipped scenarios (their ``description`` key)."""
    out = {}
    for name, path in shipped_scenarios().items():
        try:
            out[name] = str(tomllib.loads(path.read_text(encoding="utf-8")).get("description", ""))
        except (OSError, tomllib.TOMLDecodeError) as exc:
            out[name] = f"(unreadable: {exc})"
    return out


def find_scenario(text: str) -> Path:
    """The scenario file ``text`` names: an existing file, or the name of a shipped scenario (``paper``, ``paper.toml``)."""
    path = Path(text).expanduser()
    if path.is_file():
        return path
    shipped = shipped_scenarios()
    stem = text[:-5] if text.endswith(".toml") else text
    if stem in shipped and "/" not in text and "\\" not in text:
        return shipped[stem]
    what = "is a folder" if path.is_dir() else "is neither a file nor a shipped scenario"
    raise ScenarioError(text, [Problem(text, "", None, f"{what}; give a TOML file or one of the shipped scenarios: {', '.join(shipped)}")])
