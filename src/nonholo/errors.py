"""Exceptions and warnings of nonholo.

Every error the package raises derives from :class:`NonholoError`, and also
from the built-in class a caller would expect (``ValueError`` for bad input,
``RuntimeError`` for a failed computation), so ``except ValueError`` keeps
working.  Messages say what was wrong, what was expected and how to fix it.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "NonholoError",
    "InputError",
    "ShapeError",
    "AssumptionError",
    "SynthesisError",
    "InfeasibleError",
    "SimulationError",
    "SimulationInterrupted",
    "ResultFileError",
    "MissingExtraError",
    "BlockError",
    "ExportError",
    "NonholoWarning",
    "InaccurateSolveWarning",
    "ForceNotControllableWarning",
    "ForceFeedforwardWarning",
    "check_number",
    "check_shape",
    "check_finite",
]


class NonholoError(Exception):
    """Root of every exception raised by nonholo."""


class InputError(NonholoError, ValueError):
    """An argument has a wrong value (out of range, not finite, unknown key)."""


class ShapeError(InputError):
    """An array argument has the wrong shape."""


class AssumptionError(InputError):
    """A standing assumption of the method is violated (e.g. Assumption 1)."""


class SynthesisError(NonholoError, RuntimeError):
    """Gain synthesis failed (solver error, or a result that fails verification)."""


class InfeasibleError(SynthesisError):
    """The LMI (19) has no solution for the requested data."""


class SimulationError(NonholoError, RuntimeError):
    """A simulation failed (raised under ``on_failure="raise"``); ``result`` holds what it reached."""

    def __init__(self, message: str, result=None):
        super().__init__(message)
        self.result = result


class SimulationInterrupted(KeyboardInterrupt):
    """A simulation was interrupted (Ctrl-C): ``result`` holds the partial run (status ``interrupted``).

    A subclass of ``KeyboardInterrupt`` (not of :class:`NonholoError`: it is the user's stop, not an error), so an
    interrupt still stops the caller unless it asks for the partial result.
    """

    def __init__(self, result):
        t = float(result.t[-1]) if getattr(result, "t", None) is not None and result.t.size else 0.0
        super().__init__(f"simulation interrupted at t = {t:.6g} s")
        self.result = result


class ResultFileError(InputError):
    """A saved result (``result.npz``) is missing, damaged, altered or not a nonholo result file."""


class BlockError(InputError):
    """A block (:mod:`nonholo.blocks`) breaks the protocol: the message names the block, what is wrong and the fix."""


class ExportError(InputError):
    """A controller cannot be exported to C: a stage without kernels, or a kernel construct outside the C subset."""


class MissingExtraError(InputError, ImportError):
    """An optional dependency is not installed; the message names the extra (``nonholo[...]``) that brings it.

    One class for every extra (``nonholo[mujoco]``, ``nonholo[cluster]``, ``nonholo[video]``, …), so a caller
    can catch them all; the plants, studies and plotting packages raise subclasses of it.
    """


class NonholoWarning(UserWarning):
    """Root of nonholo's warning categories."""


class InaccurateSolveWarning(NonholoWarning):
    """A solver reported an inaccurate solution that still passed verification."""


class ForceNotControllableWarning(NonholoWarning):
    """The inputs cannot act along Jᵀ: the constraint force is set by the motion."""


class ForceFeedforwardWarning(NonholoWarning):
    """The force feed-forward uses estimates that need not converge and can make the force error worse."""


def check_number(
    name: str, value, *, positive: bool = False, nonnegative: bool = False, finite: bool = True, integer: bool = False
) -> float:
    """``value`` as a float (or int with ``integer``), or InputError naming ``name``, the value and what is expected.

    Strings, bools and other non-numbers are refused (``"1.0"`` is not a number here).
    """
    import numbers

    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{name}={value!r} must be {kind}, got {type(value).__name__}")
    v = float(value)
    if (finite or integer) and not np.isfinite(v):
        raise InputError(f"{name}={value!r} must be a finite number")
    if integer and v != int(v):
        raise InputError(f"{name}={value!r} must be a whole number")
    if positive and not v > 0:
        raise InputError(f"{name}={value!r} must be positive")
    if nonnegative and not v >= 0:
        raise InputError(f"{name}={value!r} must be >= 0")
    return int(v) if integer else v


def check_shape(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    """Return ``value`` as a float array of exactly ``shape`` or raise.

    Parameters
    ----------
    name : str
        Argument name used in the message.
    value : array_like
        The value to check.
    shape : tuple of int
        Expected shape.

    Raises
    ------
    ShapeError
        If the shape differs, naming expected and found shapes.
    """
    arr = np.asarray(value, dtype=float)
    if arr.shape != tuple(shape):
        raise ShapeError(
            f"{name} has shape {arr.shape}, expected {tuple(shape)}; pass an array of {int(np.prod(shape))} numbers shaped {tuple(shape)}"
        )
    return arr


def check_finite(name: str, value) -> np.ndarray:
    """Return ``value`` as a float array, raising :class:`InputError` on NaN or inf."""
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr)).tolist()
        raise InputError(f"{name} contains non-finite entries at index {bad}: {arr.tolist()}; every entry must be a finite number")
    return arr


def check_numbers(owner: str, name: str, value, *, positive=False, nonnegative=False, allow_inf=False) -> tuple:
    """One number or a list of numbers (per input, per coordinate, …) as a tuple of floats, each checked.

    Messages name ``owner.name`` (and the index for a list); sizes are checked later by :func:`expand_numbers`.
    """
    import math

    items = value if isinstance(value, (list, tuple, np.ndarray)) else [value]
    if len(items) == 0:
        raise InputError(f"{owner}.{name}=[] is empty; give one number for all or one per item")
    out = []
    for i, v in enumerate(items):
        label = f"{owner}.{name}" + (f"[{i}]" if len(items) > 1 else "")
        x = check_number(label, v, positive=positive, nonnegative=nonnegative, finite=not allow_inf)
        if math.isnan(x):
            raise InputError(f"{label}=nan must be a number")
        out.append(x)
    return tuple(out)


def expand_numbers(owner: str, name: str, values: tuple, size: int, what: str) -> np.ndarray:
    """``values`` of :func:`check_numbers` as an array of ``size`` (one value is repeated); ShapeError otherwise."""
    if len(values) == 1:
        return np.full(size, values[0])
    if len(values) != size:
        raise ShapeError(f"{owner}.{name} has {len(values)} values but the model has {size} {what}; give one number or {size}")
    return np.asarray(values, dtype=float)
