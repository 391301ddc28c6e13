"""numba kernels of the ``raycast`` renderer (imported lazily by :mod:`vrbench_renderers.raycast`).

Built on :mod:`vrbench.kernels` (plain calls, as its docstring says): this module holds only
what is the raycaster's own, the marching loop of :func:`render_view` with its ramp
refinement and empty-space leaps, and the edge flags of adaptive anti-aliasing. Per-sample
state is float32; geometry (ray parameters, sample positions) is float64 so that the sample
lattice ``t = (k + jitter) * ds`` is the same whether or not a brick is skipped.

:func:`render_view` takes its inputs as the named tuples below (build them with
``vrbench_renderers.raycast``'s helpers, which fix every field's type: numba compiles one
specialisation per combination of field types).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from vrbench.kernels import (
    bounds,
    compositing,
    geometry,
    occupancy,
    sampling,
    scheduling,
    shading,
    transfer,
)

#: Columns of the per-row counter array filled by :func:`render_view`.
C_SAMPLES, C_VISIBLE, C_TERMINATED, C_BRICKS_SKIPPED, C_RAYS_HIT, C_RAYS_MARCHED = 0, 1, 2, 3, 4, 5
C_CELLS_SKIPPED, C_REFINED, C_SHADED = 6, 7, 8
N_COUNTERS = 9


class Grid(NamedTuple):
    """The volume: ``data`` float32 ``(nz, ny, nx)`` and the spacing ``hx, hy, hz`` (float,
    world units per cell; the gradients' denominators)."""

    data: np.ndarray
    hx: float
    hy: float
    hz: float


class Rays(NamedTuple):
    """The view's rays (:func:`vrbench.kernels.geometry.pixel_ray`): NDC axes ``ucols`` (W,)
    and ``vrows`` (H,), the packed camera ``cam`` (12,), ``half``, ``persp`` (int), the world
    to index transform ``scale``, ``offset`` (3,), per-ray lattice ``jitter`` (H * W,) in
    units of the step, and ``short = min(W, H)``."""

    ucols: np.ndarray
    vrows: np.ndarray
    cam: np.ndarray
    half: float
    persp: int
    scale: np.ndarray
    offset: np.ndarray
    jitter: np.ndarray
    short: float


class Marching(NamedTuple):
    """Sampling along the ray: step ``ds`` (world units), opacity-correction exponent
    ``alpha_exp = ds / unit_distance``, early ``termination`` opacity, ramp refinement
    ``refine`` (most sub-steps, int; 1 = never) and ``refine_threshold``."""

    ds: float
    alpha_exp: float
    termination: float
    refine: int
    refine_threshold: float


class Classification(NamedTuple):
    """The lookup table ``lut`` float32 ``(M, 4)`` (colour not opacity-weighted), looked up at
    ``(v - lo) * scale``."""

    lut: np.ndarray
    lo: float
    scale: float


class Lighting(NamedTuple):
    """Phong (eq. 9): ``shaded`` (int; 0 = no gradients at all), ``ka, kd, ks, ns``,
    ``ambient`` intensity, ``int_ns`` (:func:`vrbench.kernels.shading.integer_exponent`),
    light directions ``light_dirs`` float32 and ``light_dirs64`` float64 and
    ``light_cols`` float32 (colour times intensity), all ``(L, 3)``; ``gtol2``: the squared
    gradient length at or below which a sample gets ambient light only; ``gvol``: float32
    ``(nz, ny, nx, 4)`` per-voxel central differences (:func:`gradient_volume`) the shaded
    samples interpolate, or a ``(1, 1, 1, 4)`` dummy: then each shaded sample evaluates them
    from its cell's 4x4x4 value neighbourhood."""

    shaded: int
    ka: float
    kd: float
    ks: float
    ns: float
    ambient: float
    int_ns: int
    light_dirs: np.ndarray
    light_dirs64: np.ndarray
    light_cols: np.ndarray
    gtol2: float
    gvol: np.ndarray


class Skipping(NamedTuple):
    """Empty-space skipping: ``skip`` (int), the block distances ``dist`` uint8 of blocks of
    ``block`` cells (:func:`vrbench.kernels.occupancy.block_distance`), the cell bits
    ``cells`` (:func:`~vrbench.kernels.occupancy.occupied_cell_bits`); ``bounded`` (int) and
    the projected boxes ``rect, trange, start, members`` of
    :func:`vrbench.kernels.bounds.project_boxes` for bands of ``band`` rows."""

    skip: int
    dist: np.ndarray
    block: int
    cells: np.ndarray
    bounded: int
    band: int
    rect: np.ndarray
    trange: np.ndarray
    start: np.ndarray
    members: np.ndarray


class Antialiasing(NamedTuple):
    """The pass: ``nsub`` 0 is the pixel pass (one ray per pixel centre; the other fields
    unused); ``nsub`` > 0 re-traces the pixels of ``src`` float32 (H, W, 4) whose RGBA differs
    from one of their ``neighbours`` (4 or 8) by more than ``threshold`` with ``nsub`` x
    ``nsub`` sub-pixel rays, flagging them in ``flags`` uint8 (H, W)."""

    nsub: int
    threshold: float
    neighbours: int
    src: np.ndarray
    flags: np.ndarray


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


@njit(cache=True, inline="always")
def _classify(dens, x, y, z, i0, j0, k0, lut, flo, fscale):
    """Trilinear value at ``(x, y, z)`` of cell ``(i0, j0, k0)``, classified by the table:
    ``(a, r, g, b)`` in float32 (:func:`vrbench.kernels.transfer.lookup`)."""
    v = sampling.trilinear(dens, i0, j0, k0, np.float32(x - i0), np.float32(y - j0),
                           np.float32(z - k0))
    return transfer.lookup(lut, v, flo, fscale)


@njit(cache=True)
def gradient_volume(data, hx, hy, hz):
    """Per-voxel central differences of ``data`` (float32 ``(nz, ny, nx)``) as float32
    ``(nz, ny, nx, 4)`` (``gx, gy, gz, 0``): ``(v[i + 1] - v[i - 1]) / (2 h)``, one-sided
    ``/ h`` on the border, the differences and denominators of
    :func:`vrbench.kernels.sampling.central_gradient` (``h`` in float32), so that their
    trilinear interpolation (:func:`_interpolated_gradient`) is that function's gradient up to
    the rounding of where the division happens."""
    nz, ny, nx = data.shape
    out = np.empty((nz, ny, nx, 4), dtype=np.float32)
    fhx = np.float32(hx)
    fhy = np.float32(hy)
    fhz = np.float32(hz)
    for k in range(nz):
        ka = k - 1 if k > 0 else 0
        kb = k + 1 if k + 1 < nz else nz - 1
        cz = fhz * np.float32(kb - ka)
        for j in range(ny):
            ja = j - 1 if j > 0 else 0
            jb = j + 1 if j + 1 < ny else ny - 1
            cy = fhy * np.float32(jb - ja)
            for i in range(nx):
                ia = i - 1 if i > 0 else 0
                ib = i + 1 if i + 1 < nx else nx - 1
                out[k, j, i, 0] = (data[k, j, ib] - data[k, j, ia]) / (fhx * np.float32(ib - ia))
                out[k, j, i, 1] = (data[k, jb, i] - data[k, ja, i]) / cy
                out[k, j, i, 2] = (data[kb, j, i] - data[ka, j, i]) / cz
                out[k, j, i, 3] = np.float32(0.0)
    return out


@njit(cache=True, inline="always")
def _interpolated_gradient(gvol, i0, j0, k0, fx, fy, fz):
    """Trilinear interpolation of the stored differences ``gvol`` at offsets ``(fx, fy, fz)``
    of cell ``(i0, j0, k0)``, with the weights of ``central_gradient``."""
    f1 = np.float32(1.0)
    gx_ = f1 - fx
    gy_ = f1 - fy
    gz_ = f1 - fz
    i1 = i0 + 1
    j1 = j0 + 1
    k1 = k0 + 1
    gx = (gy_ * gz_ * (gx_ * gvol[k0, j0, i0, 0] + fx * gvol[k0, j0, i1, 0])
          + fy * gz_ * (gx_ * gvol[k0, j1, i0, 0] + fx * gvol[k0, j1, i1, 0])
          + gy_ * fz * (gx_ * gvol[k1, j0, i0, 0] + fx * gvol[k1, j0, i1, 0])
          + fy * fz * (gx_ * gvol[k1, j1, i0, 0] + fx * gvol[k1, j1, i1, 0]))
    gy = (gx_ * gz_ * (gy_ * gvol[k0, j0, i0, 1] + fy * gvol[k0, j1, i0, 1])
          + fx * gz_ * (gy_ * gvol[k0, j0, i1, 1] + fy * gvol[k0, j1, i1, 1])
          + gx_ * fz * (gy_ * gvol[k1, j0, i0, 1] + fy * gvol[k1, j1, i0, 1])
          + fx * fz * (gy_ * gvol[k1, j0, i1, 1] + fy * gvol[k1, j1, i1, 1]))
    gz = (gx_ * gy_ * (gz_ * gvol[k0, j0, i0, 2] + fz * gvol[k1, j0, i0, 2])
          + fx * gy_ * (gz_ * gvol[k0, j0, i1, 2] + fz * gvol[k1, j0, i1, 2])
          + gx_ * fy * (gz_ * gvol[k0, j1, i0, 2] + fz * gvol[k1, j1, i0, 2])
          + fx * fy * (gz_ * gvol[k0, j1, i1, 2] + fz * gvol[k1, j1, i1, 2]))
    return gx, gy, gz


@njit(cache=True, inline="always")
def _shade(dens, x, y, z, i0, j0, k0, sr, sg, sb, lit, hv, vx, vy, vz):
    """Eq. 9 of the colour ``(sr, sg, sb)`` at ``(x, y, z)`` of cell ``(i0, j0, k0)`` with the
    interpolated central-difference gradient: from the stored differences ``gvol`` when it
    is a real gradient volume, else evaluated from ``dens`` (the cell's 4x4x4 neighbourhood).
    ``lit`` packs ``(hx, hy, hz, ambient, kd, ks, ns, int_ns, g2_min, light_dirs, light_cols,
    gvol)`` (scalars float32); ``hv`` are the ray's half vectors, ``(vx, vy, vz)`` its view
    vector."""
    hx, hy, hz, amb, kd, ks, ns, ins, g2_min, light_dirs, light_cols, gvol = lit
    fx = np.float32(x - i0)
    fy = np.float32(y - j0)
    fz = np.float32(z - k0)
    if gvol.shape[0] > 1:
        gx, gy, gz = _interpolated_gradient(gvol, i0, j0, k0, fx, fy, fz)
    else:
        gx, gy, gz = sampling.central_gradient(dens, i0, j0, k0, fx, fy, fz, hx, hy, hz)
    return shading.phong(sr, sg, sb, gx, gy, gz, g2_min, vx, vy, vz, amb, kd, ks, ns, ins,
                         light_dirs, hv, light_cols)


@njit(cache=True, error_model="numpy")
def render_band(q, grid, rays, march, tf, lighting, skipping, aa, image, counters):
    """Band ``q`` of :func:`render_view`: image rows ``q * band .. q * band + band - 1``.

    The marching loop is compiled as this plain function (``error_model="numpy"``, as a
    parallel loop's body would be), called once per band from :func:`render_view`'s parallel
    loop, so that numba's parallel passes see only the call.
    """
    dens, hx, hy, hz = grid
    ucols, vrows, cam, half, persp, scale, offset, jitter, short = rays
    ds, alpha_exp, termination, refine, refine_threshold = march
    lut, lut_lo, lut_scale = tf
    (shaded, ka, kd, ks, ns, ambient, int_ns, light_dirs, light_dirs64, light_cols,
     gtol2, gvol) = lighting
    skip, dist, block, cells, bounded, band, rect, trange, start, members = skipping
    nsub, threshold, neighbours, src, flags = aa
    nz, ny, nx = dens.shape
    f0 = np.float32(0.0)
    f1 = np.float32(1.0)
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
    ins = int_ns
    fia = np.float32(ambient)
    fg2 = np.float32(gtol2)
    amb = fka * fia
    nlights = light_dirs.shape[0]
    lit = (np.float32(hx), np.float32(hy), np.float32(hz), amb, fkd, fks, fns, ins, fg2,
           light_dirs, light_cols, gvol)
    nbz, nby, nbx = dist.shape[0], dist.shape[1], dist.shape[2]
    shift = 0
    while (1 << shift) < block:
        shift += 1
    ids = 1.0 / ds
    height = vrows.shape[0]
    width = ucols.shape[0]
    nsr = max(nsub, 1)  # sub-rays per pixel along each axis
    fnorm = np.float32(1.0 / (nsr * nsr))
    thr = np.float32(threshold)
    sub_u = np.zeros(nsr * nsr)  # NDC offsets of the sub-pixel centres (0 for one ray)
    sub_v = np.zeros(nsr * nsr)
    if nsub > 0:
        for s in range(nsr * nsr):
            sub_u[s] = (2 * (s % nsr) + 1 - nsr) / (nsr * short)
            sub_v[s] = (2 * (s // nsr) + 1 - nsr) / (nsr * short)
    r_a = q * band
    r_b = min(r_a + band, height)
    if nsub > 0:  # sub-ray pass: flag the band's pixels first; nothing to do if none
        n_flagged = flag_edges(src, r_a, r_b, thr, neighbours, flags)
        if n_flagged == 0:
            return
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
            bounds.pixel_depth_bounds(q, band, flags, rect, trange, start, members, tmin, tmax)
        else:
            bounds.band_depth_bounds(q, band, width, rect, trange, start, members, tmin, tmax)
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
                ox, oy, oz, d0, d1, d2 = geometry.pixel_ray(
                    ucols[col] + sub_u[s], vrows[row] - sub_v[s], cam, half, persp, scale,
                    offset)
                dx = d0 * scale[0]
                dy = d1 * scale[1]
                dz = d2 * scale[2]
                cr = f0
                cg = f0
                cb = f0
                ca = f0
                t0, t1 = geometry.ray_box(ox, oy, oz, dx, dy, dz, nx, ny, nz)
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
                            shading.half_vectors(light_dirs64, d0, d1, d2, hv)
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
                            i0 = sampling.cell_of(x, nx)
                            j0 = sampling.cell_of(y, ny)
                            k0 = sampling.cell_of(z, nz)
                            if skip and not occupancy.cell_is_occupied(cells, i0, j0, k0):
                                n_cskip += 1
                            else:
                                a, sr, sg, sb = _classify(dens, x, y, z, i0, j0, k0, lut,
                                                          flo, fscale)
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
                                pr_, pg_, pb_ = _shade(dens, px, py, pz, pi, pj, pk, pr_,
                                                       pg_, pb_, lit, hv, vx, vy, vz)
                            pa_ = transfer.correct_opacity(pa, fexp * wt)
                            cr, cg, cb, ca = compositing.over_front_to_back(
                                cr, cg, cb, ca, pr_, pg_, pb_, pa_)
                            if compositing.terminated(ca, fterm):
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
                                i1 = sampling.cell_of(xs, nx)
                                j1 = sampling.cell_of(ys, ny)
                                k1 = sampling.cell_of(zs, nz)
                                a1, r1, g1, b1 = _classify(dens, xs, ys, zs, i1, j1, k1, lut,
                                                           flo, fscale)
                                n_samples += 1
                                n_refined += 1
                                if a1 > f0:
                                    n_visible += 1
                                    if shaded:
                                        n_shaded += 1
                                        r1, g1, b1 = _shade(dens, xs, ys, zs, i1, j1, k1, r1,
                                                            g1, b1, lit, hv, vx, vy, vz)
                                    a1 = transfer.correct_opacity(a1, fe)
                                    cr, cg, cb, ca = compositing.over_front_to_back(
                                        cr, cg, cb, ca, r1, g1, b1, a1)
                                    if compositing.terminated(ca, fterm):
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
                                    sr, sg, sb = _shade(dens, x, y, z, i0, j0, k0, sr, sg,
                                                        sb, lit, hv, vx, vy, vz)
                                cr, cg, cb, _ = compositing.over_front_to_back(
                                    cr, cg, cb, ca, sr, sg, sb, f1)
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


@njit(cache=True, parallel=True)
def render_view(grid, rays, march, tf, lighting, skipping, aa, image, counters, next_band,
                workers):
    """Raycast every pixel of one view: post-classified, trilinear, Phong, front to back.

    The rays are those of :meth:`vrbench.camera.Camera.pixel_rays`, generated here with the
    same floating-point operations (:func:`vrbench.kernels.geometry.pixel_ray`); ``t`` is in
    world units. The inputs are the named tuples of this module: ``grid`` (:class:`Grid`),
    ``rays`` (:class:`Rays`), ``march`` (:class:`Marching`), ``tf``
    (:class:`Classification`), ``lighting`` (:class:`Lighting`), ``skipping``
    (:class:`Skipping`) and ``aa`` (:class:`Antialiasing`).

    - Ramp refinement: where the table's opacity at consecutive lattice points ``k - 1``,
      ``k`` differs by ``jump > refine_threshold`` (a skipped point, and the point after the
      march, count as 0), the interval is cut into ``m = min(refine, ceil(jump /
      refine_threshold))`` sub-steps: the ``m - 1`` points between them inside the box are
      composited first and every sample of the interval uses the exponent
      ``alpha_exp / m``.
    - Skipping (``skip`` 1): from a sample in an empty block the ray leaps to the block's exit
      and at least ``block * (dist - 1)`` cells (L-infinity) further; a sample in an
      unoccupied cell is not reconstructed. With ``bounded`` 1 a ray marches only over
      ``[tmin, tmax]`` of its pixel, computed per band of ``band`` rows from the projected
      boxes. The bands are the parallel work items, claimed one at a time by the threads
      (:mod:`vrbench.kernels.scheduling`: a thread whose core is busy delays only the band it
      is on).
    - Anti-aliasing pass (``aa.nsub`` > 0): flagged pixels get the mean of ``nsub`` x ``nsub``
      rays at the centres of their sub-pixels (NDC offsets ``(2 i + 1 - nsub) / (nsub *
      short)``), each with the pixel's jitter; other pixels are not written, and the depth
      bounds must cover a pixel's whole footprint. Counters count sub-rays.

    ``image`` float32 (H, W, 4) receives premultiplied RGBA (in the anti-aliasing pass: a copy
    of ``src``, updated); ``counters`` int64 (H, N_COUNTERS) the per-row work counters (the
    ``C_*`` constants). ``next_band`` int64 (1,) is the threads' shared band counter: pass
    zeros (a new array per call); ``workers`` the number of threads to use
    (``numba.get_num_threads()``, passed in: calling it here would keep numba from caching the
    kernel).
    """
    nband = (rays.vrows.shape[0] + skipping.band - 1) // skipping.band
    for _ in prange(max(min(workers, nband), 1)):  # one iteration per thread
        while True:  # claim bands until none is left (a short loop: cheap to compile)
            q = scheduling.claim(next_band, nband)
            if q < 0:
                break
            render_band(q, grid, rays, march, tf, lighting, skipping, aa, image, counters)
