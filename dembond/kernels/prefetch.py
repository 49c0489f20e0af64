"""A software prefetch hint for the bond pass (LLVM's llvm.prefetch).

The bond pass streams a dozen per-bond arrays in step; at 64,000 spheres they no longer fit the
cache, and the hardware prefetcher does not keep up with that many streams: the bond pass ran 70 ns
per bond on one thread (61 with every array in cache). Asking for each array's row two blocks
ahead brought it to 63 in the same run (README, Speed). A prefetch never faults, changes no result.
"""

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def prefetch(typingctx, arr, index):
    """Hint that row `index` of array `arr` will be read soon (index within the array)."""
    sig = types.void(arr, index)

    def codegen(context, builder, signature, args):
        ary_ty, index_ty = signature.args
        ary = context.make_array(ary_ty)(context, builder, args[0])
        row = context.cast(builder, args[1], index_ty, types.intp)
        zero = ir.Constant(row.type, 0)
        ptr = cgutils.get_item_pointer2(context, builder, ary.data, cgutils.unpack_tuple(builder, ary.shape),
                                        cgutils.unpack_tuple(builder, ary.strides), ary_ty.layout,
                                        [row] + [zero] * (ary_ty.ndim - 1), wraparound=False, boundscheck=False)
        i32 = ir.IntType(32)
        byte_ptr = builder.bitcast(ptr, ir.IntType(8).as_pointer())
        hint = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [byte_ptr.type, i32, i32, i32]), "llvm.prefetch.p0")
        # read, keep in every cache level, data cache
        builder.call(hint, [byte_ptr, ir.Constant(i32, 0), ir.Constant(i32, 3), ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return sig, codegen
