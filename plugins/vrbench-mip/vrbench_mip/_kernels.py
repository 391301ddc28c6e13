"""numba kernel of the ``mip`` renderer (imported only when rendering).

Built from :mod:`vrbench.kernels`, as a third-party plugin would: the ray-box clip of
:mod:`~vrbench.kernels.geometry`, the trilinear value of :mod:`~vrbench.kernels.sampling`
and the table lookup of :mod:`~vrbench.kernels.transfer`. Arrays, ints and floats only,
``cache=True``: compiled once per machine, never at import of :mod:`vrbench_mip`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from vrbench.kernels.geometry import ray_box
from vrbench.kernels.sampling import trilinear_at
from vrbench.kernels.transfer import lookup


@njit(cache=True, parallel=True)
def mip_rays(o_idx, d_idx, data, ds, lut, lut_lo, lut_scale, image, samples):
    """Maximum intensity projection of ``n`` rays into ``image`` (n, 4) and ``samples`` (n,).

    Ray ``r`` is ``p(t) = o_idx[r] + t * d_idx[r]`` in index coordinates with ``t`` in world
    units; it is clipped to the voxel-centre box ``[0, n_a - 1]`` and sampled at
    ``t_entry + m * ds``. The maximum value is classified with the table ``lut`` (linear
    interpolation, clamped) into premultiplied RGBA.
    """
    nz, ny, nx = data.shape
    for r in prange(o_idx.shape[0]):
        ox, oy, oz = o_idx[r, 0], o_idx[r, 1], o_idx[r, 2]
        dx, dy, dz = d_idx[r, 0], d_idx[r, 1], d_idx[r, 2]
        t0, t1 = ray_box(ox, oy, oz, dx, dy, dz, nx, ny, nz)
        if not t1 >= t0:
            continue
        count = int(np.floor((t1 - t0) / ds)) + 1
        best = -np.inf
        for m in range(count):
            t = t0 + m * ds
            # clamp: rounding can put the last sample a hair outside the box
            x = min(max(ox + t * dx, 0.0), nx - 1.0)
            y = min(max(oy + t * dy, 0.0), ny - 1.0)
            z = min(max(oz + t * dz, 0.0), nz - 1.0)
            v = trilinear_at(data, x, y, z)
            if v > best:
                best = v
        samples[r] = count
        alpha, cr, cg, cb = lookup(lut, best, lut_lo, lut_scale)
        image[r, 0] = cr * alpha
        image[r, 1] = cg * alpha
        image[r, 2] = cb * alpha
        image[r, 3] = alpha
