"""Where the ideal model breaks on a MuJoCo robot: sweeps of the wheel friction and the robot's mass (docs/mujoco.md)."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cases import PAPER_DEFAULTS
from ..files import atomic_write_text
from .mujoco_case import mujoco_case, mujoco_plant, optional_number

__all__ = ["limits_study", "LimitsStudy", "lateral_friction_limit", "PAPER_FRICTIONS", "REFERENCE_FRICTIONS", "MASS_SWEEPS"]

#: Wheel friction coefficients of the friction sweep from the paper's initial state.
PAPER_FRICTIONS = (20.0, 10.0, 5.0, 4.0, 3.0, 2.5, 2.0, 1.75, 1.5, 1.25, 1.0, 0.75, 0.5)
#: Wheel friction coefficients of the friction sweep started on the circle (no start-up burst).
REFERENCE_FRICTIONS = (5.0, 1.0, 0.5, 0.3, 0.25, 0.22, 0.2, 0.18, 0.15, 0.1)
#: (wheel friction, effective masses m in kg) of the mass sweeps (the chassis' mass changes, I0 is kept).
MASS_SWEEPS = ((1.0, (0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0, 4.0)), (5.0, (0.2, 0.25, 0.3, 0.4, 0.5, 1.0, 2.0, 4.0)))


# ------------------------------------------------------------------ where the ideal model breaks
@dataclass(frozen=True)
class LimitsStudy:
    """Rows of the friction and mass sweeps (:func:`limits_study`) with the thresholds the physics predicts.

    Attributes
    ----------
    friction_rows, mass_rows : list of dict
        One per run: ``series``, ``start``, ``wheel_friction``, ``m``, ``I0``, ``status``, ``tracking_status``,
        ``t_reached``, ``final_position_error``, ``max_wheel_slip``, ``max_lateral_slip``, ``slip_time``,
        ``max_traction_ratio``, ``estimates``, ``message``.
    nominal_mass, nominal_inertia : float
        m (kg) and I0 (kg·m²) of the robot in the friction sweeps.
    lateral_limit : float
        :func:`lateral_friction_limit`: the friction below which the wheels cannot hold the circle.
    startup_ratio : float
        Peak traction/load ratio a wheel needed at μ = 20 from the paper's initial state (no slip).
    """

    friction_rows: list = field(default_factory=list)
    mass_rows: list = field(default_factory=list)
    nominal_mass: float = 0.5
    nominal_inertia: float = 0.5
    lateral_limit: float = 0.0
    startup_ratio: float = 0.0

    def friction_lines(self):
        return [(self.lateral_limit, "circle: M v ω / wheel load"), (self.startup_ratio, "start-up: peak traction / load")]

    def mass_lines(self):
        return []

    COLUMNS = (
        "series",
        "start",
        "wheel_friction",
        "m",
        "status",
        "tracking_status",
        "t_reached",
        "final_position_error",
        "max_wheel_slip",
        "max_lateral_slip",
        "slip_time",
        "max_traction_ratio",
    )

    def to_csv(self, path) -> Path:
        """Every row (the columns of :attr:`COLUMNS` and the estimates), atomically."""
        buf = io.StringIO()
        writer = csv.writer(buf)
        writer.writerow([*self.COLUMNS, "m_hat", "I0_hat", "message"])
        for r in self.friction_rows + self.mass_rows:
            est = r["estimates"] or [None, None]
            writer.writerow([_cell(r[k]) for k in self.COLUMNS] + [_cell(est[0]), _cell(est[1]), r["message"]])
        return atomic_write_text(path, buf.getvalue())

    def table(self) -> str:
        """A Markdown table of the rows (what docs/mujoco.md shows)."""
        head = "| sweep | start | μ | m [kg] | outcome | final error [m] | max wheel slip [m/s] | max lateral slip [m/s] | slipping [s] | peak traction/load |"
        lines = [head, "|" + "---|" * 10]
        for r in self.friction_rows + self.mass_rows:
            outcome = r["tracking_status"] if r["status"] == "success" else f"lost at {r['t_reached']:.2f} s ({r['status']})"
            lines.append(
                f"| {r['series']} | {r['start']} | {r['wheel_friction']:g} | {r['m']:.3g} | {outcome} | {optional_number(r['final_position_error'], '.2e')} | "
                f"{optional_number(r['max_wheel_slip'], '.2g')} | {optional_number(r['max_lateral_slip'], '.2g')} | {optional_number(r['slip_time'], '.3g')} | {optional_number(r['max_traction_ratio'], '.3g')} |"
            )
        return "\n".join(lines)


def _cell(v):
    if v is None:
        return ""
    return f"{v:.6g}" if isinstance(v, float) else v


#: q(0), q̇(0) on the paper's circle q_d = (2 cos t, 2 sin t, t) at t = 0.
ON_REFERENCE = {"q0": (2.0, 0.0, 0.0), "dq0": (0.0, 2.0, 1.0)}


def lateral_friction_limit(plant) -> float:
    """The friction below which the wheels cannot hold the paper's circle: M v ω / (the wheels' rest load).

    M is the robot's mass (what the centripetal force acts on), v ω = radius × rate² of the reference, the load the
    vertical force on the wheels at rest (the casters carry the rest of the weight); v ω / g when the wheels carry it all.
    """
    vw = float(PAPER_DEFAULTS["radius"]) * float(PAPER_DEFAULTS["angular_rate"]) ** 2
    return plant.effective.total_mass * vw / float(np.sum(plant.rest_wheel_load))


def _limit_row(series: str, start: str, plant, res) -> dict:
    m = res.metrics()
    return {
        "series": series,
        "start": start,
        "wheel_friction": float(plant.wheel_friction()[0]),
        "m": float(plant.effective.m),
        "I0": float(plant.effective.I0),
        "status": str(res.status),
        "tracking_status": m["tracking_status"],
        "t_reached": float(res.t[-1]) if res.t.size else 0.0,
        "final_position_error": m["final_position_error"],
        "max_wheel_slip": m.get("max_wheel_slip"),
        "max_lateral_slip": m.get("max_lateral_slip"),
        "slip_time": m.get("slip_time"),
        "max_traction_ratio": m.get("max_traction_ratio"),
        "estimates": m["estimates"],
        "message": res.message,
    }


def _one(series, start, plant, t_final, control_rate, record_interval, progress) -> dict:
    case = mujoco_case(plant, t_final=t_final, **(ON_REFERENCE if start == "on_reference" else {}))
    res = plant.run(case, control_rate=control_rate, record_interval=record_interval)
    row = _limit_row(series, start, plant, res)
    if progress is not None:
        progress(row)
    return row


def limits_study(
    *,
    paper_frictions=PAPER_FRICTIONS,
    reference_frictions=REFERENCE_FRICTIONS,
    mass_sweeps=MASS_SWEEPS,
    t_final: float = 20.0,
    control_rate: float = 1000.0,
    record_interval: float = 0.02,
    mjcf=None,
    progress=None,
) -> LimitsStudy:
    """Lower the wheel friction and change the robot's mass until the wheels slip and tracking is lost.

    Parameters
    ----------
    paper_frictions, reference_frictions : sequence of float
        Wheel friction coefficients of the runs from the paper's q(0) (the start-up torque burst) and of the runs
        started on the circle (only the steady lateral force v ω m is asked of the wheels).
    mass_sweeps : sequence of (friction, masses)
        For each friction, effective masses m (kg) reached by changing the chassis' mass (I0 kept), from the paper's q(0).
    t_final, control_rate, record_interval : float
        Horizon (s), controller rate (Hz) and record interval (s) of every run.
    mjcf : path, optional
        The MJCF (default: the shipped robot).
    progress : callable (row dict), optional
        Called after each run.

    Returns
    -------
    LimitsStudy
    """
    base = mujoco_plant(mjcf)
    fixed = base.effective.m - float(base.model.body_mass[base.index.chassis_body])  # what the chassis does not carry
    friction_rows = [
        _one("friction", "paper", mujoco_plant(mjcf, wheel_friction=mu), t_final, control_rate, record_interval, progress)
        for mu in paper_frictions
    ]
    friction_rows += [
        _one("friction", "on_reference", mujoco_plant(mjcf, wheel_friction=mu), t_final, control_rate, record_interval, progress)
        for mu in reference_frictions
    ]
    mass_rows = []
    for mu, masses in mass_sweeps:
        for target in masses:
            plant = mujoco_plant(mjcf, wheel_friction=mu, chassis_mass=target - fixed)
            mass_rows.append(_one(f"mass, μ = {mu:g}", "paper", plant, t_final, control_rate, record_interval, progress))
    ratios = [r["max_traction_ratio"] for r in friction_rows if r["start"] == "paper" and r["wheel_friction"] == max(paper_frictions)]
    return LimitsStudy(
        friction_rows=friction_rows,
        mass_rows=mass_rows,
        nominal_mass=float(base.effective.m),
        nominal_inertia=float(base.effective.I0),
        lateral_limit=lateral_friction_limit(base),
        startup_ratio=float(ratios[0]) if ratios and ratios[0] is not None else 0.0,
    )
