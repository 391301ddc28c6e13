"""Geometry: rays against the volume's box, the camera's pixel rays, projection to the image.

Conventions (shared with :mod:`vrbench.camera`): index space has voxel centres at integer
coordinates, the box of the voxel centres is ``[0, n - 1]`` per axis, and a world point ``p``
is at index ``p * scale + offset`` (:func:`vrbench.camera.world_to_index_transform`). A camera
is passed packed as ``cam`` float64 ``(12,)``: ``eye, right, up, forward`` in the world frame,
with ``half`` its ``half_extent`` and ``persp`` 1 for perspective, 0 for orthographic.
Normalised device coordinates of pixel ``(row, col)`` of a ``W x H`` image are
``u = (2 col + 1 - W) / short``, ``v = (H - 2 row - 1) / short`` with ``short = min(W, H)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def slab(o, d, lo, hi, t0, t1):
    """Clip the parameter interval ``[t0, t1]`` of the ray ``o + t * d`` to ``lo <= x <= hi``.

    A ray parallel to the slab (``d == 0``) keeps the interval when its origin lies inside,
    else the interval becomes empty (returned as ``(1, 0)``, so ``t0 > t1``).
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
    """Entry and exit parameters of the ray ``o + t * d`` (index space) against the
    voxel-centre box ``[0, nx - 1] x [0, ny - 1] x [0, nz - 1]``.

    Returns ``(t_enter, t_exit)``; the ray misses when ``t_enter > t_exit``. ``t_enter`` is
    clamped to 0: nothing behind the origin counts.
    """
    t0, t1 = slab(ox, dx, 0.0, nx - 1.0, 0.0, math.inf)
    t0, t1 = slab(oy, dy, 0.0, ny - 1.0, t0, t1)
    t0, t1 = slab(oz, dz, 0.0, nz - 1.0, t0, t1)
    return t0, t1


@njit(cache=True)
def pixel_ray(u, v, cam, half, persp, scale, offset):
    """The camera ray of NDC ``(u, v)``, bit for bit :meth:`vrbench.camera.Camera.rays_for_ndc`.

    Orthographic: origin ``eye + half * (u * right + v * up)``, direction ``forward``;
    perspective: origin ``eye``, direction ``normalize(forward + half * (u * right + v * up))``.
    Returns ``(ox, oy, oz, d0, d1, d2)``: the origin in index space and the unit direction in
    the world frame (its index-space direction is ``d * scale``, with ``t`` in world units).
    """
    if persp:
        d0 = cam[9] + half * (u * cam[3] + v * cam[6])
        d1 = cam[10] + half * (u * cam[4] + v * cam[7])
        d2 = cam[11] + half * (u * cam[5] + v * cam[8])
        nrm = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        d0 = d0 / nrm
        d1 = d1 / nrm
        d2 = d2 / nrm
        ox = cam[0] * scale[0] + offset[0]
        oy = cam[1] * scale[1] + offset[1]
        oz = cam[2] * scale[2] + offset[2]
    else:
        d0 = cam[9]
        d1 = cam[10]
        d2 = cam[11]
        ox = (cam[0] + half * (u * cam[3] + v * cam[6])) * scale[0] + offset[0]
        oy = (cam[1] + half * (u * cam[4] + v * cam[7])) * scale[1] + offset[1]
        oz = (cam[2] + half * (u * cam[5] + v * cam[8])) * scale[2] + offset[2]
    return ox, oy, oz, d0, d1, d2


@njit(cache=True)
def view_rays(ucols, vrows, cam, half, persp, scale, offset):
    """Every pixel's :func:`pixel_ray`: ``(H, W, 3)`` index-space origins and world directions
    for the NDC axes ``ucols`` (W,) and ``vrows`` (H,) (``Camera.ndc_axes``)."""
    h, w = vrows.shape[0], ucols.shape[0]
    o = np.empty((h, w, 3))
    d = np.empty((h, w, 3))
    for r in range(h):
        for c in range(w):
            o[r, c, 0], o[r, c, 1], o[r, c, 2], d[r, c, 0], d[r, c, 1], d[r, c, 2] = pixel_ray(
                ucols[c], vrows[r], cam, half, persp, scale, offset)
    return o, d


@njit(cache=True)
def project_point(x, y, z, cam, half, persp, width, height):
    """Project the world point ``(x, y, z)`` onto a ``width x height`` image.

    Returns ``(col, row, depth)``: fractional pixel coordinates (pixel centres are at
    integers) and the depth along ``forward`` from the eye (orthographic: from the origin
    plane through the eye). ``col`` and ``row`` are NaN for a perspective point at or behind
    the eye (``depth <= 1e-9``).
    """
    qx = x - cam[0]
    qy = y - cam[1]
    qz = z - cam[2]
    xx = qx * cam[3] + qy * cam[4] + qz * cam[5]
    yy = qx * cam[6] + qy * cam[7] + qz * cam[8]
    zz = qx * cam[9] + qy * cam[10] + qz * cam[11]
    if persp:
        if zz <= 1e-9:
            return math.nan, math.nan, zz
        xx = xx / zz
        yy = yy / zz
    short = float(min(width, height))
    col = (xx / half * short + width) * 0.5 - 0.5
    row = (height - yy / half * short) * 0.5 - 0.5
    return col, row, zz


@njit(cache=True)
def project_box(lo, hi, spacing, offset, cam, half, persp, width, height, margin):
    """Image rectangle and ray-parameter range of the index-space box ``[lo, hi]``.

    ``lo`` and ``hi`` are index coordinates (3,); world ``p = (i - offset) * spacing``. The
    projection of a box in front of the eye is the convex hull of its projected corners, so
    the rectangle of the eight corners is exact. Returns ``(c0, c1, r0, r1, t0, t1)``:
    fractional column and row bounds of pixel centres (infinite when the box reaches behind
    a perspective eye) and the range of ray parameters inside the box (orthographic: depth
    along ``forward``; perspective: distance from the eye, from the box's nearest point to
    its farthest corner), widened by ``margin``.
    """
    umin = math.inf
    umax = -math.inf
    vmin = math.inf
    vmax = -math.inf
    zmin = math.inf
    zmax = -math.inf
    d2max = 0.0
    behind = False
    short = float(min(width, height))
    for corner in range(8):
        ix = hi[0] if corner & 1 else lo[0]
        iy = hi[1] if corner & 2 else lo[1]
        iz = hi[2] if corner & 4 else lo[2]
        qx = (ix - offset[0]) * spacing[0] - cam[0]
        qy = (iy - offset[1]) * spacing[1] - cam[1]
        qz = (iz - offset[2]) * spacing[2] - cam[2]
        xx = qx * cam[3] + qy * cam[4] + qz * cam[5]
        yy = qx * cam[6] + qy * cam[7] + qz * cam[8]
        zz = qx * cam[9] + qy * cam[10] + qz * cam[11]
        zmin = min(zmin, zz)
        zmax = max(zmax, zz)
        if persp:
            d2max = max(d2max, qx * qx + qy * qy + qz * qz)
            if zz <= 1e-9:
                behind = True
                continue
            xx = xx / zz
            yy = yy / zz
        umin = min(umin, xx / half)
        umax = max(umax, xx / half)
        vmin = min(vmin, yy / half)
        vmax = max(vmax, yy / half)
    if persp:
        dd = 0.0  # squared distance of the box's nearest point to the eye
        for a in range(3):
            lw = (lo[a] - offset[a]) * spacing[a] - cam[a]
            hw = (hi[a] - offset[a]) * spacing[a] - cam[a]
            if lw > 0.0:
                dd += lw * lw
            elif hw < 0.0:
                dd += hw * hw
        t0 = math.sqrt(dd) - margin
        t1 = math.sqrt(d2max) + margin
    else:
        t0 = zmin - margin
        t1 = zmax + margin
    if behind:
        return -math.inf, math.inf, -math.inf, math.inf, t0, t1
    cf0 = (umin * short + width) * 0.5 - 0.5
    cf1 = (umax * short + width) * 0.5 - 0.5
    rf0 = (height - vmax * short) * 0.5 - 0.5
    rf1 = (height - vmin * short) * 0.5 - 0.5
    return cf0, cf1, rf0, rf1, t0, t1


@njit(cache=True)
def pixel_rect(cf0, cf1, rf0, rf1, pad, width, height):
    """The pixels ``(c0, c1, r0, r1)`` (inclusive) whose centres lie within ``pad`` pixels of
    the fractional rectangle, clipped to the image; ``c0 > c1`` or ``r0 > r1`` when none."""
    cf0 = cf0 - pad
    cf1 = cf1 + pad
    rf0 = rf0 - pad
    rf1 = rf1 + pad
    if cf1 < 0.0 or rf1 < 0.0 or cf0 > width - 1.0 or rf0 > height - 1.0:
        return 1, 0, 1, 0
    return (int(math.ceil(max(cf0, 0.0))), int(math.floor(min(cf1, width - 1.0))),
            int(math.ceil(max(rf0, 0.0))), int(math.floor(min(rf1, height - 1.0))))
