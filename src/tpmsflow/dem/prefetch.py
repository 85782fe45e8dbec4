"""Software prefetch from Numba kernels: LLVM's ``llvm.prefetch`` on one row of an array.

Numba has no prefetch of its own; these intrinsics emit the instruction (``prefetcht0`` /
``prefetchw`` on x86-64) for the address of row ``i`` of ``arr`` (element ``arr[i, 0, ...]``).
A prefetch never faults and changes no value, so the results of a kernel that uses it are
bitwise those of the same kernel without it. The caller keeps ``i`` a valid row (the address
is computed without the negative-index wraparound or bounds check). With
``NUMBA_DISABLE_JIT=1`` (the kernels as plain Python) both are no-ops.
"""

from llvmlite import ir
from numba import config, types
from numba.core import cgutils
from numba.extending import intrinsic


def _prefetch(arr, write):
    """Typing and code of a prefetch of row i of ``arr`` (``write``: for a store)."""
    if not isinstance(arr, types.Array):
        return None
    sig = types.void(arr, types.uint64)

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        zero = context.get_constant(types.intp, 0)
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary,
                                       [args[1]] + [zero] * (aryty.ndim - 1), wraparound=False)
        i8p = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
        # (address, 0 read / 1 write, locality 3: keep in all cache levels, 1: data cache)
        builder.call(fn, [builder.bitcast(ptr, i8p), i32(int(write)), i32(3), i32(1)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def prefetch(typingctx, arr, i):
    """Prefetch row ``i`` (uint64) of ``arr`` for reading."""
    return _prefetch(arr, False)


@intrinsic
def prefetch_w(typingctx, arr, i):
    """Prefetch row ``i`` (uint64) of ``arr`` for writing."""
    return _prefetch(arr, True)


if config.DISABLE_JIT:  # an intrinsic cannot run as plain Python; a hint can be left out
    def prefetch(arr, i):  # noqa: F811
        """No-op (JIT disabled)."""

    def prefetch_w(arr, i):  # noqa: F811
        """No-op (JIT disabled)."""
