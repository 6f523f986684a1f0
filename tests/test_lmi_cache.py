"""The disk cache of LMI (19) solutions: a hit equals the solve bit for bit and is verified again before use."""

from __future__ import annotations

import json

import numpy as np
import pytest

from nonholo.synthesis import cache as lmi_cache
from nonholo.synthesis import cached_synthesize_gain, verify_gain

N, D, T = 3, 1.0, 0.5


@pytest.fixture
def cache_root(tmp_path, monkeypatch):
    monkeypatch.setenv("NONHOLO_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("NONHOLO_LMI_CACHE", raising=False)
    return tmp_path


def _count_solves(monkeypatch):
    calls = []
    real = lmi_cache.synthesize_gain

    def counting(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(lmi_cache, "synthesize_gain", counting)
    return calls


def _stored(cache_root):
    files = sorted((cache_root / "lmi").glob("*.json"))
    assert len(files) == 1, files
    return files[0]


def test_a_hit_equals_the_solve_and_skips_the_solver(cache_root, monkeypatch):
    calls = _count_solves(monkeypatch)
    first = cached_synthesize_gain(N, D, T)
    second = cached_synthesize_gain(N, D, T)
    assert len(calls) == 1 and not first.cached and second.cached
    for name in ("K", "P", "X", "W"):
        np.testing.assert_array_equal(getattr(second, name), getattr(first, name))
    assert second.gain_norm == first.gain_norm and second.objective == first.objective
    assert np.isnan(second.gain_norm_bound) == np.isnan(first.gain_norm_bound)
    # the certificate is recomputed, not read: the same independent check of the same K and P
    again = verify_gain(first.K, N, D, T, first.P)
    assert second.certificate.admissible and second.certificate.hinf_norm == again.hinf_norm
    assert second.to_dict()["cached"] is True
    # another problem is another key
    other = cached_synthesize_gain(N, D, 0.4)
    assert len(calls) == 2 and not other.cached


def test_a_file_that_fails_the_check_is_solved_again(cache_root, monkeypatch):
    calls = _count_solves(monkeypatch)
    good = cached_synthesize_gain(N, D, T)
    path = _stored(cache_root)
    data = json.loads(path.read_text())
    data["K"] = [[0.5, 0.5]]  # A + BK is not Hurwitz: verify_gain must reject it
    path.write_text(json.dumps(data))
    fixed = cached_synthesize_gain(N, D, T)
    assert len(calls) == 2 and not fixed.cached
    np.testing.assert_array_equal(fixed.K, good.K)
    assert json.loads(path.read_text())["K"] == np.asarray(good.K).tolist()  # the solve replaced the file
    path.write_text("{not json")
    assert not cached_synthesize_gain(N, D, T).cached and len(calls) == 3


def test_the_cache_can_be_switched_off(cache_root, monkeypatch):
    calls = _count_solves(monkeypatch)
    monkeypatch.setenv("NONHOLO_LMI_CACHE", "0")
    cached_synthesize_gain(N, D, T)
    cached_synthesize_gain(N, D, T)
    assert len(calls) == 2 and not (cache_root / "lmi").exists()


def test_the_key_follows_the_source_of_the_synthesis(cache_root, monkeypatch):
    key = lmi_cache._key(N, D, T, "min_gain")
    assert key != lmi_cache._key(N, D, T, "feasibility") and key != lmi_cache._key(N, D, 0.5000001, "min_gain")
    real = type(lmi_cache.Path(lmi_cache.__file__)).read_bytes

    def edited(self):
        data = real(self)
        return data + b"# edited\n" if self.name == "objectives.py" else data

    monkeypatch.setattr(type(lmi_cache.Path(lmi_cache.__file__)), "read_bytes", edited)
    assert lmi_cache._key(N, D, T, "min_gain") != key


def test_paper_case_reads_its_gain_from_the_cache(cache_root, monkeypatch):
    import nonholo

    calls = _count_solves(monkeypatch)
    with pytest.warns(nonholo.ForceNotControllableWarning):
        a = nonholo.paper_case()
    with pytest.warns(nonholo.ForceNotControllableWarning):
        b = nonholo.paper_case()
    assert len(calls) == 1
    np.testing.assert_array_equal(a.controller.gains.K, b.controller.gains.K)
