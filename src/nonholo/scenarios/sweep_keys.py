"""What a sweep may vary: the keys the batch engine changes per run (:data:`PER_RUN`), the refused ones with
their reasons, and what a key needs in the base scenario (see :mod:`nonholo.scenarios.sweep`)."""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..simulation.case import Case
from .schema import section

#: Random draws per grid point when ``samples`` is absent and some key is drawn at random.
DEFAULT_SAMPLES = 1000

#: A key path: dotted names, optionally one index (``initial.q0[2]``).
_PATH = re.compile(r"^(?P<name>[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*)(?:\[(?P<index>\d+)\])?$")


@dataclass(frozen=True)
class PerRun:
    """Where a per-run key goes and what the base scenario must have for it.

    ``target``: ``q0``, ``dq0`` (initial state), ``estimates`` (β̂(0)), ``plant`` (true plant parameters),
    ``gains`` (controller gains), ``conditions`` (a condition's packed block), ``seed`` (the noise seed),
    ``safeguards`` (the adaptation safeguards' blocks).  ``needs``: "" (always), ``conditions`` (a condition
    other than the input disturbance on: the loop's condition blocks are there), ``sampled`` (a digital controller), ``disturbance``, ``payload`` (that table),
    ``safeguards`` (a safeguard on: the flag SG).
    """

    target: str
    needs: str = ""


#: The keys a sweep can vary per run (``plant.<name>`` and ``conditions.payload.add.<name>`` too).
PER_RUN: dict[str, PerRun] = {
    "initial.q0": PerRun("q0"),
    "initial.dq0": PerRun("dq0"),
    "controller.initial_estimates": PerRun("estimates"),
    "gains.k1": PerRun("gains"),
    "gains.damping": PerRun("gains"),
    "gains.adaptation": PerRun("gains"),
    "gains.force_gain": PerRun("gains"),
    "conditions.torque_limit": PerRun("conditions", "conditions"),
    "conditions.torque_rate_limit": PerRun("conditions", "sampled"),
    "conditions.noise_q_std": PerRun("conditions", "sampled"),
    "conditions.noise_dq_std": PerRun("conditions", "sampled"),
    "conditions.friction_viscous": PerRun("conditions", "conditions"),
    "conditions.friction_coulomb": PerRun("conditions", "conditions"),
    "conditions.friction_velocity": PerRun("conditions", "conditions"),
    "conditions.seed": PerRun("seed"),
    "conditions.disturbance.amplitude": PerRun("conditions", "disturbance"),
    "conditions.disturbance.frequency": PerRun("conditions", "disturbance"),
    "conditions.disturbance.phase": PerRun("conditions", "disturbance"),
    "conditions.disturbance.bandwidth": PerRun("conditions", "disturbance"),
    "conditions.payload.time": PerRun("conditions", "payload"),
    "adaptation.projection_lower": PerRun("safeguards", "safeguards"),
    "adaptation.projection_upper": PerRun("safeguards", "safeguards"),
    "adaptation.leakage": PerRun("safeguards", "safeguards"),
}

#: Why the other numeric keys cannot vary per run (by key path, else by section).
REFUSED: dict[str, str] = {
    "model": "the controller's nominal model: it also sets the true plant unless [plant] gives it, and defaults derived "
    "when the case is built; vary the true plant with plant.<name>",
    "reference": "the reference is checked against the plant and Assumption 1 and feeds the gain synthesis when the case "
    "is built: one reference per sweep (make one sweep per reference)",
    "gains.K": "K comes with the P of its certificate (18), computed when the case is built; a per-run K would keep the "
    "base P (make one sweep per K)",
    "synthesis": "the gain synthesis (LMI (19)) runs once, when the case is built",
    "simulation": "the horizon, the integrator and the recording are shared by every run of a batch call",
    "conditions.control_rate": "the digital controller's rate is an argument of the whole sampled-loop batch",
    "conditions.control_substeps": "the plant's substeps per period are an argument of the whole sampled-loop batch",
    "conditions.delay": "the delay (whole periods and phase) is an argument of the whole sampled-loop batch",
    "conditions.disturbance.kind": "the disturbance's kind fixes which loop parameters it feeds",
    "initial.lateral_offset": "it only sets q0 when q0 is absent; vary initial.q0[i]",
    "sweep": "the sweep's own settings",
    "": "not a per-run input",
}

#: What a per-run key needs in the base scenario, and why.
NEEDS = {
    "conditions": "acts through the conditions' blocks (friction, limits, noise), which the loop has only when the base "
    "scenario has a condition other than an input disturbance on; turn one on in the base scenario, e.g. conditions.torque_limit = 1e12 "
    "(a limit never reached)",
    "sampled": "acts on a digital controller only: the base scenario needs conditions.control_rate",
    "disturbance": "needs a [conditions.disturbance] table in the base scenario (its kind fixes which loop parameters it feeds)",
    "payload": "needs a [conditions.payload] table in the base scenario",
    "safeguards": "the safeguards' code is compiled out when the base scenario has none (structure flag SG); give the "
    "base scenario a safeguard, e.g. adaptation.projection_lower = -1e12 (a bound never reached)",
}


# ------------------------------------------------------------------ what may vary
def _split(path: str) -> tuple[str, str, str]:
    """(section, key, sub-key) of a dotted key path (``conditions.payload.add.m`` → conditions.payload, add, m)."""
    parts = path.split(".")
    for cut in range(len(parts) - 1, -1, -1):
        sec = ".".join(parts[:cut])
        if section(sec) is not None:
            rest = parts[cut:]
            return sec, rest[0] if rest else "", ".".join(rest[1:])
    return "", parts[0], ".".join(parts[1:])


def why_not_per_run(name: str) -> str | None:
    """Why key ``name`` (no index) cannot vary per run, or None if it can (given what the base needs)."""
    sec, key, sub = _split(name)
    if sec == "plant" or name in PER_RUN or (sec == "conditions.payload" and key == "add" and sub):
        return None
    for prefix in (name, f"{sec}.{key}" if sec else key, sec, sec.split(".")[0]):
        if prefix in REFUSED:
            return REFUSED[prefix]
    return REFUSED[""]


def _per_run_target(name: str) -> PerRun:
    sec, key, _ = _split(name)
    if sec == "plant":
        return PerRun("plant")
    if sec == "conditions.payload" and key == "add":
        return PerRun("conditions", "payload")
    return PER_RUN[name]


def _base_has(needs: str, case: Case) -> bool:
    cond = case.conditions
    return {
        "": True,
        "conditions": cond.in_loop,  # the loop's condition blocks are there (an input disturbance alone does not put them)
        "sampled": cond.sampled,
        "disturbance": cond.disturbance is not None,
        "payload": cond.payload is not None,
        "safeguards": case.controller.safeguards.active,
    }[needs]


def _lookup(resolved: dict, sec: str, key: str, sub: str):
    node = resolved
    for part in sec.split(".") if sec else ():
        node = node.get(part, {}) if isinstance(node, dict) else {}
    value = node.get(key) if isinstance(node, dict) else None
    if sub:
        value = (value or {}).get(sub, 0.0) if isinstance(value, dict) else None
    return value
