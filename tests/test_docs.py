"""The docs hold: the example and the walk-through run as written, links resolve, stated numbers are measured."""

from __future__ import annotations

import contextlib
import io
import os
import re
import runpy
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    env["MPLBACKEND"] = "Agg"
    return env


def _python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(encoding="utf-8"), flags=re.S)


_FINAL_ERROR = re.compile(r"final position error ([0-9.eE+-]+) m")


def _run_here(code: str | None = None, path: Path | None = None, ignore_warnings: bool = False) -> str:
    """Run ``code`` (or the script at ``path``, as ``python path`` does: ``__name__ == "__main__"``) in this process,
    in a fresh namespace, and return what it printed; an error in it fails the test with its traceback. (A new
    interpreter would only add its start-up, about a second each: the code itself defines every name it uses.)"""
    buffer = io.StringIO()
    with warnings.catch_warnings(), contextlib.redirect_stdout(buffer):
        if ignore_warnings:
            warnings.simplefilter("ignore")  # as `python -W ignore`
        if path is not None:
            runpy.run_path(str(path), run_name="__main__")
        else:
            exec(compile(code, "<docs>", "exec"), {"__name__": "__main__"})
    return buffer.getvalue()


@pytest.fixture(scope="module")
def example_output():
    return _run_here(path=ROOT / "examples" / "own_robot.py")


def test_own_robot_example_runs_and_converges(example_output):
    assert "status success" in example_output


def test_own_robot_walkthrough_runs_as_written_and_matches_the_example(example_output):
    """The python blocks of docs/own_robot.md, run in order, define every name they use and give the example's result."""
    blocks = _python_blocks(ROOT / "docs" / "own_robot.md")
    assert len(blocks) >= 8, "the walk-through has one block per step"
    code = "\n".join(blocks) + "\nprint(f\"final position error {metrics['final_position_error']:.2e} m\")\n"
    doc_error = _FINAL_ERROR.findall(_run_here(code, ignore_warnings=True))[-1]
    example_error = _FINAL_ERROR.findall(example_output)[-1]
    assert doc_error == example_error  # same code, same run
    assert float(doc_error) < 0.02


def test_readme_python_snippet_runs(tmp_path, monkeypatch):
    blocks = _python_blocks(ROOT / "README.md")
    assert blocks, "README has no python block"
    monkeypatch.chdir(tmp_path)  # the snippet writes run.npz: not into the checkout
    out = _run_here("\n".join(blocks), ignore_warnings=True)
    assert (tmp_path / "run.npz").is_file()
    assert float(out.strip().splitlines()[0]) < 0.01  # the printed final position error, m


def test_readme_holds_exactly_two_setup_commands_and_ci_uses_one():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert text.count("<!-- main-command -->") == 1 and text.count("<!-- test-command -->") == 1
    assert "test-command" in (ROOT / ".ci" / "run").read_text()


# ------------------------------------------------------------------ links

_INLINE_LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+[\"'(][^)]*)?\)")
_REFERENCE_LINK = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s|$)", flags=re.M)
_HTML_LINK = re.compile(r"""(?:href|src)\s*=\s*["']([^"']+)["']""")
_RELATIVE_PATH = re.compile(r"(?<![\w/.])(\.{1,2}/[^\s`'\")\]>]+)")  # ./x or ../x written as text or code
_SCHEME = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:")


def relative_targets(text: str) -> list[str]:
    """Every relative link target of a Markdown text (inline, reference, HTML) and every ./ or ../ path in it."""
    found = []
    for pattern in (_INLINE_LINK, _REFERENCE_LINK, _HTML_LINK, _RELATIVE_PATH):
        found += pattern.findall(text)
    out = []
    for target in found:
        if _SCHEME.match(target) or target.startswith("#"):
            continue  # a URL (http:, mailto:, …) or an anchor of the same page
        target = target.split("#", 1)[0].split("?", 1)[0].rstrip(".,;:")
        if target and target not in out:
            out.append(target)
    return out


def broken_links(path: Path, text: str | None = None) -> list[str]:
    """Targets of ``path`` (or of ``text`` read as if it were at ``path``) that are not files or folders inside ROOT."""
    text = path.read_text(encoding="utf-8") if text is None else text
    bad = []
    for target in relative_targets(text):
        base = ROOT if target.startswith("/") else path.parent
        resolved = (base / target.lstrip("/")).resolve()
        if not resolved.is_relative_to(ROOT):
            bad.append(f"{target} (outside the repository)")
        elif not resolved.exists():
            bad.append(f"{target} (no such file)")
    return bad


def test_link_checker_finds_links_and_paths():
    doc, readme = ROOT / "docs" / "derivation.md", ROOT / "README.md"
    text = "see [the errata](../shared/paper/errata.md), `../shared/paper/errata.md`, [web](https://x.org/a), [top](#top)"
    assert relative_targets(text) == ["../shared/paper/errata.md"]
    assert broken_links(readme, text) == ["../shared/paper/errata.md (outside the repository)"]
    assert broken_links(doc, text) == ["../shared/paper/errata.md (no such file)"]  # docs/../shared is not in the repo
    assert broken_links(doc, "[ok](architecture.md#data-flow) and [src](../src/nonholo/loop/law.py)") == []
    assert broken_links(doc, "[gone](missing.md)") == ["missing.md (no such file)"]
    assert broken_links(doc, "[ref]: ../../elsewhere.md") == ["../../elsewhere.md (outside the repository)"]


@pytest.mark.parametrize("path", DOCS, ids=[p.name for p in DOCS])
def test_every_relative_link_resolves_inside_the_repository(path):
    assert broken_links(path) == []


# --------------------------------------------------- numbers stated in docs


def test_force_feedforward_numbers_of_the_derivation():
    """docs/derivation.md §9: fully actuated paper case, k1 = 1, K_λ = 1, λ − λ_d at 20 s with and without λ̂."""
    import nonholo

    errors, m_hat = {}, {}
    for ff in (False, True):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the feed-forward may warn that β̂ need not converge: that is the point here
            case = nonholo.paper_case(actuation="full", k1=1.0, force_gain=1.0, force_feedforward=ff)
        res = nonholo.simulate(case, t_final=20.0)
        assert res.success, res.message
        errors[ff] = float(res.lam[-1, 0] - res.lam_desired[-1, 0])
        m_hat[ff] = float(res.beta_hat[-1, 0])
    m, v_omega, k_lambda = 0.5, 2.0, 1.0
    assert abs(errors[False] - (-m * v_omega / (1 + k_lambda))) < 5e-3  # −0.500 N
    assert abs(errors[True] - (m_hat[True] - m) * v_omega / (1 + k_lambda)) < 5e-3  # (m̂ − m) v ω / (1 + K_λ)
    assert abs(errors[True]) > abs(errors[False])  # m̂ = 1.41 ≠ 0.5: the feed-forward makes it worse
    text = (ROOT / "docs" / "derivation.md").read_text(encoding="utf-8")
    row = f"| 1.0 | {m_hat[True]:.3f} | {errors[False]:+.3f} N | {errors[True]:+.3f} N (worse) |".replace("-", "−")
    assert row in text, row


# ------------------------------------------------------------------ the docs site (mkdocs.yml, tools/mkdocs_hooks.py)


def _site_tools():
    for name in ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python", "yaml"):
        pytest.importorskip(name, reason=f"the docs site needs {name}: pip install '.[docs]'")


def _hooks():
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import mkdocs_hooks
    finally:
        sys.path.remove(str(ROOT / "tools"))
    return mkdocs_hooks


def _build_site(config: Path, site: Path):
    env = _env() | {"NO_MKDOCS_2_WARNING": "1"}
    args = [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(config), "-d", str(site)]
    return subprocess.run(args, capture_output=True, text=True, env=env, timeout=300)


def test_site_hooks_find_the_public_packages_and_rewrite_the_readme_links():
    pytest.importorskip("mkdocs", reason="the docs site needs mkdocs: pip install '.[docs]'")
    hooks = _hooks()
    parts = hooks.public_parts()
    expected = ["cases", "compiled", "conditions", "controllers", "errors", "models", "motors", "plants", "plotting"]
    expected += ["reference", "results", "scenarios", "simulation", "studies", "synthesis", "transforms"]
    assert set(expected) <= set(parts), sorted(set(expected) - set(parts))
    assert "cli" not in parts and "loop" not in parts and "version" not in parts  # no __all__: not public API
    assert hooks.readme_page("see [d](docs/derivation.md#x) and [e](examples/own_robot.py)") == (
        "see [d](derivation.md#x) and [e](examples/own_robot.py)"
    )
    assert "simulate" in hooks.top_level_names() and "paper_case" in hooks.top_level_names()


def test_sphinx_roles_of_docstrings_become_optional_links():
    pytest.importorskip("griffe", reason="the docs site needs griffe (mkdocstrings[python]): pip install '.[docs]'")
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        from griffe_sphinx_roles import rewrite_roles
    finally:
        sys.path.remove(str(ROOT / "tools"))
    link = '<autoref identifier="{}" optional><code>{}</code></autoref>'
    assert (
        rewrite_roles("see :class:`~nonholo.results.SimulationResult`.")
        == f"see {link.format('nonholo.results.SimulationResult', 'SimulationResult')}."
    )
    assert rewrite_roles(":func:`simulate`", "nonholo.backends", {"simulate": 1}) == link.format("nonholo.backends.simulate", "simulate")
    assert rewrite_roles(":meth:`Case.replace`") == link.format("Case.replace", "Case.replace")  # not found: shown as code
    assert rewrite_roles(":data:`the schema <nonholo.scenarios.schema.SECTIONS>`") == link.format(
        "nonholo.scenarios.schema.SECTIONS", "the schema"
    )
    assert rewrite_roles("no roles, `code` and [a](b.md)") == "no roles, `code` and [a](b.md)"


def test_docs_site_builds_strictly_with_every_page_and_the_api_reference(tmp_path):
    """`mkdocs build --strict`: the README (home page), every docs/*.md, one reference page per public package."""
    _site_tools()
    out = _build_site(ROOT / "mkdocs.yml", tmp_path / "site")
    assert out.returncode == 0, out.stderr[-3000:]
    site = tmp_path / "site"
    home = (site / "index.html").read_text(encoding="utf-8")
    assert "Motion/force tracking control of nonholonomic mechanical systems" in home
    assert 'href="derivation/"' in home  # README's docs/derivation.md link, made relative to the site
    for page in sorted((ROOT / "docs").glob("*.md")):
        assert (site / page.stem / "index.html").is_file(), f"docs/{page.name} is not in the site"
    for part in _hooks().public_parts():
        html = (site / "reference" / part / "index.html").read_text(encoding="utf-8")
        assert f'id="nonholo.{part}"' in html, part
        assert html.count(f'id="nonholo.{part}.') >= 1, f"the page of nonholo.{part} documents none of its names"
    results = (site / "reference" / "results" / "index.html").read_text(encoding="utf-8")
    assert 'id="nonholo.results.SimulationResult.metrics"' in results  # members are rendered, not just the module
    api = (site / "reference" / "index.html").read_text(encoding="utf-8")
    assert "nonholo.simulate" in api and "backends/#nonholo.backends.simulate" in api  # top-level names link to their docs
    simulation = (site / "reference" / "simulation" / "index.html").read_text(encoding="utf-8")
    assert ":class:`" not in simulation and 'href="#nonholo.simulation.ProgressOptions"><code>ProgressOptions</code>' in simulation


def test_docs_site_build_fails_on_a_broken_link_anchor_or_reference(tmp_path):
    """The same site with a link to a missing page, a missing anchor and an unknown API name: each is named, the build fails."""
    _site_tools()
    import yaml

    docs = tmp_path / "docs"
    docs.mkdir()
    for path in (ROOT / "docs").iterdir():
        (docs / path.name).symlink_to(path)
    (docs / "broken.md").write_text(
        "# Broken\n\n[gone](missing_page.md), [anchor](architecture.md#no-such-section), [api][nonholo.no_such_name]\n",
        encoding="utf-8",
    )
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))
    config["docs_dir"] = str(docs)
    config["hooks"] = [str(ROOT / hook) for hook in config["hooks"]]
    python = config["plugins"][1]["mkdocstrings"]["handlers"]["python"]
    python["paths"] = [str(ROOT / "src")]
    python["options"]["extensions"] = [str(ROOT / extension) for extension in python["options"]["extensions"]]
    (tmp_path / "mkdocs.yml").write_text(yaml.safe_dump(config, allow_unicode=True), encoding="utf-8")
    out = _build_site(tmp_path / "mkdocs.yml", tmp_path / "site")
    assert out.returncode != 0
    for named in ("missing_page.md", "no-such-section", "nonholo.no_such_name"):
        assert named in out.stderr, (named, out.stderr[-3000:])
