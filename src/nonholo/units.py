"""Units of the names a model, a transform or a reference declares (for figures, tables and metrics).

A model states the units of its coordinates, inputs and parameters where it
knows them (``coordinate_units``, ``input_units``, ``parameter_units``); a
``from_lagrangian`` model takes them from ``units=`` and otherwise from
:func:`guess_unit`, which reads the conventional names (θ, φ → rad;
τ → N·m; f → N; m → kg; I → kg·m²; a first moment m·d → kg·m; lengths → m).
"""

from __future__ import annotations

__all__ = ["guess_unit", "ANGLE_NAMES", "rate_unit", "input_metric_units", "unit_text"]

#: Coordinate names read as angles.
ANGLE_NAMES = ("theta", "phi", "psi", "alpha", "beta", "gamma", "delta", "yaw", "angle")

_LENGTHS = ("r", "L", "d", "a", "ell", "l", "b", "w", "h", "R")


def guess_unit(name: str, kind: str) -> str:
    """The conventional SI unit of ``name`` as a ``kind`` ("q", "tau" or "beta"); "" when nothing can be said."""
    base = name.strip().lstrip("_")
    low = base.lower()
    if kind == "q":
        return "rad" if any(low.startswith(a) for a in ANGLE_NAMES) else "m"
    if kind == "tau":
        if low.startswith("tau"):
            return "N·m"
        if low.startswith("f"):
            return "N"
        return ""
    if kind == "beta":
        if base in ("m", "M") or low.startswith("mass"):
            return "kg"
        if base.startswith("I") or base.startswith("J"):
            return "kg·m²"
        if low.startswith("m_") or low in ("md", "ma", "mr"):
            return "kg·m"
        if base in _LENGTHS:
            return "m"
        return ""
    raise ValueError(f"kind={kind!r}; expected 'q', 'tau' or 'beta'")


def rate_unit(unit: str) -> str:
    """The unit of the time derivative of a quantity in ``unit`` ("m" → "m/s", "" → "1/s")."""
    if not unit or unit == "1":
        return "1/s"
    return f"{unit}/s" if "/" not in unit else f"({unit})/s"


def input_metric_units(input_units) -> dict:
    """Units of the metrics of the inputs τ, from the inputs' own units (the one source for results and sweeps).

    ``peak_torque`` (max |τ_j| over the run and the inputs) is the inputs' unit when they share one, else the
    list of each input's unit (``["N", "N·m"]`` for the car: the peak is in the unit of the input it is
    reached on); ``control_energy`` (∫ τᵀτ dt) is ``(unit)²·s``, ``(N or N·m)²·s`` for mixed inputs.
    """
    units = [str(u) for u in input_units]
    distinct = sorted(set(units))
    return {
        "peak_torque": units[0] if len(distinct) == 1 else units,
        "control_energy": "(" + " or ".join(distinct) + ")²·s",
    }


def unit_text(unit) -> str:
    """A unit as one string: a list of per-item units (one per input, say) as its distinct units, ``"N, N·m"``."""
    if isinstance(unit, (list, tuple)):
        return ", ".join(dict.fromkeys(str(u) for u in unit))
    return str(unit)
