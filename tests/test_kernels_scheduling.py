"""Dynamic scheduling (vrbench.kernels.scheduling) against its definition: every item of a
parallel loop's work list is claimed exactly once, whichever thread claims it."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from vrbench.kernels import scheduling


@njit(cache=True)
def _sequential_fetch_adds(n):
    counter = np.zeros(1, dtype=np.int64)
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        out[i] = scheduling.fetch_add(counter, 2)
    return out, counter[0]


@njit(cache=True)
def _worker(next_item, n_items, claims, by_worker, w):
    while True:
        item = scheduling.claim(next_item, n_items)
        if item < 0:
            return
        claims[item] += 1
        by_worker[w] += 1


@njit(cache=True, parallel=True)
def _claim_all(next_item, claims, by_worker):
    for w in prange(by_worker.shape[0]):
        _worker(next_item, claims.shape[0], claims, by_worker, np.int64(w))


def test_fetch_add_returns_the_value_before_and_adds():
    out, final = _sequential_fetch_adds(5)
    np.testing.assert_array_equal(out, [0, 2, 4, 6, 8])
    assert final == 10


def test_claim_hands_out_every_item_once_then_minus_one():
    counter = np.zeros(1, dtype=np.int64)
    got = [scheduling.claim(counter, 3) for _ in range(5)]
    assert got == [0, 1, 2, -1, -1]


def test_parallel_workers_claim_each_item_exactly_once():
    n_items, n_workers = 20000, 4
    next_item = np.zeros(1, dtype=np.int64)
    claims = np.zeros(n_items, dtype=np.int64)
    by_worker = np.zeros(n_workers, dtype=np.int64)
    _claim_all(next_item, claims, by_worker)
    np.testing.assert_array_equal(claims, 1)  # every item once, none twice
    assert by_worker.sum() == n_items
    # each worker's last claim finds the list empty and overshoots the counter by one
    assert next_item[0] == n_items + n_workers
