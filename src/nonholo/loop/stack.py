"""Scratch arrays of the loop kernels.

Every loop kernel takes its temporaries from :func:`stack_empty`.  Run as
Python it is ``numpy.empty``; in the compiled core the generator binds the
same name to :func:`nonholo.compiled.intrinsics.stack_empty`, a fixed-size
array on the stack of the compiled function (no allocation, kept in
registers once the kernels are inlined).  A scratch array is never returned
or stored: in compiled code its memory is gone when the function returns.
"""

from __future__ import annotations

import numpy as np

__all__ = ["stack_empty"]


def stack_empty(shape: tuple) -> np.ndarray:
    """An uninitialised float64 array of ``shape`` (a tuple of ints)."""
    return np.empty(shape)
