"""vrbench.kernels.occupancy against numpy brute force."""

from __future__ import annotations

import numpy as np

from vrbench.kernels import occupancy


def _volume(seed=0, shape=(13, 10, 17)):
    rng = np.random.default_rng(seed)
    return rng.random(shape).astype(np.float32)


def test_brick_min_max_includes_the_shared_face_voxels():
    data = _volume()
    got = occupancy.brick_min_max(data, 4)
    nz, ny, nx = data.shape
    assert got.shape == (3, 3, 4, 2)
    for bz in range(3):
        for by in range(3):
            for bx in range(4):
                blk = data[bz * 4:min(bz * 4 + 4, nz - 1) + 1, by * 4:min(by * 4 + 4, ny - 1) + 1,
                           bx * 4:min(bx * 4 + 4, nx - 1) + 1]
                assert got[bz, by, bx, 0] == blk.min() and got[bz, by, bx, 1] == blk.max()


def _margin_rule(vlo, vhi, alpha, lo, scale):
    n = alpha.shape[0]
    ilo = np.clip(np.floor((vlo - lo) * scale).astype(int) - 1, 0, n - 1)
    ihi = np.clip(np.ceil((vhi - lo) * scale).astype(int) + 1, 0, n - 1)
    pairs = zip(ilo.ravel(), ihi.ravel(), strict=True)
    return np.array([not alpha[a:b + 1].any() for a, b in pairs]).reshape(np.shape(vlo))


def test_empty_bricks_and_cells_from_the_table():
    z, y, x = np.indices((13, 10, 17))
    data = np.exp(-((x - 3.0) ** 2 + (y - 4.0) ** 2 + (z - 5.0) ** 2) / 12.0).astype(np.float32)
    alpha = np.zeros(128, np.float32)
    alpha[60:] = 0.5
    lo, scale = 0.0, 127.0
    mm = occupancy.brick_min_max(data, 4)
    empty = occupancy.empty_bricks_from_lut(mm, alpha, lo, scale)
    want = _margin_rule(mm[..., 0], mm[..., 1], alpha, lo, scale)
    np.testing.assert_array_equal(empty, want.astype(np.uint8))
    assert 0 < empty.sum() < empty.size
    bits = occupancy.occupied_cell_bits(data, alpha, lo, scale)
    corners = np.stack([data[dk:data.shape[0] - 1 + dk, dj:data.shape[1] - 1 + dj,
                             di:data.shape[2] - 1 + di]
                        for dk in (0, 1) for dj in (0, 1) for di in (0, 1)])
    cell_empty = _margin_rule(corners.min(0).astype(np.float64),
                              corners.max(0).astype(np.float64), alpha, lo, scale)
    unpacked = np.unpackbits(bits, axis=2, bitorder="little")[:, :, :data.shape[2] - 1]
    np.testing.assert_array_equal(unpacked, (~cell_empty).astype(np.uint8))
    k, j, i = 3, 4, 9
    assert occupancy.cell_is_occupied(bits, i, j, k) == (not cell_empty[k, j, i])


def test_empty_bricks_from_control_points_is_exact():
    data = _volume(2)
    mm = occupancy.brick_min_max(data, 2)
    xs = np.array([0.0, 0.4, 0.45, 1.0])
    al = np.array([[0.0], [0.0], [1.0], [1.0]])
    empty = occupancy.empty_bricks_from_control_points(mm, xs, al, 0.0)
    np.testing.assert_array_equal(empty, (mm[..., 1] <= 0.4).astype(np.uint8))


def test_block_distance_is_the_chebyshev_distance():
    rng = np.random.default_rng(7)
    empty = (rng.random((7, 9, 11)) > 0.03).astype(np.uint8)
    empty[3, 4, 5] = 0
    got = occupancy.block_distance(empty, 5)
    occ = np.argwhere(empty == 0)
    grid = np.indices(empty.shape).reshape(3, -1).T
    cheb = np.abs(grid[:, None, :] - occ[None, :, :]).max(axis=-1).min(axis=1)
    np.testing.assert_array_equal(got.ravel(), np.minimum(cheb, 5))


def test_border_brick_boxes_are_the_occupied_bricks_next_to_empty_ones():
    rng = np.random.default_rng(5)
    empty = np.ones((8, 8, 8), np.uint8)
    empty[2:7, 1:6, 2:8] = rng.random((5, 5, 6)) > 0.1  # a mostly occupied lump
    empty[2:7, 1:6, 2:8] ^= 1
    nx, ny, nz = 30, 31, 29
    boxes = occupancy.border_brick_boxes(empty, 2, 4, nx, ny, nz)
    occ = np.zeros((4, 4, 4), bool)
    for z, y, x in np.argwhere(empty == 0):
        occ[z // 2, y // 2, x // 2] = True
    pad = np.pad(occ, 1, constant_values=False)
    want = set()
    for z, y, x in np.argwhere(occ):
        if not pad[z:z + 3, y:y + 3, x:x + 3].all():
            want.add((x * 8, y * 8, z * 8, min(x * 8 + 8, nx - 1), min(y * 8 + 8, ny - 1),
                      min(z * 8 + 8, nz - 1)))
    assert {tuple(int(v) for v in b) for b in boxes} == want
    assert len(boxes) == len(want) > 0
