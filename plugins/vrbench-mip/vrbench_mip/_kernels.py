"""numba kernel of the ``mip`` renderer (imported only when rendering).

Arrays, ints and floats only, ``cache=True``: compiled once per machine, never at import of
:mod:`vrbench_mip`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, inline="always")
def _trilinear(data, x, y, z):
    """Trilinear value at index coordinates (x, y, z) inside ``[0, n - 1]`` per axis."""
    nz, ny, nx = data.shape
    i = min(int(x), nx - 2)
    j = min(int(y), ny - 2)
    k = min(int(z), nz - 2)
    fx = x - i
    fy = y - j
    fz = z - k
    c00 = data[k, j, i] * (1.0 - fx) + data[k, j, i + 1] * fx
    c10 = data[k, j + 1, i] * (1.0 - fx) + data[k, j + 1, i + 1] * fx
    c01 = data[k + 1, j, i] * (1.0 - fx) + data[k + 1, j, i + 1] * fx
    c11 = data[k + 1, j + 1, i] * (1.0 - fx) + data[k + 1, j + 1, i + 1] * fx
    c0 = c00 * (1.0 - fy) + c10 * fy
    c1 = c01 * (1.0 - fy) + c11 * fy
    return c0 * (1.0 - fz) + c1 * fz


@njit(cache=True, parallel=True)
def mip_rays(o_idx, d_idx, data, ds, lut, lut_lo, lut_scale, image, samples):
    """Maximum intensity projection of ``n`` rays into ``image`` (n, 4) and ``samples`` (n,).

    Ray ``r`` is ``p(t) = o_idx[r] + t * d_idx[r]`` in index coordinates with ``t`` in world
    units; it is clipped to the voxel-centre box ``[0, n_a - 1]`` and sampled at
    ``t_entry + m * ds``. The maximum value is classified with the table ``lut`` (linear
    interpolation, clamped) into premultiplied RGBA.
    """
    nz, ny, nx = data.shape
    hi = np.array([nx - 1.0, ny - 1.0, nz - 1.0])
    nlut = lut.shape[0]
    for r in prange(o_idx.shape[0]):
        t0 = 0.0
        t1 = np.inf
        for a in range(3):
            o = o_idx[r, a]
            d = d_idx[r, a]
            if d == 0.0:
                if o < 0.0 or o > hi[a]:
                    t1 = -1.0
            else:
                ta = (0.0 - o) / d
                tb = (hi[a] - o) / d
                if ta > tb:
                    ta, tb = tb, ta
                t0 = max(t0, ta)
                t1 = min(t1, tb)
        if not t1 >= t0:
            continue
        count = int(np.floor((t1 - t0) / ds)) + 1
        best = -np.inf
        for m in range(count):
            t = t0 + m * ds
            x = min(max(o_idx[r, 0] + t * d_idx[r, 0], 0.0), hi[0])
            y = min(max(o_idx[r, 1] + t * d_idx[r, 1], 0.0), hi[1])
            z = min(max(o_idx[r, 2] + t * d_idx[r, 2], 0.0), hi[2])
            v = _trilinear(data, x, y, z)
            if v > best:
                best = v
        samples[r] = count
        u = min(max((best - lut_lo) * lut_scale, 0.0), nlut - 1.0)
        i0 = min(int(u), nlut - 2)
        w = u - i0
        alpha = lut[i0, 3] * (1.0 - w) + lut[i0 + 1, 3] * w
        for c in range(3):
            image[r, c] = (lut[i0, c] * (1.0 - w) + lut[i0 + 1, c] * w) * alpha
        image[r, 3] = alpha
