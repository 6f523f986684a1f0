"""A griffe extension of the docs site (mkdocs.yml): Sphinx roles in the docstrings become links where they can.

The docstrings name other objects the Sphinx way, ``:func:`simulate```, ``:class:`~nonholo.results.SimulationResult```;
mkdocstrings would print those roles as they are. This extension rewrites each into an *optional* cross-reference
(mkdocs-autorefs' ``<autoref optional>``): a link when the target is documented in the site, plain code otherwise
(a private helper, a name of another library), never a broken link. A name without a dot is looked up in the
docstring's own module first. ``~`` shows only the last part of the name, as in Sphinx.
"""

from __future__ import annotations

import html
import re

import griffe

_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|data|attr|exc|obj|const):`([^`]+)`")


def _module_path(obj) -> str:
    while obj is not None and not obj.is_module:
        obj = obj.parent
    return obj.path if obj is not None else ""


def rewrite_roles(text: str, module: str = "", members=()) -> str:
    """``text`` with every Sphinx role made an optional autoref (``members``: names defined in ``module``)."""

    def replace(match: re.Match) -> str:
        target = match.group(1).strip()
        title = target
        if "<" in target and target.endswith(">"):  # :func:`title <target>`
            title, target = (part.strip() for part in target[:-1].split("<", 1))
        short = target.startswith("~")
        target = target.lstrip("~").lstrip(".").rstrip("()")
        if title.lstrip("~") == match.group(1).strip().lstrip("~"):
            title = target.rsplit(".", 1)[-1] if short else target
        if "." not in target and target.split(".", 1)[0] in members:
            target = f"{module}.{target}"
        return f'<autoref identifier="{html.escape(target)}" optional><code>{html.escape(title)}</code></autoref>'

    return _ROLE.sub(replace, text)


class SphinxRoles(griffe.Extension):
    """Rewrite the Sphinx roles of every docstring when griffe has loaded a package."""

    def on_package(self, *, pkg, **kwargs) -> None:
        self._walk(pkg)

    def _walk(self, obj) -> None:
        if obj.is_alias:
            return
        if obj.docstring is not None and ":`" in obj.docstring.value:
            module = _module_path(obj)
            members = obj.module.members if obj.module is not None else {}
            obj.docstring.value = rewrite_roles(obj.docstring.value, module, members)
        for member in list(obj.members.values()):
            self._walk(member)
