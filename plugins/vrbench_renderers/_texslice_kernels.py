"""numba kernels of the ``texslice`` renderer (3D texture slicing, emulated on the CPU).

Three steps, as the texture-mapping pipeline ran them:

1. :func:`build_texture`: the RGBA texture at the grid points (pre-classified; shaded at the
   grid points for a shaded scene, opacity corrected for the slice distance, optionally
   opacity-weighted), one channel per array.
2. :func:`slice_polygons`: the proxy polygons, planes at the slice depths clipped to the
   volume's box, projected onto the image.
3. :func:`render_view`: every image band rasterises every polygon back to front; each fragment
   samples the texture trilinearly and is blended into the band's framebuffer, which is rounded
   to its precision after every fragment (:func:`vrbench.kernels.precision.round_to_levels`).

The building blocks (gradient, Phong, opacity correction, trilinear sampling, *over*, the pixel
rays and the projection) are :mod:`vrbench.kernels`'.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from vrbench.kernels import compositing, geometry, sampling, shading, transfer
from vrbench.kernels.precision import round_to_levels

#: Most vertices of a proxy polygon as collected (a plane on a face meets 12 edges at 4 corners).
MAX_VERTS = 12
#: Counter columns of :func:`render_view`.
C_FRAGMENTS = 0
N_COUNTERS = 1


# -- 1. the texture -------------------------------------------------------------------------------
@njit(cache=True)
def _gradient_slab(k, data, hx, hy, hz, out):
    nz, ny, nx = data.shape
    k0 = sampling.cell_of(k, nz)
    fz = np.float32(k - k0)
    for j in range(ny):
        j0 = sampling.cell_of(j, ny)
        fy = np.float32(j - j0)
        for i in range(nx):
            i0 = sampling.cell_of(i, nx)
            fx = np.float32(i - i0)
            gx, gy, gz = sampling.central_gradient(data, i0, j0, k0, fx, fy, fz, hx, hy, hz)
            out[0, k, j, i] = gx
            out[1, k, j, i] = gy
            out[2, k, j, i] = gz


@njit(cache=True, parallel=True)
def grid_gradients(data, hx, hy, hz, out):
    """Central-difference gradient at every grid point (``vrbench.kernels.sampling``'s
    operator evaluated at the cell corners) into ``out`` float32 ``(3, nz, ny, nx)``."""
    for k in prange(data.shape[0]):
        _gradient_slab(np.int64(k), data, hx, hy, hz, out)


@njit(cache=True)
def _texture_slab(k, base, grad, shaded, exponent, weighted, lighting, lights, view, eye,
                  persp, world, out):
    _, nz, ny, nx = base.shape
    ka_ia, kd, ks, ns, int_ns, g2_min = lighting
    ldirs64, ldirs, lcols = lights
    ox, oy, oz, sx, sy, sz = world
    nl = ldirs.shape[0]
    half = np.empty((nl, 3), dtype=np.float32)
    vx = view[0]
    vy = view[1]
    vz = view[2]
    if shaded and not persp:
        shading.half_vectors(ldirs64, -vx, -vy, -vz, half)
    for j in range(ny):
        for i in range(nx):
            a = transfer.correct_opacity(base[3, k, j, i], exponent)
            r = base[0, k, j, i]
            g = base[1, k, j, i]
            b = base[2, k, j, i]
            if shaded:
                if persp:  # the view vector from this grid point to the eye
                    px = eye[0] - (i * sx - ox)
                    py = eye[1] - (j * sy - oy)
                    pz = eye[2] - (k * sz - oz)
                    pn = math.sqrt(px * px + py * py + pz * pz)
                    vx = px / pn
                    vy = py / pn
                    vz = pz / pn
                    shading.half_vectors(ldirs64, -vx, -vy, -vz, half)
                r, g, b = shading.phong(r, g, b, grad[0, k, j, i], grad[1, k, j, i],
                                        grad[2, k, j, i], g2_min, np.float32(vx),
                                        np.float32(vy), np.float32(vz), ka_ia, kd, ks, ns,
                                        int_ns, ldirs, half, lcols)
            if weighted:
                r = r * a
                g = g * a
                b = b * a
            out[0, k, j, i] = r
            out[1, k, j, i] = g
            out[2, k, j, i] = b
            out[3, k, j, i] = a


@njit(cache=True, parallel=True)
def build_texture(base, grad, shaded, exponent, weighted, lighting, lights, view, eye, persp,
                  world, out):
    """The RGBA texture of one view into ``out`` float32 ``(4, nz, ny, nx)``.

    ``base`` is ``(4, nz, ny, nx)``: the transfer function's colour (not opacity-weighted,
    defined also where the opacity is 0) and opacity per unit distance at each grid point.
    The opacity is corrected to ``exponent`` unit distances (``1`` leaves it); with ``shaded``
    the colour is lit by eq. 9 with the grid point's gradient ``grad`` (``lighting`` =
    ``(ka Ia, kd, ks, ns, int_ns, g2_min)``, ``lights`` = ``(dirs64, dirs, colours)``), the view
    vector ``view`` (orthographic) or towards ``eye`` (perspective; ``world`` =
    ``(cx, cy, cz, sx, sy, sz)`` maps index to world: ``p = i s - c``); with ``weighted`` the
    colour is multiplied by the corrected opacity.
    """
    for k in prange(base.shape[1]):
        _texture_slab(np.int64(k), base, grad, shaded, exponent, weighted, lighting, lights,
                      view, eye, persp, world, out)


# -- 2. the proxy polygons ------------------------------------------------------------------------
@njit(cache=True)
def slice_polygons(normal, depths, hx, hy, hz, cam, half, persp, width, height):
    """Proxy polygons: each plane ``p . normal = depths[s]`` (world frame) clipped to the box
    ``|x| <= hx, |y| <= hy, |z| <= hz`` and projected onto the image.

    Returns ``(verts, counts)``: ``verts`` float64 ``(S, MAX_VERTS, 2)`` image ``(col, row)``
    of the polygon's vertices in angular order around their centroid (corners where the plane
    meets a box edge; a vertex may repeat where the plane passes through a box corner), and
    ``counts`` int64 ``(S,)`` how many (0 when the plane misses the box).
    """
    ns = depths.shape[0]
    verts = np.zeros((ns, MAX_VERTS, 2))
    counts = np.zeros(ns, dtype=np.int64)
    corners = np.empty((8, 3))
    for c in range(8):
        corners[c, 0] = hx if c & 1 else -hx
        corners[c, 1] = hy if c & 2 else -hy
        corners[c, 2] = hz if c & 4 else -hz
    edges = np.empty((12, 2), dtype=np.int64)
    e = 0
    for c in range(8):
        for bit in (1, 2, 4):
            if not c & bit:
                edges[e, 0] = c
                edges[e, 1] = c | bit
                e += 1
    scale = abs(hx * normal[0]) + abs(hy * normal[1]) + abs(hz * normal[2])
    eps = 1e-9 * max(scale, 1e-300)
    pts = np.empty((MAX_VERTS, 3))
    ang = np.empty(MAX_VERTS)
    for s in range(ns):
        n = 0
        for e in range(12):
            p0 = corners[edges[e, 0]]
            p1 = corners[edges[e, 1]]
            d0 = p0[0] * normal[0] + p0[1] * normal[1] + p0[2] * normal[2] - depths[s]
            d1 = p1[0] * normal[0] + p1[1] * normal[1] + p1[2] * normal[2] - depths[s]
            on0 = abs(d0) <= eps
            on1 = abs(d1) <= eps
            if on0 and n < MAX_VERTS:
                pts[n] = p0
                n += 1
            if on1 and n < MAX_VERTS:
                pts[n] = p1
                n += 1
            if not on0 and not on1 and d0 * d1 < 0.0 and n < MAX_VERTS:
                t = d0 / (d0 - d1)
                for a in range(3):
                    pts[n, a] = p0[a] + t * (p1[a] - p0[a])
                n += 1
        if n < 3:
            continue
        cx = 0.0
        cy = 0.0
        for q in range(n):
            col, row, _ = geometry.project_point(pts[q, 0], pts[q, 1], pts[q, 2], cam, half,
                                                 persp, width, height)
            verts[s, q, 0] = col
            verts[s, q, 1] = row
            cx += col
            cy += row
        cx /= n
        cy /= n
        for q in range(n):
            ang[q] = math.atan2(verts[s, q, 1] - cy, verts[s, q, 0] - cx)
        for q in range(1, n):  # insertion sort by angle
            a0 = ang[q]
            v0 = verts[s, q, 0]
            v1 = verts[s, q, 1]
            m = q - 1
            while m >= 0 and ang[m] > a0:
                ang[m + 1] = ang[m]
                verts[s, m + 1, 0] = verts[s, m, 0]
                verts[s, m + 1, 1] = verts[s, m, 1]
                m -= 1
            ang[m + 1] = a0
            verts[s, m + 1, 0] = v0
            verts[s, m + 1, 1] = v1
        counts[s] = n
    return verts, counts


@njit(cache=True)
def row_span(verts, n, row, width):
    """Columns ``(c0, c1)`` of the pixel centres of image row ``row`` inside the convex
    polygon ``verts[:n]`` (inclusive; ``c0 > c1`` when none)."""
    eps = 1e-7
    xmin = math.inf
    xmax = -math.inf
    for q in range(n):
        x0 = verts[q, 0]
        y0 = verts[q, 1]
        x1 = verts[(q + 1) % n, 0]
        y1 = verts[(q + 1) % n, 1]
        if y0 == y1:
            if abs(row - y0) <= eps:
                xmin = min(xmin, x0, x1)
                xmax = max(xmax, x0, x1)
        elif min(y0, y1) - eps <= row <= max(y0, y1) + eps:
            t = min(max((row - y0) / (y1 - y0), 0.0), 1.0)
            x = x0 + t * (x1 - x0)
            xmin = min(xmin, x)
            xmax = max(xmax, x)
    if xmin > xmax:
        return 1, 0
    c0 = max(int(math.ceil(xmin - eps)), 0)
    c1 = min(int(math.floor(xmax + eps)), width - 1)
    return c0, c1


# -- 3. slicing and blending ----------------------------------------------------------------------
@njit(cache=True)
def _band(b, band, tex, normal, depths, verts, counts, view, levels, weighted, image,
          counters):
    tr, tg, tb, ta = tex
    ucols, vrows, cam, half, persp, scale, offset = view
    nz, ny, nx = ta.shape
    height, width = image.shape[0], image.shape[1]
    r0 = b * band
    r1 = min(r0 + band, height)
    unit = np.ones(3)
    zero = np.zeros(3)
    xmax = np.float32(nx - 1)
    ymax = np.float32(ny - 1)
    zmax = np.float32(nz - 1)
    f0 = np.float32(0.0)
    for r in range(r0, r1):
        for c in range(width):
            for ch in range(4):
                image[r, c, ch] = f0
    fragments = 0
    for s in range(depths.shape[0]):  # the depths are ordered back to front
        n = counts[s]
        if n < 3:
            continue
        ymin_p = math.inf
        ymax_p = -math.inf
        for q in range(n):
            ymin_p = min(ymin_p, verts[s, q, 1])
            ymax_p = max(ymax_p, verts[s, q, 1])
        ra = max(r0, int(math.ceil(ymin_p - 1e-7)))
        rb = min(r1 - 1, int(math.floor(ymax_p + 1e-7)))
        depth = depths[s]
        for r in range(ra, rb + 1):
            c0, c1 = row_span(verts[s], n, float(r), width)
            for c in range(c0, c1 + 1):
                ox, oy, oz, d0, d1, d2 = geometry.pixel_ray(ucols[c], vrows[r], cam, half,
                                                            persp, unit, zero)
                t = (depth - (ox * normal[0] + oy * normal[1] + oz * normal[2])) / (
                    d0 * normal[0] + d1 * normal[1] + d2 * normal[2])
                x = np.float32((ox + t * d0) * scale[0] + offset[0])
                y = np.float32((oy + t * d1) * scale[1] + offset[1])
                z = np.float32((oz + t * d2) * scale[2] + offset[2])
                x = min(max(x, f0), xmax)  # clamp to the texture's edge
                y = min(max(y, f0), ymax)
                z = min(max(z, f0), zmax)
                i0 = sampling.cell_of(x, nx)
                j0 = sampling.cell_of(y, ny)
                k0 = sampling.cell_of(z, nz)
                fx = x - np.float32(i0)
                fy = y - np.float32(j0)
                fz = z - np.float32(k0)
                sa = round_to_levels(sampling.trilinear(ta, i0, j0, k0, fx, fy, fz), levels)
                sr = round_to_levels(sampling.trilinear(tr, i0, j0, k0, fx, fy, fz), levels)
                sg = round_to_levels(sampling.trilinear(tg, i0, j0, k0, fx, fy, fz), levels)
                sb = round_to_levels(sampling.trilinear(tb, i0, j0, k0, fx, fy, fz), levels)
                if weighted:
                    cr, cg, cb, ca = compositing.over_back_to_front_premultiplied(
                        image[r, c, 0], image[r, c, 1], image[r, c, 2], image[r, c, 3],
                        sr, sg, sb, sa)
                else:
                    cr, cg, cb, ca = compositing.over_back_to_front(
                        image[r, c, 0], image[r, c, 1], image[r, c, 2], image[r, c, 3],
                        sr, sg, sb, sa)
                image[r, c, 0] = round_to_levels(cr, levels)
                image[r, c, 1] = round_to_levels(cg, levels)
                image[r, c, 2] = round_to_levels(cb, levels)
                image[r, c, 3] = round_to_levels(ca, levels)
                fragments += 1
    counters[b, C_FRAGMENTS] = fragments


@njit(cache=True, parallel=True)
def render_view(band, tex, normal, depths, verts, counts, view, levels, weighted, image,
                counters):
    """Slice and blend one view into ``image`` float32 ``(H, W, 4)``, one band of ``band``
    rows per work item.

    ``tex`` = ``(r, g, b, a)`` float32 ``(nz, ny, nx)`` texture channels; the slices are the
    planes ``p . normal = depths[s]`` (world frame, ``depths`` ordered back to front) with the
    proxy polygons ``verts, counts`` (:func:`slice_polygons`); ``view`` = ``(ucols, vrows,
    cam, half, persp, scale, offset)`` (the NDC axes, the packed camera, world to index).
    Each fragment's texture sample and each blended result are rounded to ``levels``
    (``2 ** bits - 1``, 0 for float). ``weighted``: the texture colours are opacity-weighted.
    ``counters`` int64 ``(bands, N_COUNTERS)`` receives each band's fragment count.
    """
    for b in prange(counters.shape[0]):
        _band(np.int64(b), band, tex, normal, depths, verts, counts, view, levels, weighted,
              image, counters)
