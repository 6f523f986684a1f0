"""report.html: self-contained, with the case, the metrics and their units, warnings and provenance; rendered in headless Chromium.

The Chromium tests need Debian's ``chromium`` (``.ci/run`` installs it); without it they are skipped, saying so.
"""

from __future__ import annotations

import base64
import html
import io
import json
import re
import shutil
import subprocess
import warnings
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

import nonholo
from nonholo.errors import InputError
from nonholo.plotting.output import DPI, figure_formats, figure_preview, parse_formats, save_figure
from nonholo.report import REPORT_FILE, Section, Table, write_report
from nonholo.studies.car import run_car
from nonholo.studies.paper import reproduce_paper

T_FINAL = 2.0
BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


class _Page(HTMLParser):
    """The parts of a page the tests look at: title, section ids, <img> sources, table cells, external references."""

    def __init__(self):
        super().__init__()
        self.title, self.sections, self.images, self.cells, self.external = "", [], [], [], []
        self.image_files = []  # the data-file of each <img>: the figure file it shows
        self._in, self._cell = None, None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "title":
            self._in = "title"
        elif tag == "section":
            self.sections.append(a.get("id"))
        elif tag == "img":
            self.images.append(a.get("src", ""))
            self.image_files.append(a.get("data-file"))
        elif tag in ("td", "th"):
            self._cell = ""
        for key in ("src", "href"):
            v = a.get(key) or ""
            if tag in ("img", "script", "link") and v and not v.startswith("data:"):
                self.external.append(v)

    def handle_endtag(self, tag):
        if tag == "title":
            self._in = None
        elif tag in ("td", "th") and self._cell is not None:
            self.cells.append(self._cell.strip())
            self._cell = None

    def handle_data(self, data):
        if self._in == "title":
            self.title += data
        if self._cell is not None:
            self._cell += data


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


@pytest.fixture(scope="module")
def paper_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        report = reproduce_paper(out, t_final=T_FINAL)
    return out, report


@pytest.fixture(scope="module")
def car_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("car")
    return out, run_car(out, t_final=T_FINAL)


# ------------------------------------------------------------------ content (no browser)
@pytest.mark.parametrize("which", ["paper_dir", "car_dir"])
def test_report_is_self_contained_and_embeds_every_figure(which, request):
    out, report = request.getfixturevalue(which)
    path = out / REPORT_FILE
    assert path in report.files and path.is_file()
    page = _parse(path)
    pngs = sorted(Path(p) for p in report.files if Path(p).suffix == ".png")  # the figures this run wrote
    assert len(page.images) == len(pngs) >= 5
    assert all(src.startswith("data:image/png;base64,") for src in page.images)
    assert _embedded(page) == sorted(p.read_bytes() for p in pngs)  # every figure of the run, byte for byte
    assert page.external == []  # nothing fetched from elsewhere
    assert "every figure is embedded" in path.read_text(encoding="utf-8")
    for section in ("warnings", "case", "gains-and-certificate", "metrics", "figures", "provenance"):
        assert section in page.sections, section


def _embedded(page: _Page) -> list[bytes]:
    """The decoded bytes of the page's images, sorted."""
    return sorted(base64.b64decode(s.split(",", 1)[1]) for s in page.images)


def _quiet_paper(out: Path, formats: str):
    with warnings.catch_warnings(), figure_formats(formats):
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return reproduce_paper(out, t_final=T_FINAL)


def test_a_reused_folder_embeds_this_runs_figures_only(tmp_path):
    from PIL import Image

    # an earlier PNG run left figures here: one of a name the paper run writes, one of a name it does not
    Image.new("RGB", (40, 30), "red").save(tmp_path / "fig02_tracking_errors.png")
    Image.new("RGB", (40, 30), "blue").save(tmp_path / "fig99_earlier_run.png")
    stale = {p.read_bytes() for p in tmp_path.iterdir()}
    report = _quiet_paper(tmp_path, "svg")
    page = _parse(tmp_path / REPORT_FILE)
    svgs = sorted(Path(p) for p in report.files if Path(p).suffix == ".svg")
    assert len(svgs) >= 5 and all(src.startswith("data:image/svg+xml;base64,") for src in page.images)
    assert _embedded(page) == sorted(p.read_bytes() for p in svgs)  # the new metrics' own figures, byte for byte
    assert not stale & set(_embedded(page))
    assert "fig99_earlier_run" not in (tmp_path / REPORT_FILE).read_text(encoding="utf-8")  # nor listed among the files


def test_pdf_only_figures_are_embedded_as_png_previews(tmp_path):
    from PIL import Image

    report = _quiet_paper(tmp_path, "pdf")
    text = (tmp_path / REPORT_FILE).read_text(encoding="utf-8")
    page = _parse(tmp_path / REPORT_FILE)
    pdfs = [Path(p) for p in report.files if Path(p).suffix == ".pdf"]
    assert len(pdfs) >= 5 and not list(tmp_path.glob("*.png")) and not list(tmp_path.glob("*.svg"))  # only the PDFs asked for
    assert len(page.images) == len(pdfs) and all(src.startswith("data:image/png;base64,") for src in page.images)
    assert sorted(page.image_files) == sorted(p.name for p in pdfs)
    for pdf, src in zip(page.image_files, page.images, strict=True):  # each preview is its PDF's figure: the same page size
        pdf = tmp_path / pdf
        width_pt, height_pt = map(float, re.search(rb"/MediaBox \[ *0 0 ([\d.]+) ([\d.]+) *\]", pdf.read_bytes()).groups())
        png = Image.open(io.BytesIO(base64.b64decode(src.split(",", 1)[1])))
        assert png.size == pytest.approx((width_pt / 72 * DPI, height_pt / 72 * DPI), abs=1.5), pdf.name
        assert f'<a href="{pdf.name}">{pdf.name}</a> (shown here as PNG)' in text
    assert "every figure is embedded" in text and "linked, not embedded" not in text


def test_a_pdf_preview_is_used_only_while_its_file_is_unchanged(tmp_path):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot([0, 1], [0, 1])
    [pdf] = save_figure(fig, tmp_path / "line", "pdf")
    assert figure_preview(pdf)[:8] == b"\x89PNG\r\n\x1a\n"
    page = _parse(write_report(tmp_path, title="t", files=[pdf]))
    assert len(page.images) == 1 and "every figure is embedded" in (tmp_path / REPORT_FILE).read_text()
    pdf.write_bytes(b"%PDF-1.4 another figure\n")  # rewritten by something else: its preview no longer holds
    assert figure_preview(pdf) is None
    page = _parse(write_report(tmp_path, title="t", files=[pdf]))
    assert page.images == [] and "1 of 1 figures is linked, not embedded" in (tmp_path / REPORT_FILE).read_text()
    fig, _ = plt.subplots()
    assert [p.suffix for p in save_figure(fig, tmp_path / "both", "png,pdf")] == [".png", ".pdf"]
    assert figure_preview(tmp_path / "both.pdf") is None  # a PNG file exists: no preview kept


def test_paper_report_states_the_case_units_certificate_warning_and_provenance(paper_dir):
    out, report = paper_dir
    page = _parse(out / REPORT_FILE)
    text = (out / REPORT_FILE).read_text(encoding="utf-8")
    cells = page.cells
    assert page.title == "nonholo paper: Section IV"
    # metrics with their units (from the model): a value cell followed by its unit
    i = cells.index("final_position_error")
    assert float(cells[i + 1]) == pytest.approx(report.metrics["final_position_error"], rel=1e-5) and cells[i + 2] == "m"
    i = cells.index("peak_torque")
    assert cells[i + 2] == "N·m"
    # parameters with units, the certificate
    assert cells[cells.index("I0") + 2] == "kg·m²" and cells[cells.index("L") + 2] == "m"
    assert "admissible" in cells and cells[cells.index("admissible") + 1] == "yes"
    # the unassignable λ_d and the short horizon's non-convergence are warned about
    assert "ForceNotControllableWarning" in text and "Not converged" in text
    # provenance: version, commit (or its absence), command line, time
    for key in ("nonholo", "git commit", "command line", "created (UTC)"):
        assert key in cells
    assert cells[cells.index("nonholo") + 1] == nonholo.__version__


def test_car_report_carries_the_car_units(car_dir):
    out, _ = car_dir
    cells = _parse(out / REPORT_FILE).cells
    assert cells[cells.index("m_a") + 2] == "kg·m" and cells[cells.index("ell") + 2] == "m"
    assert cells[cells.index("peak_torque") + 2] == "[N, N·m]"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["units"]["estimates"] == ["kg", "kg·m", "kg·m²", "kg·m²"]
    schema = json.loads((out / "timeseries.schema.json").read_text())["columns"]
    assert schema["y1"]["unit"] == "m" and schema["y2"]["unit"] == "1/m" and schema["y3"]["unit"] == "1"


def test_metrics_json_has_units_provenance_and_the_saved_result(paper_dir):
    out, report = paper_dir
    m = json.loads((out / "metrics.json").read_text())
    assert m["units"]["final_position_error"] == "m" and m["units"]["estimates"] == ["kg", "kg·m²"] and m["units"]["lambda_final"] == "N"
    prov = m["provenance"]
    assert prov["versions"]["nonholo"] == nonholo.__version__ and prov["command_line"] and prov["created"]
    assert "git" in prov and prov["model"] == "wheeled" and prov["transform"] == "UnicycleChainedTransform"
    assert prov["reference"].startswith("CircleReference(") and "radius=2.0" in prov["reference"]
    schema = json.loads((out / "timeseries.schema.json").read_text())["columns"]
    assert schema["y1"]["unit"] == "rad" and schema["y2"]["unit"] == "m"  # the paper robot's x1 is θ
    loaded = nonholo.load_result(out)  # the folder's result.npz
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    table = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    for i, name in enumerate(("x", "y", "theta")):
        np.testing.assert_allclose(table[:, header.index(name)], loaded.q[:, i], rtol=1e-9, atol=1e-12)
    assert loaded.metrics()["final_position_error"] == report.metrics["final_position_error"]


def test_write_report_escapes_text_and_refuses_bad_input(tmp_path):
    path = write_report(
        tmp_path,
        title="<b>x</b> & y",
        sections=[Section("S", {"a<": 1.5}, units={"a<": "m"}), Section("T", Table(rows=[{"c": "<i>"}], units={"c": "s"}))],
    )
    text = path.read_text()
    assert "<b>x</b>" not in text and "&lt;b&gt;x&lt;/b&gt; &amp; y" in text and "&lt;i&gt;" in text
    with pytest.raises(InputError, match="not a folder"):
        write_report(tmp_path / "missing", title="x")
    with pytest.raises(InputError, match="content of type"):
        write_report(tmp_path, title="x", sections=[Section("bad", 3.0)])


# ------------------------------------------------------------------ in Chromium
def _browser() -> str:
    for name in BROWSERS:
        found = shutil.which(name)
        if found:
            return found
    pytest.skip("no headless Chromium on PATH (tried " + ", ".join(BROWSERS) + "); .ci/run installs Debian's chromium")


_CHECK = """<script>
window.addEventListener("load", function () {
  var imgs = Array.prototype.slice.call(document.images);
  var out = document.createElement("pre");
  out.id = "nonholo-check";
  out.textContent = JSON.stringify({
    images: imgs.length,
    loaded: imgs.filter(function (i) { return i.complete && i.naturalWidth > 0 && i.naturalHeight > 0; }).length,
    title: document.title,
    h1: (document.querySelector("h1") || {}).textContent || "",
    metricRows: document.querySelectorAll("#metrics table tbody tr").length,
    width: document.documentElement.scrollWidth
  });
  document.body.appendChild(out);
});
</script>"""


def _chromium(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    cmd = [_browser(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--hide-scrollbars", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)


def _dom_check(report: Path, tmp_path: Path) -> dict:
    """Load a copy of the report with a script that records, after the load event, what the page holds."""
    probe = tmp_path / f"probe-{report.parent.name}.html"
    probe.write_text(report.read_text(encoding="utf-8").replace("</body>", _CHECK + "</body>"), encoding="utf-8")
    done = _chromium("--virtual-time-budget=10000", "--dump-dom", probe.as_uri())
    found = re.search(r'<pre id="nonholo-check">(.*?)</pre>', done.stdout, re.S)
    assert found, f"the probe did not run in Chromium: {done.stderr[-2000:]}"
    return json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))


def _screenshot_stats(page: Path, png: Path, size=(1280, 1800)) -> tuple[float, float]:
    """(grey-level variance, share of non-white pixels) of a screenshot of ``page``."""
    from PIL import Image, ImageStat

    done = _chromium(f"--window-size={size[0]},{size[1]}", f"--screenshot={png}", page.as_uri())
    assert png.is_file(), f"Chromium wrote no screenshot: {done.stderr[-2000:]}"
    grey = Image.open(png).convert("L")
    assert grey.size == size
    values = np.asarray(grey, dtype=float)
    return float(ImageStat.Stat(grey).var[0]), float(np.mean(values < 245))


def test_report_renders_in_chromium(paper_dir, tmp_path):
    out, report = paper_dir
    path = out / REPORT_FILE
    variance, ink = _screenshot_stats(path, tmp_path / "report.png")
    blank = tmp_path / "blank.html"
    blank.write_text("<!DOCTYPE html><html><body></body></html>")
    blank_variance, blank_ink = _screenshot_stats(blank, tmp_path / "blank.png")
    assert blank_variance < 1.0 and blank_ink < 0.001  # the measure tells a blank page
    assert variance > 200.0 and ink > 0.02, (variance, ink)
    dom = _dom_check(path, tmp_path)
    n_png = sum(1 for p in report.files if Path(p).suffix == ".png")
    assert dom["images"] == n_png and dom["loaded"] == n_png, dom  # every figure decoded
    assert dom["title"] == dom["h1"] == "nonholo paper: Section IV"
    assert dom["metricRows"] >= 20 and dom["width"] <= 1400, dom


def test_the_chromium_probe_sees_a_broken_figure(paper_dir, tmp_path):
    out, _ = paper_dir
    text = (out / REPORT_FILE).read_text(encoding="utf-8")
    first = text.index("data:image/png;base64,") + len("data:image/png;base64,")
    broken = tmp_path / "broken" / REPORT_FILE
    broken.parent.mkdir()
    broken.write_text(text[:first] + "AAAA" + text[first + 4000 :], encoding="utf-8")
    dom = _dom_check(broken, tmp_path)
    assert dom["loaded"] == dom["images"] - 1


# ------------------------------------------------------------------ the commands of many runs
def test_compare_writes_metrics_with_units_the_paper_run_and_a_report(tmp_path):
    from nonholo.scenarios import find_scenario, load_scenario
    from nonholo.studies.compare import COLUMNS, run_compare

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        scenario = load_scenario(find_scenario("paper"), overrides={"simulation.t_final": T_FINAL})
    report = run_compare(scenario, tmp_path, controllers=["paper", "paper-nonadaptive"])
    names = {p.name for p in report.files}
    assert {"metrics.json", "result.npz", REPORT_FILE} <= names
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert [r["controller"] for r in m["comparison"]] == ["paper", "paper-nonadaptive"]
    assert m["units"]["final_position_error"] == "m" and m["units"]["peak_torque"] == "N·m" and m["units"]["iae"] == "m·s"
    saved = nonholo.load_result(tmp_path)
    assert saved.metrics()["final_position_error"] == m["comparison"][0]["final_position_error"]  # the paper controller's run
    page = _parse(tmp_path / REPORT_FILE)
    assert page.title.startswith("nonholo compare paper") and "comparison" in page.sections
    assert len(page.images) == sum(1 for p in tmp_path.iterdir() if p.suffix == ".png") >= 3
    assert "final_position_error [m]" in " ".join(page.cells)
    assert set(COLUMNS) <= {c.split(" [")[0] for c in page.cells}
    _assert_case_sections(page, tmp_path / REPORT_FILE, "the paper controller's run")


def _assert_case_sections(page: _Page, path: Path, shown: str) -> None:
    """The case (model, parameters with units, reference) and the gains with the LMI certificate, saying which run."""
    assert {"case", "gains-and-certificate"} <= set(page.sections)
    cells, text = page.cells, html.unescape(path.read_text(encoding="utf-8"))
    assert cells[cells.index("model") + 1] == "wheeled" and cells[cells.index("reference") + 1].startswith("CircleReference(")
    assert cells[cells.index("I0") + 2] == "kg·m²" and cells[cells.index("L") + 2] == "m"
    assert cells[cells.index("admissible") + 1] == "yes" and "K (kinematic gain, eq. 19)" in cells
    assert shown in text


def test_sweep_writes_units_the_nominal_run_and_a_report(tmp_path):
    pytest.importorskip("pyarrow")
    from nonholo.studies.sweep import load_sweep, run_sweep

    scenario = load_sweep("robustness", samples=4, overrides={"simulation.t_final": T_FINAL})
    report = run_sweep(scenario, tmp_path / "sweep", threads=1)
    out = report.out_dir
    summary = json.loads((out / "summary.json").read_text())
    assert summary["units"]["final_position_error"] == "m" and summary["units"]["peak_torque"] == "N·m"
    assert summary["units"]["settling_time"] == "s" and summary["units"]["t_final"] == "s"
    assert summary["provenance"]["command_line"] and "git" in summary["provenance"]
    nominal = nonholo.load_result(out)  # the base scenario's run, what `nonholo animate` shows
    assert nominal.t[-1] == pytest.approx(T_FINAL) and nominal.provenance["case"] == "paper"
    page = _parse(out / REPORT_FILE)
    assert page.title == "nonholo sweep robustness" and {"outcome", "metrics", "figures", "worst-runs"} <= set(page.sections)
    i = page.cells.index("final_position_error")
    assert page.cells[i + 1] == "m"
    assert len(page.images) == len(list(out.glob("fig_*.png"))) >= 2
    _assert_case_sections(page, out / REPORT_FILE, "the base scenario's nominal run")


def test_study_report_shows_the_nominal_case_and_its_own_figures(tmp_path):
    pytest.importorskip("pyarrow")
    from nonholo.studies.robustness import robustness_study

    report = robustness_study(tmp_path, n_runs=4, seed=3, t_final=T_FINAL, threads=1)
    page = _parse(tmp_path / REPORT_FILE)
    assert page.title == "nonholo study: robustness of the paper case"
    _assert_case_sections(page, tmp_path / REPORT_FILE, "the base scenario's nominal run")
    pngs = sorted(Path(p) for p in set(report.files) if Path(p).suffix == ".png")
    assert "batch_histograms.png" in {p.name for p in pngs} and len(pngs) >= 3  # the sweep's figures and the study's
    assert set(page.image_files) <= {p.name for p in pngs}
    assert _embedded(page) == sorted({p.read_bytes() for p in pngs})  # each of the run's figures once


def test_a_failed_run_still_writes_its_result_and_a_report_that_says_so(tmp_path):
    from nonholo.simulation.options import SolverOptions

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        report = reproduce_paper(tmp_path, t_final=T_FINAL, solver=SolverOptions(max_steps=30))
    assert report.error and report.status == "too_many_steps"
    saved = nonholo.load_result(tmp_path)
    assert saved.status is nonholo.RunStatus.TOO_MANY_STEPS and saved.t[-1] < T_FINAL
    text = (tmp_path / REPORT_FILE).read_text(encoding="utf-8")
    assert "The run did not complete (status failed)" in text and "max_steps" in text
    assert 'class="badge bad">status failed' in text
    assert report.metrics["settling_time"] is None  # never settled: the summary shows n/a with no unit after it
    assert re.search(r"settling time \(0\.02 m\) n/a$", report.summary, re.M), report.summary


def test_each_figure_is_embedded_once_in_the_best_format(tmp_path):
    from PIL import Image

    from nonholo.report import figure_files

    Image.new("RGB", (8, 6), "red").save(tmp_path / "a.png")
    svg = '<svg xmlns="http://www.w3.org/2000/svg" width="8" height="6"><rect width="8" height="6"/></svg>'
    (tmp_path / "a.svg").write_text(svg)
    (tmp_path / "b.svg").write_text(svg)
    (tmp_path / "c.pdf").write_bytes(b"%PDF-1.4\n")
    (tmp_path / "d.svg").write_text(svg)  # b.svg under a second name: one figure
    assert [p.name for p in figure_files(tmp_path)] == ["a.png", "b.svg", "c.pdf"]
    page = _parse(write_report(tmp_path, title="figures"))
    assert [s.split(";")[0] for s in page.images] == ["data:image/png", "data:image/svg+xml"]
    text = (tmp_path / REPORT_FILE).read_text()
    assert 'href="c.pdf"' in text  # a PDF nonholo did not write (no preview) is linked, not embedded
    assert "1 of 3 figures is linked, not embedded" in text and "every figure is embedded" not in text


# ------------------------------------------------------------------ wording of the figure formats
def test_figure_format_option_and_its_errors_read_well(capsys):
    from nonholo.cli.main import EXIT_USAGE, main

    for empty in ("", " , ", []):
        with pytest.raises(InputError, match=r"^no figure format given .*; give one or more of png, svg, pdf") as err:
            parse_formats(empty)
        assert "no format is not allowed" not in str(err.value)
    with pytest.raises(InputError, match=r"^figure format 'gif' is not allowed; give one or more of png, svg, pdf"):
        parse_formats("png,gif")
    assert main(["paper", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "(default: png)" in out and "('png',)" not in out
    assert main(["paper", "--format", "", "--out", "unused"]) == EXIT_USAGE
    assert "argument --format: no figure format given" in capsys.readouterr().err
