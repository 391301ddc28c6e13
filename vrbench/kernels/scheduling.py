"""Scheduling: hand out work items to the threads of a ``prange`` loop dynamically.

numba's OpenMP threading layer (GNU libgomp) runs a ``prange`` loop with a *static* schedule:
the iterations, or the chunks of ``numba.parallel_chunksize``, are split among the threads
before the loop starts, so a thread whose core is taken by another process holds up the part
it was given while the others wait at the loop's end. For dynamic scheduling, run one
iteration per thread and let each thread claim items from a shared counter with
:func:`claim` until none is left::

    from numba import njit, prange
    from vrbench.kernels import scheduling

    @njit(cache=True, error_model="numpy")
    def _worker(next_item, n_items, ...):
        while True:
            item = scheduling.claim(next_item, n_items)
            if item < 0:
                return
            ...  # work on item

    @njit(cache=True, parallel=True)
    def run(next_item, n_items, workers, ...):
        for _ in prange(min(workers, n_items)):
            _worker(next_item, n_items, ...)

    run(np.zeros(1, dtype=np.int64), n_items, numba.get_num_threads(), ...)

Pass the counter and the thread count in: calling ``get_num_threads`` inside a kernel keeps
numba from caching it, and a counter allocated inside the parallel kernel is not reliably
read back after the loop. Which thread does an item never changes what it computes.
"""

from __future__ import annotations

from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def fetch_add(typingctx, counter, value):
    """Atomically add ``value`` (int64) to ``counter[0]`` (a 1-D int64 array) and return the
    value it had before (LLVM ``atomicrmw add``, sequentially consistent)."""
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64
            and counter.ndim == 1 and isinstance(value, types.Integer)):
        return None
    sig = types.int64(counter, value)

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, value=args[0])
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary,
                                       [context.get_constant(types.intp, 0)])
        val = context.cast(builder, args[1], signature.args[1], types.int64)
        return builder.atomic_rmw("add", ptr, val, "seq_cst")

    return sig, codegen


@njit(cache=True)
def claim(next_item, n_items):
    """The next unclaimed item of ``0 .. n_items - 1`` from the shared counter ``next_item``
    (int64 (1,), start it at 0), or -1 when all are claimed. Each item is returned to exactly
    one caller, whichever threads call."""
    item = fetch_add(next_item, 1)
    return item if item < n_items else -1
