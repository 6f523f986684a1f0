"""The columns of a sweep's table (``runs.parquet``): :func:`table_columns`, the documented schema, with each
column's type, unit and meaning (see :mod:`nonholo.studies.sweep_runs`)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..scenarios import Scenario
from ..scenarios.schema import section
from ..scenarios.sweep import SweepSpec, Variable
from ..status import TRACKING_THRESHOLD, RunStatus, TrackingVerdict, convergence_window
from ..units import guess_unit, input_metric_units, unit_text

#: Scalar outcomes of a run, in table order: (name, type, unit, meaning); unit None: the base case's input metric
#: unit (:func:`nonholo.units.input_metric_units` of the plant's input units: N·m for the paper's robot, "N, N·m"
#: for the car's force and torque).
OUTCOME_METRICS = (
    ("final_position_error", "float64", "m", "distance to the reference position at t_final (NaN: the run failed)"),
    ("final_heading_error", "float64", "rad", "|wrapped heading error| at t_final (NaN: failed)"),
    ("final_chained_error", "float64", "–", "‖y‖, the chained-form tracking error at t_final (NaN: failed)"),
    (
        "settling_time",
        "float64",
        "s",
        "first instant after the last one with a position error above 0.02 m (inf: still above at the end; NaN: failed)",
    ),
    (
        "peak_torque",
        "float64",
        None,
        "max |τ_j| over the run and the inputs, in the unit of the input it is reached on; up to the failure for a failed run",
    ),
    ("control_energy", "float64", None, "∫ τᵀτ dt over the run (up to the failure for a failed run)"),
    ("iae", "float64", "m·s", "∫ |position error| dt, the integral of the absolute position error (NaN: failed)"),
    ("t_end", "float64", "s", "where the run stopped: t_final, or the time of the failure"),
    ("nfev", "int64", "–", "right-hand-side evaluations (control periods for a digital controller)"),
    ("steps", "int64", "–", "accepted integrator steps"),
    ("rejected", "int64", "–", "rejected integrator steps"),
)


@dataclasses.dataclass(frozen=True)
class Column:
    """One column of the results table."""

    name: str
    type: str
    unit: str
    meaning: str

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


# ------------------------------------------------------------------ units
def _parameter_unit(plant, key: str) -> str:
    """The unit of a plant parameter: the schema's, else the plant's unit of that β, else the conventional one."""
    k = section("model.parameters").key(key)
    if k is not None and k.unit:
        return k.unit
    units = dict(zip(plant.parameter_names, plant.units["beta"]))
    return units.get(key) or guess_unit(key, "beta") or "SI"


def _key_unit(path: str, plant) -> str:
    """The unit of a scenario key path (``initial.q0[2]`` → rad), from the schema (a plant parameter's from the plant)."""
    name, _, index = path.partition("[")
    sec_path, _, key = name.rpartition(".")
    if sec_path == "plant":
        return _parameter_unit(plant, key)
    if sec_path == "conditions.payload" or name.startswith("conditions.payload.add."):
        return "SI" if "add." in name else "s"
    if sec_path == "sweep.pose":
        return section("sweep.pose").key(key).unit
    sec = section(sec_path)
    k = sec.key(key) if sec is not None else None
    unit = k.unit if k is not None else ""
    if index and "," in unit:
        parts = [u.strip("() ") for u in unit.replace("(,", ",").split(",")]
        unit = parts[min(int(index.rstrip("]")), len(parts) - 1)]
    return unit or "–"


def _input_meaning(v: Variable | None, path: str) -> str:
    if path == "conditions.seed" and v is None:
        return "noise seed of the run: the base scenario's conditions.seed + sample"
    if v is None:
        return "derived: q(0) from [sweep.pose]"
    return f"drawn input: {v.describe()}"


def table_columns(spec: SweepSpec, scenario: Scenario) -> tuple[Column, ...]:
    """The columns of ``runs.parquet`` / ``runs.csv`` in order (``runs.schema.json``).

    The units come from the base case: the input metrics' from the plant's input units
    (:func:`nonholo.units.input_metric_units`, the same as ``SimulationResult.metric_units``), the estimates'
    from the plant's parameter units.
    """
    plant = scenario.case.plant
    by_path = {v.path: v for v in spec.variables}
    inputs = input_metric_units(plant.units["tau"])
    cols = [
        Column("run", "int64", "–", "run id: grid_point × samples + sample (0 … N − 1)"),
        Column("grid_point", "int64", "–", "index of the grid point (the first grid key varies slowest)"),
        Column("sample", "int64", "–", "index of the random draw (the same draws at every grid point)"),
    ]
    for path in spec.inputs():
        v = by_path.get(path)
        typ = "int64" if (v is not None and v.integer) or path == "conditions.seed" else "float64"
        cols.append(Column(path, typ, _key_unit(path, plant), _input_meaning(v, path)))
    cols += [Column(name, typ, unit_text(inputs[name]) if unit is None else unit, meaning) for name, typ, unit, meaning in OUTCOME_METRICS]
    for b, unit in zip(plant.parameter_names, plant.units["beta"]):
        cols.append(Column(f"final_estimate.{b}", "float64", unit or "SI", f"β̂ of {b} at t_final (NaN: failed)"))
    cols.append(
        Column(
            "impossible_estimates",
            "string",
            "–",
            "the final estimates that are physically impossible (a negative mass or inertia), e.g. 'm = -1.79 kg < 0'; empty if none",
        )
    )
    cols += [
        Column("status", "string", "–", "how the integration ended: a nonholo.RunStatus value (success, diverged, non_finite, …)"),
        Column(
            "verdict",
            "string",
            "–",
            f"converged (position error <= {TRACKING_THRESHOLD:g} m at every observed instant of the final {convergence_window(scenario.t_final):g} s), "
            "not_converged, or diverged (any failure)",
        ),
        Column("message", "string", "–", "what happened in the run, with the time and the cause of a failure"),
    ]
    return tuple(cols)


def status_names(codes: np.ndarray) -> list[str]:
    """RunStatus values of status codes."""
    names = {m.code: m.value for m in RunStatus}
    return [names[int(c)] for c in codes]


def verdict_names(codes: np.ndarray) -> list[str]:
    """TrackingVerdict values of verdict codes ("" for a run without one)."""
    names = {v.code: v.value for v in TrackingVerdict}
    return [names.get(int(c), "") for c in codes]
