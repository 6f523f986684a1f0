"""A sweep's output folder: its constants, manifest, part files and the report objects (see :mod:`nonholo.studies.sweep`)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..files import atomic_write
from ..scenarios import Scenario
from ..scenarios.loader import dumps_toml
from ..scenarios.sweep import SweepSpec
from ..version import __version__
from .sweep_runs import Column, status_names, verdict_names

MANIFEST, PARTS, TABLE, CSV, SCHEMA = "sweep.json", "parts", "runs.parquet", "runs.csv", "runs.schema.json"
RESOLVED, SUMMARY_JSON, SUMMARY_TXT, RERUNS = "scenario.resolved.toml", "summary.json", "summary.txt", "reruns"
FIGURES = ("fig_histograms.png", "fig_envelopes.png", "fig_success_share.png")
#: Version of the folder's layout (the manifest's ``format``).
FORMAT = 1


@dataclass(frozen=True)
class SweepReport:
    """What :func:`run_sweep` produced: the folder, the summary (``summary.json``), the printed text, the files."""

    out_dir: Path
    summary: dict
    text: str
    files: tuple[Path, ...] = ()
    status: str = "complete"
    scenario: Scenario | None = field(default=None, repr=False)

    def _repr_html_(self) -> str:
        """The notebook view: counts and verdicts first, the metrics with units, the histogram figure."""
        from .notebook import sweep_html

        return sweep_html(self, f"nonholo sweep {self.summary.get('scenario', '')}")


class SweepInterrupted(KeyboardInterrupt):
    """:func:`run_sweep` was interrupted (Ctrl-C): the finished chunks are kept; ``--resume`` continues."""

    def __init__(self, out_dir: Path, done: int, total: int, text: str):
        super().__init__(text)
        self.out_dir, self.done, self.total, self.text = out_dir, done, total, text


def run_scenario_text(scenario: Scenario) -> str:
    """The resolved scenario as TOML text (what a Dask worker loads, and what the manifest hashes)."""
    return dumps_toml(scenario.resolved)


def _pa_types(pa) -> dict:
    return {"int64": pa.int64(), "float64": pa.float64(), "string": pa.string()}


def _schema(pa, columns: tuple[Column, ...]):
    types = _pa_types(pa)
    return pa.schema([pa.field(c.name, types[c.type]) for c in columns])


def _manifest(scenario: Scenario, columns: tuple[Column, ...]) -> dict:
    import hashlib

    text = run_scenario_text(scenario)
    cols = [c.to_dict() for c in columns]
    key = hashlib.sha256(f"{FORMAT}\0{__version__}\0{text}\0{json.dumps(cols)}".encode()).hexdigest()
    spec = scenario.sweep
    return {
        "format": FORMAT,
        "nonholo": __version__,
        "scenario": scenario.name,
        "key": key,
        "sweep": spec.to_dict(),
        "n_chunks": spec.n_chunks,
        "resolved": RESOLVED,
        "table": TABLE,
    }


def _part(out: Path, index: int) -> Path:
    return out / PARTS / f"part-{index:06d}.parquet"


def _check_folder(out: Path, manifest: dict, resume: bool) -> None:
    """Refuse a folder of another sweep (or of this one without --resume)."""
    path = out / MANIFEST
    if not path.is_file():
        return
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"{path} is not a readable sweep manifest ({exc}); remove it or use another --out") from None
    if not resume:
        raise InputError(f"{out} holds a sweep already ({MANIFEST}); continue it with --resume, or give another --out")
    if old.get("key") != manifest["key"]:
        what = [k for k in ("nonholo", "scenario", "sweep") if old.get(k) != manifest.get(k)] or ["the resolved scenario"]
        raise InputError(
            f"{out} holds another sweep: its {', '.join(what)} differ(s) from this one (manifest hash {str(old.get('key'))[:12]}… "
            f"against {manifest['key'][:12]}…); --resume needs the same scenario, --samples, --seed and nonholo version"
        )


def _finished(pq, out: Path, spec: SweepSpec, names: list[str]) -> set[int]:
    """Chunks whose part file exists, reads and has the expected rows and columns (others are run again)."""
    done = set()
    folder = out / PARTS
    if not folder.is_dir():
        return done
    for tmp in folder.glob(".part-*"):  # the temporary file of a part being written when the process was killed
        tmp.unlink(missing_ok=True)
    for path in folder.glob("part-*.parquet"):
        try:
            index = int(path.stem.split("-")[1])
            meta = pq.read_metadata(path)
            a, b = spec.chunk_range(index)
            ok = 0 <= index < spec.n_chunks and meta.num_rows == b - a and meta.schema.to_arrow_schema().names == names
        except Exception:  # a part that does not read (or any other damage) is run again
            ok = False
        if ok:
            done.add(index)
        else:
            path.unlink(missing_ok=True)
    return done


def _chunk_table(pa, schema, columns, draws: dict, outcome: dict):
    arrays = []
    for c, f in zip(columns, schema):
        if c.name == "status":
            values = status_names(outcome["status"])
        elif c.name == "verdict":
            values = verdict_names(outcome["verdict"])
        elif c.name in ("message", "impossible_estimates"):
            values = [str(m) for m in outcome[c.name]]
        else:
            values = np.asarray(draws[c.name] if c.name in draws else outcome[c.name])
        arrays.append(pa.array(values, type=f.type))
    return pa.Table.from_arrays(arrays, schema=schema)


def _write_part(pq, out: Path, index: int, table) -> None:
    atomic_write(_part(out, index), lambda tmp: pq.write_table(table, tmp))


def _allow(scenario: Scenario) -> bool:
    return bool(scenario.provenance.get("allow_code"))
