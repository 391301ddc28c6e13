"""numba kernels of the ``reference`` renderer (float64 throughout; imported lazily).

Field modes: :data:`MODE_GRID` (trilinear values, interpolated central-difference gradients),
:data:`MODE_MARSCHNER_LOBB` and :data:`MODE_SPHERE_SHELL` (the continuous procedural fields of
:mod:`vrbench.datasets.procedural` and their analytic gradients, in unit coordinates
``q = p / half_extent``).
"""

from __future__ import annotations

import math

from numba import njit, prange

from vrbench_renderers._common_kernels import ray_box

MODE_GRID, MODE_MARSCHNER_LOBB, MODE_SPHERE_SHELL = 0, 1, 2


@njit(cache=True)
def interp_pl(xs, ys, col, v):
    """Piecewise-linear ``ys[:, col]`` over ``xs`` at ``v``, constant beyond the ends."""
    n = xs.shape[0]
    if v <= xs[0]:
        return ys[0, col]
    if v >= xs[n - 1]:
        return ys[n - 1, col]
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xs[mid] <= v:
            lo = mid
        else:
            hi = mid
    f = (v - xs[lo]) / (xs[hi] - xs[lo])
    return ys[lo, col] + f * (ys[hi, col] - ys[lo, col])


@njit(cache=True)
def sample_field(mode, data, grad, shaded, x, y, z, fparams, hx, hy, hz, vscale, sx, sy, sz):
    """Value and world-frame gradient at index coordinates ``(x, y, z)``."""
    if mode == MODE_GRID:
        nz, ny, nx = data.shape
        i0 = min(max(int(x), 0), nx - 2)
        j0 = min(max(int(y), 0), ny - 2)
        k0 = min(max(int(z), 0), nz - 2)
        fx = x - i0
        fy = y - j0
        fz = z - k0
        v = 0.0
        gx = 0.0
        gy = 0.0
        gz = 0.0
        for dk in range(2):
            wz = fz if dk else 1.0 - fz
            for dj in range(2):
                wy = fy if dj else 1.0 - fy
                for di in range(2):
                    w = (fx if di else 1.0 - fx) * wy * wz
                    v += w * data[k0 + dk, j0 + dj, i0 + di]
                    if shaded:
                        gx += w * grad[k0 + dk, j0 + dj, i0 + di, 0]
                        gy += w * grad[k0 + dk, j0 + dj, i0 + di, 1]
                        gz += w * grad[k0 + dk, j0 + dj, i0 + di, 2]
        return v, gx, gy, gz
    # unit coordinates of the analytic field: world p = (index - (n-1)/2) * spacing
    nz, ny, nx = data.shape
    qx = (x - 0.5 * (nx - 1)) * sx / hx
    qy = (y - 0.5 * (ny - 1)) * sy / hy
    qz = (z - 0.5 * (nz - 1)) * sz / hz
    if mode == MODE_MARSCHNER_LOBB:
        fm = fparams[0]
        al = fparams[1]
        norm = 1.0 / (2.0 * (1.0 + al))
        r = math.sqrt(qx * qx + qy * qy)
        c = math.cos(math.pi * r / 2.0)
        v = (1.0 - math.sin(math.pi * qz / 2.0) + al * (1.0 + math.cos(2.0 * math.pi * fm * c)))
        v *= norm
        dqx = 0.0
        dqy = 0.0
        dqz = 0.0
        if shaded:
            # d/dr al*cos(2 pi fm cos(pi r/2)) = al 2 pi fm sin(2 pi fm c) sin(pi r/2) pi/2
            if r > 1e-150:
                s_over_r = math.sin(math.pi * r / 2.0) / r
            else:
                s_over_r = math.pi / 2.0
            dr_over_r = al * 2.0 * math.pi * fm * math.sin(2.0 * math.pi * fm * c) \
                * s_over_r * (math.pi / 2.0)
            dqx = norm * dr_over_r * qx
            dqy = norm * dr_over_r * qy
            dqz = -norm * (math.pi / 2.0) * math.cos(math.pi * qz / 2.0)
    else:  # MODE_SPHERE_SHELL
        radius = fparams[0]
        thick = fparams[1]
        rq = math.sqrt(qx * qx + qy * qy + qz * qz)
        e = (rq - radius) / thick
        v = math.exp(-e * e)
        dqx = 0.0
        dqy = 0.0
        dqz = 0.0
        if shaded and rq > 1e-150:
            dv = v * (-2.0 * e / thick) / rq
            dqx = dv * qx
            dqy = dv * qy
            dqz = dv * qz
    return vscale * v, vscale * dqx / hx, vscale * dqy / hy, vscale * dqz / hz


@njit(cache=True, parallel=True)
def render_rays(mode, data, grad, shaded, fparams, hx, hy, hz, vscale, sx, sy, sz,
                po, pd, ds, op_x, op_a, col_x, col_rgb, unit_distance, termination,
                empty, brick, skip, ka, kd, ks, ns, ambient, light_dirs, light_cols, gtol,
                order, out, counters):
    """Integrate every ray with midpoint quadrature over segments of length ``ds``.

    Segments start at the ray's entry into the voxel-centre box; the last one ends at the exit
    (its opacity is corrected for its true length). ``po``/``pd`` are index-space origins and
    directions with ``t`` in world units; ``out`` receives premultiplied RGBA per ray and
    ``counters`` the number of samples taken per ray.
    """
    nz, ny, nx = data.shape
    nbz, nby, nbx = empty.shape[0], empty.shape[1], empty.shape[2]
    nlights = light_dirs.shape[0]
    # world length of a unit index step along each axis: |d_world| = 1, d_index = d_world/s
    for r in prange(order.shape[0]):
        p = order[r]
        ox = po[p, 0]
        oy = po[p, 1]
        oz = po[p, 2]
        dx = pd[p, 0]
        dy = pd[p, 1]
        dz = pd[p, 2]
        # unit world direction towards the eye
        vx = -dx * sx
        vy = -dy * sy
        vz = -dz * sz
        cr = 0.0
        cg = 0.0
        cb = 0.0
        ca = 0.0
        n_samples = 0
        t0, t1 = ray_box(ox, oy, oz, dx, dy, dz, nx, ny, nz)
        if t1 > t0:
            nseg = int(math.ceil((t1 - t0) / ds))
            k = 0
            while k < nseg:
                ta = t0 + k * ds
                tb = min(ta + ds, t1)
                tm = 0.5 * (ta + tb)
                x = ox + tm * dx
                y = oy + tm * dy
                z = oz + tm * dz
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
                        # first segment whose midpoint may lie past the brick (conservative)
                        kn = int(math.ceil((te - t0) / ds - 0.5 - 1e-6))
                        k = max(k + 1, kn)
                        continue
                v, gx, gy, gz = sample_field(mode, data, grad, shaded, x, y, z, fparams,
                                             hx, hy, hz, vscale, sx, sy, sz)
                n_samples += 1
                a = interp_pl(op_x, op_a, 0, v)
                if a > 0.0:
                    a = 1.0 - (1.0 - a) ** ((tb - ta) / unit_distance)
                    sr = interp_pl(col_x, col_rgb, 0, v)
                    sg = interp_pl(col_x, col_rgb, 1, v)
                    sb = interp_pl(col_x, col_rgb, 2, v)
                    if shaded:
                        g = math.sqrt(gx * gx + gy * gy + gz * gz)
                        amb = ka * ambient
                        if g <= gtol:
                            sr *= amb
                            sg *= amb
                            sb *= amb
                        else:
                            nxn = gx / g
                            nyn = gy / g
                            nzn = gz / g
                            if nxn * vx + nyn * vy + nzn * vz < 0.0:
                                nxn = -nxn
                                nyn = -nyn
                                nzn = -nzn
                            dr = amb
                            dg = amb
                            db = amb
                            pr = 0.0
                            pg = 0.0
                            pb = 0.0
                            for li in range(nlights):
                                lx = light_dirs[li, 0]
                                ly = light_dirs[li, 1]
                                lz = light_dirs[li, 2]
                                ndl = max(nxn * lx + nyn * ly + nzn * lz, 0.0)
                                hxv = lx + vx
                                hyv = ly + vy
                                hzv = lz + vz
                                hn = math.sqrt(hxv * hxv + hyv * hyv + hzv * hzv)
                                ndh = 0.0
                                if hn > 0.0:
                                    ndh = max((nxn * hxv + nyn * hyv + nzn * hzv) / hn, 0.0)
                                spec = ks * ndh ** ns if ndh > 0.0 else 0.0
                                dr += kd * ndl * light_cols[li, 0]
                                dg += kd * ndl * light_cols[li, 1]
                                db += kd * ndl * light_cols[li, 2]
                                pr += spec * light_cols[li, 0]
                                pg += spec * light_cols[li, 1]
                                pb += spec * light_cols[li, 2]
                            sr = sr * dr + pr
                            sg = sg * dg + pg
                            sb = sb * db + pb
                    w = (1.0 - ca) * a
                    cr += w * sr
                    cg += w * sg
                    cb += w * sb
                    ca += w
                    if ca >= termination:
                        break
                k += 1
        out[p, 0] = cr
        out[p, 1] = cg
        out[p, 2] = cb
        out[p, 3] = ca
        counters[p] = n_samples
