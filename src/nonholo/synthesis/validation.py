"""Argument checks shared by the gain-synthesis modules (Jin & Fu, Section III-B).

Every public function of :mod:`nonholo.synthesis` validates its arguments
through these helpers, so the messages are the same whichever entry point
is used.  They raise :class:`~nonholo.errors.InputError` for a malformed
argument, :class:`~nonholo.errors.AssumptionError` when Assumption 1
(``|D| > T > 0``) fails and :class:`~nonholo.errors.ShapeError` for a gain
of the wrong shape.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from ..errors import AssumptionError, InputError, ShapeError, check_finite

__all__ = [
    "check_dimension",
    "check_real",
    "check_positive",
    "check_positive_int",
    "check_assumption1",
    "check_decay_rate",
    "check_gain_bound",
    "check_gain_shape",
    "as_float_array",
    "readonly_copy",
]


def check_dimension(n) -> int:
    """Chained-form dimension ``n`` as an ``int >= 3``.

    Parameters
    ----------
    n : int
        Dimension of the chained form; the error ``Y = (y2, ..., yn)`` has
        ``n - 1 >= 2`` states.

    Returns
    -------
    int

    Raises
    ------
    InputError
        ``n`` is not an integer (``bool`` included) or ``n < 3``.
    """
    if isinstance(n, bool) or not isinstance(n, numbers.Integral):
        raise InputError(f"n must be an integer >= 3 (dimension of the chained form), got {n!r}")
    if n < 3:
        raise InputError(f"n must be >= 3 (the chained-form error Y = (y2..yn) needs n-1 >= 2 states), got n={n}")
    return int(n)


def check_real(name: str, value) -> float:
    """``value`` as a finite ``float`` (``bool`` rejected).

    Parameters
    ----------
    name : str
        Argument name used in the message.
    value : real number

    Returns
    -------
    float

    Raises
    ------
    InputError
        Not a real number (strings such as ``"1.0"`` included), or not finite.
    """
    if isinstance(value, (bool, np.bool_, str, bytes, bytearray)):
        raise InputError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {v}")
    return v


def check_positive(name: str, value) -> float:
    """``value`` as a finite ``float > 0`` (e.g. ``margin``, ``decay_tol``).

    Raises
    ------
    InputError
        Not a finite real number, or ``<= 0``.
    """
    v = check_real(name, value)
    if v <= 0:
        raise InputError(f"{name} must be > 0, got {v}")
    return v


def check_positive_int(name: str, value) -> int:
    """``value`` as an ``int >= 1`` (``bool`` rejected), e.g. ``search_iters``.

    Raises
    ------
    InputError
        Not an integer, or ``< 1``.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise InputError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def check_assumption1(D, T) -> tuple[float, float]:
    """Nominal drift ``D`` and uncertainty bound ``T`` with ``|D| > T > 0`` (Assumption 1).

    Parameters
    ----------
    D : float
        Nominal value of ``d(t) = u1d(t)``.
    T : float
        Bound of the uncertainty, ``|d(t) - D| < T``.

    Returns
    -------
    (float, float)
        ``(D, T)``.

    Raises
    ------
    InputError
        Non-finite values or ``T <= 0``.
    AssumptionError
        ``|D| <= T``.
    """
    D = check_real("D", D)
    T = check_real("T", T)
    if T <= 0.0:
        raise InputError(f"T must be > 0 (bound of the uncertainty |d(t) - D| < T), got T={T}")
    if not abs(D) > T:
        raise AssumptionError(
            f"Assumption 1 requires |D| > T > 0, got D={D}, T={T} (|D|={abs(D)}); choose the nominal drift D and the bound T with T < |D|"
        )
    return D, T


def check_decay_rate(decay_rate) -> float:
    """Decay rate ``α >= 0`` of ``A + BK + αI`` (``None`` means 0).

    Raises
    ------
    InputError
        Non-finite or negative.
    """
    if decay_rate is None:
        return 0.0
    a = check_real("decay_rate", decay_rate)
    if a < 0.0:
        raise InputError(f"decay_rate must be >= 0, got {a}")
    return a


def check_gain_bound(gain_bound) -> float | None:
    """Bound ``> 0`` on ``‖K‖_2``, or ``None`` for no bound.

    Raises
    ------
    InputError
        Non-finite or ``<= 0``.
    """
    if gain_bound is None:
        return None
    g = check_real("gain_bound", gain_bound)
    if g <= 0.0:
        raise InputError(f"gain_bound must be > 0 (a bound on ||K||_2), got {g}")
    return g


def check_gain_shape(K, n: int, name: str = "K") -> np.ndarray:
    """Gain ``K`` of ``u2 = u2d + K Y`` as a finite float array of shape (1, n-1).

    Parameters
    ----------
    K : array_like, shape (n-1,) or (1, n-1)
        One gain per error state ``y2..yn``.
    n : int
        Chained-form dimension.
    name : str, default "K"
        Argument name used in the message (``"W"`` for the LMI variable).

    Returns
    -------
    ndarray, shape (1, n-1)

    Raises
    ------
    ShapeError
        Any other shape.
    InputError
        Non-finite entries.
    """
    m = n - 1
    arr = as_float_array(name, K, f"({m},) or (1, {m}) gains")
    if arr.shape == (m,):
        arr = arr.reshape(1, m)
    if arr.shape != (1, m):
        raise ShapeError(f"{name} has shape {arr.shape}, expected ({m},) or (1, {m}) for n={n} (one gain per error state y2..y{n})")
    return check_finite(name, arr)


def as_float_array(name: str, value, expected: str = "numbers") -> np.ndarray:
    """``value`` as a float array; InputError naming ``name`` for text, containers of non-numbers or ragged lists.

    Strings (``"1.0"`` too), bytes, complex or boolean entries and objects that
    are not numbers are refused; ``None`` entries become NaN (refused later by
    the finiteness checks).

    Raises
    ------
    InputError
        ``value`` is not an array of real numbers (``expected`` says what is).
    """

    def refuse(detail: str) -> InputError:
        shown = repr(value)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        return InputError(f"{name}={shown} must be an array of real numbers ({expected}); {detail}")

    if isinstance(value, (str, bytes, bytearray, dict, set, frozenset)):
        raise refuse(f"got {type(value).__name__}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise refuse(f"it cannot be read as an array ({exc})") from None
    if raw.dtype.kind in "iuf":
        return raw.astype(float, copy=False)
    if raw.dtype.kind != "O":
        raise refuse(f"its entries are of type {raw.dtype}")
    bad = [v for v in raw.ravel().tolist() if not (v is None or (isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))))]
    if bad:
        raise refuse(f"entry {bad[0]!r} ({type(bad[0]).__name__}) is not a real number")
    try:
        return raw.astype(float)
    except (TypeError, ValueError) as exc:  # pragma: no cover - every entry is a real number or None
        raise refuse(str(exc)) from None


def readonly_copy(a) -> np.ndarray:
    """Read-only float copy of ``a`` (same shape), for the frozen result classes."""
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a
