"""How the compiled core emits a loop kernel.

A loop kernel (a function whose first parameter is the binding ``k``) is, by
default, inlined into its caller by the generator: at the source level when
it returns nothing, as ``numba.njit(inline="always")`` when it returns a
value.  :func:`entry` marks the few kernels that become functions of their
own in the compiled module (cached on disk, callable from Python, and not
copied into every caller: the right-hand side, the integrators, the plant
step used by the sampled loop, the real-time update).  :func:`shared` marks a
kernel that returns nothing but is called at several places of the
integrators: there it is compiled once, as a function with the integrators'
flags, instead of being copied into each call site (numba's compile time
grows with the code it types).  The markers change nothing when the kernel
runs as Python.
"""

from __future__ import annotations

__all__ = ["entry", "shared", "emit_kind"]

ENTRY = "entry"
PARALLEL = "parallel"
SHARED = "shared"


def entry(fn=None, *, parallel: bool = False):
    """Mark ``fn`` as an entry point of the compiled core (``parallel``: a ``prange`` loop)."""

    def mark(f):
        f.__loop_emit__ = PARALLEL if parallel else ENTRY
        return f

    return mark(fn) if fn is not None else mark


def shared(fn):
    """Mark ``fn`` (returns nothing) to be one function in the integrators, which call it at several places.

    The integrators are compiled without fastmath, so there the function keeps IEEE arithmetic and its results
    are those of the inlined text bit for bit; elsewhere (entries compiled with fastmath) it is inlined as usual.
    """
    fn.__loop_emit__ = SHARED
    return fn


def emit_kind(fn) -> str | None:
    """``"entry"``, ``"parallel"``, ``"shared"`` or None (inlined)."""
    return getattr(fn, "__loop_emit__", None)
