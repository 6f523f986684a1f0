"""Modules of one job (issue 21 item 6): no module in src/ over 400 lines, no function over 80 lines of code.

The integrator's and the sampled loop's bodies are the exceptions the issue names (one loop each, read as one).
A function's docstring does not count: numpydoc's sections are documentation, not code to read at once.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "nonholo"
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 80
#: (module path under src/nonholo, function) the issue exempts: the integrator and the sampled-loop bodies.
EXEMPT = {("loop/integrate.py", "integrate"), ("loop/sampled.py", "zoh")}


def code_lines(fn: ast.FunctionDef) -> int:
    """Lines of ``fn`` from its first statement after the docstring to its end."""
    body = fn.body
    first = body[0]
    has_doc = isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str)
    start = first.end_lineno + 1 if has_doc and len(body) > 1 else first.lineno
    return fn.end_lineno - start + 1


def long_functions(source: str) -> list[tuple[str, int]]:
    """(name, code lines) of every function of ``source`` over :data:`MAX_FUNCTION_LINES`."""
    tree = ast.parse(source)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and code_lines(node) > MAX_FUNCTION_LINES:
            out.append((node.name, code_lines(node)))
    return out


def _modules():
    return sorted(SRC.rglob("*.py"))


def test_no_module_over_400_lines():
    long = {str(p.relative_to(SRC)): n for p in _modules() if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES}
    assert not long, f"split these modules by job (≤ {MAX_MODULE_LINES} lines): {long}"


def test_no_function_over_80_lines_of_code():
    long = []
    for path in _modules():
        rel = path.relative_to(SRC).as_posix()
        long += [(rel, name, n) for name, n in long_functions(path.read_text()) if (rel, name) not in EXEMPT]
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines of code (split them by step): {long}"


def test_the_exemptions_still_exist():
    """An exemption for a function that was renamed or removed would hide nothing and must go."""
    for rel, name in EXEMPT:
        tree = ast.parse((SRC / rel).read_text())
        assert any(isinstance(n, ast.FunctionDef) and n.name == name for n in ast.walk(tree)), (rel, name)


def test_the_checker_counts_code_not_docstrings():
    doc = '    """' + "\n".join(["doc"] * 100) + '"""\n'
    short = "def f():\n" + doc + "".join(f"    x{i} = {i}\n" for i in range(80))
    long = "def g():\n" + doc + "".join(f"    x{i} = {i}\n" for i in range(81))
    assert long_functions(short) == []
    assert long_functions(long) == [("g", 81)]
    nested = "def outer():\n    def inner():\n" + "".join(f"        y{i} = {i}\n" for i in range(90))
    assert ("inner", 90) in long_functions(nested)
