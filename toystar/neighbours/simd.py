"""A vector instruction numba does not reach by itself: the compaction of a neighbour
list build.

A build tests a particle against ~120 candidates to keep its ~18 neighbours (N = 10^5,
list rebuilt every step). The test vectorises (a mask); keeping the neighbours, in
order, did not: ``index[o] = J[t]; o += mask[t]`` is a loop with a store whose place
depends on the loop before, which LLVM leaves scalar, and it took a third of the
build. ``compress8`` keeps 8 candidates a call with LLVM's ``masked.compressstore``:
one ``vpcompressd`` on a CPU with AVX-512 (3x faster a candidate, measured alone), a
scalar sequence of stores on any other (LLVM expands it; the same entries either
way).
"""

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def compress8(typingctx, out, o, values, mask, t):
    """out[o:o+k] = the values[t:t+8] whose mask[t:t+8] is not 0, in order; returns k.

    out a uint32 array, values an int64 array (truncated to 32 bits), mask an int8 or
    int64 array; values and mask must have 8 entries from t on (pad them), out room
    for k from o."""
    if not (isinstance(out, types.Array) and out.dtype == types.uint32 and isinstance(values, types.Array)
            and values.dtype == types.int64 and isinstance(mask, types.Array)
            and mask.dtype in (types.int8, types.int64)):
        return None
    mask_bits = mask.dtype.bitwidth
    sig = types.int64(out, o, values, mask, t)

    def codegen(context, builder, signature, args):
        out_arr, at, values_arr, mask_arr, start = args
        out_data = context.make_array(signature.args[0])(context, builder, out_arr).data
        values_data = context.make_array(signature.args[2])(context, builder, values_arr).data
        mask_data = context.make_array(signature.args[3])(context, builder, mask_arr).data
        i64x8 = ir.VectorType(ir.IntType(64), 8)
        i32x8 = ir.VectorType(ir.IntType(32), 8)
        i1x8 = ir.VectorType(ir.IntType(1), 8)
        lanes = builder.load(builder.bitcast(builder.gep(values_data, [start]), i64x8.as_pointer()), align=8)
        flags_x8 = ir.VectorType(ir.IntType(mask_bits), 8)
        flags = builder.load(builder.bitcast(builder.gep(mask_data, [start]), flags_x8.as_pointer()),
                             align=mask_bits // 8)
        keep = builder.icmp_unsigned("!=", flags, ir.Constant(flags_x8, [0] * 8))
        store = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [i32x8, ir.IntType(32).as_pointer(), i1x8]),
            "llvm.masked.compressstore.v8i32")
        builder.call(store, [builder.trunc(lanes, i32x8),
                             builder.bitcast(builder.gep(out_data, [at]), ir.IntType(32).as_pointer()), keep])
        count = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.IntType(8), [ir.IntType(8)]), "llvm.ctpop.i8")
        return builder.zext(builder.call(count, [builder.bitcast(keep, ir.IntType(8))]), ir.IntType(64))

    return sig, codegen
