"""numba kernels of the ``shearwarp`` renderer (imported lazily by its light module).

Classification, normal quantisation, the per-view shade table, the slice compositing of one
band of intermediate-image scanlines and the final warp. Built on :mod:`vrbench.kernels`
(lookup classification, central-difference gradients, Phong, *over*, opacity correction,
bilinear image sampling).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from vrbench.kernels import compositing, sampling, shading, transfer

# per-band counters
C_COMPOSITED = 0   # resampled slice samples with opacity > 0 blended into a pixel
C_PROJECTED = 1    # non-transparent voxels decoded (shaded, premultiplied) for a slice band;
#                    upsample 1 (shaded on the fly): samples whose four voxels were shaded
C_PIXELS_SKIPPED = 2  # opaque intermediate pixels jumped over inside a voxel run's span
C_OPAQUE = 3       # intermediate pixels that reached max_ray_opacity
N_COUNTERS = 4
COUNTER_STRIDE = 16  # int64 per band row of the counters: 128 bytes, no false sharing


class Encoded(NamedTuple):
    """One principal axis' run-length encoding (slices along ``c``, scanlines along ``b``,
    voxels along ``a``; see :class:`vrbench_renderers.shearwarp.AxisEncoding`)."""

    na: int
    nb: int
    nc: int
    run_ptr: np.ndarray    # int64 (nc * nb + 1): runs of scanline (w, j) are run_ptr[w*nb+j:...+1]
    runs: np.ndarray       # int32 (R, 2): [start, end) voxel index along a of a non-transparent run
    run_vox: np.ndarray    # int64 (R,): index of the run's first voxel in ``voxels``
    voxels: np.ndarray     # uint32 or int64 (Q,): class << 16 | quantised normal index
    slice_rows: np.ndarray  # int32 (nc, 2): first and last scanline with runs (-1, -2: none)


class PostView(NamedTuple):
    """Per-view constants of the post-classified compositing (:func:`composite_post`; with a
    :class:`View` whose ``classes[c, 0]`` is class ``c``'s data value)."""

    lut: np.ndarray        # float32 (M, 4): the lookup table
    lut_lo: np.float32
    lut_scale: np.float32
    corr: np.ndarray       # float32 (N,): the whole opacity-correction table
    min_opacity: np.float32  # samples at or below this opacity are not composited


class View(NamedTuple):
    """Per-view constants of the slice compositing."""

    si: float          # shear of a per slice (index units)
    sj: float          # shear of b per slice
    ua: float          # base-plane a of intermediate column 0
    vb: float          # base-plane b of intermediate row 0
    inv_up: float      # base-plane units per intermediate pixel (1 / upsample)
    up: float          # upsample
    ascending: int     # 1: slice 0 is in front
    band: int          # intermediate rows per work item
    shade: np.ndarray      # float32 (T, 8): per normal index, ambient + diffuse factor (0:3),
    #                        specular term (4:7): one 32-byte entry
    classes: np.ndarray    # float32 (K, 4): per voxel class: corrected opacity, colour
    max_opacity: np.float32
    skip_runs: int
    skip_opaque: int
    quant8: int


# ---------------------------------------------------------------------------------- prepare
@njit(cache=True)
def _classify_slice(k, data, lut, lo, scale, alpha):
    for j in range(data.shape[1]):
        for i in range(data.shape[2]):
            a, r, g, b = transfer.lookup(lut, data[k, j, i], lo, scale)
            alpha[k, j, i] = a


@njit(cache=True, parallel=True)
def classify_opacity(data, lut, lo, scale, alpha):
    """Opacity (per unit distance) of every voxel through the lookup table (float32)."""
    for k in prange(data.shape[0]):
        _classify_slice(np.int64(k), data, lut, lo, scale, alpha)


@njit(cache=True)
def classify_colours(values, lut, lo, scale, out):
    """Classified colour (not opacity-weighted) of each value of the 1-D ``values`` (0 where
    the opacity is 0, as :func:`vrbench.kernels.transfer.lookup` leaves it)."""
    for q in range(values.shape[0]):
        a, r, g, b = transfer.lookup(lut, values[q], lo, scale)
        out[q, 0] = r
        out[q, 1] = g
        out[q, 2] = b


@njit(cache=True)
def octahedral_index(nx, ny, nz, res):
    """Index ``1 + iv * res + iu`` of the unit vector's cell on the ``res x res`` octahedral
    map (0 is reserved for "no normal")."""
    s = abs(nx) + abs(ny) + abs(nz)
    p = nx / s
    q = ny / s
    if nz < 0.0:
        p2 = (1.0 - abs(q)) * (1.0 if p >= 0.0 else -1.0)
        q2 = (1.0 - abs(p)) * (1.0 if q >= 0.0 else -1.0)
        p = p2
        q = q2
    iu = min(max(int((p + 1.0) * 0.5 * res), 0), res - 1)
    iv = min(max(int((q + 1.0) * 0.5 * res), 0), res - 1)
    return 1 + iv * res + iu


@njit(cache=True)
def octahedral_normal(index, res):
    """The unit vector at the centre of octahedral cell ``index`` (``index >= 1``)."""
    c = index - 1
    iu = c % res
    iv = c // res
    p = (iu + 0.5) / res * 2.0 - 1.0
    q = (iv + 0.5) / res * 2.0 - 1.0
    z = 1.0 - abs(p) - abs(q)
    if z < 0.0:
        p2 = (1.0 - abs(q)) * (1.0 if p >= 0.0 else -1.0)
        q2 = (1.0 - abs(p)) * (1.0 if q >= 0.0 else -1.0)
        p = p2
        q = q2
    n = math.sqrt(p * p + q * q + z * z)
    return p / n, q / n, z / n


@njit(cache=True)
def _normal_slice(k, data, alpha, min_alpha, hx, hy, hz, g2_min, res, out):
    nz, ny, nx = data.shape
    k0 = min(k, nz - 2)
    fz = np.float32(k - k0)
    for j in range(ny):
        j0 = min(j, ny - 2)
        fy = np.float32(j - j0)
        for i in range(nx):
            if alpha[k, j, i] <= min_alpha:
                out[k, j, i] = 0
                continue
            i0 = min(i, nx - 2)
            gx, gy, gz = sampling.central_gradient(data, i0, j0, k0, np.float32(i - i0), fy, fz,
                                                   hx, hy, hz)
            g2 = gx * gx + gy * gy + gz * gz
            if g2 <= g2_min:
                out[k, j, i] = 0
            else:
                inv = 1.0 / math.sqrt(g2)
                out[k, j, i] = octahedral_index(gx * inv, gy * inv, gz * inv, res)


@njit(cache=True, parallel=True)
def quantised_normals(data, alpha, min_alpha, hx, hy, hz, g2_min, res, out):
    """Quantised normal index (uint16) of every voxel with opacity above ``min_alpha``: the
    central-difference gradient at the grid point (one-sided at the border, world units),
    normalised, on the ``res x res`` octahedral map; 0 where the gradient is (almost) zero
    or the voxel is transparent."""
    for k in prange(data.shape[0]):
        _normal_slice(np.int64(k), data, alpha, min_alpha, hx, hy, hz, g2_min, res, out)


# ---------------------------------------------------------------------------------- per view
@njit(cache=True, inline="always")
def _shade_normal(t, res):
    """The float32 normal of shade-table row ``t`` (row 0: the zero vector, no normal)."""
    f0 = np.float32(0.0)
    if t == 0:
        return f0, f0, f0
    nx, ny, nz = octahedral_normal(t, res)
    return np.float32(nx), np.float32(ny), np.float32(nz)


@njit(cache=True)
def shade_normals(rows, res, out):
    """``out[k]`` = :func:`_shade_normal` of row ``rows[k]`` (float32 ``(len(rows), 3)``): the
    normals of the shade table's rows, which do not depend on the view (computed once, at
    preparation)."""
    for k in range(rows.shape[0]):
        out[k, 0], out[k, 1], out[k, 2] = _shade_normal(np.int64(rows[k]), res)


@njit(cache=True, inline="always")
def _shade_entry(t, gx, gy, gz, shaded, vx, vy, vz, ambient, kd, ks, ns, int_ns, light_dirs,
                 half_vecs, light_cols, grey, shade):
    """Row ``t`` of :func:`shade_table`, whose normal is ``(gx, gy, gz)``
    (:func:`_shade_normal`); ``grey``: every light's colour has equal channels (one Phong
    evaluation instead of two, the same values)."""
    f0 = np.float32(0.0)
    f1 = np.float32(1.0)
    if not shaded:
        shade[t, 0] = f1
        shade[t, 1] = f1
        shade[t, 2] = f1
        shade[t, 4] = f0
        shade[t, 5] = f0
        shade[t, 6] = f0
        return
    if grey:
        # grey lights: the three channels' arithmetic is the same, so one call gives the
        # specular term (colour 0) in r and colour 1's result in g, b (bit for bit)
        sr, tg, tb = shading.phong(f0, f1, f1, gx, gy, gz, np.float32(0.5), vx, vy, vz,
                                   ambient, kd, ks, ns, int_ns, light_dirs, half_vecs,
                                   light_cols)
        sg = sr
        sb = sr
        tr = tg
    else:
        sr, sg, sb = shading.phong(f0, f0, f0, gx, gy, gz, np.float32(0.5), vx, vy, vz,
                                   ambient, kd, ks, ns, int_ns, light_dirs, half_vecs,
                                   light_cols)
        tr, tg, tb = shading.phong(f1, f1, f1, gx, gy, gz, np.float32(0.5), vx, vy, vz,
                                   ambient, kd, ks, ns, int_ns, light_dirs, half_vecs,
                                   light_cols)
    shade[t, 4] = sr
    shade[t, 5] = sg
    shade[t, 6] = sb
    shade[t, 0] = tr - sr
    shade[t, 1] = tg - sg
    shade[t, 2] = tb - sb


@njit(cache=True)
def shade_table(res, shaded, vx, vy, vz, ambient, kd, ks, ns, int_ns, light_dirs, half_vecs,
                light_cols, shade):
    """Per normal index ``t``: the factor of the colour (ambient + diffuse, ``shade[t, 0:3]``)
    and the specular term (``shade[t, 4:7]``) of eq. 9 for this view (index 0, no normal:
    ambient only; unshaded: factor 1, no specular)."""
    for t in range(shade.shape[0]):
        gx, gy, gz = _shade_normal(t, res)
        _shade_entry(t, gx, gy, gz, shaded, vx, vy, vz, ambient, kd, ks, ns, int_ns,
                     light_dirs, half_vecs, light_cols, False, shade)


@njit(cache=True)
def view_tables(rows, normals, shaded, vx, vy, vz, ambient, kd, ks, ns, int_ns, light_dirs,
                half_vecs, light_cols, shade, exponent, corr, class_alpha, class_rgb, classes):
    """The rows ``rows`` (the normal indices the volume uses; the others are never read) of
    :func:`shade_table`, their normals ``normals`` (:func:`shade_normals`), then the entries of
    :func:`correction_table` that :func:`class_table` reads (the others are left at -1) and
    :func:`class_table`. Serial: a
    parallel region of its own would be one more point per frame where a two-thread render
    waits for a thread the scheduler has preempted, and costs compile time."""
    grey = True
    for li in range(light_cols.shape[0]):
        if light_cols[li, 0] != light_cols[li, 1] or light_cols[li, 0] != light_cols[li, 2]:
            grey = False
    for k in range(rows.shape[0]):
        _shade_entry(np.int64(rows[k]), normals[k, 0], normals[k, 1], normals[k, 2], shaded,
                     vx, vy, vz, ambient, kd, ks, ns, int_ns, light_dirs, half_vecs,
                     light_cols, grey, shade)
    # only the correction-table entries the classes interpolate between (the same values
    # as :func:`correction_table`; a volume has far fewer classes than entries, mostly)
    m = corr.shape[0]
    for k in range(m):
        corr[k] = -1.0
    for c in range(class_alpha.shape[0]):
        k = _class_cell(class_alpha[c], m)[0]
        for kk in range(k, k + 2):
            if corr[kk] < 0.0:
                corr[kk] = _correction_entry(kk, m, exponent)
    class_table(class_alpha, class_rgb, corr, classes)


@njit(cache=True)
def correction_table(n, exponent, out):
    """``out[k]`` = opacity correction of ``k / (n - 1)`` for a step of ``exponent`` unit
    distances (float32)."""
    for k in range(n):
        out[k] = _correction_entry(k, n, exponent)


@njit(cache=True, inline="always")
def _correction_entry(k, n, exponent):
    """Entry ``k`` of the ``n``-entry :func:`correction_table`."""
    return transfer.correct_opacity(np.float32(k / (n - 1)), np.float32(exponent))


@njit(cache=True, error_model="numpy", inline="always")
def _class_cell(alpha, m):
    """``(k, x)``: the entries ``k, k + 1`` of an ``m``-entry correction table that
    :func:`class_table` interpolates between for opacity ``alpha``, at position ``x``."""
    x = alpha * np.float32(m - 1)
    return min(int(x), m - 2), x


@njit(cache=True, error_model="numpy")
def class_table(class_alpha, class_rgb, corr, out):
    """Per voxel class ``k``: ``out[k] = (a, r, g, b)`` with ``a`` the class' opacity corrected
    for the slice distance (the table ``corr``, linearly interpolated) and its colour (not
    opacity-weighted). VolPack's order: each voxel is corrected, then the corrected,
    opacity-weighted voxels are interpolated."""
    m = corr.shape[0]
    for c in range(class_alpha.shape[0]):
        k, x = _class_cell(class_alpha[c], m)
        out[c, 0] = corr[k] + (x - np.float32(k)) * (corr[k + 1] - corr[k])
        out[c, 1] = class_rgb[c, 0]
        out[c, 2] = class_rgb[c, 1]
        out[c, 3] = class_rgb[c, 2]


@njit(cache=True, error_model="numpy", inline="always")
def _find(link, lv, u):
    """First pixel at or after ``u`` of skip-link row ``lv`` that is not opaque
    (path-compressing skip links). Rows are passed as a 2-D array and an index, not as a
    view: a view made per row costs an NRT incref/decref pair in the row loop."""
    r = u
    while link[lv, r] != r:
        r = link[lv, r]
    while link[lv, u] != r:
        nxt = link[lv, u]
        link[lv, u] = r
        u = nxt
    return r


@njit(cache=True, error_model="numpy", inline="always")
def _run_hidden(view, s, e, shift_a, vlo, vhi, v0, link):
    """Whether every intermediate pixel that voxels ``[s, e)`` of a scanline reach in rows
    ``vlo .. vhi`` (of the band starting at row ``v0``) is already opaque."""
    p, q = _pixel_span(view, s, e, shift_a)
    for v in range(vlo, vhi + 1):
        lo = min(max(p, 0), link.shape[1] - 2)  # entry wi: the find sentinel
        if lo > q:
            continue
        if _find(link, v - v0, lo) <= q:
            return False
    return True


@njit(cache=True, error_model="numpy", inline="always")
def _decode_voxel(voxels, classes, shade, q, buf, brow, i):
    """Shade compact voxel ``q`` (one record: class and normal index) and store it
    opacity-weighted in ``buf[brow, i]`` (its class' opacity is already corrected for the slice
    distance)."""
    rec = voxels[q]
    c = rec >> 16
    t = rec & 0xFFFF
    a = classes[c, 0]
    buf[brow, i, 0] = a * (classes[c, 1] * shade[t, 0] + shade[t, 4])
    buf[brow, i, 1] = a * (classes[c, 2] * shade[t, 1] + shade[t, 5])
    buf[brow, i, 2] = a * (classes[c, 3] * shade[t, 2] + shade[t, 6])
    buf[brow, i, 3] = a


@njit(cache=True, error_model="numpy", inline="always")
def _decode_row(enc, view, w, j, buf, brow, counters, shift_a, shift_b, v0, v1, link):
    """Shade and premultiply the non-transparent voxels of scanline ``(w, j)`` into ``buf[brow]``,
    leaving out the runs whose pixels in this band's rows ``v0 .. v1 - 1`` are all opaque."""
    s = w * enc.nb + j
    # the rows whose bilinear footprint reaches scanline j: b in [j - 1, j + 1)
    vlo = max(int(math.ceil((j - 1 - shift_b) * view.up)), v0)
    vhi = min(int(math.ceil((j + 1 - shift_b) * view.up)) - 1, v1 - 1)
    for r in range(enc.run_ptr[s], enc.run_ptr[s + 1]):
        if view.skip_opaque and _run_hidden(view, enc.runs[r, 0], enc.runs[r, 1], shift_a,
                                            vlo, vhi, v0, link):
            continue
        q = enc.run_vox[r]
        for i in range(enc.runs[r, 0], enc.runs[r, 1]):
            _decode_voxel(enc.voxels, view.classes, view.shade, q, buf, brow, i)
            q += 1
        counters[C_PROJECTED] += enc.runs[r, 1] - enc.runs[r, 0]


@njit(cache=True, error_model="numpy", inline="always")
def _clear_row(enc, w, j, buf, brow):
    s = w * enc.nb + j
    for r in range(enc.run_ptr[s], enc.run_ptr[s + 1]):
        for i in range(enc.runs[r, 0], enc.runs[r, 1]):
            buf[brow, i, 0] = 0.0
            buf[brow, i, 1] = 0.0
            buf[brow, i, 2] = 0.0
            buf[brow, i, 3] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _quantise8(x):
    return np.float32(math.floor(x * np.float32(255.0) + np.float32(0.5)) / np.float32(255.0))


@njit(cache=True, error_model="numpy", inline="always")
def _blend(img, v, u, sr, sg, sb, sa, quant8, max_opacity):
    """Composite the resampled sample ``(sr, sg, sb, sa)`` (opacity-weighted, opacity already
    corrected for the slice distance), ``sa > 0``, behind intermediate pixel ``(u, v)``; whether
    the pixel is now opaque."""
    inv = np.float32(1.0) / sa
    cr, cg, cb, ca = compositing.over_front_to_back(
        img[v, u, 0], img[v, u, 1], img[v, u, 2], img[v, u, 3], sr * inv, sg * inv,
        sb * inv, sa)
    if quant8:
        cr = _quantise8(cr)
        cg = _quantise8(cg)
        cb = _quantise8(cb)
        ca = _quantise8(ca)
    img[v, u, 0] = cr
    img[v, u, 1] = cg
    img[v, u, 2] = cb
    img[v, u, 3] = ca
    return compositing.terminated(ca, max_opacity)


@njit(cache=True, error_model="numpy", inline="always")
def _composite_span(view, p, q, shift_a, buf, b0, b1, fb, img, v, link, lv, counters):
    """Composite the resampled slice into the intermediate pixels ``p .. q`` of row ``v``
    (skip-link row ``lv``) from the buffered scanlines ``buf[b0]``, ``buf[b1]``."""
    f0 = np.float32(0.0)
    f1 = np.float32(1.0)
    gb = f1 - fb
    u = _find(link, lv, p) if view.skip_opaque else p
    if view.skip_opaque:
        counters[C_PIXELS_SKIPPED] += u - p
    done = 0
    while u <= q:
        a_ = u * view.inv_up + shift_a
        i0 = int(a_)
        fa = np.float32(a_ - i0)
        ga = f1 - fa
        w00 = ga * gb
        w10 = fa * gb
        w01 = ga * fb
        w11 = fa * fb
        sa = (w00 * buf[b0, i0, 3] + w10 * buf[b0, i0 + 1, 3] + w01 * buf[b1, i0, 3]
              + w11 * buf[b1, i0 + 1, 3])
        if sa > f0 and img[v, u, 3] < view.max_opacity:
            sr = (w00 * buf[b0, i0, 0] + w10 * buf[b0, i0 + 1, 0] + w01 * buf[b1, i0, 0]
                  + w11 * buf[b1, i0 + 1, 0])
            sg = (w00 * buf[b0, i0, 1] + w10 * buf[b0, i0 + 1, 1] + w01 * buf[b1, i0, 1]
                  + w11 * buf[b1, i0 + 1, 1])
            sb = (w00 * buf[b0, i0, 2] + w10 * buf[b0, i0 + 1, 2] + w01 * buf[b1, i0, 2]
                  + w11 * buf[b1, i0 + 1, 2])
            done += 1
            if _blend(img, v, u, sr, sg, sb, sa, view.quant8, view.max_opacity):
                counters[C_OPAQUE] += 1
                if view.skip_opaque:
                    link[lv, u] = u + 1
                    link[lv, link.shape[1] - 1] += 1
        u += 1
        if view.skip_opaque and link[lv, u] != u:
            nxt = _find(link, lv, u)
            counters[C_PIXELS_SKIPPED] += nxt - u
            u = nxt
    counters[C_COMPOSITED] += done


@njit(cache=True, error_model="numpy", inline="always")
def _next_open(link, lv, u):
    """:func:`_find` with the common case (``u`` itself open) first."""
    return u if link[lv, u] == u else _find(link, lv, u)


@njit(cache=True, error_model="numpy", inline="always")
def _decode_row_unit(enc, view, w, j, buf, counters, di, dj, v0, v1, links, dirty, nd, brow):
    """:func:`_decode_row` for ``upsample`` 1, voxel-exact: with ``skip_opaque``, only the
    voxels that an open (not opaque) pixel of this band reads are shaded. Voxel ``i`` of
    scanline ``j`` is read by the pixels ``u = i - di - 1, i - di`` of rows
    ``v = j - dj - 1, j - dj`` (the slice's shear is ``(di + fa, dj + fb)``). A row without
    opaque pixels (the count in its last skip-link entry) needs every voxel. Each decoded
    interval of voxels is appended to ``dirty[nd:]`` as ``(brow, first, last)`` (adjacent
    ones merged) so that only those are cleared after the slice; returns the new ``nd``."""
    s = w * enc.nb + j
    va = j - dj - 1
    vb = j - dj
    use_a = va >= v0 and va < v1
    use_b = vb >= v0 and vb < v1
    la = va - v0 if use_a else 0  # skip-link rows of the two pixel rows
    lb = vb - v0 if use_b else 0
    last_px = links.shape[1] - 3  # skip-link rows: wi links, the sentinel, the opaque count
    some_opaque = view.skip_opaque and ((use_a and links[la, last_px + 2] > 0)
                                        or (use_b and links[lb, last_px + 2] > 0))
    voxels, classes = enc.voxels, view.classes
    shade = view.shade
    decoded = 0
    far = last_px + 1
    for r in range(enc.run_ptr[s], enc.run_ptr[s + 1]):
        rs = enc.runs[r, 0]
        re = enc.runs[r, 1]
        q0 = enc.run_vox[r] - rs
        if not some_opaque:
            for i in range(rs, re):
                _decode_voxel(voxels, classes, shade, q0 + i, buf, brow, i)
            decoded += re - rs
            dirty[nd, 0] = brow
            dirty[nd, 1] = rs
            dirty[nd, 2] = re - 1
            nd += 1
            continue
        p = max(rs - 1 - di, 0)
        pq = min(re - 1 - di, last_px)
        if p > pq:
            continue
        ua = _next_open(links, la, p) if use_a else far
        ub = _next_open(links, lb, p) if use_b else far
        done = rs - 1  # voxels up to here are decoded
        while True:
            u = min(ua, ub)
            if u > pq:
                break
            i_lo = max(u + di, done + 1)
            i_hi = min(u + di + 1, re - 1)
            for i in range(i_lo, i_hi + 1):
                _decode_voxel(voxels, classes, shade, q0 + i, buf, brow, i)
            if i_hi >= i_lo:
                decoded += i_hi - i_lo + 1
                done = i_hi
                if nd > 0 and dirty[nd - 1, 0] == brow and dirty[nd - 1, 2] == i_lo - 1:
                    dirty[nd - 1, 2] = i_hi
                else:
                    dirty[nd, 0] = brow
                    dirty[nd, 1] = i_lo
                    dirty[nd, 2] = i_hi
                    nd += 1
            if ua == u:
                ua = _next_open(links, la, u + 1)
            if ub == u:
                ub = _next_open(links, lb, u + 1)
    counters[C_PROJECTED] += decoded
    return nd


@njit(cache=True, error_model="numpy", inline="always")
def _clear_intervals(buf, dirty, nd):
    """Zero the buffer voxels of the ``nd`` intervals ``dirty[k] = (row, first, last)``."""
    for k in range(nd):
        brow = dirty[k, 0]
        for i in range(dirty[k, 1], dirty[k, 2] + 1):
            buf[brow, i, 0] = 0.0
            buf[brow, i, 1] = 0.0
            buf[brow, i, 2] = 0.0
            buf[brow, i, 3] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _composite_span_unit(view, p, q, di, w00, w10, w01, w11, buf, b0, b1, img, v, link, lv,
                         counters):
    """:func:`_composite_span` for ``upsample`` 1: pixel ``u`` reads voxels ``u + di`` and
    ``u + di + 1`` with the slice's constant bilinear weights."""
    f0 = np.float32(0.0)
    u = _find(link, lv, p) if view.skip_opaque else p
    if view.skip_opaque:
        counters[C_PIXELS_SKIPPED] += u - p
    done = 0
    while u <= q:
        i0 = u + di
        sa = (w00 * buf[b0, i0, 3] + w10 * buf[b0, i0 + 1, 3] + w01 * buf[b1, i0, 3]
              + w11 * buf[b1, i0 + 1, 3])
        if sa > f0 and img[v, u, 3] < view.max_opacity:
            sr = (w00 * buf[b0, i0, 0] + w10 * buf[b0, i0 + 1, 0] + w01 * buf[b1, i0, 0]
                  + w11 * buf[b1, i0 + 1, 0])
            sg = (w00 * buf[b0, i0, 1] + w10 * buf[b0, i0 + 1, 1] + w01 * buf[b1, i0, 1]
                  + w11 * buf[b1, i0 + 1, 1])
            sb = (w00 * buf[b0, i0, 2] + w10 * buf[b0, i0 + 1, 2] + w01 * buf[b1, i0, 2]
                  + w11 * buf[b1, i0 + 1, 2])
            done += 1
            if _blend(img, v, u, sr, sg, sb, sa, view.quant8, view.max_opacity):
                counters[C_OPAQUE] += 1
                if view.skip_opaque:
                    link[lv, u] = u + 1
                    link[lv, link.shape[1] - 1] += 1
        u += 1
        if view.skip_opaque and link[lv, u] != u:
            nxt = _find(link, lv, u)
            counters[C_PIXELS_SKIPPED] += nxt - u
            u = nxt
    counters[C_COMPOSITED] += done


@njit(cache=True, error_model="numpy", inline="always")
def _tap(enc, classes, r, re_, i):
    """Voxel ``i`` of a scanline whose runs are ``r .. re_ - 1`` (``r``: the first run not
    wholly before ``i``; ``i`` never decreases between calls): the advanced ``r``, the
    voxel's corrected opacity, class and normal index (0, 0, 0 outside every run)."""
    while r < re_ and enc.runs[r, 1] <= i:
        r += 1
    if r < re_ and enc.runs[r, 0] <= i:
        rec = enc.voxels[enc.run_vox[r] + i - enc.runs[r, 0]]
        c = np.int64(rec >> 16)
        return r, classes[c, 0], c, np.int64(rec & 0xFFFF)
    return r, classes[0, 0] * np.float32(0.0), np.int64(0), np.int64(0)


@njit(cache=True, error_model="numpy", inline="always")
def _shaded(classes, shade, a, c, t, k):
    """Channel ``k`` (0-2) of a voxel of class ``c``, normal ``t``, corrected opacity ``a``,
    opacity-weighted (what :func:`_decode_voxel` stores)."""
    return a * (classes[c, 1 + k] * shade[t, k] + shade[t, 4 + k])


@njit(cache=True, error_model="numpy", inline="always")
def _composite_span_direct(enc, view, p, q, di, w00, w10, w01, w11, r0, r0e, r1, r1e,
                           img, v, link, lv, counters, line, stamp, key):
    """Composite the slice into the intermediate pixels ``p .. q`` of one row, ``upsample`` 1
    (the slice's constant bilinear weights ``w00 .. w11``), reading the voxels straight from
    the records of the two scanlines (runs ``r0 .. r0e - 1`` and ``r1 .. r1e - 1``; an empty
    range: a scanline the pixels do not read) and shading them on the fly, with no slice
    buffer: pixel ``u`` reads voxels ``u + di`` and ``u + di + 1``; the right taps of a pixel
    are the left taps of the next (their colours too, where the last pixel was composited).
    The colours shaded for the lower scanline's voxels are kept in ``line[i]`` with
    ``stamp[i] = key`` (this row's key, >= 0; the row above's is ``key - 1``; -3: the row has
    no lower scanline, keep nothing), so that the next row, whose upper scanline it is, reads
    them instead of shading them again. Returns the
    advanced run cursors."""
    f0 = np.float32(0.0)
    classes = view.classes
    shade = view.shade
    u = _find(link, lv, p) if view.skip_opaque else p
    if view.skip_opaque:
        counters[C_PIXELS_SKIPPED] += u - p
    done = 0
    prev = p - 2
    a00 = f0
    a01 = f0
    c00 = 0
    c01 = 0
    t00 = 0
    t01 = 0
    a10 = f0
    a11 = f0
    c10 = 0
    c11 = 0
    t10 = 0
    t11 = 0
    have = False  # x10*, x11*: the right taps' colours of pixel prev
    x10r = x10g = x10b = x11r = x11g = x11b = f0
    while u <= q:
        i0 = u + di
        carried = u == prev + 1
        if carried:
            a00, c00, t00 = a10, c10, t10
            a01, c01, t01 = a11, c11, t11
        else:
            r0, a00, c00, t00 = _tap(enc, classes, r0, r0e, i0)
            r1, a01, c01, t01 = _tap(enc, classes, r1, r1e, i0)
        r0, a10, c10, t10 = _tap(enc, classes, r0, r0e, i0 + 1)
        r1, a11, c11, t11 = _tap(enc, classes, r1, r1e, i0 + 1)
        prev = u
        sa = w00 * a00 + w10 * a10 + w01 * a01 + w11 * a11
        if sa > f0 and img[v, u, 3] < view.max_opacity:
            kp = key - 1
            if carried and have:  # the left taps' colours: the last pixel's right taps'
                x00r, x00g, x00b = x10r, x10g, x10b
                x01r, x01g, x01b = x11r, x11g, x11b
            else:
                if stamp[i0] == kp:
                    x00r = line[i0, 0]
                    x00g = line[i0, 1]
                    x00b = line[i0, 2]
                else:
                    x00r = _shaded(classes, shade, a00, c00, t00, 0)
                    x00g = _shaded(classes, shade, a00, c00, t00, 1)
                    x00b = _shaded(classes, shade, a00, c00, t00, 2)
                x01r = _shaded(classes, shade, a01, c01, t01, 0)
                x01g = _shaded(classes, shade, a01, c01, t01, 1)
                x01b = _shaded(classes, shade, a01, c01, t01, 2)
                line[i0, 0] = x01r
                line[i0, 1] = x01g
                line[i0, 2] = x01b
                stamp[i0] = key
            i1 = i0 + 1
            if stamp[i1] == kp:
                x10r = line[i1, 0]
                x10g = line[i1, 1]
                x10b = line[i1, 2]
            else:
                x10r = _shaded(classes, shade, a10, c10, t10, 0)
                x10g = _shaded(classes, shade, a10, c10, t10, 1)
                x10b = _shaded(classes, shade, a10, c10, t10, 2)
            x11r = _shaded(classes, shade, a11, c11, t11, 0)
            x11g = _shaded(classes, shade, a11, c11, t11, 1)
            x11b = _shaded(classes, shade, a11, c11, t11, 2)
            line[i1, 0] = x11r
            line[i1, 1] = x11g
            line[i1, 2] = x11b
            stamp[i1] = key
            have = True
            sr = w00 * x00r + w10 * x10r + w01 * x01r + w11 * x11r
            sg = w00 * x00g + w10 * x10g + w01 * x01g + w11 * x11g
            sb = w00 * x00b + w10 * x10b + w01 * x01b + w11 * x11b
            done += 1
            if _blend(img, v, u, sr, sg, sb, sa, view.quant8, view.max_opacity):
                counters[C_OPAQUE] += 1
                if view.skip_opaque:
                    link[lv, u] = u + 1
                    link[lv, link.shape[1] - 1] += 1
        else:
            have = False
        u += 1
        if view.skip_opaque and link[lv, u] != u:
            nxt = _find(link, lv, u)
            counters[C_PIXELS_SKIPPED] += nxt - u
            u = nxt
    counters[C_COMPOSITED] += done
    counters[C_PROJECTED] += done
    return r0, r1


@njit(cache=True, error_model="numpy", inline="always")
def _post_tap(enc, r, re_, i):
    """Voxel ``i`` of a scanline whose runs are ``r .. re_ - 1`` (as :func:`_tap`): the advanced
    ``r``, whether the voxel is stored, its class and normal index (0, 0 where it is not)."""
    while r < re_ and enc.runs[r, 1] <= i:
        r += 1
    if r < re_ and enc.runs[r, 0] <= i:
        rec = enc.voxels[enc.run_vox[r] + i - enc.runs[r, 0]]
        return r, True, np.int64(rec >> 16), np.int64(rec & 0xFFFF)
    return r, False, np.int64(0), np.int64(0)


@njit(cache=True, error_model="numpy", inline="always")
def post_sample(view, pv, w00, w10, w01, w11, c00, c10, c01, c11, t00, t10, t01, t11):
    """The post-classified sample of four voxels (classes ``c..``, normal indices ``t..``) with
    bilinear weights ``w..``: the interpolated data value classified through ``view.lut``, its
    opacity corrected for the slice distance (``pv.corr``, linearly interpolated), its colour
    times the interpolated shading terms of the four voxels (the colour factor and the
    specular term of their shade-table rows: Gouraud shading). Returns the opacity-weighted
    ``(r, g, b, a)``, ``a = 0`` where the classified opacity is at or below
    ``pv.min_opacity``. ``view.classes[c, 0]`` is class ``c``'s data value."""
    classes = view.classes
    shade = view.shade
    f0 = np.float32(0.0)
    val = (w00 * classes[c00, 0] + w10 * classes[c10, 0] + w01 * classes[c01, 0]
           + w11 * classes[c11, 0])
    a, r, g, b = transfer.lookup(pv.lut, val, pv.lut_lo, pv.lut_scale)
    if a <= pv.min_opacity:
        return f0, f0, f0, f0
    k, x = _class_cell(a, pv.corr.shape[0])
    ac = pv.corr[k] + (x - np.float32(k)) * (pv.corr[k + 1] - pv.corr[k])
    fr = w00 * shade[t00, 0] + w10 * shade[t10, 0] + w01 * shade[t01, 0] + w11 * shade[t11, 0]
    fg = w00 * shade[t00, 1] + w10 * shade[t10, 1] + w01 * shade[t01, 1] + w11 * shade[t11, 1]
    fb = w00 * shade[t00, 2] + w10 * shade[t10, 2] + w01 * shade[t01, 2] + w11 * shade[t11, 2]
    sr = w00 * shade[t00, 4] + w10 * shade[t10, 4] + w01 * shade[t01, 4] + w11 * shade[t11, 4]
    sg = w00 * shade[t00, 5] + w10 * shade[t10, 5] + w01 * shade[t01, 5] + w11 * shade[t11, 5]
    sb = w00 * shade[t00, 6] + w10 * shade[t10, 6] + w01 * shade[t01, 6] + w11 * shade[t11, 6]
    return ac * (r * fr + sr), ac * (g * fg + sg), ac * (b * fb + sb), ac


@njit(cache=True, error_model="numpy", inline="always")
def _composite_span_post(enc, view, pv, p, q, di, w00, w10, w01, w11, r0, r0e, r1, r1e, img,
                         v, link, lv, counters):
    """Composite the slice into the intermediate pixels ``p .. q`` of one row, ``upsample`` 1,
    post-classified (:func:`post_sample`), reading the voxels from the records of the two
    scanlines (runs ``r0 .. r0e - 1`` and ``r1 .. r1e - 1``, as
    :func:`_composite_span_direct`). A pixel one of whose taps of non-zero weight is not
    stored receives nothing: the encoding stores every voxel of each cell whose value range
    the transfer function maps above ``min_voxel_opacity`` anywhere, so that sample is at or
    below it. Returns the advanced run cursors."""
    f0 = np.float32(0.0)
    u = _find(link, lv, p) if view.skip_opaque else p
    if view.skip_opaque:
        counters[C_PIXELS_SKIPPED] += u - p
    done = 0
    while u <= q:
        i0 = u + di
        r0, h00, c00, t00 = _post_tap(enc, r0, r0e, i0)
        r1, h01, c01, t01 = _post_tap(enc, r1, r1e, i0)
        r0, h10, c10, t10 = _post_tap(enc, r0, r0e, i0 + 1)
        r1, h11, c11, t11 = _post_tap(enc, r1, r1e, i0 + 1)
        if ((h00 or w00 == f0) and (h10 or w10 == f0) and (h01 or w01 == f0)
                and (h11 or w11 == f0) and img[v, u, 3] < view.max_opacity):
            sr, sg, sb, sa = post_sample(view, pv, w00, w10, w01, w11, c00, c10, c01, c11,
                                         t00, t10, t01, t11)
            if sa > f0:
                done += 1
                if _blend(img, v, u, sr, sg, sb, sa, view.quant8, view.max_opacity):
                    counters[C_OPAQUE] += 1
                    if view.skip_opaque:
                        link[lv, u] = u + 1
                        link[lv, link.shape[1] - 1] += 1
        u += 1
        if view.skip_opaque and link[lv, u] != u:
            nxt = _find(link, lv, u)
            counters[C_PIXELS_SKIPPED] += nxt - u
            u = nxt
    counters[C_COMPOSITED] += done
    counters[C_PROJECTED] += done
    return r0, r1


@njit(cache=True, error_model="numpy", inline="always")
def _pixel_span(view, s, e, shift_a):
    """Intermediate columns whose bilinear footprint in the slice touches voxels ``[s, e)``."""
    lo = int(math.ceil((s - 1 - shift_a) * view.up))
    hi = int(math.ceil((e - shift_a) * view.up)) - 1
    return lo, hi


@njit(cache=True, error_model="numpy", inline="always")
def _start_band(img, link, v0, v1):
    """Zero the band's intermediate rows, reset its skip links."""
    for v in range(v0, v1):
        for u in range(img.shape[1]):
            img[v, u, 0] = 0.0
            img[v, u, 1] = 0.0
            img[v, u, 2] = 0.0
            img[v, u, 3] = 0.0
        for u in range(link.shape[1] - 1):
            link[v - v0, u] = u
        link[v - v0, link.shape[1] - 1] = 0


@njit(cache=True, error_model="numpy", inline="always")
def _slice_weights(fa, fb):
    """The four bilinear weights (float32) of a slice whose samples all lie at fraction
    ``fa``, ``fb`` of their cell (upsample 1): of voxels ``(i, j)``, ``(i + 1, j)``,
    ``(i, j + 1)``, ``(i + 1, j + 1)``."""
    f1 = np.float32(1.0)
    return (f1 - fa) * (f1 - fb), fa * (f1 - fb), (f1 - fa) * fb, fa * fb


@njit(cache=True, error_model="numpy")
def composite_band(bi, enc, view, img, bufs, links, dirties, counters):
    """Composite every slice, front to back, into the intermediate rows of band ``bi`` (the
    rows and skip links are reset first). The band's slice buffer ``bufs[bi]`` must be all
    zero and is left so: every voxel decoded into it for a slice is cleared after the slice.
    With ``upsample`` 1 the slice buffer is not used: the pixels are composited straight from
    the voxel records (:func:`_composite_span_direct`), and the band's ``dirties[bi]`` (int32,
    at least ``4 * (na + 1)`` entries) holds the one-scanline colour cache of that function
    (the first ``na + 1``: stamps; then ``(na + 1, 3)`` float32 colours)."""
    hi_rows, wi = img.shape[0], img.shape[1]
    v0 = bi * view.band
    v1 = min(v0 + view.band, hi_rows)
    buf = bufs[bi]
    link = links[bi]
    cnt = counters[bi]
    _start_band(img, link, v0, v1)
    zero_row = buf.shape[0] - 1
    na, nb, nc = enc.na, enc.nb, enc.nc
    dirty = dirties[bi]
    flat = dirty.reshape(-1)
    cache = flat[flat.shape[0] - 4 * (na + 1):]  # after the decoded intervals' rows
    stamp = cache[:na + 1]
    line = cache[na + 1:].view(np.float32).reshape((na + 1, 3))
    for i in range(na + 1):
        stamp[i] = -2  # no row's key - 1 (keys are >= 0)
    unit = view.up == 1.0
    for step in range(nc):
        w = step if view.ascending else nc - 1 - step
        shift_a = view.ua + view.si * w
        shift_b = view.vb + view.sj * w
        bmin = v0 * view.inv_up + shift_b
        bmax = (v1 - 1) * view.inv_up + shift_b
        if bmax < 0.0 or bmin > nb - 1:
            continue
        # upsample 1: pixel (u, v) reads voxels (u + di (+1), v + dj (+1)), constant weights
        di = int(math.floor(shift_a))
        dj = int(math.floor(shift_b))
        if unit:
            base = max(v0 + dj, 0)  # buffer row 0 is scanline base
            jhi_all = min(v1 + dj, nb - 1)
        else:
            base = max(int(math.floor(bmin)), 0)
            jhi_all = min(int(math.floor(bmax)) + 1, nb - 1)
        jlo = max(base, enc.slice_rows[w, 0])
        jhi = min(jhi_all, enc.slice_rows[w, 1])
        if jlo > jhi:
            continue
        fa_u = np.float32(shift_a - di)
        fb_u = np.float32(shift_b - dj)
        w00, w10, w01, w11 = _slice_weights(fa_u, fb_u)
        # upsample 1: once a pixel of the band is opaque, composite straight from the voxel
        # records (no slice buffer); before, decode the slice into the buffer
        direct = False
        if unit and view.skip_opaque:
            for v in range(v0, v1):
                if link[v - v0, link.shape[1] - 1] > 0:
                    direct = True
                    break
        nd = 0
        for j in range(jlo, jhi + 1):
            if enc.run_ptr[w * nb + j + 1] > enc.run_ptr[w * nb + j]:
                if unit and not direct:
                    nd = _decode_row_unit(enc, view, w, j, buf, cnt, di, dj, v0, v1,
                                          link, dirty, nd, j - base)
                elif not unit:
                    _decode_row(enc, view, w, j, buf, j - base, cnt, shift_a, shift_b, v0, v1,
                                link)
        if unit:
            ulo = max(-di, 0)
            uhi = min(na - 1 - di - (1 if fa_u > 0.0 else 0), wi - 1)
        else:  # exactly the u, v with 0 <= u / up + shift_a <= na - 1 (and b): no rounding
            sa_up = shift_a * view.up
            sb_up = shift_b * view.up
            ulo = max(-int(math.floor(sa_up)), 0)
            uhi = min((na - 1) * int(view.up) - int(math.ceil(sa_up)), wi - 1)
            vlo = -int(math.floor(sb_up))
            vhi = (nb - 1) * int(view.up) - int(math.ceil(sb_up))
        for v in range(v0, v1):
            if unit:
                j0 = v + dj
                if j0 < 0 or j0 > nb - 1 or (j0 == nb - 1 and fb_u > 0.0):
                    continue
                fb = fb_u
            else:
                if v < vlo or v > vhi:
                    continue
                b = v * view.inv_up + shift_b
                j0 = min(int(b), nb - 1)
                fb = np.float32(b - j0)
            if view.skip_runs and (j0 + 1 < jlo or j0 > jhi):
                continue  # neither contributing scanline has a run
            b0 = j0 - base  # the buffer rows of the two scanlines (no views: see _find)
            has1 = j0 + 1 <= jhi_all
            b1 = j0 + 1 - base if has1 else zero_row
            with_j1 = has1 and fb > 0.0
            if view.skip_runs:
                s0 = w * nb + j0
                if enc.run_ptr[s0 + (2 if with_j1 else 1)] == enc.run_ptr[s0]:
                    continue  # neither scanline has a run
            # the row's spans (written out here, not as an inlined helper: every array an
            # inlined call takes is reference-counted on entry and exit, a pair of atomic
            # NRT calls per array and row). Pixels ulo .. uhi where whole, else the pixel
            # spans of the runs of scanlines j0 (and j0 + 1 where with_j1), merged where they
            # overlap. A run [s, e) reaches pixels s - 1 - di .. e - 1 - di (upsample 1,
            # unit) or _pixel_span.
            whole = not view.skip_runs
            lv = v - v0
            key = step * (hi_rows + 1) + v
            s0 = w * nb + j0
            if whole:
                r0 = 0
                r0e = 0
                cur_lo = ulo
                cur_hi = uhi
            else:
                r0 = enc.run_ptr[s0]
                r0e = enc.run_ptr[s0 + 1]
                cur_lo = 0
                cur_hi = -2
            if with_j1 and not whole:
                r1 = enc.run_ptr[s0 + 1]
                r1e = enc.run_ptr[s0 + 2]
            else:
                r1 = 0
                r1e = 0
            # the direct path's run cursors into scanlines j0 and j0 + 1
            d0 = enc.run_ptr[s0]
            d0e = enc.run_ptr[s0 + 1]
            if with_j1:
                d1 = enc.run_ptr[s0 + 1]
                d1e = enc.run_ptr[s0 + 2]
            else:
                d1 = 0
                d1e = 0
            finished = False
            while not finished:
                if r0 < r0e or r1 < r1e:
                    if r1 >= r1e or (r0 < r0e and enc.runs[r0, 0] <= enc.runs[r1, 0]):
                        rs = enc.runs[r0, 0]
                        re = enc.runs[r0, 1]
                        r0 += 1
                    else:
                        rs = enc.runs[r1, 0]
                        re = enc.runs[r1, 1]
                        r1 += 1
                    if unit:
                        p = rs - 1 - di
                        q = re - 1 - di
                    else:
                        p, q = _pixel_span(view, rs, re, shift_a)
                    if p <= cur_hi + 1:
                        cur_hi = max(cur_hi, q)
                        continue
                    lo_ = max(cur_lo, ulo)
                    hi_ = min(cur_hi, uhi)
                    cur_lo = p
                    cur_hi = q
                else:
                    lo_ = max(cur_lo, ulo)
                    hi_ = min(cur_hi, uhi)
                    finished = True
                if lo_ <= hi_:
                    if unit and not direct:
                        _composite_span_unit(view, lo_, hi_, di, w00, w10, w01, w11, buf, b0,
                                             b1, img, v, link, lv, cnt)
                    elif unit:
                        d0, d1 = _composite_span_direct(
                            enc, view, lo_, hi_, di, w00, w10, w01, w11, d0, d0e, d1, d1e, img,
                            v, link, lv, cnt, line, stamp, key if with_j1 else -3)
                    else:
                        _composite_span(view, lo_, hi_, shift_a, buf, b0, b1, fb, img, v, link,
                                        lv, cnt)
        if unit and not direct:
            _clear_intervals(buf, dirty, nd)
        elif not unit:
            for j in range(jlo, jhi + 1):
                if enc.run_ptr[w * nb + j + 1] > enc.run_ptr[w * nb + j]:
                    _clear_row(enc, w, j, buf, j - base)


@njit(cache=True, parallel=True)
def composite(enc, view, img, bufs, links, dirties, counters, workers):
    """Composite all slices into the intermediate image ``img`` (float32 ``(H, W, 4)``, need
    not be zeroed: each band zeroes its rows), one band of ``view.band`` rows at a time
    (``bufs``: all-zero slice buffers, left all zero, used for ``upsample`` > 1 only;
    ``dirties``: int32 ``(bands, n, 3)`` work space, ``3 n >= 4 (na + 1)``).
    ``workers`` work items (the numba thread count), each taking every ``workers``-th band:
    bands differ widely in work (an opaque object fills few of them), and numba's OpenMP
    layer splits a ``prange`` into contiguous blocks even under ``parallel_chunksize(1)``,
    so one band per work item would hand one thread the top half of the image and the other
    the bottom half; interleaved, neighbouring bands (of similar work) go to different
    threads."""
    nbands = bufs.shape[0]
    for k in prange(workers):
        for bi in range(k, nbands, workers):
            composite_band(np.int64(bi), enc, view, img, bufs, links, dirties, counters)


@njit(cache=True, error_model="numpy", inline="always")
def _row_spans_post(enc, view, pv, w, j0, with_j1, whole, ulo, uhi, img, v, link, lv, cnt, di,
                    w00, w10, w01, w11):
    """The spans of one intermediate row, post-classified (``upsample`` 1): pixels
    ``ulo .. uhi`` where ``whole``, else the pixel spans ``s - 1 - di .. e - 1 - di`` of the
    runs ``[s, e)`` of scanlines ``j0`` (and ``j0 + 1`` where ``with_j1``), merged where they
    overlap, each composited by :func:`_composite_span_post`. The same merge as the one written
    out in :func:`composite_band`, kept apart because a shared loop with a post branch made the
    pre-classified path slower."""
    s0 = w * enc.nb + j0
    r0 = 0
    r0e = 0
    r1 = 0
    r1e = 0
    cur_lo = ulo
    cur_hi = uhi
    if not whole:
        r0 = enc.run_ptr[s0]
        r0e = enc.run_ptr[s0 + 1]
        cur_lo = 0
        cur_hi = -2
        if with_j1:
            r1 = enc.run_ptr[s0 + 1]
            r1e = enc.run_ptr[s0 + 2]
    d0 = enc.run_ptr[s0]
    d0e = enc.run_ptr[s0 + 1]
    d1 = 0
    d1e = 0
    if with_j1:
        d1 = enc.run_ptr[s0 + 1]
        d1e = enc.run_ptr[s0 + 2]
    finished = False
    while not finished:
        if r0 < r0e or r1 < r1e:
            if r1 >= r1e or (r0 < r0e and enc.runs[r0, 0] <= enc.runs[r1, 0]):
                p = enc.runs[r0, 0] - 1 - di
                q = enc.runs[r0, 1] - 1 - di
                r0 += 1
            else:
                p = enc.runs[r1, 0] - 1 - di
                q = enc.runs[r1, 1] - 1 - di
                r1 += 1
            if p <= cur_hi + 1:
                cur_hi = max(cur_hi, q)
                continue
            lo_ = max(cur_lo, ulo)
            hi_ = min(cur_hi, uhi)
            cur_lo = p
            cur_hi = q
        else:
            lo_ = max(cur_lo, ulo)
            hi_ = min(cur_hi, uhi)
            finished = True
        if lo_ <= hi_:
            d0, d1 = _composite_span_post(enc, view, pv, lo_, hi_, di, w00, w10, w01, w11, d0,
                                          d0e, d1, d1e, img, v, link, lv, cnt)


@njit(cache=True, error_model="numpy")
def composite_band_post(bi, enc, view, pv, img, links, counters):
    """:func:`composite_band` post-classified (``upsample`` 1; ``view.classes[c, 0]``: class
    ``c``'s data value): every slice, front to back, into the intermediate rows of band
    ``bi``, each sample by :func:`post_sample` straight from the voxel records."""
    hi_rows, wi = img.shape[0], img.shape[1]
    v0 = bi * view.band
    v1 = min(v0 + view.band, hi_rows)
    link = links[bi]
    cnt = counters[bi]
    _start_band(img, link, v0, v1)
    na, nb, nc = enc.na, enc.nb, enc.nc
    for step in range(nc):
        w = step if view.ascending else nc - 1 - step
        shift_a = view.ua + view.si * w
        shift_b = view.vb + view.sj * w
        if (v1 - 1) + shift_b < 0.0 or v0 + shift_b > nb - 1:
            continue
        # pixel (u, v) reads voxels (u + di (+1), v + dj (+1)), constant weights
        di = int(math.floor(shift_a))
        dj = int(math.floor(shift_b))
        jhi_all = min(v1 + dj, nb - 1)
        jlo = max(max(v0 + dj, 0), enc.slice_rows[w, 0])
        jhi = min(jhi_all, enc.slice_rows[w, 1])
        if jlo > jhi:
            continue
        fa_u = np.float32(shift_a - di)
        fb_u = np.float32(shift_b - dj)
        w00, w10, w01, w11 = _slice_weights(fa_u, fb_u)
        ulo = max(-di, 0)
        uhi = min(na - 1 - di - (1 if fa_u > 0.0 else 0), wi - 1)
        for v in range(v0, v1):
            j0 = v + dj
            if j0 < 0 or j0 > nb - 1 or (j0 == nb - 1 and fb_u > 0.0):
                continue
            if view.skip_runs and (j0 + 1 < jlo or j0 > jhi):
                continue  # neither contributing scanline has a run
            with_j1 = j0 + 1 <= jhi_all and fb_u > 0.0
            if view.skip_runs:
                s0 = w * nb + j0
                if enc.run_ptr[s0 + (2 if with_j1 else 1)] == enc.run_ptr[s0]:
                    continue  # neither scanline has a run
            _row_spans_post(enc, view, pv, w, j0, with_j1, not view.skip_runs, ulo, uhi, img,
                            v, link, v - v0, cnt, di, w00, w10, w01, w11)


@njit(cache=True, parallel=True)
def composite_post(enc, view, pv, img, links, counters, workers):
    """:func:`composite` post-classified (:func:`composite_band_post`; no slice buffers):
    ``workers`` work items, each taking every ``workers``-th band."""
    nbands = links.shape[0]
    for k in prange(workers):
        for bi in range(k, nbands, workers):
            composite_band_post(np.int64(bi), enc, view, pv, img, links, counters)


# ---------------------------------------------------------------------------------- warp
@njit(cache=True, error_model="numpy", inline="always")
def _inside_columns(c, b, lo, hi, col_lo, col_hi):
    """Narrow ``[col_lo, col_hi]`` to the columns with ``lo <= c * col + b <= hi`` (real
    bounds, widened by one column so that rounding never drops a column)."""
    if c == 0.0:
        if b < lo or b > hi:
            return 0.0, -1.0
        return col_lo, col_hi
    t0 = (lo - b) / c
    t1 = (hi - b) / c
    if t0 > t1:
        t0, t1 = t1, t0
    return max(col_lo, math.floor(t0) - 1.0), min(col_hi, math.ceil(t1) + 1.0)


@njit(cache=True, error_model="numpy")
def _warp_row(row, img, coef, out, skip_empty):
    x_row = coef[1] * row + coef[2]
    y_row = coef[4] * row + coef[5]
    width = out.shape[1]
    # only the columns whose sample point can reach the intermediate image are sampled
    # (bilinear_rgba is zero at and beyond one pixel outside it)
    lo, hi = _inside_columns(coef[0], x_row, -1.0, float(img.shape[1]), 0.0, width - 1.0)
    lo, hi = _inside_columns(coef[3], y_row, -1.0, float(img.shape[0]), lo, hi)
    c_lo = int(lo)
    c_hi = int(hi)
    f1 = np.float32(1.0)
    for col in range(width):
        if col < c_lo or col > c_hi:
            out[row, col, 0] = 0.0
            out[row, col, 1] = 0.0
            out[row, col, 2] = 0.0
            out[row, col, 3] = 0.0
            continue
        x = coef[0] * col + x_row
        y = coef[3] * col + y_row
        x0 = int(math.floor(x))
        y0 = int(math.floor(y))
        if x0 >= 0 and y0 >= 0 and x0 + 1 < img.shape[1] and y0 + 1 < img.shape[0]:
            # interior: the four taps with float32 weights (the intermediate image is float32)
            fx = np.float32(x - x0)
            fy = np.float32(y - y0)
            gx = f1 - fx
            gy = f1 - fy
            w00 = gx * gy
            w10 = fx * gy
            w01 = gx * fy
            w11 = fx * fy
            x1 = x0 + 1
            y1 = y0 + 1
            if skip_empty and (img[y0, x0, 3] == 0.0 and img[y0, x1, 3] == 0.0
                               and img[y1, x0, 3] == 0.0 and img[y1, x1, 3] == 0.0):
                # four empty taps: the sample is exactly zero (weights >= 0)
                out[row, col, 0] = 0.0
                out[row, col, 1] = 0.0
                out[row, col, 2] = 0.0
                out[row, col, 3] = 0.0
                continue
            out[row, col, 0] = (w00 * img[y0, x0, 0] + w10 * img[y0, x1, 0]
                                + w01 * img[y1, x0, 0] + w11 * img[y1, x1, 0])
            out[row, col, 1] = (w00 * img[y0, x0, 1] + w10 * img[y0, x1, 1]
                                + w01 * img[y1, x0, 1] + w11 * img[y1, x1, 1])
            out[row, col, 2] = (w00 * img[y0, x0, 2] + w10 * img[y0, x1, 2]
                                + w01 * img[y1, x0, 2] + w11 * img[y1, x1, 2])
            out[row, col, 3] = (w00 * img[y0, x0, 3] + w10 * img[y0, x1, 3]
                                + w01 * img[y1, x0, 3] + w11 * img[y1, x1, 3])
            continue
        r, g, b, a = sampling.bilinear_rgba(img, x, y)
        out[row, col, 0] = r
        out[row, col, 1] = g
        out[row, col, 2] = b
        out[row, col, 3] = a


@njit(cache=True, parallel=True)
def warp(img, coef, out, skip_empty):
    """The 2-D warp: ``out[row, col]`` = bilinear sample of the intermediate image at column
    ``coef[0] * col + coef[1] * row + coef[2]``, row ``coef[3] * col + coef[4] * row + coef[5]``
    (zero outside it). ``skip_empty``: the intermediate image's colour is zero wherever its
    opacity is (true of the float32 compositing, which blends only samples of opacity > 0,
    and so never leaves a pixel at opacity 0 once it has blended one; not guaranteed by
    ``uint8``, which rounds a faint pixel's opacity and colours separately), so a sample whose
    four interior taps have opacity 0 is written as zero without reading their colours."""
    for row in prange(out.shape[0]):
        _warp_row(np.int64(row), img, coef, out, skip_empty)
