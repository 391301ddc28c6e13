"""numba kernels of the ``raycast`` renderer (imported lazily by :mod:`vrbench_renderers.raycast`).

Everything here takes arrays, ints and floats only, is compiled with ``cache=True`` and keeps
its per-sample state in float32. Geometry (ray parameters, sample positions) is float64 so that
the sample lattice ``t = (k + jitter) * ds`` is the same whether or not a brick is skipped.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from vrbench_renderers._common_kernels import ray_box

#: Columns of the per-row counter array filled by :func:`render_rays`.
C_SAMPLES, C_VISIBLE, C_TERMINATED, C_BRICKS_SKIPPED, C_RAYS_HIT, C_RAYS_MARCHED = 0, 1, 2, 3, 4, 5
C_CELLS_SKIPPED, C_REFINED, C_SHADED = 6, 7, 8
N_COUNTERS = 9


@njit(cache=True)
def empty_bricks_from_lut(minmax, alpha, lut_lo, lut_scale):
    """Flag bricks whose value range maps only to zero opacity in the (interpolated) LUT.

    ``minmax`` is ``(nbz, nby, nbx, 2)``; ``alpha`` the LUT's opacity column. One extra table
    entry on each side of the range covers float rounding of the interpolated value, so a
    flagged brick provably contributes exactly zero opacity. Returns uint8 flags.
    """
    n = alpha.shape[0]
    # prefix[i] = number of entries with non-zero opacity among alpha[:i]
    prefix = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        prefix[i + 1] = prefix[i] + (1 if alpha[i] != 0.0 else 0)
    nbz, nby, nbx = minmax.shape[0], minmax.shape[1], minmax.shape[2]
    out = np.zeros((nbz, nby, nbx), dtype=np.uint8)
    for bz in range(nbz):
        for by in range(nby):
            for bx in range(nbx):
                ulo = (minmax[bz, by, bx, 0] - lut_lo) * lut_scale
                uhi = (minmax[bz, by, bx, 1] - lut_lo) * lut_scale
                ilo = min(max(int(math.floor(ulo)) - 1, 0), n - 1)
                ihi = min(max(int(math.ceil(uhi)) + 1, 0), n - 1)
                if prefix[ihi + 1] - prefix[ilo] == 0:
                    out[bz, by, bx] = 1
    return out


@njit(cache=True, parallel=True)
def occupied_cell_bits(data, alpha, lut_lo, lut_scale):
    """Bit mask of the cells whose trilinear values can have non-zero opacity.

    Cell ``(i, j, k)`` (the eight voxels ``i..i+1, j..j+1, k..k+1``) is occupied unless the
    (interpolated) LUT is 0 over ``[min, max]`` of its corners, with the same one-entry margin
    as :func:`empty_bricks_from_lut`. Returns uint8 ``(nz - 1, ny - 1, (nx - 1 + 7) // 8)``;
    bit ``i & 7`` of byte ``i >> 3`` is cell ``i``'s flag (1 = occupied).
    """
    n = alpha.shape[0]
    prefix = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        prefix[i + 1] = prefix[i] + (1 if alpha[i] != 0.0 else 0)
    nz, ny, nx = data.shape
    nbytes = (nx - 1 + 7) // 8
    out = np.zeros((nz - 1, ny - 1, nbytes), dtype=np.uint8)
    for k in prange(nz - 1):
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
                ulo = (np.float64(lo) - lut_lo) * lut_scale
                uhi = (np.float64(hi) - lut_lo) * lut_scale
                ilo = min(max(int(math.floor(ulo)) - 1, 0), n - 1)
                ihi = min(max(int(math.ceil(uhi)) + 1, 0), n - 1)
                if prefix[ihi + 1] - prefix[ilo] != 0:
                    out[k, j, i >> 3] |= np.uint8(1 << (i & 7))
    return out


@njit(cache=True)
def block_distance(empty, cap):
    """Chebyshev (L-infinity) distance, in blocks, from each block to the nearest occupied one.

    ``empty`` holds uint8 empty-block flags; occupied blocks get 0, empty ones
    ``min(cap, distance)`` (``cap`` <= 255; blocks outside the grid count as empty). Every block
    closer than ``distance`` is empty, which is what lets a ray leap. Computed separably, one
    axis after the other: ``d'(i) = min_s max(|s|, d(i + s))``. Returns uint8, same shape.
    Serial: the block grid is small, and parallel loops cost compile time.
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
def occupied_brick_boxes(empty, group, block, nx, ny, nz):
    """Index-space boxes of the coarse bricks (``group``^3 blocks) that bound the occupied space.

    ``empty`` are the flags of blocks of ``block`` cells. A brick is *occupied* when one of its
    blocks is; only occupied bricks on the border of the occupied set are returned: those with
    an unoccupied brick among their 26 neighbours, or on the border of the grid. A ray meets
    such a brick before its first and after its last occupied one (it enters and leaves the
    occupied set through them), so their depth ranges bound every occupied sample.

    Row ``m`` of the ``(M, 6)`` float64 result is ``(x0, y0, z0, x1, y1, z1)``: a brick of
    ``b = group * block`` cells spans ``[i * b, min((i + 1) * b, n - 1)]`` along each axis,
    which contains every position whose samples the kernel attributes to one of its blocks.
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


@njit(cache=True)
def _project_box(boxes, b, spacing, offset, cam, half, persp, width, height, short, margin):
    """Fractional pixel rectangle ``(c0, c1, r0, r1)`` (column and row coordinates of pixel
    centres, unpadded; infinite when the box reaches behind the eye) and ray-parameter range
    ``(t0, t1)`` of box ``b``; see :func:`project_boxes`."""
    umin = math.inf
    umax = -math.inf
    vmin = math.inf
    vmax = -math.inf
    zmin = math.inf
    zmax = -math.inf
    d2max = 0.0
    behind = False
    for corner in range(8):
        ix = boxes[b, 3] if corner & 1 else boxes[b, 0]
        iy = boxes[b, 4] if corner & 2 else boxes[b, 1]
        iz = boxes[b, 5] if corner & 4 else boxes[b, 2]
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
        # nearest point of the box to the eye, in world units
        dd = 0.0
        for a in range(3):
            lo = (boxes[b, a] - offset[a]) * spacing[a] - cam[a]
            hi = (boxes[b, a + 3] - offset[a]) * spacing[a] - cam[a]
            if lo > 0.0:
                dd += lo * lo
            elif hi < 0.0:
                dd += hi * hi
        t0 = math.sqrt(dd) - margin
        t1 = math.sqrt(d2max) + margin
    else:
        t0 = zmin - margin
        t1 = zmax + margin
    if behind:
        return -math.inf, math.inf, -math.inf, math.inf, t0, t1
    # pixel (row, col) has u = (2 col + 1 - W) / short, v = (H - 2 row - 1) / short
    cf0 = (umin * short + width) * 0.5 - 0.5
    cf1 = (umax * short + width) * 0.5 - 0.5
    rf0 = (height - vmax * short) * 0.5 - 0.5
    rf1 = (height - vmin * short) * 0.5 - 0.5
    return cf0, cf1, rf0, rf1, t0, t1


@njit(cache=True)
def _pixel_rect(rect, b, cf0, cf1, rf0, rf1, pad, width, height):
    """Row ``b`` of ``rect``: the pixels ``(c0, c1, r0, r1)`` whose centres lie within ``pad``
    pixels of the fractional rectangle (``c0 > c1`` or ``r0 > r1`` when there are none)."""
    cf0 = cf0 - pad
    cf1 = cf1 + pad
    rf0 = rf0 - pad
    rf1 = rf1 + pad
    if cf1 < 0.0 or rf1 < 0.0 or cf0 > width - 1.0 or rf0 > height - 1.0:
        rect[b, 0], rect[b, 1], rect[b, 2], rect[b, 3] = 1, 0, 1, 0
    else:
        rect[b, 0] = int(math.ceil(max(cf0, 0.0)))
        rect[b, 1] = int(math.floor(min(cf1, width - 1.0)))
        rect[b, 2] = int(math.ceil(max(rf0, 0.0)))
        rect[b, 3] = int(math.floor(min(rf1, height - 1.0)))


@njit(cache=True, parallel=True)
def project_boxes(boxes, spacing, offset, cam, half, persp, width, height, short, margin, band,
                  pad, pad2):
    """Project the boxes of :func:`occupied_brick_boxes` for one view and bucket them by band.

    Each box is projected exactly (its eight corners; the projection of a box in front of the
    eye is the convex hull of the projected corners) onto the image, padded by ``pad`` pixels
    (1e-3 for pixel-centre rays; 0.5 + 1e-3 covers every ray through a pixel's footprint); its
    ray-parameter range (orthographic: depth along ``forward`` from the origin plane;
    perspective: distance from the eye, from the nearest point of the box to the farthest
    corner) is padded by ``margin``. ``cam`` is ``(eye, right, up, forward)`` packed in 12
    float64 (world frame), ``half`` the camera's ``half_extent``; ``spacing`` and ``offset`` map
    index to world coordinates ``p = (i - offset) * spacing``.

    Returns ``rect`` int64 ``(M, 4)`` (``c0, c1, r0, r1`` inclusive), ``rect2`` the same
    with padding ``max(pad, pad2)`` (for rays anywhere in the pixel's footprint), ``trange``
    float64 ``(M, 2)`` and the boxes meeting each band of ``band`` image rows in ``rect2`` (a
    superset of those in ``rect``) as ``members[start[q]: start[q + 1]]`` (see
    :func:`band_depth_bounds`).
    """
    m = boxes.shape[0]
    rect = np.empty((m, 4), dtype=np.int64)
    rect2 = np.empty((m, 4), dtype=np.int64)
    trange = np.empty((m, 2), dtype=np.float64)
    for b in prange(m):
        cf0, cf1, rf0, rf1, t0, t1 = _project_box(boxes, b, spacing, offset, cam, half, persp,
                                                  width, height, short, margin)
        _pixel_rect(rect, b, cf0, cf1, rf0, rf1, pad, width, height)
        if pad2 > pad:
            _pixel_rect(rect2, b, cf0, cf1, rf0, rf1, pad2, width, height)
        else:
            rect2[b, 0], rect2[b, 1], rect2[b, 2], rect2[b, 3] = (rect[b, 0], rect[b, 1],
                                                                  rect[b, 2], rect[b, 3])
        trange[b, 0] = t0
        trange[b, 1] = t1
    rect, rect2 = rect2, rect  # bucket by the padded rectangles
    nband = (height + band - 1) // band
    start = np.zeros(nband + 1, dtype=np.int64)
    for b in range(m):
        if rect[b, 0] <= rect[b, 1] and rect[b, 2] <= rect[b, 3]:
            for q in range(rect[b, 2] // band, rect[b, 3] // band + 1):
                start[q + 1] += 1
    for q in range(nband):
        start[q + 1] += start[q]
    fill = start[:-1].copy()
    members = np.empty(start[nband], dtype=np.int64)
    for b in range(m):
        if rect[b, 0] <= rect[b, 1] and rect[b, 2] <= rect[b, 3]:
            for q in range(rect[b, 2] // band, rect[b, 3] // band + 1):
                members[fill[q]] = b
                fill[q] += 1
    return rect2, rect, trange, start, members


@njit(cache=True)
def band_depth_bounds(q, band, width, rect, trange, start, members, tmin, tmax):
    """Per-pixel ray-parameter bounds of the rows ``q * band ..`` (band ``q``) into ``tmin``,
    ``tmax`` ``(band, width)``: the union of the depth ranges of the boxes covering the pixel
    (:func:`project_boxes`); ``tmin = inf, tmax = -inf`` where no box covers it."""
    for r in range(band):
        for c in range(width):
            tmin[r, c] = math.inf
            tmax[r, c] = -math.inf
    ra = q * band
    rb = ra + band - 1
    for i in range(start[q], start[q + 1]):
        b = members[i]
        t0 = trange[b, 0]
        t1 = trange[b, 1]
        for r in range(max(rect[b, 2], ra), min(rect[b, 3], rb) + 1):
            lo = tmin[r - ra]
            hi = tmax[r - ra]
            for c in range(rect[b, 0], rect[b, 1] + 1):  # branch-free: vectorises
                lo[c] = min(lo[c], t0)
                hi[c] = max(hi[c], t1)


@njit(cache=True)
def flag_edges(src, r_a, r_b, threshold, neighbours, flags):
    """Flag rows ``r_a .. r_b - 1`` of ``flags`` (uint8 (H, W)): 1 where one of the pixel's
    RGBA channels in ``src`` differs from that of one of its ``neighbours`` (4 or 8)
    neighbours by more than ``threshold``. Returns the number flagged."""
    height, width = src.shape[0], src.shape[1]
    n_flagged = 0
    for row in range(r_a, r_b):
        for col in range(width):
            f = 0
            for nb in range(8 if neighbours == 8 else 4):
                if nb < 4:  # the 4-neighbours, then the diagonal ones
                    rr = row + (nb - 1 if nb < 2 else 0)
                    cc = col + (nb - 3 if nb >= 2 else 0)
                else:
                    rr = row + (1 if nb & 1 else -1)
                    cc = col + (1 if nb & 2 else -1)
                if 0 <= rr < height and 0 <= cc < width:
                    for ch in range(4):
                        if abs(src[row, col, ch] - src[rr, cc, ch]) > threshold:
                            f = 1
                    if f:
                        break
            flags[row, col] = f
            n_flagged += f
    return n_flagged


@njit(cache=True)
def pixel_depth_bounds(q, band, flags, rect, trange, start, members, tmin, tmax):
    """:func:`band_depth_bounds` for the flagged pixels of band ``q`` only (each tested
    against the band's boxes: the same minima and maxima, cheaper when few are flagged)."""
    width = flags.shape[1]
    r_a = q * band
    for row in range(r_a, min(r_a + band, flags.shape[0])):
        for col in range(width):
            if flags[row, col]:
                lo = math.inf
                hi = -math.inf
                for i in range(start[q], start[q + 1]):
                    bb = members[i]
                    if rect[bb, 0] <= col <= rect[bb, 1] and rect[bb, 2] <= row <= rect[bb, 3]:
                        lo = min(lo, trange[bb, 0])
                        hi = max(hi, trange[bb, 1])
                tmin[row - r_a, col] = lo
                tmax[row - r_a, col] = hi


@njit(cache=True)
def view_depth_bounds(boxes, spacing, offset, cam, half, persp, width, height, short, margin,
                      pad=1e-3):
    """The whole image's ``(tmin, tmax)``, float64 ``(height, width)`` each, from
    :func:`project_boxes` and :func:`band_depth_bounds` (for tests and inspection)."""
    rect, _, trange, start, members = project_boxes(boxes, spacing, offset, cam, half, persp,
                                                    width, height, short, margin, 1, pad, 0.0)
    tmin = np.empty((height, width))
    tmax = np.empty((height, width))
    for q in range(height):
        band_depth_bounds(q, 1, width, rect, trange, start, members, tmin[q:q + 1],
                          tmax[q:q + 1])
    return tmin, tmax


@njit(cache=True)
def pixel_ray(u, v, cam, half, persp, scale, offset):
    """The ray of NDC ``(u, v)``, bit for bit as :meth:`vrbench.camera.Camera.rays_for_ndc`.

    Returns ``(ox, oy, oz, d0, d1, d2)``: the origin in index space (``p * scale + offset``)
    and the unit direction in the world frame. ``cam`` packs ``eye, right, up, forward``.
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
    """All rays of :func:`pixel_ray` as ``(H, W, 3)`` index-space origins and world directions
    (for checking them against the camera)."""
    h, w = vrows.shape[0], ucols.shape[0]
    o = np.empty((h, w, 3))
    d = np.empty((h, w, 3))
    for r in range(h):
        for c in range(w):
            o[r, c, 0], o[r, c, 1], o[r, c, 2], d[r, c, 0], d[r, c, 1], d[r, c, 2] = pixel_ray(
                ucols[c], vrows[r], cam, half, persp, scale, offset)
    return o, d


# _classify and _shade are inlined into render_view (numba ``inline="always"``) and each
# computes its own interpolation weights, and _shade writes out the x, y and z arms of its
# gradient stencil: with shared helpers called from them the inlined kernel rendered wrong
# images (numba 0.68; the oracle tests caught it), so they stay free of calls.
@njit(cache=True, inline="always")
def _classify(x, y, z, i0, j0, k0, dens, lut, nlut, ulut_max, flo, fscale):
    """Reconstruct and classify the point ``(x, y, z)`` (index space) of cell ``(i0, j0, k0)``:
    the trilinear value of ``dens`` and the interpolated table. Returns ``(a, r, g, b)``: the
    opacity before the step's correction and the unshaded colour (0 where ``a`` is 0; not
    opacity-weighted)."""
    f0 = np.float32(0.0)
    f1 = np.float32(1.0)
    fx = np.float32(x - i0)
    fy = np.float32(y - j0)
    fz = np.float32(z - k0)
    gx_ = f1 - fx
    gy_ = f1 - fy
    gz_ = f1 - fz
    w00 = gy_ * gz_
    w10 = fy * gz_
    w01 = gy_ * fz
    w11 = fy * fz
    v = (gx_ * w00 * dens[k0, j0, i0] + fx * w00 * dens[k0, j0, i0 + 1]
         + gx_ * w10 * dens[k0, j0 + 1, i0] + fx * w10 * dens[k0, j0 + 1, i0 + 1]
         + gx_ * w01 * dens[k0 + 1, j0, i0] + fx * w01 * dens[k0 + 1, j0, i0 + 1]
         + gx_ * w11 * dens[k0 + 1, j0 + 1, i0]
         + fx * w11 * dens[k0 + 1, j0 + 1, i0 + 1])
    u = (v - flo) * fscale
    if u < f0:
        u = f0
    if u > ulut_max:
        u = ulut_max
    li = min(int(u), nlut - 2)
    lf = u - np.float32(li)
    a0 = lut[li, 3]
    a = a0 + lf * (lut[li + 1, 3] - a0)
    sr = f0
    sg = f0
    sb = f0
    if a > f0:
        r0 = lut[li, 0]
        g0 = lut[li, 1]
        b0 = lut[li, 2]
        sr = r0 + lf * (lut[li + 1, 0] - r0)
        sg = g0 + lf * (lut[li + 1, 1] - g0)
        sb = b0 + lf * (lut[li + 1, 2] - b0)
    return a, sr, sg, sb


@njit(cache=True, inline="always")
def _shade(x, y, z, i0, j0, k0, sr, sg, sb, dens, nx, ny, nz, hx, hy, hz, amb, fkd, fks, fns,
           ins, fg2, nlights, light_dirs, light_cols, hv, vx, vy, vz):
    """Two-sided Phong (eq. 9) of the colour ``(sr, sg, sb)`` at the point ``(x, y, z)`` of
    cell ``(i0, j0, k0)``: the direction of the interpolated gradient, summed over the lights
    with the half vectors ``hv`` and the view vector ``(vx, vy, vz)``; ambient only where the
    gradient is (almost) zero. ``ins`` is the Phong exponent ``fns`` as an int when it is one
    (then the power is taken by repeated squaring, cheaper than ``powf``), else 0. Returns the
    shaded ``(r, g, b)``.

    The gradient is the trilinear interpolation of the central differences at the cell's
    eight corners (``(v[i+1] - v[i-1]) / (2 h)``, one-sided ``/ h`` at the grid's border;
    ``hx, hy, hz`` are the spacings), evaluated here from ``dens`` rather than read from a
    precomputed gradient volume: the 4x4x4 neighbourhood mostly lies in the cache lines the
    classification just read, whereas a (nz, ny, nx, 3) float32 gradient volume is three
    times the data and misses the cache (measured: the gradient loads were the hottest
    instructions of a frame)."""
    f0 = np.float32(0.0)
    f1 = np.float32(1.0)
    fx = np.float32(x - i0)
    fy = np.float32(y - j0)
    fz = np.float32(z - k0)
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
    cx0 = gx_ / np.float32((i0 + 1 - ia) * hx)
    cx1 = fx / np.float32((ib - i0) * hx)
    cy0 = gy_ / np.float32((j0 + 1 - ja) * hy)
    cy1 = fy / np.float32((jb - j0) * hy)
    cz0 = gz_ / np.float32((k0 + 1 - ka) * hz)
    cz1 = fz / np.float32((kb - k0) * hz)
    j1 = j0 + 1
    k1 = k0 + 1
    i1 = i0 + 1
    gx = (gy_ * gz_ * (cx0 * (dens[k0, j0, i1] - dens[k0, j0, ia])
                       + cx1 * (dens[k0, j0, ib] - dens[k0, j0, i0]))
          + fy * gz_ * (cx0 * (dens[k0, j1, i1] - dens[k0, j1, ia])
                        + cx1 * (dens[k0, j1, ib] - dens[k0, j1, i0]))
          + gy_ * fz * (cx0 * (dens[k1, j0, i1] - dens[k1, j0, ia])
                        + cx1 * (dens[k1, j0, ib] - dens[k1, j0, i0]))
          + fy * fz * (cx0 * (dens[k1, j1, i1] - dens[k1, j1, ia])
                       + cx1 * (dens[k1, j1, ib] - dens[k1, j1, i0])))
    gy = (gx_ * gz_ * (cy0 * (dens[k0, j1, i0] - dens[k0, ja, i0])
                       + cy1 * (dens[k0, jb, i0] - dens[k0, j0, i0]))
          + fx * gz_ * (cy0 * (dens[k0, j1, i1] - dens[k0, ja, i1])
                        + cy1 * (dens[k0, jb, i1] - dens[k0, j0, i1]))
          + gx_ * fz * (cy0 * (dens[k1, j1, i0] - dens[k1, ja, i0])
                        + cy1 * (dens[k1, jb, i0] - dens[k1, j0, i0]))
          + fx * fz * (cy0 * (dens[k1, j1, i1] - dens[k1, ja, i1])
                       + cy1 * (dens[k1, jb, i1] - dens[k1, j0, i1])))
    gz = (gx_ * gy_ * (cz0 * (dens[k1, j0, i0] - dens[ka, j0, i0])
                       + cz1 * (dens[kb, j0, i0] - dens[k0, j0, i0]))
          + fx * gy_ * (cz0 * (dens[k1, j0, i1] - dens[ka, j0, i1])
                        + cz1 * (dens[kb, j0, i1] - dens[k0, j0, i1]))
          + gx_ * fy * (cz0 * (dens[k1, j1, i0] - dens[ka, j1, i0])
                        + cz1 * (dens[kb, j1, i0] - dens[k0, j1, i0]))
          + fx * fy * (cz0 * (dens[k1, j1, i1] - dens[ka, j1, i1])
                       + cz1 * (dens[kb, j1, i1] - dens[k0, j1, i1])))
    g2 = gx * gx + gy * gy + gz * gz
    if g2 <= fg2:
        sr = sr * amb
        sg = sg * amb
        sb = sb * amb
    else:
        inv = f1 / np.float32(math.sqrt(g2))
        nxn = gx * inv
        nyn = gy * inv
        nzn = gz * inv
        if nxn * vx + nyn * vy + nzn * vz < f0:
            nxn = -nxn
            nyn = -nyn
            nzn = -nzn
        dr = amb
        dg = amb
        db = amb
        pr = f0
        pg = f0
        pb = f0
        for li_ in range(nlights):
            ndl = (nxn * light_dirs[li_, 0]
                   + nyn * light_dirs[li_, 1]
                   + nzn * light_dirs[li_, 2])
            if ndl > f0:
                dr += fkd * ndl * light_cols[li_, 0]
                dg += fkd * ndl * light_cols[li_, 1]
                db += fkd * ndl * light_cols[li_, 2]
            ndh = (nxn * hv[li_, 0] + nyn * hv[li_, 1]
                   + nzn * hv[li_, 2])
            if ndh > f0 and fks > f0:
                if ins > 0:  # integer exponent: repeated squaring, not powf
                    pw = f1
                    bs = ndh
                    e = ins
                    while e:
                        if e & 1:
                            pw *= bs
                        bs *= bs
                        e >>= 1
                    s = fks * pw
                else:
                    s = fks * ndh ** fns
                pr += s * light_cols[li_, 0]
                pg += s * light_cols[li_, 1]
                pb += s * light_cols[li_, 2]
        sr = sr * dr + pr
        sg = sg * dg + pg
        sb = sb * db + pb
    return sr, sg, sb


@njit(cache=True, parallel=True)
def render_view(dens, shaded, nx, ny, nz, hx, hy, hz, ucols, vrows, cam, half, persp, scale, offset,
                jitter, ds, lut, lut_lo, lut_scale, alpha_exp, termination, refine,
                refine_threshold, dist, block, skip, cells, bounded, band, rect, trange, start,
                members,
                ka, kd, ks, ns, ambient, light_dirs, light_dirs64, light_cols, gtol2,
                nsub, short, threshold, neighbours, src, flags, image, counters):
    """Raycast every pixel of one view: post-classified, trilinear, Phong, front to back.

    The rays are those of :meth:`vrbench.camera.Camera.pixel_rays`, generated here with the
    same floating-point operations (so bit for bit the same): orthographic origins
    ``eye + half * (u * right + v * up)`` along ``forward``; perspective from the eye along
    ``normalize(forward + half * (u * right + v * up))``; then mapped to index space
    (``p * scale + offset``). ``t`` is in world units.

    Parameters (all plain arrays and scalars)
    ----------
    dens : float32 (nz, ny, nx)
        Values; when ``shaded`` is 1 also the source of the gradients (central differences
        at the grid points, interpolated; computed per shaded sample, see :func:`_shade`).
    hx, hy, hz : float
        Grid spacing (world units per cell) along x, y, z: the gradients' denominators.
    ucols, vrows : float64 (W,), (H,)
        Normalised device coordinates of the pixel columns and rows (``Camera.ndc``).
    cam : float64 (12,)
        ``eye, right, up, forward`` (world frame); ``half`` is ``Camera.half_extent`` and
        ``persp`` 1 for perspective.
    scale, offset : float64 (3,)
        World to index transform.
    jitter : float64 (H * W,)
        Lattice offset in units of ``ds`` per ray (0 without jitter).
    lut : float32 (M, 4)
        Transfer function table (colour not opacity-weighted), looked up at
        ``(v - lut_lo) * lut_scale`` with linear interpolation.
    alpha_exp : float
        ``ds / unit_distance`` of opacity correction.
    refine, refine_threshold : int, float
        Ramp refinement: where the table's opacity at consecutive lattice points ``k - 1``,
        ``k`` differs by ``jump > refine_threshold`` (a skipped point, and the point after the
        march, count as 0), the interval is cut into ``m = min(refine, ceil(jump /
        refine_threshold))`` sub-steps: the ``m - 1`` points between them inside the box are
        composited first and every sample of the interval uses the exponent
        ``alpha_exp / m``. ``refine`` 1: never.
    dist : uint8 (nbz, nby, nbx)
        :func:`block_distance` of the empty flags of blocks of ``block`` (a power of two) cells;
        used when ``skip`` is 1: from a sample in an empty block the ray leaps to the block's
        exit and at least ``block * (dist - 1)`` cells (L-infinity) further.
    cells : uint8 (nz - 1, ny - 1, nbytes)
        :func:`occupied_cell_bits`; with ``skip`` 1, a sample in an unoccupied cell is not
        reconstructed (it would have opacity 0).
    bounded, band, rect, trange, start, members
        When ``bounded`` is 1, a ray marches only over ``[tmin, tmax]`` of its pixel, which
        :func:`band_depth_bounds` computes per band of ``band`` rows from the projected boxes
        (:func:`project_boxes`); outside lie empty blocks only. The bands are the parallel
        work items (schedule them dynamically, ``numba.parallel_chunksize(1)``).
    light_dirs, light_dirs64, light_cols : (L, 3)
        World directions towards the lights (float32 and float64) and ``colour * intensity``.
    nsub, short, threshold, neighbours, src, flags
        ``nsub`` 0: the pixel pass, one ray per pixel centre (``src``, ``flags``, ``short``,
        ``threshold``, ``neighbours`` unused). ``nsub`` > 0: the anti-aliasing pass over the
        pixel pass's image ``src`` (float32 (H, W, 4)): a pixel is flagged (``flags`` uint8
        (H, W), output) when one of its RGBA channels differs from that of one of its
        ``neighbours`` (4 or 8) neighbours by more than
        ``threshold``; each flagged pixel is traced again with ``nsub`` x ``nsub`` rays at the
        centres of its sub-pixels (NDC offsets ``(2 i + 1 - nsub) / (nsub * short)``, ``short``
        = min(W, H)), each with the pixel's jitter, and gets their mean (an area average);
        other pixels are not written. The depth bounds (``rect``) must then cover a pixel's
        whole footprint (projected with half a pixel of padding). Counters count sub-rays.
    image : float32 (H, W, 4)
        Output, premultiplied RGBA (in the anti-aliasing pass: a copy of ``src``, updated).
    counters : int64 (H, N_COUNTERS)
        Per-row work counters (see the ``C_*`` constants).
    """
    f0 = np.float32(0.0)
    f1 = np.float32(1.0)
    nlut = lut.shape[0]
    ulut_max = np.float32(nlut - 1)
    flo = np.float32(lut_lo)
    fscale = np.float32(lut_scale)
    fexp = np.float32(alpha_exp)
    fterm = np.float32(termination)
    refine = max(refine, 1)
    rthr = np.float32(refine_threshold)
    fka = np.float32(ka)
    fkd = np.float32(kd)
    fks = np.float32(ks)
    fns = np.float32(ns)
    ins = int(ns) if ns == math.floor(ns) and 1.0 <= ns <= 4096.0 else 0
    fia = np.float32(ambient)
    fg2 = np.float32(gtol2)
    amb = fka * fia
    nlights = light_dirs.shape[0]
    nbz, nby, nbx = dist.shape[0], dist.shape[1], dist.shape[2]
    shift = 0
    while (1 << shift) < block:
        shift += 1
    ids = 1.0 / ds
    height = vrows.shape[0]
    width = ucols.shape[0]
    nband = (height + band - 1) // band
    nsr = max(nsub, 1)  # sub-rays per pixel along each axis
    fnorm = np.float32(1.0 / (nsr * nsr))
    thr = np.float32(threshold)
    sub_u = np.zeros(nsr * nsr)  # NDC offsets of the sub-pixel centres (0 for one ray)
    sub_v = np.zeros(nsr * nsr)
    if nsub > 0:
        for s in range(nsr * nsr):
            sub_u[s] = (2 * (s % nsr) + 1 - nsr) / (nsr * short)
            sub_v[s] = (2 * (s // nsr) + 1 - nsr) / (nsr * short)
    for q in prange(nband):
        r_a = q * band
        r_b = min(r_a + band, height)
        if nsub > 0:  # sub-ray pass: flag the band's pixels first; nothing to do if none
            n_flagged = flag_edges(src, r_a, r_b, thr, neighbours, flags)
            if n_flagged == 0:
                continue
        hv = np.empty((max(nlights, 1), 3), dtype=np.float32)
        tmin = np.empty((band, width))
        tmax = np.empty((band, width))
        if bounded:
            per_pixel = False
            if nsub > 0:
                # few flagged pixels: test each against the band's boxes rather than scatter
                # every box over the band (the same minima and maxima either way)
                area = 0
                for i in range(start[q], start[q + 1]):
                    bb = members[i]
                    area += ((min(rect[bb, 3], r_b - 1) - max(rect[bb, 2], r_a) + 1)
                             * (rect[bb, 1] - rect[bb, 0] + 1))
                per_pixel = 2 * n_flagged * (start[q + 1] - start[q]) < area
            if per_pixel:
                pixel_depth_bounds(q, band, flags, rect, trange, start, members, tmin, tmax)
            else:
                band_depth_bounds(q, band, width, rect, trange, start, members, tmin, tmax)
        ready = False
        vx = vy = vz = f0
        idx = idy = idz = leap = 0.0
        sxo = syo = szo = 0
        for row in range(r_a, r_b):
            n_samples = 0
            n_visible = 0
            n_term = 0
            n_skip = 0
            n_hit = 0
            n_marched = 0
            n_cskip = 0
            n_refined = 0
            n_shaded = 0
            for col in range(width):
                if nsub > 0 and not flags[row, col]:
                    continue
                p = row * width + col
                jit = jitter[p]
                sr_ = f0
                sg_ = f0
                sb_ = f0
                sa_ = f0
                for s in range(nsr * nsr):  # stratified: the centres of the sub-pixels
                    ox, oy, oz, d0, d1, d2 = pixel_ray(ucols[col] + sub_u[s], vrows[row] - sub_v[s],
                                                       cam, half, persp, scale, offset)
                    dx = d0 * scale[0]
                    dy = d1 * scale[1]
                    dz = d2 * scale[2]
                    cr = f0
                    cg = f0
                    cb = f0
                    ca = f0
                    t0, t1 = ray_box(ox, oy, oz, dx, dy, dz, nx, ny, nz)
                    tbox = t0  # sub-samples of refinement stay inside the box
                    tbox_end = t1
                    a_prev = f0  # the last lattice point's opacity (0 where skipped)
                    ended = False  # terminated early
                    # the pending lattice point (composited once the next one decides
                    # whether the interval between them is refined)
                    p_vis = False
                    p_left = True
                    pa = pr_ = pg_ = pb_ = f0
                    px = py = pz = 0.0
                    pi = pj = pk = 0
                    if t0 <= t1:
                        n_hit += 1
                        if bounded:
                            t0 = max(t0, tmin[row - r_a, col])
                            t1 = min(t1, tmax[row - r_a, col])
                    if t0 <= t1:
                        n_marched += 1
                        k = int(math.ceil(t0 / ds - jit))
                        kend = int(math.floor(t1 / ds - jit))
                        # per-ray constants; orthographic rays share one direction, so one
                        # computation per band serves them all (the same bits)
                        if persp or not ready:
                            vx = np.float32(-d0)
                            vy = np.float32(-d1)
                            vz = np.float32(-d2)
                            if shaded:
                                for li_ in range(nlights):
                                    h0 = light_dirs64[li_, 0] - d0
                                    h1 = light_dirs64[li_, 1] - d1
                                    h2 = light_dirs64[li_, 2] - d2
                                    hn = max(math.sqrt(h0 * h0 + h1 * h1 + h2 * h2), 1e-300)
                                    hv[li_, 0] = np.float32(h0 / hn)
                                    hv[li_, 1] = np.float32(h1 / hn)
                                    hv[li_, 2] = np.float32(h2 / hn)
                            # constants of the block walk
                            idx = 1.0 / dx if dx != 0.0 else 0.0
                            idy = 1.0 / dy if dy != 0.0 else 0.0
                            idz = 1.0 / dz if dz != 0.0 else 0.0
                            sxo = 1 if dx > 0.0 else 0
                            syo = 1 if dy > 0.0 else 0
                            szo = 1 if dz > 0.0 else 0
                            # t per cell of L-infinity index distance
                            leap = block / max(abs(dx), abs(dy), abs(dz))
                            ready = True
                        # Lattice points k .. kend, then one more: the virtual point past the
                        # march (opacity 0), so that a ramp the march ends in is refined as
                        # marching on would refine it (keeps the depth bounds exact).
                        while k <= kend + 1:
                            kn = k + 1  # the next lattice point
                            a = f0  # the opacity at k: 0 where k is skipped or virtual
                            sr = sg = sb = f0
                            t = (k + jit) * ds
                            x = ox + t * dx
                            y = oy + t * dy
                            z = oz + t * dz
                            sampled = False
                            i0 = j0 = k0 = 0
                            dd = 0
                            bx = by = bz = 0
                            if skip and k <= kend:
                                bx = min(max(int(x), 0) >> shift, nbx - 1)
                                by = min(max(int(y), 0) >> shift, nby - 1)
                                bz = min(max(int(z), 0) >> shift, nbz - 1)
                                dd = dist[bz, by, bx]
                            if k > kend:
                                pass
                            elif dd:
                                te = math.inf
                                if dx != 0.0:
                                    te = min(te, ((bx + sxo) * block - ox) * idx)
                                if dy != 0.0:
                                    te = min(te, ((by + syo) * block - oy) * idy)
                                if dz != 0.0:
                                    te = min(te, ((bz + szo) * block - oz) * idz)
                                # first lattice point at or (by a hair) before the block's exit;
                                # one still inside is simply tested again, so nothing is missed
                                kl = int(math.ceil(te * ids - jit - 1e-4))
                                if dd > 1:
                                    # every point within L-inf (dd - 1) blocks is empty: the
                                    # first lattice point past t + leap * (dd - 1), or one a
                                    # hair before
                                    tl = t + leap * (dd - 1)
                                    kl = max(kl, int(math.floor(tl * ids - jit - 1e-4)) + 1)
                                kn = max(k + 1, kl)
                                n_skip += 1
                            else:
                                i0 = min(max(int(x), 0), nx - 2)
                                j0 = min(max(int(y), 0), ny - 2)
                                k0 = min(max(int(z), 0), nz - 2)
                                if skip and not (cells[k0, j0, i0 >> 3] >> (i0 & 7)) & 1:
                                    n_cskip += 1
                                else:
                                    a, sr, sg, sb = _classify(
                                        x, y, z, i0, j0, k0, dens, lut, nlut, ulut_max, flo,
                                        fscale)
                                    n_samples += 1
                                    sampled = True
                            m = 1  # sub-steps of the interval (k - 1, k]
                            jump = abs(a - a_prev)
                            if refine > 1 and jump > rthr:
                                m = min(refine, int(math.ceil(jump / rthr)))
                            # 1. the pending lattice point k - 1: its half-step after it,
                            #    unless (k - 1, k) is refined, and its half-step before it,
                            #    unless (k - 2, k - 1) was
                            wt = np.float32(0.5) * (np.float32(p_left) + np.float32(m == 1))
                            if p_vis and wt > f0:
                                n_visible += 1
                                if shaded:
                                    n_shaded += 1
                                    pr_, pg_, pb_ = _shade(
                                        px, py, pz, pi, pj, pk, pr_, pg_, pb_, dens, nx, ny, nz,
                                        hx, hy, hz, amb, fkd, fks, fns, ins, fg2, nlights,
                                        light_dirs, light_cols, hv, vx, vy, vz)
                                fe = fexp * wt
                                pa_ = pa if fe == f1 else f1 - (f1 - pa) ** fe
                                w = (f1 - ca) * pa_
                                cr += w * pr_
                                cg += w * pg_
                                cb += w * pb_
                                ca += w
                                if ca >= fterm:
                                    n_term += 1
                                    break
                            # 2. a refined interval: m sub-samples at the centres of its m
                            #    parts, ds / m each
                            if m > 1:
                                fe = np.float32(alpha_exp / m)
                                for jsub in range(m):
                                    ts = (k - 1 + jit + (jsub + 0.5) / m) * ds
                                    if ts < tbox or ts > tbox_end:
                                        continue
                                    xs = ox + ts * dx
                                    ys = oy + ts * dy
                                    zs = oz + ts * dz
                                    i1 = min(max(int(xs), 0), nx - 2)
                                    j1 = min(max(int(ys), 0), ny - 2)
                                    k1 = min(max(int(zs), 0), nz - 2)
                                    a1, r1, g1, b1 = _classify(
                                        xs, ys, zs, i1, j1, k1, dens, lut, nlut, ulut_max, flo,
                                        fscale)
                                    n_samples += 1
                                    n_refined += 1
                                    if a1 > f0:
                                        n_visible += 1
                                        if shaded:
                                            n_shaded += 1
                                            r1, g1, b1 = _shade(
                                                xs, ys, zs, i1, j1, k1, r1, g1, b1, dens, nx, ny,
                                                nz, hx, hy, hz, amb, fkd, fks, fns, ins, fg2,
                                                nlights, light_dirs, light_cols, hv, vx, vy, vz)
                                        a1 = f1 - (f1 - a1) ** fe
                                        w = (f1 - ca) * a1
                                        cr += w * r1
                                        cg += w * g1
                                        cb += w * b1
                                        ca += w
                                        if ca >= fterm:
                                            ended = True
                                            break
                                if ended:
                                    n_term += 1
                                    break
                            # 3. k is pending until the next lattice point decides about (k, k + 1]
                            a_prev = a
                            p_vis = sampled and a > f0
                            p_left = m == 1
                            if p_vis:
                                if p_left and a == f1:  # opaque: alpha 1 whatever the rest
                                    n_visible += 1
                                    if shaded:
                                        n_shaded += 1
                                        sr, sg, sb = _shade(
                                            x, y, z, i0, j0, k0, sr, sg, sb, dens, nx, ny, nz, hx,
                                            hy, hz, amb, fkd, fks, fns, ins, fg2, nlights,
                                            light_dirs, light_cols, hv, vx, vy, vz)
                                    w = f1 - ca
                                    cr += w * sr
                                    cg += w * sg
                                    cb += w * sb
                                    ca = f1
                                    n_term += 1
                                    break
                                pa = a
                                pr_ = sr
                                pg_ = sg
                                pb_ = sb
                                px = x
                                py = y
                                pz = z
                                pi = i0
                                pj = j0
                                pk = k0
                            k = kn
                    sr_ += cr
                    sg_ += cg
                    sb_ += cb
                    sa_ += ca
                # area average of the sub-rays (one ray: exactly its value, 0 + x = x)
                image[row, col, 0] = sr_ * fnorm
                image[row, col, 1] = sg_ * fnorm
                image[row, col, 2] = sb_ * fnorm
                image[row, col, 3] = sa_ * fnorm
            counters[row, C_SAMPLES] = n_samples
            counters[row, C_VISIBLE] = n_visible
            counters[row, C_TERMINATED] = n_term
            counters[row, C_BRICKS_SKIPPED] = n_skip
            counters[row, C_RAYS_HIT] = n_hit
            counters[row, C_RAYS_MARCHED] = n_marched
            counters[row, C_CELLS_SKIPPED] = n_cskip
            counters[row, C_REFINED] = n_refined
            counters[row, C_SHADED] = n_shaded
