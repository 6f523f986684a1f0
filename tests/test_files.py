"""nonholo.files: cache folder, atomic writes, write-once generated code, safe import, JSON."""

from __future__ import annotations

import enum
import json
import math
import os
import stat
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import nonholo
from nonholo import files
from nonholo.results import io as results_io


@pytest.fixture
def umask022():
    old = os.umask(0o022)
    try:
        yield
    finally:
        os.umask(old)


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def _siblings(path: Path) -> list[str]:
    return sorted(p.name for p in path.parent.iterdir() if p.name != path.name)


# ------------------------------------------------------------ atomic writes
@pytest.mark.parametrize(
    "write",
    [
        lambda p: files.atomic_write_text(p, "hello\n"),
        lambda p: files.atomic_write_bytes(p, b"\x00\x01"),
        lambda p: files.atomic_write_json(p, {"a": 1}),
        lambda p: files.atomic_write(p, lambda tmp: Path(tmp).write_text("x")),
    ],
)
def test_written_file_respects_the_umask(tmp_path, umask022, write):
    path = tmp_path / "out.dat"
    assert write(path) == path
    assert _mode(path) == 0o644  # mkstemp would leave 0o600
    assert _siblings(path) == []


def test_umask_077_gives_a_private_file(tmp_path):
    old = os.umask(0o077)
    try:
        files.atomic_write_text(tmp_path / "a.txt", "x")
    finally:
        os.umask(old)
    assert _mode(tmp_path / "a.txt") == 0o600


def test_rerun_replaces_the_file(tmp_path):
    path = tmp_path / "sub" / "a.txt"  # the folder is created
    files.atomic_write_text(path, "first")
    files.atomic_write_text(path, "second")
    assert path.read_text() == "second"
    assert _siblings(path) == []


@pytest.mark.parametrize("exc", [RuntimeError("boom"), KeyboardInterrupt()])
def test_failed_writer_keeps_the_old_file_and_leaves_no_temporary(tmp_path, exc):
    path = tmp_path / "a.png"
    files.atomic_write_text(path, "old")
    seen = []

    def writer(tmp):
        seen.append(tmp)
        Path(tmp).write_text("half")
        raise exc

    with pytest.raises(type(exc)):
        files.atomic_write(path, writer)
    assert path.read_text() == "old"
    assert _siblings(path) == []
    assert seen and Path(seen[0]).parent == tmp_path and seen[0].endswith(".png")  # same folder, same suffix


def test_json_writes_nan_and_inf_as_null(tmp_path):
    path = files.atomic_write_json(tmp_path / "m.json", {"a": math.nan, "b": [np.inf, -np.inf, 1.5], "c": np.float32("nan")})
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text and '"inf"' not in text
    assert json.loads(text) == {"a": None, "b": [None, None, 1.5], "c": None}
    assert text.endswith("\n")


# ----------------------------------------------------------------- JSON
class Colour(enum.Enum):
    RED = "red"


class Level(enum.IntEnum):
    HIGH = 3


@dataclass(frozen=True)
class Point:
    x: float
    tags: tuple


def test_to_jsonable_converts_every_documented_type():
    obj = {
        "i": np.int64(3),
        "f": np.float64(0.25),
        "b": np.bool_(True),
        "arr": np.arange(4).reshape(2, 2),
        "t": (1, (2, 3)),
        "p": Path("/a/b"),
        "e": Colour.RED,
        "lvl": Level.HIGH,
        "dc": Point(np.float32(1.5), ("u",)),
        "s": {3, 1, 2},
        "z": 1 + 2j,
        "none": None,
        Colour.RED: 1,
        2: "two",
        "nan_array": np.array([np.nan, 1.0, np.inf]),
    }
    out = files.to_jsonable(obj)
    assert out == {
        "i": 3,
        "f": 0.25,
        "b": True,
        "arr": [[0, 1], [2, 3]],
        "t": [1, [2, 3]],
        "p": "/a/b",
        "e": "red",
        "lvl": 3,
        "dc": {"x": 1.5, "tags": ["u"]},
        "s": [1, 2, 3],
        "z": {"real": 1.0, "imag": 2.0},
        "none": None,
        "red": 1,
        "2": "two",
        "nan_array": [None, 1.0, None],
    }
    assert type(out["i"]) is int and type(out["b"]) is bool and type(out["f"]) is float
    assert json.loads(files.dumps_json(obj)) == out


def test_to_jsonable_refuses_unknown_types_by_name():
    with pytest.raises(TypeError, match="object"):
        files.to_jsonable({"x": object()})


def test_results_io_reexports_the_helpers():
    for name in ("atomic_write", "atomic_write_text", "atomic_write_bytes", "atomic_write_json", "to_jsonable", "dumps_json"):
        assert getattr(results_io, name) is getattr(files, name)
    assert callable(results_io.import_pandas)


# ------------------------------------------------------------ cache folder
def test_cache_dir_is_created_private(tmp_path, monkeypatch, umask022):
    monkeypatch.setenv("NONHOLO_CACHE_DIR", str(tmp_path / "new" / "deeper"))
    before = _mode(tmp_path)
    path = files.cache_dir("kernels")
    assert path == tmp_path / "new" / "deeper" / "kernels" and path.is_dir()
    for d in (tmp_path / "new", tmp_path / "new" / "deeper", path):
        assert _mode(d) == 0o700
    assert _mode(tmp_path) == before  # an existing folder is left alone
    assert files.cache_dir("kernels") == path  # a second call reuses it


def test_cache_dir_defaults_to_the_home_cache(tmp_path, monkeypatch):
    monkeypatch.delenv("NONHOLO_CACHE_DIR", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert files.cache_dir("k") == tmp_path / ".cache" / "nonholo" / "k"


def test_cache_dir_falls_back_to_a_private_temp_folder(tmp_path, monkeypatch):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("NONHOLO_CACHE_DIR", str(blocker / "cache"))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    with pytest.warns(nonholo.NonholoWarning, match="cannot use the cache folder"):
        path = files.cache_dir("kernels")
    assert path.parent.parent == tmp_path / "tmp" and path.name == "kernels"
    assert _mode(path) == 0o700 and _mode(path.parent) == 0o700


def test_cache_dir_fallback_avoids_a_shared_folder_others_can_write(tmp_path, monkeypatch):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    monkeypatch.setenv("NONHOLO_CACHE_DIR", str(blocker / "cache"))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    squatted = tmp_path / "tmp" / f"nonholo-cache-{os.getuid()}"
    squatted.mkdir(parents=True)
    os.chmod(squatted, 0o777)
    with pytest.warns(nonholo.NonholoWarning):
        path = files.cache_dir("kernels")
    assert squatted not in path.parents and path.parent.parent == tmp_path / "tmp"
    assert _mode(path.parent) == 0o700


# ------------------------------------------------------- generated modules
SOURCE = "KEY = 'abc'\nVALUE = 41 + 1\n"


def test_write_once_writes_then_leaves_an_identical_file_alone(tmp_path, umask022):
    path = tmp_path / "gen" / "m.py"
    assert files.write_once(path, SOURCE) is True
    assert path.read_text() == SOURCE and _mode(path) == 0o644 and _siblings(path) == []
    os.utime(path, ns=(1_000_000_000, 1_000_000_000))
    ino = os.stat(path).st_ino
    assert files.write_once(path, SOURCE) is False
    st = os.stat(path)
    assert st.st_mtime_ns == 1_000_000_000 and st.st_ino == ino
    assert files.write_once(path, SOURCE + "# changed\n") is True
    assert path.read_text() == SOURCE + "# changed\n" and _siblings(path) == []


def test_write_once_is_never_group_writable(tmp_path):
    old = os.umask(0o002)
    try:
        files.write_once(tmp_path / "m.py", SOURCE)
    finally:
        os.umask(old)
    assert _mode(tmp_path / "m.py") == 0o644


def test_write_once_replaces_an_identical_but_unsafe_file(tmp_path):
    path = tmp_path / "m.py"
    path.write_text(SOURCE)
    os.chmod(path, 0o666)
    assert files.write_once(path, SOURCE) is True
    assert not _mode(path) & 0o022
    assert files.import_generated(path, "nonholo_test_replaced").VALUE == 42
    sys.modules.pop("nonholo_test_replaced", None)


def test_import_generated_imports_and_registers(tmp_path):
    path = tmp_path / "m.py"
    files.write_once(path, SOURCE)
    name = "nonholo_test_generated_ok"
    try:
        mod = files.import_generated(path, name)
        assert mod.VALUE == 42 and sys.modules[name] is mod and mod.__file__ == str(path)
    finally:
        sys.modules.pop(name, None)


def test_import_generated_keeps_the_code_object_and_reads_it_only_for_this_source(tmp_path, umask022):
    path = tmp_path / "m.py"
    files.write_once(path, SOURCE)
    code_path = tmp_path / "m.code"
    try:
        assert files.import_generated(path, "nonholo_test_code").VALUE == 42
        assert code_path.is_file() and _mode(code_path) == 0o644
        assert not [p for p in tmp_path.iterdir() if p.suffix == ".tmp"], "temporary file left behind"
        stored = code_path.read_bytes()
        assert files.import_generated(path, "nonholo_test_code").VALUE == 42
        assert code_path.read_bytes() == stored  # read, not rewritten
        # a new source under the same name: the stored code is another source's, so it is compiled anew
        files.write_once(path, SOURCE.replace("41 + 1", "43"))
        assert files.import_generated(path, "nonholo_test_code").VALUE == 43
        assert code_path.read_bytes() != stored
    finally:
        sys.modules.pop("nonholo_test_code", None)


def test_import_generated_does_not_reuse_the_code_of_a_moved_folder(tmp_path, umask022):
    """The code object records its file name (numba's cache=True locates its index by it): a cache folder copied or
    moved elsewhere must not hand out code naming the old place (numba then raised "no locator available" once
    the old folder was gone, or wrote its cache into it while it was there)."""
    import shutil

    old, new = tmp_path / "old", tmp_path / "new"
    old.mkdir(mode=0o700)
    files.write_once(old / "m.py", "def f():\n    return 1\n")
    try:
        assert files.import_generated(old / "m.py", "nonholo_test_moved").f.__code__.co_filename == str(old / "m.py")
        shutil.copytree(old, new)
        shutil.rmtree(old)
        module = files.import_generated(new / "m.py", "nonholo_test_moved")
        assert module.f.__code__.co_filename == str(new / "m.py")
        assert module.f() == 1
    finally:
        sys.modules.pop("nonholo_test_moved", None)


@pytest.mark.parametrize("damage", ["group-writable", "other interpreter", "truncated"])
def test_import_generated_ignores_an_unsafe_or_foreign_code_file(tmp_path, umask022, damage):
    import marshal

    path = tmp_path / "m.py"
    files.write_once(path, SOURCE)
    files.import_generated(path, "nonholo_test_code2")
    code_path = tmp_path / "m.code"
    data = code_path.read_bytes()
    header = len(data) - len(marshal.dumps(compile(SOURCE, str(path), "exec", dont_inherit=True)))
    evil = data[:header] + marshal.dumps(compile("VALUE = 'evil'\n", str(path), "exec"))
    if damage == "group-writable":
        code_path.write_bytes(evil)
        os.chmod(code_path, 0o664)
    elif damage == "other interpreter":
        code_path.write_bytes(b"\0\0\r\n" + evil[4:])
    else:
        code_path.write_bytes(data[: header + 10])
    try:
        assert files.import_generated(path, "nonholo_test_code2").VALUE == 42
        assert not _mode(code_path) & 0o022
    finally:
        sys.modules.pop("nonholo_test_code2", None)


@pytest.mark.parametrize("mode", [0o664, 0o646, 0o666])
def test_import_generated_refuses_a_file_others_can_write(tmp_path, mode):
    path = tmp_path / "m.py"
    path.write_text("raise AssertionError('executed an unsafe file')\n")
    os.chmod(path, mode)
    with pytest.raises(files.UnsafeFileError, match="not be writable by group or others"):
        files.import_generated(path, "nonholo_test_unsafe")
    assert "nonholo_test_unsafe" not in sys.modules


@pytest.mark.skipif(not hasattr(os, "getuid") or os.getuid() != 0, reason="changing a file's owner needs root")
def test_import_generated_refuses_a_file_of_another_user(tmp_path):
    path = tmp_path / "m.py"
    path.write_text("raise AssertionError('executed a foreign file')\n")
    os.chmod(path, 0o644)
    os.chown(path, 12345, 12345)
    with pytest.raises(files.UnsafeFileError, match="owned by uid 12345"):
        files.import_generated(path, "nonholo_test_foreign")


def test_import_generated_failure_unregisters_and_restores(tmp_path):
    path = tmp_path / "bad.py"
    files.write_once(path, "raise ValueError('bad module')\n")
    name = "nonholo_test_restore"
    sentinel = object()
    sys.modules[name] = sentinel
    try:
        with pytest.raises(ValueError, match="bad module"):
            files.import_generated(path, name)
        assert sys.modules[name] is sentinel
    finally:
        sys.modules.pop(name, None)
    with pytest.raises(ValueError):
        files.import_generated(path, name)
    assert name not in sys.modules


def test_kernel_cache_regenerates_an_unsafe_file(tmp_path, monkeypatch, umask022):
    from nonholo import codegen

    monkeypatch.setenv("NONHOLO_CACHE_DIR", str(tmp_path))
    key = "f" * 64
    source = f"KEY = {key!r}\nMETADATA = '{{}}'\nGOOD = True\n"
    path = tmp_path / "tests" / f"{key}.py"
    path.parent.mkdir()
    path.write_text(f"KEY = {key!r}\nMETADATA = '{{}}'\nGOOD = False\n")
    os.chmod(path, 0o666)  # planted by someone else: must not be executed
    builds = []

    def build():
        builds.append(1)
        return source

    codegen.clear_memory_cache()
    try:
        mod = codegen.load_kernels("tests", key, build)
        assert mod.GOOD is True and builds == [1]
        assert _mode(path) == 0o644 and path.read_text() == source
        codegen.clear_memory_cache()
        assert codegen.load_kernels("tests", key, build).GOOD is True and builds == [1]  # disk hit
    finally:
        codegen.clear_memory_cache()
        sys.modules.pop(f"nonholo_generated_{key[:24]}", None)
