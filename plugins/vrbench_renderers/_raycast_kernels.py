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
C_SAMPLES, C_VISIBLE, C_TERMINATED, C_BRICKS_SKIPPED, C_RAYS_HIT = 0, 1, 2, 3, 4
N_COUNTERS = 5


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
def render_rays(dens, vol4, shaded, nx, ny, nz, po, pd, view, jitter, ds,
                lut, lut_lo, lut_scale, alpha_exp, termination,
                empty, brick, skip,
                ka, kd, ks, ns, ambient, light_dirs, light_cols, halfvec, gtol2,
                row_order, width, image, counters):
    """Raycast every pixel: post-classified, trilinear, Phong, front to back.

    Parameters (all plain arrays and scalars)
    ----------
    dens : float32 (nz, ny, nx)
        Values (read when ``shaded`` is 0).
    vol4 : float32 (nz, ny, nx, 4)
        Value and world-unit gradient packed (read when ``shaded`` is 1).
    po, pd : float64 (N, 3)
        Ray origins and directions in index space; ``t`` is in world units.
    view : float32 (N, 3)
        Unit vector towards the eye per ray (world frame).
    jitter : float64 (N,)
        Lattice offset in units of ``ds`` per ray (0 without jitter).
    lut : float32 (M, 4)
        Transfer function table (colour not opacity-weighted), looked up at
        ``(v - lut_lo) * lut_scale`` with linear interpolation.
    alpha_exp : float
        ``ds / unit_distance`` of opacity correction.
    empty : uint8 (nbz, nby, nbx)
        Empty-brick flags; used when ``skip`` is 1.
    light_dirs, light_cols : float32 (L, 3)
        World directions towards the lights and ``colour * intensity``.
    halfvec : float32 (N, L, 3)
        Phong half vectors per ray and light.
    image : float32 (H, W, 4)
        Output, premultiplied RGBA.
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
    correct = alpha_exp != 1.0
    fterm = np.float32(termination)
    fka = np.float32(ka)
    fkd = np.float32(kd)
    fks = np.float32(ks)
    fns = np.float32(ns)
    fia = np.float32(ambient)
    fg2 = np.float32(gtol2)
    nlights = light_dirs.shape[0]
    nbz, nby, nbx = empty.shape[0], empty.shape[1], empty.shape[2]
    height = row_order.shape[0]
    for r in prange(height):
        row = row_order[r]
        n_samples = 0
        n_visible = 0
        n_term = 0
        n_skip = 0
        n_hit = 0
        for col in range(width):
            p = row * width + col
            ox = po[p, 0]
            oy = po[p, 1]
            oz = po[p, 2]
            dx = pd[p, 0]
            dy = pd[p, 1]
            dz = pd[p, 2]
            cr = f0
            cg = f0
            cb = f0
            ca = f0
            t0, t1 = ray_box(ox, oy, oz, dx, dy, dz, nx, ny, nz)
            if t0 <= t1:
                n_hit += 1
                jit = jitter[p]
                k = int(math.ceil(t0 / ds - jit))
                kend = int(math.floor(t1 / ds - jit))
                vx = view[p, 0]
                vy = view[p, 1]
                vz = view[p, 2]
                while k <= kend:
                    t = (k + jit) * ds
                    x = ox + t * dx
                    y = oy + t * dy
                    z = oz + t * dz
                    if skip:
                        bx = min(max(int(x) // brick, 0), nbx - 1)
                        by = min(max(int(y) // brick, 0), nby - 1)
                        bz = min(max(int(z) // brick, 0), nbz - 1)
                        if empty[bz, by, bx]:
                            te = math.inf
                            if dx > 0.0:
                                te = min(te, ((bx + 1) * brick - ox) / dx)
                            elif dx < 0.0:
                                te = min(te, (bx * brick - ox) / dx)
                            if dy > 0.0:
                                te = min(te, ((by + 1) * brick - oy) / dy)
                            elif dy < 0.0:
                                te = min(te, (by * brick - oy) / dy)
                            if dz > 0.0:
                                te = min(te, ((bz + 1) * brick - oz) / dz)
                            elif dz < 0.0:
                                te = min(te, (bz * brick - oz) / dz)
                            # first lattice point at or (by a hair) before the brick's exit;
                            # one still inside is simply tested again, so nothing is missed
                            kn = int(math.ceil(te / ds - jit - 1e-4))
                            k = max(k + 1, kn)
                            n_skip += 1
                            continue
                    i0 = min(max(int(x), 0), nx - 2)
                    j0 = min(max(int(y), 0), ny - 2)
                    k0 = min(max(int(z), 0), nz - 2)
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
                    w000 = gx_ * w00
                    w100 = fx * w00
                    w010 = gx_ * w10
                    w110 = fx * w10
                    w001 = gx_ * w01
                    w101 = fx * w01
                    w011 = gx_ * w11
                    w111 = fx * w11
                    if shaded:
                        v = (w000 * vol4[k0, j0, i0, 0] + w100 * vol4[k0, j0, i0 + 1, 0]
                             + w010 * vol4[k0, j0 + 1, i0, 0] + w110 * vol4[k0, j0 + 1, i0 + 1, 0]
                             + w001 * vol4[k0 + 1, j0, i0, 0] + w101 * vol4[k0 + 1, j0, i0 + 1, 0]
                             + w011 * vol4[k0 + 1, j0 + 1, i0, 0]
                             + w111 * vol4[k0 + 1, j0 + 1, i0 + 1, 0])
                    else:
                        v = (w000 * dens[k0, j0, i0] + w100 * dens[k0, j0, i0 + 1]
                             + w010 * dens[k0, j0 + 1, i0] + w110 * dens[k0, j0 + 1, i0 + 1]
                             + w001 * dens[k0 + 1, j0, i0] + w101 * dens[k0 + 1, j0, i0 + 1]
                             + w011 * dens[k0 + 1, j0 + 1, i0]
                             + w111 * dens[k0 + 1, j0 + 1, i0 + 1])
                    n_samples += 1
                    u = (v - flo) * fscale
                    if u < f0:
                        u = f0
                    if u > ulut_max:
                        u = ulut_max
                    li = min(int(u), nlut - 2)
                    lf = u - np.float32(li)
                    a0 = lut[li, 3]
                    a = a0 + lf * (lut[li + 1, 3] - a0)
                    if a > f0:
                        n_visible += 1
                        if correct:
                            a = f1 - (f1 - a) ** fexp
                        r0 = lut[li, 0]
                        g0 = lut[li, 1]
                        b0 = lut[li, 2]
                        sr = r0 + lf * (lut[li + 1, 0] - r0)
                        sg = g0 + lf * (lut[li + 1, 1] - g0)
                        sb = b0 + lf * (lut[li + 1, 2] - b0)
                        if shaded:
                            gx = (w000 * vol4[k0, j0, i0, 1] + w100 * vol4[k0, j0, i0 + 1, 1]
                                  + w010 * vol4[k0, j0 + 1, i0, 1]
                                  + w110 * vol4[k0, j0 + 1, i0 + 1, 1]
                                  + w001 * vol4[k0 + 1, j0, i0, 1]
                                  + w101 * vol4[k0 + 1, j0, i0 + 1, 1]
                                  + w011 * vol4[k0 + 1, j0 + 1, i0, 1]
                                  + w111 * vol4[k0 + 1, j0 + 1, i0 + 1, 1])
                            gy = (w000 * vol4[k0, j0, i0, 2] + w100 * vol4[k0, j0, i0 + 1, 2]
                                  + w010 * vol4[k0, j0 + 1, i0, 2]
                                  + w110 * vol4[k0, j0 + 1, i0 + 1, 2]
                                  + w001 * vol4[k0 + 1, j0, i0, 2]
                                  + w101 * vol4[k0 + 1, j0, i0 + 1, 2]
                                  + w011 * vol4[k0 + 1, j0 + 1, i0, 2]
                                  + w111 * vol4[k0 + 1, j0 + 1, i0 + 1, 2])
                            gz = (w000 * vol4[k0, j0, i0, 3] + w100 * vol4[k0, j0, i0 + 1, 3]
                                  + w010 * vol4[k0, j0 + 1, i0, 3]
                                  + w110 * vol4[k0, j0 + 1, i0 + 1, 3]
                                  + w001 * vol4[k0 + 1, j0, i0, 3]
                                  + w101 * vol4[k0 + 1, j0, i0 + 1, 3]
                                  + w011 * vol4[k0 + 1, j0 + 1, i0, 3]
                                  + w111 * vol4[k0 + 1, j0 + 1, i0 + 1, 3])
                            g2 = gx * gx + gy * gy + gz * gz
                            amb = fka * fia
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
                                    ndl = (nxn * light_dirs[li_, 0] + nyn * light_dirs[li_, 1]
                                           + nzn * light_dirs[li_, 2])
                                    if ndl > f0:
                                        dr += fkd * ndl * light_cols[li_, 0]
                                        dg += fkd * ndl * light_cols[li_, 1]
                                        db += fkd * ndl * light_cols[li_, 2]
                                    ndh = (nxn * halfvec[p, li_, 0] + nyn * halfvec[p, li_, 1]
                                           + nzn * halfvec[p, li_, 2])
                                    if ndh > f0 and fks > f0:
                                        s = fks * ndh ** fns
                                        pr += s * light_cols[li_, 0]
                                        pg += s * light_cols[li_, 1]
                                        pb += s * light_cols[li_, 2]
                                sr = sr * dr + pr
                                sg = sg * dg + pg
                                sb = sb * db + pb
                        w = (f1 - ca) * a
                        cr += w * sr
                        cg += w * sg
                        cb += w * sb
                        ca += w
                        if ca >= fterm:
                            n_term += 1
                            break
                    k += 1
            image[row, col, 0] = cr
            image[row, col, 1] = cg
            image[row, col, 2] = cb
            image[row, col, 3] = ca
        counters[row, C_SAMPLES] = n_samples
        counters[row, C_VISIBLE] = n_visible
        counters[row, C_TERMINATED] = n_term
        counters[row, C_BRICKS_SKIPPED] = n_skip
        counters[row, C_RAYS_HIT] = n_hit
