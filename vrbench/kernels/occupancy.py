"""Occupancy: which cells and bricks of the grid the transfer function leaves empty.

A region is *empty* when every value a trilinear sample inside it can take (the range of the
voxels it reads) classifies to exactly zero opacity, so skipping it cannot change an image.
Bricks of ``brick`` cells along each axis cover cells ``[b * brick, (b + 1) * brick)`` and
therefore voxels ``b * brick .. (b + 1) * brick`` inclusive (the face voxels are shared).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from vrbench.kernels.transfer import (
    lut_range_is_transparent,
    nonzero_prefix,
    piecewise_linear_range,
)


@njit(cache=True)
def _brick_min_max_slab(data, brick, bz, out):
    """Row ``bz`` of :func:`brick_min_max` (the bricks of one z slab) into ``out``."""
    nz, ny, nx = data.shape
    nby, nbx = out.shape[1], out.shape[2]
    for by in range(nby):
        for bx in range(nbx):
            lo = np.inf
            hi = -np.inf
            for k in range(bz * brick, min((bz + 1) * brick, nz - 1) + 1):
                for j in range(by * brick, min((by + 1) * brick, ny - 1) + 1):
                    for i in range(bx * brick, min((bx + 1) * brick, nx - 1) + 1):
                        v = data[k, j, i]
                        if v < lo:
                            lo = v
                        if v > hi:
                            hi = v
            out[bz, by, bx, 0] = lo
            out[bz, by, bx, 1] = hi


@njit(cache=True, parallel=True)
def brick_min_max(data, brick):
    """Minimum and maximum value per brick of ``brick`` cells, including the shared face
    voxels: every voxel a trilinear sample inside the brick reads. Returns float64
    ``(nbz, nby, nbx, 2)``."""
    nz, ny, nx = data.shape
    nbz = max(1, (nz - 1 + brick - 1) // brick)
    nby = max(1, (ny - 1 + brick - 1) // brick)
    nbx = max(1, (nx - 1 + brick - 1) // brick)
    out = np.empty((nbz, nby, nbx, 2), dtype=np.float64)
    for bz in prange(nbz):  # the parallel loop only calls: cheap to compile
        _brick_min_max_slab(data, brick, np.int64(bz), out)
    return out


@njit(cache=True)
def empty_bricks_from_lut(minmax, alpha, lut_lo, lut_scale):
    """uint8 flags, 1 where the brick's value range (``minmax`` of :func:`brick_min_max`)
    maps only to zero opacity in the interpolated table with opacity column ``alpha``
    (:func:`vrbench.kernels.transfer.lut_range_is_transparent`)."""
    prefix = nonzero_prefix(alpha)
    nbz, nby, nbx = minmax.shape[0], minmax.shape[1], minmax.shape[2]
    out = np.zeros((nbz, nby, nbx), dtype=np.uint8)
    for bz in range(nbz):
        for by in range(nby):
            for bx in range(nbx):
                if lut_range_is_transparent(prefix, minmax[bz, by, bx, 0],
                                            minmax[bz, by, bx, 1], lut_lo, lut_scale):
                    out[bz, by, bx] = 1
    return out


@njit(cache=True)
def empty_bricks_from_control_points(minmax, xs, alphas, margin):
    """uint8 flags, 1 where the piecewise-linear opacity ``(xs, alphas[:, 0])`` is exactly 0
    over the brick's value range widened by ``margin`` (exact: no table)."""
    nbz, nby, nbx = minmax.shape[0], minmax.shape[1], minmax.shape[2]
    out = np.zeros((nbz, nby, nbx), dtype=np.uint8)
    for bz in range(nbz):
        for by in range(nby):
            for bx in range(nbx):
                amin, amax = piecewise_linear_range(xs, alphas, 0, minmax[bz, by, bx, 0] - margin,
                                                    minmax[bz, by, bx, 1] + margin)
                if amin == 0.0 and amax == 0.0:
                    out[bz, by, bx] = 1
    return out


@njit(cache=True)
def _cell_bits_slab(data, prefix, lut_lo, lut_scale, k, out):
    """Slab ``k`` of :func:`occupied_cell_bits` into ``out``."""
    nz, ny, nx = data.shape
    for j in range(ny - 1):
        for i in range(nx - 1):
            lo = data[k, j, i]
            hi = lo
            for dk in range(2):
                for dj in range(2):
                    for di in range(2):
                        v = data[k + dk, j + dj, i + di]
                        if v < lo:
                            lo = v
                        if v > hi:
                            hi = v
            if not lut_range_is_transparent(prefix, np.float64(lo), np.float64(hi), lut_lo,
                                            lut_scale):
                out[k, j, i >> 3] |= np.uint8(1 << (i & 7))


@njit(cache=True, parallel=True)
def occupied_cell_bits(data, alpha, lut_lo, lut_scale):
    """Bit mask of the cells whose trilinear values can have non-zero opacity in the table.

    Cell ``(i, j, k)`` (the eight voxels ``i..i+1, j..j+1, k..k+1``) is occupied unless its
    corners' ``[min, max]`` is transparent
    (:func:`~vrbench.kernels.transfer.lut_range_is_transparent`).
    Returns uint8 ``(nz - 1, ny - 1, (nx - 1 + 7) // 8)``; bit ``i & 7`` of byte ``i >> 3``
    is cell ``i``'s flag (1 = occupied); test it with :func:`cell_is_occupied`.
    """
    prefix = nonzero_prefix(alpha)
    nz, ny, nx = data.shape
    nbytes = (nx - 1 + 7) // 8
    out = np.zeros((nz - 1, ny - 1, nbytes), dtype=np.uint8)
    for k in prange(nz - 1):
        _cell_bits_slab(data, prefix, lut_lo, lut_scale, np.int64(k), out)
    return out


@njit(cache=True)
def cell_is_occupied(bits, i, j, k):
    """Whether cell ``(i, j, k)`` is flagged in the :func:`occupied_cell_bits` mask."""
    return (bits[k, j, i >> 3] >> (i & 7)) & 1 != 0


@njit(cache=True)
def block_distance(empty, cap):
    """Chebyshev (L-infinity) distance, in blocks, from each block to the nearest occupied one.

    ``empty`` holds uint8 empty-block flags; occupied blocks get 0, empty ones
    ``min(cap, distance)`` (``cap`` <= 255; blocks outside the grid count as empty). Every
    block closer than ``distance`` is empty, which is what lets a ray leap. Computed
    separably, one axis after the other: ``d'(i) = min_s max(|s|, d(i + s))``. Returns uint8,
    the same shape.
    """
    nbz, nby, nbx = empty.shape[0], empty.shape[1], empty.shape[2]
    d = np.empty((nbz, nby, nbx), dtype=np.int32)
    for z in range(nbz):
        for y in range(nby):
            for x in range(nbx):
                d[z, y, x] = cap if empty[z, y, x] else 0
    e = np.empty_like(d)
    for z in range(nbz):  # along x
        for y in range(nby):
            for x in range(nbx):
                best = d[z, y, x]
                s = 1
                while s < best:
                    if x - s >= 0:
                        best = min(best, max(s, d[z, y, x - s]))
                    if x + s < nbx:
                        best = min(best, max(s, d[z, y, x + s]))
                    s += 1
                e[z, y, x] = best
    for z in range(nbz):  # along y
        for y in range(nby):
            for x in range(nbx):
                best = e[z, y, x]
                s = 1
                while s < best:
                    if y - s >= 0:
                        best = min(best, max(s, e[z, y - s, x]))
                    if y + s < nby:
                        best = min(best, max(s, e[z, y + s, x]))
                    s += 1
                d[z, y, x] = best
    out = np.empty((nbz, nby, nbx), dtype=np.uint8)
    for z in range(nbz):  # along z
        for y in range(nby):
            for x in range(nbx):
                best = d[z, y, x]
                s = 1
                while s < best:
                    if z - s >= 0:
                        best = min(best, max(s, d[z - s, y, x]))
                    if z + s < nbz:
                        best = min(best, max(s, d[z + s, y, x]))
                    s += 1
                out[z, y, x] = best
    return out


@njit(cache=True)
def border_brick_boxes(empty, group, block, nx, ny, nz):
    """Index-space boxes of the coarse bricks (``group``^3 blocks) that bound the occupied space.

    ``empty`` are the flags of blocks of ``block`` cells. A brick is *occupied* when one of
    its blocks is; only occupied bricks on the border of the occupied set are returned: those
    with an unoccupied brick among their 26 neighbours, or on the border of the grid. A ray
    meets such a brick before its first and after its last occupied one (it enters and leaves
    the occupied set through them), so their depth ranges bound every occupied sample
    (:mod:`vrbench.kernels.bounds`).

    Row ``m`` of the ``(M, 6)`` float64 result is ``(x0, y0, z0, x1, y1, z1)``: a brick of
    ``b = group * block`` cells spans ``[i * b, min((i + 1) * b, n - 1)]`` along each axis.
    """
    nbz, nby, nbx = empty.shape[0], empty.shape[1], empty.shape[2]
    gz = (nbz + group - 1) // group
    gy = (nby + group - 1) // group
    gx = (nbx + group - 1) // group
    occ = np.zeros((gz, gy, gx), dtype=np.uint8)
    for z in range(nbz):
        for y in range(nby):
            for x in range(nbx):
                if not empty[z, y, x]:
                    occ[z // group, y // group, x // group] = 1
    border = np.zeros((gz, gy, gx), dtype=np.uint8)
    m = 0
    for z in range(gz):
        for y in range(gy):
            for x in range(gx):
                if not occ[z, y, x]:
                    continue
                edge = (z == 0 or y == 0 or x == 0 or z == gz - 1 or y == gy - 1
                        or x == gx - 1)
                if not edge:
                    for dz in range(-1, 2):
                        for dy in range(-1, 2):
                            for dx in range(-1, 2):
                                if not occ[z + dz, y + dy, x + dx]:
                                    edge = True
                if edge:
                    border[z, y, x] = 1
                    m += 1
    out = np.empty((m, 6), dtype=np.float64)
    b = group * block
    m = 0
    for z in range(gz):
        for y in range(gy):
            for x in range(gx):
                if border[z, y, x]:
                    out[m, 0] = x * b
                    out[m, 1] = y * b
                    out[m, 2] = z * b
                    out[m, 3] = min((x + 1) * b, nx - 1)
                    out[m, 4] = min((y + 1) * b, ny - 1)
                    out[m, 5] = min((z + 1) * b, nz - 1)
                    m += 1
    return out
