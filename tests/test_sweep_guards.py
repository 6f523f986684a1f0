"""Sweeps refuse to overwrite and to start unbounded work (issue 25, item 4): ``--resume`` on a folder that is not a
sweep of this scenario, and ``--samples`` whose tables would not fit on the disk, are refused before any run."""

from __future__ import annotations

import shutil
from collections import namedtuple
from pathlib import Path

import pytest

from nonholo.cli.main import main
from nonholo.errors import InputError

pytest.importorskip("pyarrow", reason="sweeps need the extra nonholo[cluster]")

from nonholo.studies import sweep_size
from nonholo.studies.sweep import load_sweep
from nonholo.studies.sweep_runs import table_columns

SCENARIO = """
name = "{name}"
[simulation]
t_final = 0.5
rtol = 1e-6
atol = 1e-9
[sweep]
samples = {samples}
seed = 5
envelope_runs = 0
[sweep.vary]
"plant.m" = {{ uniform = [0.8, 1.2], relative = true }}
"gains.k1" = {{ grid = [0.1, 0.2] }}
"""


def _write(tmp_path: Path, name="g", samples=20) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(SCENARIO.format(name=name, samples=samples))
    return path


def _snapshot(folder: Path) -> dict:
    return {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_resume_refuses_a_folder_that_is_not_a_sweep_and_leaves_it_alone(tmp_path, capsys):
    paper = tmp_path / "paper"
    paper.mkdir()
    for name, data in (("report.html", b"<html>paper</html>"), ("result.npz", b"npz"), ("summary.txt", b"paper summary")):
        (paper / name).write_bytes(data)
    before = _snapshot(paper)
    rc = main(["sweep", str(_write(tmp_path)), "--out", str(paper), "--resume", "--quiet", "--no-figures"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "is not a sweep folder" in err[0] and "sweep.json" in err[0]
    assert _snapshot(paper) == before


def test_resume_refuses_a_sweep_of_another_scenario(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sweep", str(_write(tmp_path, "one", 2)), "--out", str(out), "--quiet", "--no-figures"]) == 0
    before = _snapshot(out)
    capsys.readouterr()
    assert main(["sweep", str(_write(tmp_path, "two", 2)), "--out", str(out), "--resume", "--quiet", "--no-figures"]) == 2
    assert "holds another sweep" in capsys.readouterr().err
    assert _snapshot(out) == before
    # the same scenario resumes (nothing left to compute), and --resume on an empty or new folder starts a sweep
    assert main(["sweep", str(_write(tmp_path, "one", 2)), "--out", str(out), "--resume", "--quiet", "--no-figures"]) == 0
    (tmp_path / "empty").mkdir()
    assert main(["sweep", str(_write(tmp_path, "one", 2)), "--out", str(tmp_path / "empty"), "--resume", "--quiet", "--no-figures"]) == 0


def test_huge_samples_are_refused_with_the_estimated_size_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "huge"
    rc = main(["sweep", str(_write(tmp_path)), "--out", str(out), "--samples", "1000000000000", "--quiet", "--no-figures"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert "2,000,000,000,000 runs would write about" in err[0] and "TB" in err[0] and "are free on" in err[0]
    assert not out.exists() or not any(out.iterdir())


def test_the_size_estimate_bounds_what_a_sweep_writes(tmp_path):
    path = _write(tmp_path, "size", 100)
    out = tmp_path / "s"
    assert main(["sweep", str(path), "--out", str(out), "--quiet", "--no-figures"]) == 0
    written = sum(p.stat().st_size for p in (out / "parts").glob("*.parquet")) + (out / "runs.parquet").stat().st_size
    written += (out / "runs.csv").stat().st_size
    sc = load_sweep(path)
    estimate = sweep_size.estimated_output_bytes(sc.sweep.n_runs, table_columns(sc.sweep, sc))
    assert written <= estimate <= 3 * written, (written, estimate)


def test_check_output_size_compares_with_the_free_space(tmp_path, monkeypatch):
    sc = load_sweep(_write(tmp_path))
    cols = table_columns(sc.sweep, sc)
    need = sweep_size.estimated_output_bytes(1000, cols)
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10 * need, 0, need + 1))
    sweep_size.check_output_size(tmp_path / "a" / "b", 1000, cols)  # fits: no error (a missing folder: its parent's disk)
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10 * need, 0, need - 1))
    with pytest.raises(InputError, match=r"1,000 runs would write about .* free on"):
        sweep_size.check_output_size(tmp_path, 1000, cols)
