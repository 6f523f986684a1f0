"""Layering rules of the package, checked statically by walking every module's imports with ``ast``.

Nothing here imports ``nonholo``: the source files are parsed, so the rules can be checked even
when the package does not import.  Module-level and function-level imports count alike; relative
imports are resolved to absolute module names; ``from pkg import name`` is an import of the
submodule ``pkg.name`` when such a module exists, otherwise an import of ``pkg`` (its ``__init__``).

A *node* is a first-level subpackage (``nonholo.models``, ``nonholo.compiled``, …) or a top-level
module (``nonholo.errors``, ``nonholo.codegen``, …); the root ``nonholo/__init__`` is the public
facade, which imports everything, and is its own node ``nonholo``.

Rules (one test each):

(a) no import cycle between nodes (imports of the root facade are left out of this graph: they
    are rule (b));
(b) no upward import: no module other than the root ``__init__`` and ``__main__`` imports the root
    package itself (``import nonholo``, ``from nonholo import X`` / ``from .. import X`` with X not
    a submodule; ``from .. import codegen`` is fine, it names the module ``nonholo.codegen``), and
    no module imports the ``__init__`` of a package it is inside of when that ``__init__``
    imports the module back (directly or transitively);
(d) an explicit layer order (:data:`LAYERS`): a node imports only nodes of lower layers, and every node
    has a layer (a new subpackage or top-level module is placed in it by hand, on purpose);
(e) no import cycle between the modules *inside* one node either (except the lazy ones of
    :data:`ALLOWED_MODULE_CYCLES`, each with its reason);
(c) no reading of another package's internals: no private name (``_x``, not dunder) or private
    module imported from a different node; no ``mod._x`` on a module bound by an import, when
    that module belongs to a different node; no ``getattr(obj, "_x"[, default])`` or
    ``hasattr(obj, "_x")`` with a literal private name anywhere (except on ``self`` / ``cls``).

``test_checker_detects_every_offence`` runs the same checker on a synthetic tree holding one of
each offence (and the allowed look-alikes), so the checker cannot pass by seeing nothing.
"""

from __future__ import annotations

import ast
import textwrap
from collections import defaultdict, deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PACKAGE = "nonholo"


def is_private(name: str) -> bool:
    """``_x`` and ``__x`` are private; ``__x__`` (``__version__``, ``__file__``) is not."""
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__") and len(name) > 4)


@dataclass(frozen=True)
class ImportSite:
    """One imported name: ``importer`` imports module ``target`` (and ``name`` from it, if not a submodule)."""

    importer: str
    path: str
    line: int
    target: str
    name: str | None
    statement: str

    def where(self) -> str:
        return f"{self.path}:{self.line}"


@dataclass(frozen=True)
class Offence:
    path: str | None
    line: int | None
    message: str

    def __str__(self) -> str:
        if self.path is None:
            return self.message
        return f"{self.path}:{self.line}: {self.message}"


class PackageIndex:
    """The modules of one package under ``src_dir``, their syntax trees and their import sites."""

    def __init__(self, src_dir: Path, package: str) -> None:
        self.src_dir = src_dir
        self.package = package
        self.modules: dict[str, Path] = {}
        self.packages: set[str] = set()
        for path in sorted((src_dir / package).rglob("*.py")):
            parts = list(path.relative_to(src_dir).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
                self.packages.add(".".join(parts))
            self.modules[".".join(parts)] = path
        if package not in self.packages:
            raise FileNotFoundError(f"no package {package!r} under {src_dir}")
        self.trees = {m: ast.parse(p.read_text(encoding="utf-8"), filename=str(p)) for m, p in self.modules.items()}
        self.sites = [site for m in self.modules for site in self._import_sites(m)]

    # -- naming -----------------------------------------------------------------------------------
    def relpath(self, module: str) -> str:
        path = self.modules[module]
        try:
            return path.relative_to(self.src_dir.parent).as_posix()
        except ValueError:  # pragma: no cover - src_dir at a file-system root
            return path.as_posix()

    def is_internal(self, module: str) -> bool:
        return module == self.package or module.startswith(self.package + ".")

    def node(self, module: str) -> str:
        """``nonholo.compiled.core`` → ``nonholo.compiled``; ``nonholo.errors`` → itself; root → root."""
        return ".".join(module.split(".")[:2])

    def resolve(self, importer: str, level: int, module: str | None) -> str:
        """The absolute name of ``from {'.' * level}{module} import …`` written in ``importer``."""
        if level == 0:
            return module or ""
        base = importer if importer in self.packages else importer.rpartition(".")[0]
        parts = base.split(".")
        if level - 1 >= len(parts):
            raise ImportError(f"{self.relpath(importer)}: relative import beyond the top-level package")
        parts = parts[: len(parts) - (level - 1)]
        return ".".join([*parts, module] if module else parts)

    # -- import sites -----------------------------------------------------------------------------
    def _import_sites(self, module: str) -> Iterator[ImportSite]:
        path = self.relpath(module)
        for stmt in ast.walk(self.trees[module]):
            if isinstance(stmt, ast.Import):
                for alias in stmt.names:
                    if self.is_internal(alias.name):
                        yield ImportSite(module, path, stmt.lineno, alias.name, None, ast.unparse(stmt))
            elif isinstance(stmt, ast.ImportFrom):
                source = self.resolve(module, stmt.level, stmt.module)
                if not self.is_internal(source):
                    continue
                for alias in stmt.names:
                    sub = f"{source}.{alias.name}"
                    if sub in self.modules:
                        yield ImportSite(module, path, stmt.lineno, sub, None, ast.unparse(stmt))
                    else:
                        yield ImportSite(module, path, stmt.lineno, source, alias.name, ast.unparse(stmt))

    def module_bindings(self, module: str) -> dict[str, set[str]]:
        """Names bound to package modules by the imports of ``module`` (in any scope)."""
        bound: dict[str, set[str]] = defaultdict(set)
        for stmt in ast.walk(self.trees[module]):
            if isinstance(stmt, ast.Import):
                for alias in stmt.names:
                    if not self.is_internal(alias.name):
                        continue
                    if alias.asname:
                        bound[alias.asname].add(alias.name)
                    else:  # ``import a.b.c`` binds ``a``
                        bound[alias.name.split(".")[0]].add(alias.name.split(".")[0])
            elif isinstance(stmt, ast.ImportFrom):
                source = self.resolve(module, stmt.level, stmt.module)
                if not self.is_internal(source):
                    continue
                for alias in stmt.names:
                    if f"{source}.{alias.name}" in self.modules:
                        bound[alias.asname or alias.name].add(f"{source}.{alias.name}")
        return bound

    def module_graph(self) -> dict[str, set[str]]:
        graph: dict[str, set[str]] = defaultdict(set)
        for site in self.sites:
            if site.target != site.importer:
                graph[site.importer].add(site.target)
        return graph


# -- graph helpers ------------------------------------------------------------------------------------
def shortest_path(graph: dict[str, set[str]], start: str, goal: str, within: set[str] | None = None) -> list[str] | None:
    """Shortest ``start → … → goal`` (at least one edge), optionally through ``within`` only."""
    prev: dict[str, str] = {}
    queue = deque([start])
    seen: set[str] = set()
    while queue:
        cur = queue.popleft()
        for nxt in sorted(graph.get(cur, ())):
            if within is not None and nxt not in within:
                continue
            if nxt == goal:
                path = [goal, cur]
                while path[-1] != start:
                    path.append(prev[path[-1]])
                return path[::-1]
            if nxt not in seen:
                seen.add(nxt)
                prev[nxt] = cur
                queue.append(nxt)
    return None


def strongly_connected(graph: dict[str, set[str]]) -> list[set[str]]:
    """Tarjan's strongly connected components."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[set[str]] = []
    nodes = sorted(set(graph) | {n for targets in graph.values() for n in targets})

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.add(w)
                if w == v:
                    break
            out.append(comp)

    for v in nodes:
        if v not in index:
            visit(v)
    return out


# -- the checks ---------------------------------------------------------------------------------------
#: Imports left out of rule (a), each exactly one (importer module, imported module) with its reason; each must
#: be an import inside a function (``test_allowed_imports_are_lazy``), so importing the importer never loads it.
ALLOWED_IMPORTS = {
    ("nonholo.results.simulation_result", "nonholo.plotting.figures"): (
        "SimulationResult.plot() hands the result to the figures the commands write; results sits below plotting, "
        "so the method imports plotting when it is called (results never loads matplotlib or plotting on import)"
    ),
    ("nonholo.controllers.cascaded", "nonholo.export.api"): (
        "CascadedAdaptiveController.export_c() hands the controller to the C exporter, which translates the generated "
        "module (compiled, above controllers); the method imports it when it is called"
    ),
    ("nonholo.simulation.case", "nonholo.export.api"): (
        "Case.export_c() hands the case (controller, blocks, conditions, certificate) to the C exporter, which sits "
        "above simulation; the method imports it when it is called"
    ),
}


def check_cycles(idx: PackageIndex, allowed=None) -> list[Offence]:
    """(a) Cycles between nodes; each reported with one cycle and every import inside it (``allowed`` imports left out)."""
    allowed = ALLOWED_IMPORTS if allowed is None else allowed
    edges: dict[tuple[str, str], list[ImportSite]] = defaultdict(list)
    for site in idx.sites:
        if (site.importer, site.target) in allowed:
            continue
        a, b = idx.node(site.importer), idx.node(site.target)
        if a != b and idx.package not in (a, b):
            edges[a, b].append(site)
    graph: dict[str, set[str]] = defaultdict(set)
    for a, b in edges:
        graph[a].add(b)
    offences = []
    for comp in strongly_connected(graph):
        if len(comp) < 2:
            continue
        start = min(comp)
        cycle = shortest_path(graph, start, start, within=comp)
        assert cycle is not None
        lines = [f"import cycle between subpackages: {' → '.join(cycle)}"]
        if len(comp) > len(cycle) - 1:
            lines.append(f"  (strongly connected: {', '.join(sorted(comp))})")
        for (a, b), sites in sorted(edges.items()):
            if a in comp and b in comp:
                lines.append(f"  {a} → {b}:")
                statements = sorted({(s.path, s.line, s.statement) for s in sites})
                lines.extend(f"      {path}:{line}  {statement}" for path, line, statement in statements)
        offences.append(Offence(None, None, "\n".join(lines)))
    return offences


#: The layers of the package, lowest first: a node may import only nodes of lower layers (nodes of one layer are
#: independent of one another).  The root facade ``nonholo`` (which imports everything) is outside the order.
LAYERS = (
    ("nonholo.errors", "nonholo.jsonable", "nonholo.status", "nonholo.units", "nonholo.version"),  # the vocabulary
    ("nonholo.files", "nonholo.conditions", "nonholo.motors", "nonholo.sensors"),  # files; option objects of the loop
    ("nonholo.codegen", "nonholo.loop", "nonholo.synthesis"),  # sympy → code; the loop's kernels; the LMI
    ("nonholo.models", "nonholo.transforms", "nonholo.blocks"),  # blocks: the public face of the loop's block protocol
    ("nonholo.reference",),
    ("nonholo.controllers",),
    ("nonholo.results",),
    ("nonholo.simulation",),
    ("nonholo.cases", "nonholo.compiled", "nonholo.plotting"),
    ("nonholo.backends", "nonholo.scenarios", "nonholo.plants", "nonholo.report", "nonholo.export"),
    ("nonholo.studies",),
    ("nonholo.cli",),
    ("nonholo.__main__",),
)

#: Cycles between modules of one node left out of rule (e): (module, module) → reason; each edge of the cycle
#: in one direction at least must be an import inside a function (``test_allowed_module_cycles_are_lazy``).
ALLOWED_MODULE_CYCLES = {
    ("nonholo.controllers.cascaded", "nonholo.controllers.realtime_face"): (
        "CascadedAdaptiveController.real_time() returns the RealTimeController face, which wraps (and checks for) the "
        "controller class; the method imports the face when it is called"
    ),
    ("nonholo.results.simulation_result", "nonholo.results.store"): (
        "SimulationResult.save() calls the store, and the store builds a SimulationResult when it loads one; "
        "both imports sit inside the functions that need them"
    ),
}


def check_layers(idx: PackageIndex, layers=None, allowed=None) -> list[Offence]:
    """(d) Every node in a layer; every import between nodes goes to a lower layer (``allowed`` imports left out)."""
    layers = LAYERS if layers is None else layers
    allowed = ALLOWED_IMPORTS if allowed is None else allowed
    level = {node: i for i, names in enumerate(layers) for node in names}
    offences = []
    nodes = sorted({idx.node(m) for m in idx.modules} - {idx.package})
    for node in nodes:
        if node not in level:
            offences.append(Offence(None, None, f"{node} has no layer: add it to LAYERS in tests/test_architecture.py"))
    for site in idx.sites:
        a, b = idx.node(site.importer), idx.node(site.target)
        if a == b or idx.package in (a, b) or (site.importer, site.target) in allowed or a not in level or b not in level:
            continue
        if level[b] >= level[a]:
            where = "the same layer as" if level[b] == level[a] else "a higher layer than"
            offences.append(Offence(site.path, site.line, f"{site.importer} imports {site.target}, of {where} {a}: `{site.statement}`"))
    return offences


def check_module_cycles(idx: PackageIndex, allowed=None) -> list[Offence]:
    """(e) Cycles between the modules of one node (a package's ``__init__`` re-exporting its modules is no cycle)."""
    allowed = ALLOWED_MODULE_CYCLES if allowed is None else allowed
    graph: dict[str, set[str]] = defaultdict(set)
    for site in idx.sites:
        a, b = site.importer, site.target
        if a != b and idx.node(a) == idx.node(b) and a not in idx.packages and b not in idx.packages:
            graph[a].add(b)
    offences = []
    for comp in strongly_connected(graph):
        if len(comp) < 2 or (len(comp) == 2 and tuple(sorted(comp)) in allowed):
            continue
        start = min(comp)
        cycle = shortest_path(graph, start, start, within=comp)
        offences.append(Offence(None, None, f"import cycle inside {idx.node(start)}: {' → '.join(cycle or [start])}"))
    return offences


def check_upward(idx: PackageIndex) -> list[Offence]:
    """(b) Imports of the root package, and of an enclosing package's ``__init__`` that imports back."""
    offences = []
    graph = idx.module_graph()
    allowed_root_importers = {idx.package, f"{idx.package}.__main__"}
    for site in idx.sites:
        if site.target == idx.package and site.importer not in allowed_root_importers:
            what = f"name {site.name!r} from" if site.name else "the module"
            offences.append(
                Offence(
                    site.path,
                    site.line,
                    f"{site.importer} imports {what} the root package {idx.package} (its __init__): "
                    f"`{site.statement}`; import it from the module that defines it",
                )
            )
        elif site.target != idx.package and site.importer.startswith(site.target + "."):
            back = shortest_path(graph, site.target, site.importer)
            if back is not None:
                offences.append(
                    Offence(
                        site.path,
                        site.line,
                        f"{site.importer} imports its enclosing package's __init__ {site.target}: "
                        f"`{site.statement}`, which imports it back ({' → '.join(back)})",
                    )
                )
    return offences


def check_private_imports(idx: PackageIndex) -> list[Offence]:
    """(c) ``from ..x.y import _name`` (or a private module) from a node other than x's."""
    offences = []
    for site in idx.sites:
        if idx.node(site.importer) == idx.node(site.target):
            continue
        private_modules = [p for p in site.target.split(".")[1:] if is_private(p)]
        if site.name is not None and is_private(site.name):
            what = f"private name {site.name!r} of {site.target}"
        elif private_modules:
            what = f"private module {site.target}"
        else:
            continue
        offences.append(
            Offence(
                site.path,
                site.line,
                f"{site.importer} ({idx.node(site.importer)}) imports {what} ({idx.node(site.target)}): `{site.statement}`",
            )
        )
    return offences


def dotted(expr: ast.expr) -> list[str] | None:
    parts = []
    while isinstance(expr, ast.Attribute):
        parts.append(expr.attr)
        expr = expr.value
    if not isinstance(expr, ast.Name):
        return None
    parts.append(expr.id)
    return parts[::-1]


def check_private_module_attributes(idx: PackageIndex) -> list[Offence]:
    """(c) ``mod._name`` on a module of another node bound by an import (``import x as mod`` / ``from .. import mod``)."""
    offences = []
    for module, tree in idx.trees.items():
        bindings = idx.module_bindings(module)
        if not bindings:
            continue
        for expr in ast.walk(tree):
            if not isinstance(expr, ast.Attribute) or not is_private(expr.attr):
                continue
            chain = dotted(expr.value)
            if chain is None or chain[0] not in bindings:
                continue
            for bound in sorted(bindings[chain[0]]):
                owner = ".".join([bound, *chain[1:]])
                if owner in idx.modules and idx.node(owner) != idx.node(module):
                    offences.append(
                        Offence(
                            idx.relpath(module),
                            expr.lineno,
                            f"{module} reads private attribute {expr.attr!r} of module {owner}: `{ast.unparse(expr)}`",
                        )
                    )
    return offences


def check_private_getattr(idx: PackageIndex) -> list[Offence]:
    """(c) ``getattr(obj, "_name"[, default])`` / ``hasattr(obj, "_name")`` with a literal private name."""
    offences = []
    for module, tree in idx.trees.items():
        for call in ast.walk(tree):
            if not (isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and call.func.id in ("getattr", "hasattr")):
                continue
            if len(call.args) < 2:
                continue
            obj, name = call.args[0], call.args[1]
            if not (isinstance(name, ast.Constant) and isinstance(name.value, str) and is_private(name.value)):
                continue
            if isinstance(obj, ast.Name) and obj.id in ("self", "cls"):
                continue
            offences.append(
                Offence(
                    idx.relpath(module),
                    call.lineno,
                    f"{module} reads another object's private attribute {name.value!r}: `{ast.unparse(call)}`",
                )
            )
    return offences


CHECKS = {
    "cycles": check_cycles,
    "layers": check_layers,
    "module_cycles": check_module_cycles,
    "upward": check_upward,
    "private_imports": check_private_imports,
    "private_module_attributes": check_private_module_attributes,
    "private_getattr": check_private_getattr,
}


def report(title: str, offences: Iterable[Offence]) -> str:
    offences = sorted(offences, key=lambda o: (o.path or "", o.line or 0, o.message))
    body = "\n".join(f"- {o}" for o in offences)
    return f"{len(offences)} {title}:\n{body}"


# -- the tests on nonholo -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def index() -> PackageIndex:
    return PackageIndex(SRC, PACKAGE)


def test_index_sees_the_package(index):
    # guard against a checker that walks nothing: the package has subpackages and imports between them
    assert f"{PACKAGE}.simulation.scipy_backend" in index.modules
    assert len({index.node(m) for m in index.modules}) > 5
    assert any(index.node(s.importer) != index.node(s.target) for s in index.sites)


def test_no_import_cycles_between_subpackages(index):
    offences = check_cycles(index)
    if offences:
        pytest.fail(report("import cycle(s) between subpackages", offences), pytrace=False)


def test_allowed_imports_are_lazy(index):
    """Every allowed import exists and sits inside a function (never at a module's top level)."""
    for (importer, target), reason in ALLOWED_IMPORTS.items():
        assert reason and importer in index.modules and target in index.modules, (importer, target)
        sites = [s for s in index.sites if (s.importer, s.target) == (importer, target)]
        assert sites, f"{importer} no longer imports {target}: remove the allowance"
        path = SRC / (importer.replace(".", "/") + ".py")
        tree = ast.parse(path.read_text(encoding="utf-8"))
        top_level = {n.lineno for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))}
        assert not top_level & {s.line for s in sites}, f"{importer} imports {target} at module level; import it inside the method"


def test_layer_order(index):
    offences = check_layers(index)
    if offences:
        pytest.fail(report("import(s) against the layer order", offences), pytrace=False)


def test_no_import_cycles_inside_packages(index):
    offences = check_module_cycles(index)
    if offences:
        pytest.fail(report("import cycle(s) inside a package", offences), pytrace=False)


def test_allowed_module_cycles_are_lazy(index):
    for (a, b), reason in ALLOWED_MODULE_CYCLES.items():
        assert reason and a in index.modules and b in index.modules, (a, b)
        lazy = []
        for importer, target in ((a, b), (b, a)):
            sites = [s for s in index.sites if (s.importer, s.target) == (importer, target)]
            assert sites, f"{importer} no longer imports {target}: remove the allowance"
            top = {n.lineno for n in index.trees[importer].body if isinstance(n, (ast.Import, ast.ImportFrom))}
            lazy.append(not top & {s.line for s in sites})
        assert any(lazy), f"{a} and {b} import each other at module level"


def test_no_upward_imports(index):
    offences = check_upward(index)
    if offences:
        pytest.fail(report("upward import(s)", offences), pytrace=False)


def test_no_private_names_imported_across_packages(index):
    offences = check_private_imports(index)
    if offences:
        pytest.fail(report("private name(s) imported across packages", offences), pytrace=False)


def test_no_private_module_attributes_read_across_packages(index):
    offences = check_private_module_attributes(index)
    if offences:
        pytest.fail(report("private module attribute(s) read across packages", offences), pytrace=False)


def test_no_getattr_of_private_names(index):
    offences = check_private_getattr(index)
    if offences:
        pytest.fail(report("getattr/hasattr of private name(s)", offences), pytrace=False)


# -- the checker on a synthetic tree ------------------------------------------------------------------
# Each offending line carries ``# OFFENCE: <check>``; every other line must pass.
SYNTHETIC = {
    "__init__.py": """
        from .a import thing
        from .c import run
        __version__ = "1.0"
    """,
    "errors.py": """
        class FakeError(Exception):
            pass
    """,
    "util.py": """
        def helper():
            return 1
    """,
    "__main__.py": """
        import fakepkg
        from . import thing
    """,
    "a/__init__.py": """
        from .mod import thing
    """,
    "a/_own.py": """
        VALUE = 1
    """,
    "a/mod.py": """
        import fakepkg.b.impl as bi
        from .. import util
        from ..b import impl
        from ..b.impl import _secret  # OFFENCE: private_imports
        from ..b.impl import public
        from ..errors import FakeError
        from . import _own
        from ._own import VALUE


        class Holder:
            def __init__(self):
                self._cache = None

            def cached(self):
                return getattr(self, "_cache", None)


        def thing():
            from ..b import _hidden  # OFFENCE: private_imports
            y = impl._internal  # OFFENCE: private_module_attributes
            z = bi._other  # OFFENCE: private_module_attributes
            w = getattr(thing, "_cache", None)  # OFFENCE: private_getattr
            if hasattr(bi, "_flag"):  # OFFENCE: private_getattr
                pass
            ok = (getattr(thing, "__name__"), impl.__file__, util.helper(), _own._x, public, VALUE, FakeError)
            return y, z, w, ok, _secret, _hidden
    """,
    "b/__init__.py": "",
    "b/_hidden.py": "",
    "b/impl.py": """
        def public():
            from ..a.mod import thing
            return thing


        def _secret():
            return 2
    """,
    "c/__init__.py": """
        from .core import run
    """,
    "c/core.py": """
        from .. import __version__  # OFFENCE: upward
        from .. import util


        def run():
            from . import run as again  # OFFENCE: upward
            return again, __version__, util
    """,
    "c/leaf.py": """
        from . import run
    """,
    "d/__init__.py": "",
    "d/x.py": """
        import fakepkg  # OFFENCE: upward
        import fakepkg.c.leaf
        from fakepkg import util
        from fakepkg.errors import FakeError
    """,
    "e/__init__.py": """
        from ..f import g
    """,
    "f/__init__.py": """
        from . import g
    """,
    "f/g.py": """
        def h():
            import fakepkg.e
    """,
    "g/__init__.py": """
        from .one import x
    """,
    "g/one.py": """
        from .two import y
        x = 1
    """,
    "g/two.py": """
        y = 2


        def later():
            from .one import x
            return x
    """,
}


def write_synthetic(tmp_path: Path) -> tuple[PackageIndex, dict[str, set[tuple[str, int]]]]:
    expected: dict[str, set[tuple[str, int]]] = defaultdict(set)
    for rel, text in SYNTHETIC.items():
        path = tmp_path / "src" / "fakepkg" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        source = textwrap.dedent(text).lstrip("\n")
        path.write_text(source, encoding="utf-8")
        for lineno, line in enumerate(source.splitlines(), start=1):
            if "# OFFENCE:" in line:
                expected[line.split("# OFFENCE:")[1].strip()].add((f"src/fakepkg/{rel}", lineno))
    return PackageIndex(tmp_path / "src", "fakepkg"), expected


def test_checker_detects_every_offence(tmp_path):
    idx, expected = write_synthetic(tmp_path)

    # resolution: relative imports from a module and from an __init__; submodule vs name
    assert idx.resolve("fakepkg.a.mod", 2, "b.impl") == "fakepkg.b.impl"
    assert idx.resolve("fakepkg.a", 1, "mod") == "fakepkg.a.mod"
    assert idx.resolve("fakepkg.a", 2, None) == "fakepkg"
    with pytest.raises(ImportError):
        idx.resolve("fakepkg.a.mod", 4, None)
    targets = {(s.importer, s.target, s.name) for s in idx.sites}
    assert ("fakepkg.a.mod", "fakepkg.util", None) in targets  # from .. import util: the module
    assert ("fakepkg.c.core", "fakepkg", "__version__") in targets  # from .. import __version__: the root
    assert ("fakepkg.b.impl", "fakepkg.a.mod", "thing") in targets  # function-level import counts

    for name in ("upward", "private_imports", "private_module_attributes", "private_getattr"):
        found = {(o.path, o.line) for o in CHECKS[name](idx)}
        assert found == expected[name], f"{name}: found {sorted(found)}, expected {sorted(expected[name])}"

    layers = (("fakepkg.errors", "fakepkg.util"), ("fakepkg.b",), ("fakepkg.a",), ("fakepkg.c", "fakepkg.d"), ("fakepkg.e",))
    found = [str(o) for o in check_layers(idx, layers=layers, allowed={})]
    assert any("fakepkg.f has no layer" in o for o in found)
    assert any("fakepkg.b.impl imports fakepkg.a.mod, of a higher layer than fakepkg.b" in o for o in found)
    assert any("fakepkg.d.x imports fakepkg.c.leaf, of the same layer as fakepkg.d" in o for o in found)
    assert not any("fakepkg.a.mod imports fakepkg.b" in o or "fakepkg.c.core" in o for o in found)  # downward: fine
    assert len(found) == 5, found  # __main__, f and g without a layer, b → a, d → c
    inner = [str(o) for o in check_module_cycles(idx, allowed={})]
    assert inner == ["import cycle inside fakepkg.g: fakepkg.g.one → fakepkg.g.two → fakepkg.g.one"], inner
    assert check_module_cycles(idx, allowed={("fakepkg.g.one", "fakepkg.g.two"): "lazy"}) == []

    cycles = [str(o) for o in check_cycles(idx)]
    assert len(cycles) == 2, cycles
    ab = next(c for c in cycles if "fakepkg.a" in c.splitlines()[0])
    assert "fakepkg.a → fakepkg.b → fakepkg.a" in ab
    assert "src/fakepkg/a/mod.py:1" in ab and "src/fakepkg/b/impl.py:2" in ab  # both directions, with sites
    ef = next(c for c in cycles if "fakepkg.e" in c.splitlines()[0])
    assert "fakepkg.e → fakepkg.f → fakepkg.e" in ef
    # the root facade imports everything; it is not a cycle member (its importers are rule (b))
    assert all("fakepkg → " not in c and "→ fakepkg\n" not in c for c in cycles)
    # __main__ may import the root; c/leaf.py imports its own __init__, which does not import it back
    assert not any("__main__" in str(o) or "leaf" in str(o) for o in check_upward(idx))
