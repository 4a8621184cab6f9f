"""Borrowed views: arrays without a reference count, for the compiled hot loop.

numba counts references to every array with atomic operations: each time an inlined step
unpacks a tuple of arrays or passes an array on, it increments and later decrements the
array's count, some 80 atomic operations per agent-step in :func:`advice.kernels.run_episodes`,
which cost more than the step's arithmetic (and make two threads contend for the same
counters, since every run's view shares its parent's count).

:func:`borrowed` returns the same array (or tuple of arrays, nested) with no reference count
attached (a null meminfo, which numba's incref and decref skip). The caller must keep the
original alive for as long as the borrowed view is used and must never return it or store it
anywhere that outlives the call: in this library, a kernel borrows its own arguments for the
duration of its loop.
"""

from __future__ import annotations

from numba.core import cgutils, types
from numba.extending import intrinsic

__all__ = ["borrowed"]


def _borrow(context, builder, ty, value):
    """``value`` of numba type ``ty`` with every array in it detached from its meminfo."""
    if isinstance(ty, types.Array):
        src = context.make_array(ty)(context, builder, value)
        dst = context.make_array(ty)(context, builder)
        for name in ("data", "shape", "strides", "itemsize", "nitems"):
            setattr(dst, name, getattr(src, name))
        dst.meminfo = cgutils.get_null_value(dst.meminfo.type)
        dst.parent = cgutils.get_null_value(dst.parent.type)
        return dst._getvalue()
    if isinstance(ty, types.BaseTuple):
        out = cgutils.get_null_value(value.type)
        for i, item_ty in enumerate(ty):
            item = _borrow(context, builder, item_ty, builder.extract_value(value, i))
            out = builder.insert_value(out, item, i)
        return out
    # Anything else (scalars, functions) is passed on; a counted object gets its own reference,
    # as the caller will release the result.
    if context.enable_nrt:
        context.nrt.incref(builder, ty, value)
    return value


@intrinsic
def borrowed(typingctx, value):
    """``value`` (an array or a tuple of arrays, nested) as borrowed views: no reference count.

    Use only inside a compiled function, on arrays that outlive every use of the result.
    """

    def codegen(context, builder, signature, args):
        return _borrow(context, builder, signature.args[0], args[0])

    return value(value), codegen
