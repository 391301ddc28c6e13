"""numba kernels of the ``splat`` renderer (see :mod:`vrbench_renderers.splat` for the method).

Per view: :func:`bin_bricks` lists, per tile of pixels, the bricks of relevant voxels whose
footprints reach it, in the order of their first sheet; then :func:`render_tiles` renders every
tile on its own (a parallel loop over tiles): the tile's sheets front to back, each brick
opened at its first sheet (or culled whole by the occlusion map), its voxels projected and held
until their own first sheet, where each adds all its footprint slices to a ring of sheets; each
sheet then classified, shaded and composited over the region its footprints touched.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from vrbench.kernels import compositing, geometry, sampling, shading, transfer

# counters, per tile
C_FOOTPRINTS = 0
C_CULLED = 1
C_FOOTPRINT_PIXELS = 2
C_SHEETS = 3
C_CLASSIFIED = 4
C_COMPOSITED = 5
C_SKIPPED = 6
C_SHADED = 7
C_BLOCK_CULLED = 8
C_TILE_VOXELS = 9
C_SHEET_VISITS = 10
C_CULL_PIXELS = 11
N_COUNTERS = 12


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


@njit(cache=True, parallel=True)
def field_gradients(data, ijk, step, hx, hy, hz, out):
    """The grid ``data``'s gradient (world units; the trilinear interpolation of its central
    differences, :func:`vrbench.kernels.sampling.central_gradient`, the raycaster's estimator)
    at the points ``ijk[q] * step`` (index space of ``data``: ``step`` (3,) is how many of its
    cells one index of ``ijk`` is along x, y, z) into ``out`` (N, 3)."""
    for q in prange(ijk.shape[0]):
        p = np.empty(6)
        p[3] = hx
        p[4] = hy
        p[5] = hz
        gx, gy, gz = _field_gradient(data, ijk[q, 0] * step[0], ijk[q, 1] * step[1],
                                     ijk[q, 2] * step[2], p)
        out[q, 0] = gx
        out[q, 1] = gy
        out[q, 2] = gz


# -- per view ---------------------------------------------------------------------------------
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



# -- per view: bricks to tiles ------------------------------------------------------------------
@njit(cache=True)
def brick_extents(brick_box, affine, object_aligned, axis, ascending, naxis, nkeys, radius_px,
                  depth_w, z_start, dz, width, height, bkey0, bkey1, brect):
    """Per brick ``b`` (index bounds ``brick_box[b] = i0 i1 j0 j1 k0 k1``): the pixel rectangle
    ``brect[b] = c0 c1 r0 r1`` (clipped to the image) its footprints can reach, from the
    extremes of the ``affine`` projection (column, row, depth) over its box, and the key range
    ``[bkey0[b], bkey1[b]]`` holding every key of its voxels with one key of margin, clipped to
    ``[0, nkeys)``; both keys ``-1`` where the rectangle is empty. Object-aligned keys are the
    slice numbers along ``axis`` front to back (``ascending`` or not, ``naxis`` slices)."""
    lo = np.zeros(3)
    hi = np.zeros(3)
    for b in range(brick_box.shape[0]):
        for o in range(3):
            lo[o] = affine[o, 0]
            hi[o] = affine[o, 0]
            for a in range(3):
                x0 = brick_box[b, 2 * a] * affine[o, a + 1]
                x1 = brick_box[b, 2 * a + 1] * affine[o, a + 1]
                lo[o] += min(x0, x1)
                hi[o] += max(x0, x1)
        c0 = max(math.ceil(lo[0] - radius_px), 0.0)
        c1 = min(math.floor(hi[0] + radius_px), width - 1.0)
        r0 = max(math.ceil(lo[1] - radius_px), 0.0)
        r1 = min(math.floor(hi[1] + radius_px), height - 1.0)
        brect[b, 0] = int(c0)
        brect[b, 1] = int(c1)
        brect[b, 2] = int(r0)
        brect[b, 3] = int(r1)
        if c0 > c1 or r0 > r1:
            bkey0[b] = -1
            bkey1[b] = -1
            continue
        if object_aligned:
            s0 = brick_box[b, 2 * axis]
            s1 = brick_box[b, 2 * axis + 1]
            k0 = s0 if ascending else naxis - 1 - s1
            k1 = s1 if ascending else naxis - 1 - s0
        else:
            k0 = int(math.floor((lo[2] - depth_w - z_start) / dz))
            k1 = int(math.floor((hi[2] - depth_w - z_start) / dz))
        bkey0[b] = min(max(k0 - 1, 0), nkeys - 1)
        bkey1[b] = min(max(k1 + 1, 0), nkeys - 1)


@njit(cache=True)
def bin_bricks(order, bkey0, brect, tile, tiles_x, tiles_y):
    """Lists of the bricks each ``tile`` x ``tile`` pixel tile's rectangle meets, in the order
    ``order`` (bricks by first key): ``(start, members)``, the bricks of tile ``t`` at
    ``members[start[t]:start[t + 1]]``; bricks with ``bkey0 < 0`` go nowhere."""
    ntiles = tiles_x * tiles_y
    count = np.zeros(ntiles + 1, dtype=np.int64)
    for b in order:
        if bkey0[b] < 0:
            continue
        for ty in range(brect[b, 2] // tile, brect[b, 3] // tile + 1):
            for tx in range(brect[b, 0] // tile, brect[b, 1] // tile + 1):
                count[ty * tiles_x + tx + 1] += 1
    for t in range(ntiles):
        count[t + 1] += count[t]
    cursor = count[:-1].copy()
    members = np.empty(count[-1], dtype=np.int32)
    for b in order:
        if bkey0[b] < 0:
            continue
        for ty in range(brect[b, 2] // tile, brect[b, 3] // tile + 1):
            for tx in range(brect[b, 0] // tile, brect[b, 1] // tile + 1):
                t = ty * tiles_x + tx
                members[cursor[t]] = b
                cursor[t] += 1
    return count, members


# -- per tile -----------------------------------------------------------------------------------
@njit(cache=True)
def _culled(opaque, r0, r1, c0, c1):
    """Whether every pixel of the tile-local rectangle is already opaque."""
    for r in range(r0, r1 + 1):
        for c in range(c0, c1 + 1):
            if opaque[r, c] == 0:
                return False
    return True


@njit(cache=True)
def _footprint_pixels(cx, cy, r0, r1, c0, c1, qscale, qmax, across, row_len, nch, poff, pw):
    """The pixels of the tile-local rectangle ``r0..r1, c0..c1`` inside the footprint centred
    at ``(cx, cy)`` (``across`` coordinate ``u = r^2 * qscale < qmax``): their offsets
    ``(r * row_len + c) * nch`` into a flat sheet and their ``across`` weights into
    ``poff, pw``. Returns how many."""
    n = 0
    for r in range(r0, r1 + 1):
        dy = np.float32(r - cy)
        dy2 = dy * dy
        for c in range(c0, c1 + 1):
            dx = np.float32(c - cx)
            u = (dx * dx + dy2) * qscale
            if u >= qmax:
                continue
            j = int(u)
            a = across[j]
            poff[n] = (r * row_len + c) * nch
            pw[n] = a + (u - np.float32(j)) * (across[j + 1] - a)
            n += 1
    return n


@njit(cache=True)
def _add_footprint(flat, base, h, npx, poff, pw, f, gx, gy, gz, shaded):
    """Add one footprint slice, the weights ``pw * h`` at the flat offsets ``base + poff`` (see
    :func:`_footprint_pixels`), into a sheet: value, weight and for a shaded scene gradient."""
    hf = h * f
    if shaded:
        hx = h * gx
        hy = h * gy
        hz = h * gz
        for p in range(npx):
            o = base + poff[p]
            w = pw[p]
            flat[o] += w * hf
            flat[o + 1] += w * h
            flat[o + 2] += w * hx
            flat[o + 3] += w * hy
            flat[o + 4] += w * hz
    else:
        for p in range(npx):
            o = base + poff[p]
            w = pw[p]
            flat[o] += w * hf
            flat[o + 1] += w * h


@njit(cache=True)
def _field_gradient(field, x, y, z, pdir):
    """The grid's gradient (float32, world units) at the index-space point ``(x, y, z)``,
    clamped into the grid; ``pdir[3:]`` are the spacings."""
    nz, ny, nx = field.shape
    x = min(max(x, 0.0), nx - 1.0)
    y = min(max(y, 0.0), ny - 1.0)
    z = min(max(z, 0.0), nz - 1.0)
    i0 = min(int(x), nx - 2)
    j0 = min(int(y), ny - 2)
    k0 = min(int(z), nz - 2)
    return sampling.central_gradient(field, i0, j0, k0, np.float32(x - i0), np.float32(y - j0),
                                     np.float32(z - k0), np.float32(pdir[3]),
                                     np.float32(pdir[4]), np.float32(pdir[5]))


@njit(cache=True)
def _composite_sheet(sheet, image, opaque, tin, tout, r0, r1, cspan, y0, x0, zf, zb,
                     object_aligned, plane_o, plane_inv_d, plane_s, lut, lut_lo, lut_scale,
                     inv_unit, lighting, ldirs, hvecs, lcols, vx, vy, vz, threshold, eliminate,
                     counters, volume_gradient, field, porig, pdir, vlo, vhi):
    """Classify, shade and composite the sheet's pixels in the tile-local rows ``r0..r1``,
    columns ``cspan[r, 0]..cspan[r, 1]`` of row ``r`` (the tile's corner at image row ``y0``,
    column ``x0``), then clear them. Image-aligned: the slab
    ``[zf, zb]`` clipped to the pixel's box range; object-aligned: the sheet is the index plane
    ``plane_s`` along the principal axis, met by the pixel's ray at depth
    ``(plane_s - plane_o[r, c]) * plane_inv_d``, and it stands for ``zb - zf``. With
    ``volume_gradient`` the shading normal is the grid's central-difference gradient
    (:func:`vrbench.kernels.sampling.central_gradient`) at the pixel's ray (index-space origin
    ``porig[r, c]``, direction ``pdir[:3]`` per world unit of depth) in the middle of the slab's
    part inside the box (object-aligned: where it meets the sheet's plane), ``pdir[3:]`` the
    spacings; otherwise the splatted gradient. Values ``<= vlo`` or ``>= vhi`` classify to
    zero opacity without a table lookup. Returns how many pixels became opaque."""
    shaded = lighting[0] > 0.0
    newly = 0
    for r in range(r0, r1 + 1):
        ir = r + y0
        for c in range(cspan[r, 0], cspan[r, 1] + 1):
            w = sheet[r, c, 1]
            if w <= 0.0:
                continue
            ic = c + x0
            v = sheet[r, c, 0] / w
            gx = gy = gz = np.float32(0.0)
            if shaded and not volume_gradient:
                gx = sheet[r, c, 2]
                gy = sheet[r, c, 3]
                gz = sheet[r, c, 4]
            for ch in range(sheet.shape[2]):
                sheet[r, c, ch] = 0.0
            if eliminate and opaque[r, c]:
                counters[C_SKIPPED] += 1
                continue
            if v <= vlo or v >= vhi:
                # outside the values of non-zero opacity: transparent, no table lookup needed
                counters[C_CLASSIFIED] += 1
                continue
            t0 = tin[ir, ic]
            t1 = tout[ir, ic]
            if object_aligned:
                tp = (plane_s - plane_o[ir, ic]) * plane_inv_d
                if tp < t0 - 1e-6 or tp > t1 + 1e-6:
                    continue
                length = zb - zf
            else:
                length = min(zb, t1) - max(zf, t0)
                if length <= 0.0:
                    continue
                tp = 0.5 * (min(zb, t1) + max(zf, t0))
            counters[C_CLASSIFIED] += 1
            a, sr, sg, sb = transfer.lookup(lut, v, lut_lo, lut_scale)
            if a <= 0.0:
                continue
            a = transfer.correct_opacity(a, np.float32(length * inv_unit))
            if shaded:
                if volume_gradient:
                    gx, gy, gz = _field_gradient(field, porig[ir, ic, 0] + pdir[0] * tp,
                                                 porig[ir, ic, 1] + pdir[1] * tp,
                                                 porig[ir, ic, 2] + pdir[2] * tp, pdir)
                    inv = np.float32(1.0)
                else:
                    inv = np.float32(1.0) / w
                sr, sg, sb = shading.phong(
                    sr, sg, sb, gx * inv, gy * inv, gz * inv, np.float32(lighting[5]),
                    np.float32(vx), np.float32(vy), np.float32(vz), np.float32(lighting[1]),
                    np.float32(lighting[2]), np.float32(lighting[3]), np.float32(lighting[4]),
                    int(lighting[6]), ldirs, hvecs, lcols)
                counters[C_SHADED] += 1
            cr, cg, cb, ca = compositing.over_front_to_back(
                image[ir, ic, 0], image[ir, ic, 1], image[ir, ic, 2], image[ir, ic, 3],
                sr, sg, sb, a)
            image[ir, ic, 0] = cr
            image[ir, ic, 1] = cg
            image[ir, ic, 2] = cb
            image[ir, ic, 3] = ca
            counters[C_COMPOSITED] += 1
            if compositing.terminated(ca, threshold) and opaque[r, c] == 0:
                opaque[r, c] = 1
                newly += 1
    return newly


@njit(cache=True, error_model="numpy")
def render_tile(t, tile, tiles_x, width, height, nkeys, span, sheet_ring, pending_ring,
                tile_start, tile_bricks, brick_start, bkey0, brect, ijk, affine, axis,
                ascending, naxis, rec, across, along, qscale, radius_px, depth_w,
                z_start, dz, table_u0, table_du, per_slab,
                object_aligned, plane_o, plane_inv_d, plane_s0, plane_ds, tin, tout, lut,
                lut_lo, lut_scale, inv_unit, lighting, ldirs, hvecs, lcols, view, threshold,
                eliminate, image, counters, sheet_used, volume_gradient, field, porig, pdir, vlo,
                 vhi):
    """Render the tile ``t``: its sheets front to back (see the module).

    Its bricks come in the order of their first key; a brick is opened at the sheet of its
    first key (where the occlusion map may cull it whole) and its voxels that reach the tile
    wait, in ``pending_ring`` lists by key, for the sheet of their own first key; there each
    is culled against the occlusion map or splats all its footprint slices at once into the
    ``sheet_ring`` sheets ahead of it; then the sheet is composited and cleared."""
    y0 = (t // tiles_x) * tile
    x0 = (t % tiles_x) * tile
    ths = min(tile, height - y0)
    tws = min(tile, width - x0)
    p = tile_start[t]
    pend = tile_start[t + 1]
    if p == pend:
        return
    # the tile's counters in its own array, copied out at the end: the rows of `counters` of
    # neighbouring tiles share cache lines, and two threads incrementing them per voxel
    # would take the lines from each other
    cnt = np.zeros(counters.shape[1], dtype=np.int64)
    shaded = lighting[0] > 0.0
    nch = 5 if shaded and not volume_gradient else 2
    pmask = pending_ring - 1  # both rings hold a power of two of entries
    smask = sheet_ring - 1
    cap = 0
    for m in range(p, pend):
        b = tile_bricks[m]
        cap += brick_start[b + 1] - brick_start[b]
    vid = np.empty(cap, dtype=np.int32)
    nxt = np.empty(cap, dtype=np.int32)
    pcx = np.empty(cap, dtype=np.float32)
    pcy = np.empty(cap, dtype=np.float32)
    pz = np.empty(cap, dtype=np.float64)
    head = np.full(pending_ring, -1, dtype=np.int32)
    used = 0
    npending = 0
    sheet = np.zeros((sheet_ring, ths, tws, nch), dtype=np.float32)
    box = np.empty((sheet_ring, 4), dtype=np.int64)  # touched rows (2, 3) per sheet slot
    for s in range(sheet_ring):
        box[s, 0] = tws
        box[s, 1] = -1
        box[s, 2] = ths
        box[s, 3] = -1
    cspan = np.empty((sheet_ring, ths, 2), dtype=np.int64)  # touched columns per sheet row
    cspan[:, :, 0] = tws
    cspan[:, :, 1] = -1
    opaque = np.zeros((ths, tws), dtype=np.uint8)
    nopaque = 0
    area = ths * tws
    side = int(2.0 * radius_px) + 2
    poff = np.empty(side * side, dtype=np.int64)  # one footprint's pixels and weights
    pw = np.empty(side * side, dtype=np.float32)
    qmax = np.float32(across.shape[0] - 1)
    nalong = along.shape[0]
    inv_dz = 1.0 / dz
    flat = sheet.reshape(-1)
    plane = ths * tws * nch
    n_footprints = 0
    n_footprint_pixels = 0
    last_touched = -1
    for k in range(bkey0[tile_bricks[p]], nkeys):
        if (p == pend and npending == 0 and k > last_touched) or (eliminate
                                                                   and nopaque == area):
            break
        # open the bricks whose first key is k
        while p < pend and bkey0[tile_bricks[p]] == k:
            b = tile_bricks[p]
            p += 1
            bc0 = max(brect[b, 0] - x0, 0)
            bc1 = min(brect[b, 1] - x0, tws - 1)
            br0 = max(brect[b, 2] - y0, 0)
            br1 = min(brect[b, 3] - y0, ths - 1)
            if eliminate and _culled(opaque, br0, br1, bc0, bc1):
                cnt[C_BLOCK_CULLED] += brick_start[b + 1] - brick_start[b]
                continue
            cnt[C_TILE_VOXELS] += brick_start[b + 1] - brick_start[b]
            for q in range(brick_start[b], brick_start[b + 1]):
                # the voxel's record: its position now, its value and gradient (likely still
                # cached, the same 32 bytes) when it splats
                vi = rec[q, 4]
                vj = rec[q, 5]
                vk = rec[q, 6]
                cx = np.float32(affine[0, 0] + vi * affine[0, 1] + vj * affine[0, 2]
                                + vk * affine[0, 3] - x0)
                cy = np.float32(affine[1, 0] + vi * affine[1, 1] + vj * affine[1, 2]
                                + vk * affine[1, 3] - y0)
                if (cx + radius_px < 0.0 or cx - radius_px > tws - 1.0
                        or cy + radius_px < 0.0 or cy - radius_px > ths - 1.0):
                    continue
                z = affine[2, 0] + vi * affine[2, 1] + vj * affine[2, 2] + vk * affine[2, 3]
                if object_aligned:
                    kq = ijk[q, axis] if ascending else naxis - 1 - ijk[q, axis]
                else:
                    kq = int(math.floor((z - depth_w - z_start) * inv_dz))
                if kq < k or kq >= nkeys:
                    continue
                s = kq & pmask
                vid[used] = q
                pcx[used] = cx
                pcy[used] = cy
                pz[used] = z
                nxt[used] = head[s]
                head[s] = used
                used += 1
                npending += 1
        # splat the voxels whose first key is k
        s = k & pmask
        m = head[s]
        head[s] = -1
        klim = min(k + span, nkeys)  # a voxel's slices: at most span, none past the last key
        zf0 = z_start + k * dz
        while m >= 0:
            q = vid[m]
            cx = pcx[m]
            cy = pcy[m]
            z = pz[m]
            m = nxt[m]
            npending -= 1
            c0 = max(int(math.ceil(cx - radius_px)), 0)
            c1 = min(int(math.floor(cx + radius_px)), tws - 1)
            r0 = max(int(math.ceil(cy - radius_px)), 0)
            r1 = min(int(math.floor(cy + radius_px)), ths - 1)
            if c0 > c1 or r0 > r1:
                continue
            nsl = 1
            if not object_aligned:
                # the slabs from k on whose front lies before the kernel's back
                nsl = max(min(int(math.ceil((z + depth_w - z_start) * inv_dz)), klim) - k, 1)
            cnt[C_CULL_PIXELS] += (r1 - r0 + 1) * (c1 - c0 + 1)
            if eliminate and _culled(opaque, r0, r1, c0, c1):
                cnt[C_CULLED] += nsl
                continue
            f = rec[q, 0]
            gx = rec[q, 1]
            gy = rec[q, 2]
            gz = rec[q, 3]
            npx = _footprint_pixels(cx, cy, r0, r1, c0, c1, qscale, qmax, across, tws, nch,
                                    poff, pw)
            # the slices' along weights: rows per_slab apart, one interpolation weight
            u = ((zf0 - z) - table_u0) * table_du
            u = max(u, 0.0)
            i0 = int(u)
            tu = np.float32(u - i0)
            for j in range(nsl):
                kk = k + j
                ss = kk & smask
                if object_aligned:
                    h = along[0]
                else:
                    ii = i0 + j * per_slab
                    if ii + 1 >= nalong:
                        break
                    a0 = along[ii]
                    h = a0 + tu * (along[ii + 1] - a0)
                _add_footprint(flat, ss * plane, h, npx, poff, pw, f, gx, gy, gz, nch == 5)
                box[ss, 2] = min(box[ss, 2], r0)
                box[ss, 3] = max(box[ss, 3], r1)
                for r in range(r0, r1 + 1):
                    cspan[ss, r, 0] = min(cspan[ss, r, 0], c0)
                    cspan[ss, r, 1] = max(cspan[ss, r, 1], c1)
            n_footprints += nsl
            n_footprint_pixels += nsl * npx
            last_touched = max(last_touched, k + nsl - 1)
        # composite sheet k
        ss = k & smask
        if box[ss, 3] < 0:
            continue
        zf = z_start + k * dz
        cnt[C_SHEETS] += 1
        for r in range(box[ss, 2], box[ss, 3] + 1):
            cnt[C_SHEET_VISITS] += max(cspan[ss, r, 1] - cspan[ss, r, 0] + 1, 0)
        sheet_used[t, k] = 1
        nopaque += _composite_sheet(sheet[ss], image, opaque, tin, tout, box[ss, 2], box[ss, 3],
                                    cspan[ss], y0, x0, zf, zf + dz, object_aligned,
                                    plane_o, plane_inv_d, plane_s0 + k * plane_ds, lut, lut_lo,
                                    lut_scale, inv_unit, lighting, ldirs, hvecs, lcols, view[0],
                                    view[1], view[2], threshold, eliminate, cnt,
                                    volume_gradient, field, porig, pdir, vlo, vhi)
        for r in range(box[ss, 2], box[ss, 3] + 1):
            cspan[ss, r, 0] = tws
            cspan[ss, r, 1] = -1
        box[ss, 2] = ths
        box[ss, 3] = -1
    cnt[C_FOOTPRINTS] += n_footprints
    cnt[C_FOOTPRINT_PIXELS] += n_footprint_pixels
    for i in range(cnt.shape[0]):
        counters[t, i] = cnt[i]


@njit(cache=True, parallel=True)
def render_tiles(tile, tiles_x, tiles_y, width, height, nkeys, span, sheet_ring, pending_ring,
                 tile_start, tile_bricks, brick_start, bkey0, brect, ijk, affine, axis,
                 ascending, naxis, rec, across, along, qscale, radius_px, depth_w,
                 z_start, dz, table_u0, table_du, per_slab,
                 object_aligned, plane_o, plane_inv_d, plane_s0, plane_ds, tin, tout, lut,
                 lut_lo, lut_scale, inv_unit, lighting, ldirs, hvecs, lcols, view, threshold,
                 eliminate, image, counters, sheet_used, volume_gradient, field, porig, pdir, vlo,
                 vhi):
    """Every tile in parallel (:func:`render_tile`); ``image`` starts at zero;
    ``sheet_used[t, k]`` is set to 1 where tile ``t`` composited sheet ``k``; ``counters[t]``
    is tile ``t``'s counters."""
    for t in prange(tiles_x * tiles_y):
        render_tile(np.int64(t), tile, tiles_x, width, height, nkeys, span, sheet_ring,
                    pending_ring, tile_start, tile_bricks, brick_start, bkey0, brect, ijk,
                    affine, axis, ascending, naxis, rec, across, along, qscale, radius_px,
                    depth_w, z_start, dz, table_u0, table_du, per_slab, object_aligned, plane_o,
                    plane_inv_d, plane_s0, plane_ds, tin, tout, lut, lut_lo, lut_scale,
                    inv_unit, lighting, ldirs, hvecs, lcols, view, threshold, eliminate, image,
                    counters, sheet_used, volume_gradient, field, porig, pdir, vlo, vhi)
