"""Sampling: reconstruct a value and its gradient from the grid at a point.

``data`` is ``(nz, ny, nx)``, indexed ``data[k, j, i]``; a point in index space lies in the cell
``(i0, j0, k0)`` (:func:`cell_of`: clamped so that the cell's far corner is on the grid) at the
fractional offsets ``fx = x - i0``, ``fy``, ``fz``. The kernels compute in the precision of the
offsets (see :mod:`vrbench.kernels.precision`): float32 offsets with float32 data give float32
arithmetic, float64 offsets float64.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def cell_of(x, n):
    """Index of the cell containing coordinate ``x`` along an axis of ``n`` voxels, clamped to
    ``0 .. n - 2`` (points on or outside the last face belong to the last cell)."""
    return min(max(int(x), 0), n - 2)


@njit(cache=True, inline="always")
def trilinear(data, i0, j0, k0, fx, fy, fz):
    """Trilinear value of ``data`` at offsets ``(fx, fy, fz)`` in cell ``(i0, j0, k0)``."""
    f1 = np.float32(1.0)
    gx = f1 - fx
    gy = f1 - fy
    gz = f1 - fz
    w00 = gy * gz
    w10 = fy * gz
    w01 = gy * fz
    w11 = fy * fz
    return (gx * w00 * data[k0, j0, i0] + fx * w00 * data[k0, j0, i0 + 1]
            + gx * w10 * data[k0, j0 + 1, i0] + fx * w10 * data[k0, j0 + 1, i0 + 1]
            + gx * w01 * data[k0 + 1, j0, i0] + fx * w01 * data[k0 + 1, j0, i0 + 1]
            + gx * w11 * data[k0 + 1, j0 + 1, i0] + fx * w11 * data[k0 + 1, j0 + 1, i0 + 1])


@njit(cache=True)
def trilinear_at(data, x, y, z):
    """Trilinear value of ``data`` at the index-space point ``(x, y, z)`` (float64; points
    outside the grid extrapolate from the border cell, so clamp them first)."""
    nz, ny, nx = data.shape
    i0 = cell_of(x, nx)
    j0 = cell_of(y, ny)
    k0 = cell_of(z, nz)
    return trilinear(data, i0, j0, k0, x - i0, y - j0, z - k0)


@njit(cache=True, inline="always")
def central_gradient(data, i0, j0, k0, fx, fy, fz, hx, hy, hz):
    """Gradient at offsets ``(fx, fy, fz)`` of cell ``(i0, j0, k0)``: the trilinear
    interpolation of the central differences at the cell's eight corners.

    At a grid point the difference is ``(v[i + 1] - v[i - 1]) / (2 h)``, one-sided
    ``(v[1] - v[0]) / h`` and ``(v[n-1] - v[n-2]) / h`` on the grid's border (as
    ``numpy.gradient``); ``hx, hy, hz`` are the spacings (world units per cell), so the
    gradient is in value units per world unit. Pass them in the precision wanted (the
    denominators are ``h * 1`` or ``h * 2``, exact in either precision). Reads the 4x4x4
    neighbourhood of the cell; the differences are taken in the data's precision (pass float64
    data for float64 gradients). Returns ``(gx, gy, gz)``.
    """
    nz, ny, nx = data.shape
    f1 = np.float32(1.0)
    gx_ = f1 - fx
    gy_ = f1 - fy
    gz_ = f1 - fz
    # the stencil's outer indices, clamped (one-sided differences at the border)
    ia = i0 - 1 if i0 > 0 else 0
    ib = i0 + 2 if i0 + 2 < nx else nx - 1
    ja = j0 - 1 if j0 > 0 else 0
    jb = j0 + 2 if j0 + 2 < ny else ny - 1
    ka = k0 - 1 if k0 > 0 else 0
    kb = k0 + 2 if k0 + 2 < nz else nz - 1
    # per axis: the weights of the two corner differences, divided by their lengths
    cx0 = gx_ / (hx * np.float32(i0 + 1 - ia))
    cx1 = fx / (hx * np.float32(ib - i0))
    cy0 = gy_ / (hy * np.float32(j0 + 1 - ja))
    cy1 = fy / (hy * np.float32(jb - j0))
    cz0 = gz_ / (hz * np.float32(k0 + 1 - ka))
    cz1 = fz / (hz * np.float32(kb - k0))
    j1 = j0 + 1
    k1 = k0 + 1
    i1 = i0 + 1
    gx = (gy_ * gz_ * (cx0 * (data[k0, j0, i1] - data[k0, j0, ia])
                       + cx1 * (data[k0, j0, ib] - data[k0, j0, i0]))
          + fy * gz_ * (cx0 * (data[k0, j1, i1] - data[k0, j1, ia])
                        + cx1 * (data[k0, j1, ib] - data[k0, j1, i0]))
          + gy_ * fz * (cx0 * (data[k1, j0, i1] - data[k1, j0, ia])
                        + cx1 * (data[k1, j0, ib] - data[k1, j0, i0]))
          + fy * fz * (cx0 * (data[k1, j1, i1] - data[k1, j1, ia])
                       + cx1 * (data[k1, j1, ib] - data[k1, j1, i0])))
    gy = (gx_ * gz_ * (cy0 * (data[k0, j1, i0] - data[k0, ja, i0])
                       + cy1 * (data[k0, jb, i0] - data[k0, j0, i0]))
          + fx * gz_ * (cy0 * (data[k0, j1, i1] - data[k0, ja, i1])
                        + cy1 * (data[k0, jb, i1] - data[k0, j0, i1]))
          + gx_ * fz * (cy0 * (data[k1, j1, i0] - data[k1, ja, i0])
                        + cy1 * (data[k1, jb, i0] - data[k1, j0, i0]))
          + fx * fz * (cy0 * (data[k1, j1, i1] - data[k1, ja, i1])
                       + cy1 * (data[k1, jb, i1] - data[k1, j0, i1])))
    gz = (gx_ * gy_ * (cz0 * (data[k1, j0, i0] - data[ka, j0, i0])
                       + cz1 * (data[kb, j0, i0] - data[k0, j0, i0]))
          + fx * gy_ * (cz0 * (data[k1, j0, i1] - data[ka, j0, i1])
                        + cz1 * (data[kb, j0, i1] - data[k0, j0, i1]))
          + gx_ * fy * (cz0 * (data[k1, j1, i0] - data[ka, j1, i0])
                        + cz1 * (data[kb, j1, i0] - data[k0, j1, i0]))
          + fx * fy * (cz0 * (data[k1, j1, i1] - data[ka, j1, i1])
                       + cz1 * (data[kb, j1, i1] - data[k0, j1, i1])))
    return gx, gy, gz


@njit(cache=True)
def bilinear_rgba(image, x, y):
    """Bilinear value of the ``(H, W, 4)`` image at column ``x``, row ``y`` (pixel centres at
    integer coordinates; float64 weights). Pixels outside the image count as zero
    (transparent), so the value falls to zero within one pixel outside the border and is zero
    beyond. Returns ``(r, g, b, a)`` as float64."""
    h = image.shape[0]
    w = image.shape[1]
    r = 0.0
    g = 0.0
    b = 0.0
    a = 0.0
    if not (x > -1.0 and y > -1.0 and x < w and y < h):
        return r, g, b, a
    x0 = int(np.floor(x))
    y0 = int(np.floor(y))
    fx = x - x0
    fy = y - y0
    if x0 >= 0 and y0 >= 0 and x0 + 1 < w and y0 + 1 < h:  # inside: the four taps directly
        gx = 1.0 - fx
        gy = 1.0 - fy
        w00 = gx * gy
        w10 = fx * gy
        w01 = gx * fy
        w11 = fx * fy
        return (w00 * image[y0, x0, 0] + w10 * image[y0, x0 + 1, 0]
                + w01 * image[y0 + 1, x0, 0] + w11 * image[y0 + 1, x0 + 1, 0],
                w00 * image[y0, x0, 1] + w10 * image[y0, x0 + 1, 1]
                + w01 * image[y0 + 1, x0, 1] + w11 * image[y0 + 1, x0 + 1, 1],
                w00 * image[y0, x0, 2] + w10 * image[y0, x0 + 1, 2]
                + w01 * image[y0 + 1, x0, 2] + w11 * image[y0 + 1, x0 + 1, 2],
                w00 * image[y0, x0, 3] + w10 * image[y0, x0 + 1, 3]
                + w01 * image[y0 + 1, x0, 3] + w11 * image[y0 + 1, x0 + 1, 3])
    for dy in range(2):
        yy = y0 + dy
        if yy < 0 or yy >= h:
            continue
        wy = fy if dy == 1 else 1.0 - fy
        for dx in range(2):
            xx = x0 + dx
            if xx < 0 or xx >= w:
                continue
            wgt = wy * (fx if dx == 1 else 1.0 - fx)
            if wgt == 0.0:
                continue
            r += wgt * image[yy, xx, 0]
            g += wgt * image[yy, xx, 1]
            b += wgt * image[yy, xx, 2]
            a += wgt * image[yy, xx, 3]
    return r, g, b, a
