"""The honest limits of the electric drive (docs/electric.md §8): a voltage limit, a slow electrical pole, L → 0.

``python -m nonholo.studies.electric`` prints the tables of docs/electric.md (compiled backend, a few
seconds once compiled).  Each row is one run of ``paper_case(drive="electric", ...)`` over 20 s.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from ..backends import simulate
from ..cases import paper_case
from ..errors import ForceNotControllableWarning
from ..motors import DEFAULT_MOTOR

__all__ = [
    "VOLTAGE_LIMITS",
    "INDUCTANCES",
    "SMALL_INDUCTANCES",
    "voltage_limit_study",
    "inductance_study",
    "small_inductance_study",
    "main",
]

#: Supply voltages of the voltage-limit study, V (None: unlimited).
VOLTAGE_LIMITS = (None, 12.0, 10.0, 9.5, 9.0, 8.0, 6.0)
#: Motor inductances of the slow-pole study, H (L/R from 0.45 ms to 0.45 s with R = 2.2 Ω).
INDUCTANCES = (1e-3, 1e-2, 1e-1, 3e-1, 1.0)
#: Inductances of the L → 0 study, H.
SMALL_INDUCTANCES = (1e-3, 3e-4, 1e-4, 3e-5)


def _case(**options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        return paper_case(**options)


def _row(result, limit=None) -> dict:
    m = result.metrics()
    sat = float(np.mean(np.abs(result.voltage) >= limit * (1 - 1e-9))) if limit else 0.0
    return {
        "status": str(result.status),
        "tracking": m["tracking_status"],
        "final_position_error": m["final_position_error"],
        "settling_time": m["settling_time"],
        "peak_voltage": m["peak_voltage"],
        "peak_current": m["peak_current"],
        "final_current_error": m["final_current_error"],
        "V_e_max_increase": m["V_e_max_increase"],
        "saturated_share": sat,
        "final_estimates": [float(v) for v in result.beta_hat[-1]],
        "impossible_estimates": m["impossible_estimates"],
    }


def _estimates(r) -> str:
    """β̂ at the end (m̂, Î0), marked when physically impossible (a negative mass or inertia)."""
    text = ", ".join(f"{v:.3g}" for v in r["final_estimates"])
    return f"{text} (**impossible**: {'; '.join(r['impossible_estimates'])})" if r["impossible_estimates"] else text


def back_emf_need(case) -> float:
    """The voltage the faster wheel needs on the reference at steady speed, N k_b ω_max (V): below it the circle is out of reach."""
    ref = case.reference.sample(case.t_final)
    w = case.plant.input_matrix(ref.q).T @ ref.dq
    m = case.drive.motors_for(case.plant.n_inputs)
    return float(max(abs(wj) * mj.gear_ratio * mj.back_emf_constant for wj, mj in zip(w, m)))


def voltage_limit_study(limits=VOLTAGE_LIMITS, t_final: float = 20.0, backend: str = "compiled") -> list[dict]:
    """One row per supply voltage: tracking, settling, the share of samples with a saturated voltage, V_e's largest increase."""
    rows = []
    for limit in limits:
        case = _case(drive="electric", voltage_limit=limit, t_final=t_final)
        rows.append({"voltage_limit": limit, "back_emf_need": back_emf_need(case), **_row(simulate(case, t_final, backend=backend), limit)})
    return rows


def inductance_study(inductances=INDUCTANCES, voltage_limit=12.0, t_final: float = 20.0, backend: str = "compiled") -> list[dict]:
    """One row per motor inductance (the slow electrical pole L/R), with the supply ``voltage_limit`` (None: unlimited)."""
    rows = []
    for L in inductances:
        motor = dataclasses.replace(DEFAULT_MOTOR, inductance=L)
        case = _case(drive="electric", motor=motor, voltage_limit=voltage_limit, t_final=t_final)
        row = _row(simulate(case, t_final, backend=backend), voltage_limit)
        rows.append({"inductance": L, "time_constant": motor.electrical_time_constant, "voltage_limit": voltage_limit, **row})
    return rows


def small_inductance_study(
    inductances=SMALL_INDUCTANCES, t_final: float = 5.0, exact: bool = True, backend: str = "compiled"
) -> list[dict]:
    """max |q − q_torque| over [0, t_final] against L (the controller's nominal motor exact when ``exact``)."""
    torque = simulate(_case(t_final=t_final), t_final, backend=backend)
    rows = []
    for L in inductances:
        motor = dataclasses.replace(DEFAULT_MOTOR, inductance=L)
        extra = {"motor_nominal": motor} if exact else {}
        res = simulate(_case(drive="electric", motor=motor, t_final=t_final, **extra), t_final, backend=backend)
        rows.append({"inductance": L, "exact": exact, "max_difference": float(np.abs(res.q - torque.q).max())})
    return rows


def _fmt(v, spec=".3g") -> str:
    if v is None:
        return "—"
    if isinstance(v, float) and math.isinf(v):
        return "∞ (not settled)"
    return format(v, spec)


def main() -> None:
    """Print the three tables (markdown)."""
    print(
        "| V_lim [V] | tracking | error at 20 s [m] | settling [s] | saturated share | peak current [A] | max V_e increase "
        "| m̂ [kg], Î0 [kg·m²] at 20 s |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in voltage_limit_study():
        print(
            f"| {_fmt(r['voltage_limit'], 'g')} | {r['tracking']} | {_fmt(r['final_position_error'])} | {_fmt(r['settling_time'])} | "
            f"{r['saturated_share']:.2f} | {_fmt(r['peak_current'])} | {_fmt(r['V_e_max_increase'])} | {_estimates(r)} |"
        )
    for limit in (None, 12.0):
        print(
            "\n| L [H] | L/R [ms] | V_lim | tracking | error at 20 s [m] | settling [s] | peak voltage [V] | peak current [A] | max V_e increase |"
        )
        print("|---|---|---|---|---|---|---|---|---|")
        for r in inductance_study(voltage_limit=limit):
            print(
                f"| {r['inductance']:g} | {1e3 * r['time_constant']:.3g} | {_fmt(limit, 'g')} | {r['tracking']} | {_fmt(r['final_position_error'])} | "
                f"{_fmt(r['settling_time'])} | {_fmt(r['peak_voltage'])} | {_fmt(r['peak_current'])} | {_fmt(r['V_e_max_increase'])} |"
            )
    print("\n| L [H] | nominal motor | max over [0, 5 s] of abs(q − q_torque) [m] |")
    print("|---|---|---|")
    for exact in (True, False):
        for r in small_inductance_study(exact=exact):
            print(f"| {r['inductance']:g} | {'exact' if exact else 'default (L +25 %, R −20 %, k_b +10 %)'} | {r['max_difference']:.3g} |")


if __name__ == "__main__":  # pragma: no cover
    main()
