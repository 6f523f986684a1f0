"""Low-level numba helpers of the generated simulation core.

:func:`stack_empty` gives a small, fixed-size float64 array that lives on the
stack of the compiled function that calls it (an ``alloca`` in its entry
block).  It costs nothing to create, is never freed, and, because it cannot
alias any other array, LLVM can keep its entries in registers once the
kernels that fill it are inlined.  It must never be returned or stored:
its memory is gone when the function that created it returns.
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["stack_empty"]


@intrinsic(prefer_literal=True)
def stack_empty(typingctx, shape):
    """``stack_empty((d0, d1, ...))``: an uninitialised C-contiguous float64 array.

    The shape must be a tuple of compile-time integer constants (literals or
    module-level int constants of the calling module).
    """
    if not isinstance(shape, types.BaseTuple) or len(shape) == 0:
        return None
    dims = []
    for s in shape:
        if not isinstance(s, types.IntegerLiteral):
            return None
        dims.append(int(s.literal_value))
    if min(dims) < 0:
        return None
    arrty = types.Array(types.float64, len(dims), "C")
    size = 1
    for d in dims:
        size *= d

    def codegen(context, builder, signature, args):
        ary = context.make_array(arrty)(context, builder)
        ptr = cgutils.alloca_once(builder, context.get_data_type(types.float64), size=max(size, 1))
        intp = types.intp
        strides = []
        acc = 8
        for d in reversed(dims):
            strides.append(acc)
            acc *= max(d, 1)
        context.populate_array(
            ary,
            data=ptr,
            shape=[context.get_constant(intp, d) for d in dims],
            strides=[context.get_constant(intp, s) for s in reversed(strides)],
            itemsize=context.get_constant(intp, 8),
            meminfo=None,
        )
        return ary._getvalue()

    return arrty(shape), codegen
