"""Results show themselves in Jupyter (issue 25, item 7): ``_repr_html_`` of a single run, a batch, a sweep and a
comparison — status and verdicts first, key metrics with units, a small path figure — checked by rendering."""

from __future__ import annotations

import warnings
from html.parser import HTMLParser

import numpy as np
import pytest

import nonholo
from nonholo.compiled import perturb, run_batch


class _Tree(HTMLParser):
    """Collects the text, the tags and checks that every opened tag is closed in order."""

    VOID = frozenset({"img", "br", "hr", "meta", "input"})

    def __init__(self):
        super().__init__()
        self.stack, self.tags, self.text = [], [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, f"</{tag}> closes {self.stack[-1:]}"
        self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


def render(obj) -> _Tree:
    html = obj._repr_html_()
    assert isinstance(html, str) and html.startswith("<div")
    tree = _Tree()
    tree.feed(html)
    tree.close()
    assert not tree.stack, f"unclosed tags {tree.stack}"
    tree.joined = " ".join(tree.text)
    return tree


def _order(text: str, *words: str) -> None:
    where = [text.index(w) for w in words]
    assert where == sorted(where), (words, where)


def _polylines(tree) -> list[np.ndarray]:
    out = []
    for tag, attrs in tree.tags:
        if tag == "polyline":
            out.append(np.array([[float(v) for v in p.split(",")] for p in attrs["points"].split()]))
    return out


@pytest.fixture(scope="module")
def paper():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return nonholo.paper_case()


def test_a_single_result_shows_status_verdict_metrics_with_units_and_its_path(paper):
    short = nonholo.simulate(paper, 2.0, backend="compiled")  # 2 s: not converged
    tree = render(short)
    t = tree.joined
    _order(t, "status success", "tracking not_converged", "final position error")
    assert "over the final 0.5 s" in t  # the window of the verdict is stated
    pe = short.metrics()["final_position_error"]
    assert f"{pe:.3e} m" in t and " N·m" in t and " kg" in t
    lines = _polylines(tree)
    assert len(lines) == 2  # desired (dashed) and actual
    # the drawn actual path is the recorded one, up to an affine map with equal scales (y flipped)
    x, y = short.q[:, 0], short.q[:, 1]
    px, py = lines[1][:, 0], lines[1][:, 1]
    sx = (px[-1] - px[0]) / (x[-1] - x[0])
    sy = (py[-1] - py[0]) / (y[-1] - y[0])
    assert sx > 0 and sy < 0 and abs(sx + sy) < 0.02 * sx
    # a converged run says so, without the warning line
    full = render(nonholo.simulate(paper, 20.0, backend="compiled")).joined
    assert "tracking converged" in full and "⚠" not in full


def test_a_result_escapes_its_texts(paper):
    import dataclasses

    res = nonholo.simulate(paper, 0.5, backend="compiled")
    odd = dataclasses.replace(res, message="<script>alert(1)</script>", provenance={**res.provenance, "case": "<b>x</b>"})
    html = odd._repr_html_()
    assert "<script>" not in html and "&lt;script&gt;" in html and "<b>x</b>" not in html


def test_a_batch_result_shows_counts_first_and_paths_or_a_histogram(paper):
    kw = perturb(paper, 6, seed=1, q0=0.3)
    b = run_batch(paper, t_final=3.0, keep_trajectories=True, **kw)
    tree = render(b)
    t = tree.joined
    _order(t, f"{b.n_converged} of 6 converged", "not converged", "failed", "final position error")
    assert "median" in t and " m" in t and " s" in t and "N·m" in t
    assert len(_polylines(tree)) == 6  # one path per run
    # without trajectories: the final-error histogram, with the threshold marked
    h = render(run_batch(paper, t_final=3.0, **kw))
    assert any(tag == "rect" for tag, _ in h.tags) and any(tag == "line" for tag, _ in h.tags)


def test_a_sweep_and_a_comparison_render(tmp_path, paper):
    pytest.importorskip("pyarrow")
    from nonholo.scenarios import loads_scenario
    from nonholo.studies.compare import compare_controllers
    from nonholo.studies.sweep import run_sweep

    text = """
name = "nb"
[simulation]
t_final = 2.0
rtol = 1e-6
atol = 1e-9
[sweep]
samples = 4
seed = 2
envelope_runs = 0
[sweep.vary]
"plant.m" = { uniform = [0.8, 1.2], relative = true }
"""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        sc = loads_scenario(text)
    report = run_sweep(sc, tmp_path / "sw")
    tree = render(report)
    s = report.summary
    _order(tree.joined, "status complete", f"{s['n_converged']} of 4 converged", "final position error")
    imgs = [a for tag, a in tree.tags if tag == "img"]
    assert imgs and imgs[0]["src"].startswith("data:image/png;base64,")
    import dataclasses

    comp = compare_controllers(dataclasses.replace(paper, t_final=3.0), ["paper", "kinematic"])
    tree = render(comp)
    assert "paper" in tree.joined and "kinematic" in tree.joined and "controllers converged" in tree.joined
    assert len(_polylines(tree)) == 3  # desired + each controller
