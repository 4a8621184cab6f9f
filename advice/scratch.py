"""Scratch vectors for compiled loops that count no references.

numba counts references to every array it holds (atomic increments and decrements, and the
code for them); a large inlined loop spends most of its compilation on that code. The loop
compiled with ``_nrt=False`` (:func:`advice.step_source.entry_point`) has none, but then numba
cannot allocate in it either. Its scratch comes from :func:`zeros_floats` and
:func:`zeros_ints`, which allocate a counted vector (one reference, the loop's), and goes back
through :func:`release` when the loop is done with it. Where references are counted, the
same calls allocate a vector numba releases itself, so a loop's source is the same in both.
"""

from __future__ import annotations

from llvmlite import ir as llvm_ir
from numba.core import cgutils, types
from numba.core.runtime.context import NRTContext
from numba.extending import intrinsic
from numba.np.arrayobj import populate_array

__all__ = ["zeros_floats", "zeros_ints", "release"]

_ALIGN = 32  #: numba's own alignment of an array's data


def _zeros(dtype):
    array_type = types.Array(dtype, 1, "C")

    def typer(typingctx, n):
        if not isinstance(n, types.Integer):
            return None

        def codegen(context, builder, signature, args):
            counted = NRTContext(context, True)  # the allocation counts, whatever the loop does
            length = context.cast(builder, args[0], signature.args[0], types.intp)
            itemsize = context.get_constant(types.intp, context.get_abi_sizeof(
                context.get_data_type(dtype)))
            nbytes = builder.mul(length, itemsize)
            meminfo = counted.meminfo_alloc_aligned(builder, size=nbytes, align=_ALIGN)
            data = counted.meminfo_data(builder, meminfo)
            cgutils.memset(builder, data, nbytes, 0)
            ary = context.make_array(array_type)(context, builder)
            populate_array(
                ary, data=builder.bitcast(data, ary.data.type), shape=[length],
                strides=[itemsize], itemsize=itemsize, meminfo=meminfo,
            )
            return ary._getvalue()

        return array_type(n), codegen

    return typer


zeros_floats = intrinsic(_zeros(types.float64))
zeros_floats.__doc__ = "``np.zeros(n)``, allocated even where the caller counts no references."
zeros_ints = intrinsic(_zeros(types.int64))
zeros_ints.__doc__ = ("``np.zeros(n, dtype=np.int64)``, allocated even where the caller counts "
                      "no references.")


@intrinsic
def release(typingctx, array):
    """Drop the loop's reference to ``array``, the scratch :func:`zeros_floats` or
    :func:`zeros_ints` gave: ``NRT_decref`` of its meminfo in a function compiled without
    reference counting; where references are counted, nothing (numba drops it after this
    last use), so the array lives at least to here in either case."""
    if not isinstance(array, types.Array):
        return None

    def codegen(context, builder, signature, args):
        if context.enable_nrt:
            return context.get_dummy_value()
        meminfo = context.make_array(signature.args[0])(context, builder, args[0]).meminfo
        fnty = llvm_ir.FunctionType(llvm_ir.VoidType(), [cgutils.voidptr_t])
        builder.call(cgutils.get_or_insert_function(builder.module, fnty, "NRT_decref"),
                     [meminfo])
        return context.get_dummy_value()

    return types.none(array), codegen
