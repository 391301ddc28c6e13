"""Jitted helpers shared by the raycaster and the reference renderer.

Kernels take arrays, ints and floats only (so numba's on-disk cache works) and are compiled on
first use, never at import of a renderer class (this module is imported lazily).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


@njit(cache=True, parallel=True)
def brick_min_max(data, brick):
    """Minimum and maximum value per brick of ``brick`` cells, including the shared face voxels.

    Brick ``b`` along an axis covers cells ``[b*brick, (b+1)*brick)`` and therefore voxels
    ``b*brick .. (b+1)*brick`` inclusive: every voxel a trilinear sample inside the brick reads.
    Returns ``(nbz, nby, nbx, 2)`` float64.
    """
    nz, ny, nx = data.shape
    nbz = max(1, (nz - 1 + brick - 1) // brick)
    nby = max(1, (ny - 1 + brick - 1) // brick)
    nbx = max(1, (nx - 1 + brick - 1) // brick)
    out = np.empty((nbz, nby, nbx, 2), dtype=np.float64)
    for bz in prange(nbz):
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
    return out


@njit(cache=True)
def slab(o, d, lo, hi, t0, t1):
    """Clip the parameter interval ``[t0, t1]`` of the ray ``o + t*d`` to ``lo <= x <= hi``.

    A ray parallel to the slab keeps the interval when its origin lies inside, else it becomes
    empty (``t0 > t1``).
    """
    if d == 0.0:
        if o < lo or o > hi:
            return 1.0, 0.0
        return t0, t1
    a = (lo - o) / d
    b = (hi - o) / d
    if a > b:
        a, b = b, a
    return max(t0, a), min(t1, b)


@njit(cache=True)
def ray_box(ox, oy, oz, dx, dy, dz, nx, ny, nz):
    """Entry and exit parameters of a ray against the voxel-centre box ``[0, n-1]^3`` (index space).

    Returns ``(t_enter, t_exit)``; the ray misses when ``t_enter > t_exit``. ``t_enter`` is
    clamped to 0 (samples never lie behind the origin).
    """
    t0, t1 = slab(ox, dx, 0.0, nx - 1.0, 0.0, math.inf)
    t0, t1 = slab(oy, dy, 0.0, ny - 1.0, t0, t1)
    t0, t1 = slab(oz, dz, 0.0, nz - 1.0, t0, t1)
    return t0, t1
