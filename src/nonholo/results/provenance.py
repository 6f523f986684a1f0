"""The provenance of a result: how it was produced (case, plant, solver or sampling, conditions, gains, versions)."""

from __future__ import annotations

import dataclasses
import datetime
import platform

import numpy as np

from .context import run_context

__all__ = ["provenance"]


def _versions() -> dict:
    import scipy

    from ..version import __version__

    return {"nonholo": __version__, "numpy": np.__version__, "scipy": scipy.__version__, "python": platform.python_version()}


def provenance(case, *, t_final, solver, sampling) -> dict:
    """JSON-serialisable description of how a result was produced."""
    return {
        "case": case.name,
        "case_info": case.info,
        "plant": type(case.plant).__name__,
        "plant_parameters": dataclasses.asdict(case.plant.params),
        "plant_parameter_units": dict(case.plant.physical_units),
        "t_final": float(t_final),
        "solver": dataclasses.asdict(solver) if sampling is None else None,
        "sampling": dataclasses.asdict(sampling) if sampling is not None else None,
        "conditions": None if case.conditions.ideal else case.conditions.to_dict(),
        "safeguards": case.controller.safeguards.to_dict() if case.controller.safeguards.active else None,
        "drive": _drive_record(case),
        "model": getattr(case.plant, "name", type(case.plant).__name__),
        "transform": type(case.controller.transform).__name__,
        "reference": _short_repr(case.controller.reference),
        "force_reference": _short_repr(getattr(case.controller, "force_reference", None)),
        "gains": _gain_record(case.controller.gains),
        "versions": _versions(),
        **run_context(),
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }


def _short_repr(obj, limit: int = 400) -> str | None:
    """``repr(obj)`` cut to ``limit`` characters (None for None)."""
    if obj is None:
        return None
    text = repr(obj)
    if text.startswith("<") and " object at 0x" in text:  # the default repr: name the class and its plain attributes
        plain = {k: v for k, v in vars(obj).items() if not k.startswith("_") and _plain(v)}
        text = f"{type(obj).__name__}({', '.join(f'{k}={v!r}' for k, v in plain.items())})"
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _plain(v) -> bool:
    """A number, a string, or a short tuple of numbers (what a one-line description shows)."""
    if isinstance(v, (bool, int, float, str)):
        return True
    return isinstance(v, tuple) and len(v) <= 6 and all(isinstance(x, (int, float)) for x in v)


def _gain_record(gains) -> dict:
    """The controller gains beyond K and P (which ``case_summary`` holds): k1, the damping and adaptation matrices, K_λ."""
    out = {"k1": float(gains.k1)}
    for name in ("damping", "adaptation", "force_gain"):
        value = getattr(gains, name, None)
        out[name] = None if value is None else np.asarray(value, dtype=float).tolist()
    return out


def _drive_record(case) -> dict | None:
    """The true motors and the current loop of an electric case (None when torque-driven)."""
    drive = getattr(case, "drive", None)
    if drive is None:
        return None
    return {"motors": drive.to_dict(), "current_loop": case.controller.current_loop.to_dict()}
