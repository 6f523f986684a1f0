"""Output folders: files readable by others under the default umask, replaced consistently on a rerun."""

from __future__ import annotations

import os
import stat
import warnings

import pytest

import nonholo
from nonholo.studies.paper import reproduce_paper


@pytest.fixture()
def umask_022():
    old = os.umask(0o022)
    try:
        yield
    finally:
        os.umask(old)


def test_paper_outputs_are_readable_by_others_and_replaced_on_rerun(tmp_path, umask_022):
    out = tmp_path / "paper"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        first = reproduce_paper(out, t_final=2.0)
        mtimes = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
        second = reproduce_paper(out, t_final=2.0)
    assert len(first.files) == len(second.files) >= 8
    for p in out.iterdir():
        mode = stat.S_IMODE(p.stat().st_mode)
        assert mode == 0o644, f"{p.name} has mode {oct(mode)} (expected 0o644 under umask 022)"
        assert p.stat().st_mtime_ns >= mtimes[p.name]
    assert not [p for p in out.iterdir() if p.name.startswith(".") or p.suffix == ".tmp"], "temporary files left behind"
