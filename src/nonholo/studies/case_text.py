"""The text of a case's summary: quantities with units, status and tracking, conditions, the drive, estimates."""

from __future__ import annotations

import numpy as np

from ..conditions import Conditions
from ..jsonable import to_jsonable

__all__ = [
    "FORCE_NOTE",
    "quantity_text",
    "status_text",
    "tracking_text",
    "conditions_lines",
    "electric_lines",
    "unit_text",
    "estimates_text",
    "case_title",
    "paper_summary",
]

FORCE_NOTE = (
    "With two wheel torques the constraint force cannot be assigned: J D^-1 B = 0, so lambda is set by the "
    "motion (lambda = -m v omega, -1 N on the paper's circle) and the paper's lambda_d = 10 N cannot be reached. "
    "Use --actuation full for a variant with an input along J^T."
)


def _fmt(v, spec=".4g"):
    return "n/a" if v is None else format(v, spec)


def quantity_text(v, unit: str, spec: str = ".4g") -> str:
    """``v`` with its unit (``"3.21 s"``), or ``"n/a"`` with no unit when there is no value (a run that never settled)."""
    return "n/a" if v is None else f"{format(v, spec)} {unit}"


def status_text(m: dict) -> str:
    """The status for a summary: ``success``, or ``failed (too_many_steps)`` for a failed run."""
    return m["status"] + (f" ({m['simulation_status']})" if "simulation_status" in m else "")


def tracking_text(m: dict) -> str:
    """The verdict for a summary: ``tracking converged (threshold 0.02 m over the final 5 s)``."""
    win = m.get("convergence_window")
    over = f" over the final {win:.4g} s" if isinstance(win, (int, float)) else ""
    return f"tracking {m['tracking_status']} (threshold {m['tracking_threshold']:g} m{over})"


def _after_payload(m: dict) -> str:
    after = m.get("true_parameters_after_payload")
    return "" if not after else f"; {', '.join(f'{v:g}' for v in after)} after the payload"


def conditions_lines(result) -> list[str]:
    """Summary lines naming the conditions and safeguards a run had on (none for the ideal loop)."""
    lines = []
    cond = result.provenance.get("conditions")
    if cond:
        ideal = to_jsonable(Conditions().to_dict())
        on = {k: v for k, v in to_jsonable(cond).items() if v != ideal.get(k)}
        lines.append("  conditions: " + ", ".join(f"{k} = {v}" for k, v in on.items()) + " (docs/conditions.md)")
    sg = result.provenance.get("safeguards")
    if sg:
        lines.append("  adaptation safeguards: " + ", ".join(f"{k} = {v}" for k, v in sg.items() if v))
    return lines


def electric_lines(m: dict) -> list[str]:
    """Summary lines of an electric drive (none when torque-driven)."""
    if m.get("peak_voltage") is None:
        return []
    est = ", ".join(f"{n}={v:.4g}" for n, v in zip(m["electrical_parameter_names"], m["electrical_estimates"]))
    true = ", ".join(f"{v:.4g}" for v in m["true_electrical_parameters"] or [])
    lines = [
        f"  electric drive (docs/electric.md): peak voltage {m['peak_voltage']:.4g} V, peak current {m['peak_current']:.4g} A, "
        f"final |i - i*| {m['final_current_error']:.3e} A, V_e max increase {_fmt(m['V_e_max_increase'], '.3g')}",
        f"  electrical estimates {est} (true {true})",
    ]
    cmp = m.get("drive_comparison")
    if cmp:
        lines.append(
            f"  torque-driven twin: final position error {_fmt(cmp['torque_driven']['final_position_error'], '.3e')} m "
            f"(voltage-driven {_fmt(cmp['voltage_driven']['final_position_error'], '.3e')} m), max |position difference| "
            f"{cmp['max_position_difference']:.3g} m (drive_comparison.png)"
        )
    return lines


def unit_text(m: dict, key: str) -> str:
    """The unit of metric ``key`` as metrics.json's ``units`` states it ("N·m", or "N / N·m" for one per input)."""
    unit = (m.get("units") or {}).get(key) or ""
    return " / ".join(dict.fromkeys(unit)) if isinstance(unit, list) else unit


def estimates_text(m: dict) -> str:
    """``m=0.4998 kg, I0=0.5003 kg·m² (true 0.5, 0.5)``: the final estimates with their units."""
    units = (m.get("units") or {}).get("estimates") or [""] * len(m["parameter_names"])
    est = ", ".join(f"{n}={v:.4f}{' ' + u if u else ''}" for n, v, u in zip(m["parameter_names"], m["estimates"], units))
    flag = f" — PHYSICALLY IMPOSSIBLE: {', '.join(m['impossible_estimates'])}" if m.get("impossible_estimates") else ""
    return f"{est} (true {', '.join(f'{v:g}' for v in m['true_parameters'])}){flag}"


def case_title(m: dict, command: str) -> str:
    """The title of a case's summary and report: ``nonholo run NAME`` for a scenario, else ``command``."""
    scenario = m.get("scenario", {}).get("name")
    return f"nonholo run {scenario}" if scenario else command


def paper_summary(m: dict, result, sweep=None) -> str:
    K = np.asarray(m["K"]).ravel()
    title = case_title(m, "nonholo paper: Section IV")
    lines = [
        f"{title}, {'two-wheel robot' if not m['force_controllable'] else 'fully actuated variant (input along J^T)'}"
        f"{' driven by DC motors (Section V)' if m.get('peak_voltage') is not None else ''}, t_final = {_fmt(m['t_final'])} s — status {status_text(m)}, {tracking_text(m)} ({m['message']})",
        f"  gain K = [{', '.join(f'{k:.4f}' for k in K)}] ({m['gain_source']}), D = {m['D']:g}, T = {m['T']:g}, "
        f"||F(sI-A-BK)^-1 E||_inf = {m['hinf_norm']:.4f}",
        f"  paper's K = {m['paper_gain_check']['K']}: admissible = {m['paper_gain_check']['admissible']}, "
        f"for T < {m['paper_gain_check']['max_uncertainty']:.4f}",
        f"  final position error {_fmt(m['final_position_error'], '.3e')} m, heading error {_fmt(m['final_heading_error'], '.3e')} rad, "
        f"||y|| {_fmt(m['final_chained_error'], '.3e')}, settling time (0.02 m) {quantity_text(m['settling_time'], 's')}",
        f"  estimates {estimates_text(m)}{_after_payload(m)}; peak |tau| {_fmt(m['peak_torque'])} {unit_text(m, 'peak_torque')}",
        f"  lambda(t_final) = {_fmt(m['lambda_final'])} N, lambda_d = {_fmt(m['lambda_desired'])} N, force_controllable = {m['force_controllable']}",
    ]
    lines += conditions_lines(result)
    lines += electric_lines(m)
    if m.get("identification_verdict"):
        lines.append("  identification: " + m["identification_verdict"])
    if not m["force_controllable"]:
        lines.append("  NOTE: " + FORCE_NOTE)
    elif "lambda_error_predicted" in m:
        lines.append(
            f"  force loop: K_lambda = {np.asarray(m['force_gain']).ravel().tolist()}, final |lambda - lambda_d| = "
            f"{m['lambda_error_final']:.4g} N; predicted (I + K_lambda)^-1 lambda_nat = {m['lambda_error_predicted']:.4g} N "
            f"(lambda_nat = {m['lambda_natural_final']} N)"
        )
    if sweep is not None:
        lines.append("  final force error against K_lambda (force_gain_sweep.csv, force_error_vs_gain.png):")
        lines.append(sweep.table())
    return "\n".join(lines)
