"""The like-for-like rule of ``nonholo compare`` (docs/baselines.md): which conditions each row ran under.

Every torque-level controller runs in the one closed loop and sees all of a scenario's conditions; the kinematic
ideal sees those of :func:`nonholo.simulation.kinematic.kinematic_condition_use`.  A row is comparable only if it
ran under every one; the tables, the report and the figures say so (:data:`CONDITION_COLUMNS`).
"""

from __future__ import annotations

from ..conditions import ConditionUse
from ..simulation.kinematic import kinematic_condition_use

__all__ = ["CONDITION_COLUMNS", "condition_use", "condition_cells", "conditions_md", "conditions_text", "not_comparable", "shown_rows"]

#: Columns after :data:`COLUMNS` (and ``gains``, ``tuning``) in comparison.csv and the last of :data:`ROBUST_COLUMNS`:
#: whether the row ran under every condition of the scenario, why not, the conditions it ran under and those that could
#: not act on it ("; "-separated names of :data:`nonholo.conditions.CONDITION_NAMES`).
CONDITION_COLUMNS = ("comparable", "comparable_reason", "conditions", "not_applied")


def conditions_md(rows, conditions: str) -> str:
    """The conditions paragraph of comparison.md: the scenario's, and each row that did not run under all of them (†)."""
    if not conditions:
        return "**Conditions.** None: every row runs the ideal loop (continuous control, no limits, noise or friction)."
    text = f"**Conditions.** {conditions}."
    apart = [r for r in rows if not r["comparable"]]
    if not apart:
        return text + " Every row ran under all of them: the rows compare like for like."
    items = [
        f"- † `{r['controller']}` ran under {r['conditions'].replace('; ', ', ') or 'none of them'}; {r['comparable_reason']}."
        for r in apart
    ]
    head = " Every other row ran under all of them. A row marked † did not: its `converged` and numbers are not comparable."
    return "\n".join([text + head, *items])


def conditions_text(conditions) -> str:
    """The scenario's active conditions with their values and units (comparison.md, the report, the figures' note)."""
    values = {
        "control_rate": f"{conditions.control_rate:g} Hz" if conditions.sampled else "",
        "delay": f"{conditions.delay:g} s",
        "noise_q_std": f"{_numbers(conditions.noise_q_std)} (q's units)",
        "noise_dq_std": f"{_numbers(conditions.noise_dq_std)} (q̇'s units)",
        "torque_limit": f"{_numbers(conditions.torque_limit)} N·m",
        "torque_rate_limit": f"{_numbers(conditions.torque_rate_limit)} N·m/s",
        "friction": f"viscous {_numbers(conditions.friction_viscous)} N·m·s/rad, Coulomb {_numbers(conditions.friction_coulomb)} N·m",
        "disturbance": conditions.disturbance.kind if conditions.disturbance is not None else "",
        "payload": f"at {conditions.payload.time:g} s" if conditions.payload is not None else "",
    }
    return ", ".join(f"{name} {values[name]}" for name in conditions.active())


def _numbers(values) -> str:
    return ", ".join(f"{v:g}" for v in values) if len(values) > 1 else f"{values[0]:g}"


def condition_use(name: str, case, run=None) -> ConditionUse:
    """Which of ``case``'s conditions controller ``name`` runs under.

    Every torque-level controller runs in the one closed loop and sees all of them; the kinematic ideal sees those of
    :func:`~nonholo.simulation.kinematic.kinematic_condition_use` (its run records them).
    """
    if name == "kinematic":
        return run.conditions if run is not None else kinematic_condition_use(case.conditions, case.plant)
    return ConditionUse.all_of(case.conditions)


def condition_cells(use: ConditionUse) -> dict:
    """The :data:`CONDITION_COLUMNS` of one row."""
    return {
        "comparable": use.comparable,
        "comparable_reason": use.reason,
        "conditions": "; ".join(use.applied),
        "not_applied": "; ".join(name for name, _ in use.not_applied),
    }


def not_comparable(rows) -> dict:
    """{controller: the conditions it did not run under} of the rows that are not comparable (the figures draw them apart)."""
    return {r["controller"]: r["not_applied"] for r in rows if not r["comparable"]}


def shown_rows(rows: list[dict]) -> list[dict]:
    """The rows as the report shows them: a row that did not run under every condition has its ``converged`` marked."""
    from ..report import format_value

    shown = []
    for r in rows:
        key = "converged" if "converged" in r else "converged_share"
        shown.append(r if r["comparable"] else {**r, key: f"{format_value(r[key])} (not comparable)"})
    return shown
