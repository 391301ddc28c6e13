"""Which thread runs which iteration of a ``prange`` loop under numba's OpenMP layer, with
``parallel_chunksize(1)`` (what raycast used to rely on for dynamic scheduling), against
threads claiming the items from a shared counter (:mod:`vrbench.kernels.scheduling`, what
raycast does now). 32 items, the first 16 heavy: the thread of every item is printed (its
``numba.get_thread_id()``) with the wall time of the loop (the last of 3 calls).

Usage::

    NUMBA_NUM_THREADS=2 python benchmarks/raycast_scheduling_probe.py
"""
import time

import numba
import numpy as np
from numba import get_thread_id, njit, parallel_chunksize, prange

from vrbench.kernels import scheduling


@njit
def work(i, heavy):
    s = 0.0
    for k in range(heavy if i < 16 else 1):
        s += np.sin(k * 1e-3 + i)
    return s

@njit(parallel=True)
def static_loop(tid, out, heavy):
    for i in prange(32):
        tid[i] = get_thread_id()
        out[i] = work(i, heavy)

@njit
def _w(next_item, tid, out, heavy):
    while True:
        i = scheduling.claim(next_item, 32)
        if i < 0:
            return
        tid[i] = get_thread_id()
        out[i] = work(i, heavy)

@njit(parallel=True)
def dynamic_loop(next_item, tid, out, heavy, workers):
    for _ in prange(workers):
        _w(next_item, tid, out, heavy)

tid = np.zeros(32, np.int64)
out = np.zeros(32)
for name in ("static", "dynamic"):
    for _ in range(3):
        t0 = time.perf_counter()
        with parallel_chunksize(1):
            if name == "static":
                static_loop(tid, out, 200000)
            else:
                dynamic_loop(np.zeros(1, np.int64), tid, out, 200000, numba.get_num_threads())
        dt = time.perf_counter() - t0
    print(name, "threads of items 0..31:", "".join(str(t) for t in tid), f"{dt*1e3:.1f} ms")
