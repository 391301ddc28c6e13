"""numba kernels of the ``splat`` renderer (see :mod:`vrbench_renderers.splat` for the method).

Per view: :func:`transform_voxels` projects the relevant voxels, :func:`bin_voxels` buckets
them by image band and by first sheet (a counting sort), then :func:`render_bands` renders
every band of image rows on its own (a parallel loop over bands): the band's sheets front to
back, each rasterised from the footprint table, classified, shaded and composited over the
region its footprints touched.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from vrbench.kernels import compositing, geometry, sampling, shading, transfer

# counters, per band
C_FOOTPRINTS = 0
C_CULLED = 1
C_FOOTPRINT_PIXELS = 2
C_SHEETS = 3
C_CLASSIFIED = 4
C_COMPOSITED = 5
C_SKIPPED = 6
C_SHADED = 7
N_COUNTERS = 8


# -- prepare ------------------------------------------------------------------------------------
@njit(cache=True, parallel=True)
def transparent_neighbourhoods(vmin, vmax, prefix, lut_lo, lut_scale, out):
    """``out[v] = 1`` where the value range ``[vmin[v], vmax[v]]`` (of a voxel's
    neighbourhood) classifies to zero opacity everywhere
    (:func:`vrbench.kernels.transfer.lut_range_is_transparent`)."""
    n = vmin.shape[0]
    for q in prange(n):
        out[q] = 1 if transfer.lut_range_is_transparent(prefix, float(vmin[q]), float(vmax[q]),
                                                        lut_lo, lut_scale) else 0


@njit(cache=True)
def _grid_gradient(data, i, j, k, hx, hy, hz):
    nz, ny, nx = data.shape
    i0 = min(i, nx - 2)
    j0 = min(j, ny - 2)
    k0 = min(k, nz - 2)
    return sampling.central_gradient(data, i0, j0, k0, np.float32(i - i0), np.float32(j - j0),
                                     np.float32(k - k0), hx, hy, hz)


@njit(cache=True, parallel=True)
def grid_gradients(data, ijk, hx, hy, hz, out):
    """Central-difference gradients (world units, one-sided at the border) at the grid points
    ``ijk`` (N, 3) into ``out`` (N, 3)."""
    for q in prange(ijk.shape[0]):
        gx, gy, gz = _grid_gradient(data, ijk[q, 0], ijk[q, 1], ijk[q, 2], hx, hy, hz)
        out[q, 0] = gx
        out[q, 1] = gy
        out[q, 2] = gz


# -- per view: transform and bin ----------------------------------------------------------------
@njit(cache=True, parallel=True)
def transform_voxels(ijk, spacing, offset, cam, half, width, height, col, row, depth):
    """Screen position (fractional column and row) and depth along ``forward`` of every voxel
    centre ``ijk`` (orthographic camera ``cam``)."""
    for q in prange(ijk.shape[0]):
        x = (ijk[q, 0] - offset[0]) * spacing[0]
        y = (ijk[q, 1] - offset[1]) * spacing[1]
        z = (ijk[q, 2] - offset[2]) * spacing[2]
        c, r, d = geometry.project_point(x, y, z, cam, half, 0, width, height)
        col[q] = c
        row[q] = r
        depth[q] = d


@njit(cache=True, inline="always")
def _voxel_bands(q, col, row, key, radius_px, band, width, height):
    """The bands ``[b0, b1]`` of ``band`` rows voxel ``q``'s footprint reaches; ``b0 > b1``
    when its key is negative or its footprint misses the image."""
    if key[q] < 0 or col[q] + radius_px < 0.0 or col[q] - radius_px > width - 1.0:
        return 1, 0
    r0 = max(int(math.ceil(row[q] - radius_px)), 0)
    r1 = min(int(math.floor(row[q] + radius_px)), height - 1)
    if r0 > r1:
        return 1, 0
    return r0 // band, r1 // band


@njit(cache=True)
def bin_voxels(col, row, key, nkeys, radius_px, band, width, height):
    """Bucket voxels by (image band, key): returns ``(start, members)`` with the voxels of
    bucket ``b * nkeys + key`` at ``members[start[..]:start[.. + 1]]``. A voxel goes into every
    band of ``band`` rows its footprint (radius ``radius_px``) reaches, and into none when its
    footprint misses the image or its key is negative."""
    nbands = (height + band - 1) // band
    count = np.zeros(nbands * nkeys + 1, dtype=np.int64)
    n = col.shape[0]
    for q in range(n):
        b0, b1 = _voxel_bands(q, col, row, key, radius_px, band, width, height)
        for b in range(b0, b1 + 1):
            count[b * nkeys + key[q] + 1] += 1
    for b in range(nbands * nkeys):
        count[b + 1] += count[b]
    cursor = count[:-1].copy()
    members = np.empty(count[-1], dtype=np.int32)
    for q in range(n):
        b0, b1 = _voxel_bands(q, col, row, key, radius_px, band, width, height)
        for b in range(b0, b1 + 1):
            i = b * nkeys + key[q]
            members[cursor[i]] = q
            cursor[i] += 1
    return count, members


@njit(cache=True, parallel=True)
def box_depths(ucols, vrows, cam, half, scale, offset, nx, ny, nz, tin, tout):
    """Per pixel, the depth range ``[tin, tout]`` (world units along ``forward``) of its
    orthographic ray inside the voxel-centre box (``tin > tout`` when it misses)."""
    h = vrows.shape[0]
    for r in prange(h):
        _box_depth_row(np.int64(r), ucols, vrows, cam, half, scale, offset, nx, ny, nz, tin,
                       tout)


@njit(cache=True)
def _box_depth_row(r, ucols, vrows, cam, half, scale, offset, nx, ny, nz, tin, tout):
    for c in range(ucols.shape[0]):
        ox, oy, oz, d0, d1, d2 = geometry.pixel_ray(ucols[c], vrows[r], cam, half, 0, scale,
                                                    offset)
        # t may be negative here: the ray origin plane lies in front of the volume
        t0, t1 = geometry.slab(ox, d0 * scale[0], 0.0, nx - 1.0, -math.inf, math.inf)
        t0, t1 = geometry.slab(oy, d1 * scale[1], 0.0, ny - 1.0, t0, t1)
        t0, t1 = geometry.slab(oz, d2 * scale[2], 0.0, nz - 1.0, t0, t1)
        tin[r, c] = t0
        tout[r, c] = t1


# -- per band -----------------------------------------------------------------------------------
@njit(cache=True)
def _lookup_row(table, u):
    """Row index and fraction of the table coordinate ``u`` (clamped)."""
    nr = table.shape[0]
    if u <= 0.0:
        return 0, 0.0
    if u >= nr - 1:
        return nr - 2, 1.0
    i = int(u)
    return i, u - i


@njit(cache=True)
def _culled(opaque, r0, r1, c0, c1):
    """Whether every pixel of the band-local rectangle is already opaque."""
    for r in range(r0, r1 + 1):
        for c in range(c0, c1 + 1):
            if opaque[r, c] == 0:
                return False
    return True


@njit(cache=True)
def _rasterise(sheet, table, ti, tf, qscale, cx, cy, r0, r1, c0, c1, f, g, shaded, band_row0):
    """Add one footprint (table row ``ti`` + fraction ``tf``; ``q = r^2 * qscale`` is the table
    column) into the sheet (value, weight, gradient) over the band-local rows ``r0..r1``."""
    nq = table.shape[1]
    qmax = np.float32(nq - 1)
    t1 = np.float32(tf)
    t0 = np.float32(1.0) - t1
    npix = 0
    r2max = qmax / qscale  # squared footprint radius in pixels
    for r in range(r0, r1 + 1):
        dy = np.float32(r + band_row0 - cy)
        dy2 = dy * dy
        if dy2 >= r2max:
            continue
        hw = math.sqrt(r2max - dy2)  # the footprint's chord along this row
        ca = max(c0, int(math.ceil(cx - hw)))
        cb = min(c1, int(math.floor(cx + hw)))
        for c in range(ca, cb + 1):
            dx = np.float32(c - cx)
            u = (dx * dx + dy2) * qscale
            if u >= qmax:
                continue
            j = int(u)
            fj = u - np.float32(j)
            w = (t0 * (table[ti, j] + fj * (table[ti, j + 1] - table[ti, j]))
                 + t1 * (table[ti + 1, j] + fj * (table[ti + 1, j + 1] - table[ti + 1, j])))
            sheet[r, c, 0] += w * f
            sheet[r, c, 1] += w
            if shaded:
                sheet[r, c, 2] += w * g[0]
                sheet[r, c, 3] += w * g[1]
                sheet[r, c, 4] += w * g[2]
        npix += max(cb - ca + 1, 0)
    return npix


@njit(cache=True)
def _composite_sheet(sheet, image, opaque, tin, tout, r0, r1, c0, c1, band_row0, zf, zb,
                     object_aligned, plane_o, plane_inv_d, plane_s, lut, lut_lo, lut_scale,
                     inv_unit, lighting, ldirs, hvecs, lcols, vx, vy, vz, threshold, eliminate,
                     counters):
    """Classify, shade and composite the sheet's pixels in the band-local rectangle, then clear
    them. Image-aligned: the slab ``[zf, zb]`` clipped to the pixel's box range; object-aligned:
    the sheet is the index plane ``plane_s`` along the principal axis, met by the pixel's ray
    at depth ``(plane_s - plane_o[r, c]) * plane_inv_d``, and it stands for ``zb - zf``."""
    shaded = lighting[0] > 0.0
    for r in range(r0, r1 + 1):
        ir = r + band_row0
        for c in range(c0, c1 + 1):
            w = sheet[r, c, 1]
            if w <= 0.0:
                continue
            v = sheet[r, c, 0] / w
            gx = sheet[r, c, 2]
            gy = sheet[r, c, 3]
            gz = sheet[r, c, 4]
            for ch in range(sheet.shape[2]):
                sheet[r, c, ch] = 0.0
            if eliminate and opaque[r, c]:
                counters[C_SKIPPED] += 1
                continue
            t0 = tin[ir, c]
            t1 = tout[ir, c]
            if object_aligned:
                tp = (plane_s - plane_o[ir, c]) * plane_inv_d
                if tp < t0 - 1e-6 or tp > t1 + 1e-6:
                    continue
                length = zb - zf
            else:
                length = min(zb, t1) - max(zf, t0)
                if length <= 0.0:
                    continue
            counters[C_CLASSIFIED] += 1
            a, sr, sg, sb = transfer.lookup(lut, v, lut_lo, lut_scale)
            if a <= 0.0:
                continue
            a = transfer.correct_opacity(a, np.float32(length * inv_unit))
            if shaded:
                inv = np.float32(1.0) / w
                sr, sg, sb = shading.phong(
                    sr, sg, sb, gx * inv, gy * inv, gz * inv, np.float32(lighting[5]),
                    np.float32(vx), np.float32(vy), np.float32(vz), np.float32(lighting[1]),
                    np.float32(lighting[2]), np.float32(lighting[3]), np.float32(lighting[4]),
                    int(lighting[6]), ldirs, hvecs, lcols)
                counters[C_SHADED] += 1
            cr, cg, cb, ca = compositing.over_front_to_back(
                image[ir, c, 0], image[ir, c, 1], image[ir, c, 2], image[ir, c, 3],
                sr, sg, sb, a)
            image[ir, c, 0] = cr
            image[ir, c, 1] = cg
            image[ir, c, 2] = cb
            image[ir, c, 3] = ca
            counters[C_COMPOSITED] += 1
            if compositing.terminated(ca, threshold):
                opaque[r, c] = 1


@njit(cache=True)
def render_band(b, band, width, height, nkeys, span, start, members, col, row, depth, value,
                grad, table, qscale, radius_px, radius_w, z_start, dz, table_u0, table_du,
                object_aligned, plane_o, plane_inv_d, plane_s0, plane_ds, tin, tout, lut, lut_lo,
                lut_scale, inv_unit,
                lighting, ldirs, hvecs, lcols, view, threshold, eliminate, image, counters,
                sheet_used):
    """Render the band ``b`` of image rows: its sheets front to back (see the module)."""
    row0 = b * band
    rows = min(band, height - row0)
    shaded = lighting[0] > 0.0
    nch = 5 if shaded else 2
    sheet = np.zeros((rows, width, nch), dtype=np.float32)
    opaque = np.zeros((rows, width), dtype=np.uint8)
    cnt = counters[b]
    g = np.zeros(3, dtype=np.float32)
    base = b * nkeys
    for k in range(nkeys):
        zf = z_start + k * dz
        zb = zf + dz
        tr0 = rows
        tr1 = -1
        tc0 = width
        tc1 = -1
        for kk in range(max(0, k - span + 1), k + 1):
            for m in range(start[base + kk], start[base + kk + 1]):
                q = members[m]
                z = depth[q]
                if not object_aligned:
                    if z - radius_w >= zb or z + radius_w <= zf:
                        continue
                cx = col[q]
                cy = row[q]
                c0 = max(int(math.ceil(cx - radius_px)), 0)
                c1 = min(int(math.floor(cx + radius_px)), width - 1)
                r0 = max(int(math.ceil(cy - radius_px)) - row0, 0)
                r1 = min(int(math.floor(cy + radius_px)) - row0, rows - 1)
                if c0 > c1 or r0 > r1:
                    continue
                if eliminate and _culled(opaque, r0, r1, c0, c1):
                    cnt[C_CULLED] += 1
                    continue
                if object_aligned:
                    ti = 0
                    tf = 0.0
                else:
                    ti, tf = _lookup_row(table, ((zf - z) - table_u0) * table_du)
                if shaded:
                    g[0] = grad[q, 0]
                    g[1] = grad[q, 1]
                    g[2] = grad[q, 2]
                cnt[C_FOOTPRINT_PIXELS] += _rasterise(sheet, table, ti, tf, qscale, cx, cy, r0,
                                                      r1, c0, c1, value[q], g, shaded, row0)
                cnt[C_FOOTPRINTS] += 1
                tr0 = min(tr0, r0)
                tr1 = max(tr1, r1)
                tc0 = min(tc0, c0)
                tc1 = max(tc1, c1)
        if tr1 < 0:
            continue
        cnt[C_SHEETS] += 1
        sheet_used[k] = 1
        _composite_sheet(sheet, image, opaque, tin, tout, tr0, tr1, tc0, tc1, row0, zf, zb,
                         object_aligned, plane_o, plane_inv_d, plane_s0 + k * plane_ds, lut,
                         lut_lo, lut_scale, inv_unit,
                         lighting, ldirs, hvecs, lcols, view[0], view[1], view[2], threshold,
                         eliminate, cnt)


@njit(cache=True, parallel=True)
def render_bands(band, width, height, nkeys, span, start, members, col, row, depth, value,
                 grad, table, qscale, radius_px, radius_w, z_start, dz, table_u0, table_du,
                 object_aligned, plane_o, plane_inv_d, plane_s0, plane_ds, tin, tout, lut, lut_lo,
                lut_scale, inv_unit,
                 lighting, ldirs, hvecs, lcols, view, threshold, eliminate, image, counters,
                 sheet_used):
    """Every band of rows in parallel (:func:`render_band`); ``image`` starts at zero;
    ``sheet_used[k]`` is set to 1 where some band composited sheet ``k``."""
    nbands = (height + band - 1) // band
    for b in prange(nbands):
        render_band(np.int64(b), band, width, height, nkeys, span, start, members, col, row,
                    depth, value, grad, table, qscale, radius_px, radius_w, z_start, dz,
                    table_u0, table_du, object_aligned, plane_o, plane_inv_d, plane_s0, plane_ds,
                    tin, tout, lut, lut_lo,
                    lut_scale, inv_unit, lighting, ldirs, hvecs, lcols, view, threshold,
                    eliminate, image, counters, sheet_used)
