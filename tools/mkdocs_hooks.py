"""mkdocs hooks of the docs site (mkdocs.yml): the README as the home page and one API reference page per public package.

* the home page (``index.html``) is README.md, with its links into ``docs/`` made relative to the site
  (``docs/x.md`` → ``x.md``); any other relative link of the README is left as written, so
  ``mkdocs build --strict`` fails on it (naming README.md) unless it resolves in the site.
* ``reference/<name>.md`` is a mkdocstrings page (``::: nonholo.<name>``) for every public part of the package:
  each subpackage and top-level module of ``src/nonholo`` that declares ``__all__``; ``reference/index.md`` is the
  top-level ``nonholo`` API. A new package appears in the site without editing mkdocs.yml.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "nonholo"
_DOCS_LINK = re.compile(r"(\]\(\s*<?)docs/")
_DECLARES_ALL = re.compile(r"^__all__\s*[:=]", flags=re.M)


def readme_page(text: str) -> str:
    """The README's Markdown as the site's home page: links ``docs/x`` become ``x`` (the site's root is docs/)."""
    return _DOCS_LINK.sub(r"\1", text)


def public_parts(package: Path = PACKAGE) -> list[str]:
    """Names of the subpackages and modules of ``package`` that declare ``__all__`` (sorted; no private ones)."""
    names = []
    for path in sorted(package.iterdir()):
        source = path / "__init__.py" if path.is_dir() else path
        if path.name.startswith("_") or source.suffix != ".py" or not source.is_file():
            continue
        if _DECLARES_ALL.search(source.read_text(encoding="utf-8")):
            names.append(path.stem)
    return names


def reference_page(name: str | None) -> str:
    """The Markdown of the reference page of ``nonholo.<name>`` (the top-level API when ``name`` is None)."""
    if name is None:
        names = "\n".join(f"- [`nonholo.{n}`][nonholo.{n}]" for n in top_level_names() if not n.startswith("_"))
        parts = "\n".join(f"- [`nonholo.{part}`]({part}.md)" for part in public_parts())
        return (
            "# API reference\n\n::: nonholo\n    options:\n      show_root_heading: false\n      members: false\n\n"
            f"## The names of `import nonholo`\n\nEach is documented in the package that defines it.\n\n{names}\n\n"
            f"## The packages\n\n{parts}\n"
        )
    page = f"---\ntitle: nonholo.{name}\n---\n\n::: nonholo.{name}\n"
    parts = lazy_parts(name)
    if parts:  # the package's names are loaded on first use: document the modules that define them
        page += "    options:\n      members: false\n\n"
        page += "".join(f"::: nonholo.{name}.{part}\n    options:\n      heading_level: 2\n\n" for part in parts)
    return page


def _static_all(source: Path) -> list[str] | None:
    """``__all__`` of a module read from its source when it is a literal list or tuple of strings, else None."""
    tree = ast.parse(source.read_text(encoding="utf-8"))
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) else []
        if any(getattr(t, "id", None) == "__all__" for t in targets):
            try:
                return list(ast.literal_eval(node.value))
            except ValueError:
                return None
    return None


def lazy_parts(name: str, package: Path = PACKAGE) -> list[str]:
    """The public modules of the subpackage ``name`` when its ``__all__`` is not a literal (names loaded lazily), else []."""
    init = package / name / "__init__.py"
    if not init.is_file() or _static_all(init) is not None:
        return []
    return public_parts(package / name)


def top_level_names(package: Path = PACKAGE) -> list[str]:
    """The names of ``nonholo.__all__``, read from the source (importing nonholo is not needed to build the site)."""
    return _static_all(package / "__init__.py") or []


def on_files(files, config):
    """Add the home page and the reference pages to the site's files (mkdocs event)."""
    # named README.md in the site too (mkdocs makes it the home page, index.html): messages name the file to fix
    files.append(File.generated(config, "README.md", content=readme_page((ROOT / "README.md").read_text(encoding="utf-8"))))
    files.append(File.generated(config, "reference/index.md", content=reference_page(None)))
    for part in public_parts():
        files.append(File.generated(config, f"reference/{part}.md", content=reference_page(part)))
    return files
