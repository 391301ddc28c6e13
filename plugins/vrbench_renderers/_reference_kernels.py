"""numba kernels of the ``reference`` renderer (float64 throughout; imported lazily).

Built on :mod:`vrbench.kernels` (trilinear values and central-difference gradients, exact
piecewise-linear transfer functions, Phong, front-to-back compositing); this module holds the
reference's own parts: the analytic fields, the DDA over occupied bricks and the adaptive
quadrature of :func:`render_rays`.

Field modes: :data:`MODE_GRID` (trilinear values, interpolated central-difference gradients),
:data:`MODE_MARSCHNER_LOBB` and :data:`MODE_SPHERE_SHELL` (the continuous procedural fields of
:mod:`vrbench.datasets.procedural` and their analytic gradients, in unit coordinates
``q = p / half_extent``).

Gradients (the ``shaded`` argument): :data:`GRADIENT_NONE` (unshaded), :data:`GRADIENT_FIELD`
(the field's own: central differences in grid mode, analytic in the analytic modes) or
:data:`GRADIENT_GRID` (central differences of the grid ``data`` in every mode: an analytic
field's values with the gradients the renderers under test compute).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from vrbench.kernels import compositing, geometry, sampling, shading, transfer

MODE_GRID, MODE_MARSCHNER_LOBB, MODE_SPHERE_SHELL = 0, 1, 2
GRADIENT_NONE, GRADIENT_FIELD, GRADIENT_GRID = 0, 1, 2


@njit(cache=True)
def sample_field(mode, data, shaded, x, y, z, fparams, hx, hy, hz, vscale, sx, sy, sz):
    """Value and world-frame gradient at index coordinates ``(x, y, z)``.

    :data:`MODE_GRID`: trilinear value of ``data`` (float64) and the interpolated
    central-difference gradient (spacing ``sx, sy, sz``); else the analytic field in unit
    coordinates (half extents ``hx, hy, hz``, values times ``vscale``). The gradient is 0
    unless ``shaded``; ``shaded == GRADIENT_GRID`` takes it from the grid (float64 ``data``)
    in every mode.
    """
    if mode == MODE_GRID:
        nz, ny, nx = data.shape
        i0 = sampling.cell_of(x, nx)
        j0 = sampling.cell_of(y, ny)
        k0 = sampling.cell_of(z, nz)
        fx = x - i0
        fy = y - j0
        fz = z - k0
        v = sampling.trilinear(data, i0, j0, k0, fx, fy, fz)
        if not shaded:
            return v, 0.0, 0.0, 0.0
        gx, gy, gz = sampling.central_gradient(data, i0, j0, k0, fx, fy, fz, sx, sy, sz)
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
    if shaded == GRADIENT_GRID:
        i0 = sampling.cell_of(x, nx)
        j0 = sampling.cell_of(y, ny)
        k0 = sampling.cell_of(z, nz)
        gx, gy, gz = sampling.central_gradient(data, i0, j0, k0, x - i0, y - j0, z - k0,
                                               sx, sy, sz)
        return vscale * v, gx, gy, gz
    return vscale * v, vscale * dqx / hx, vscale * dqy / hy, vscale * dqz / hz


@njit(cache=True)
def occupied_run(ox, oy, oz, dx, dy, dz, t, tend, occ, brick):
    """First maximal run ``[s, e]`` of occupied bricks the ray meets in ``[t, tend]``.

    3D DDA (Amanatides-Woo) over the brick grid ``occ`` (``brick`` cells per brick, index
    space). Returns ``(inf, inf)`` when no occupied brick is met. The run is widened by a tiny
    margin so that rounding at brick faces can never skip occupied space.
    """
    nbz, nby, nbx = occ.shape
    if not t <= tend:
        return math.inf, math.inf
    x = ox + t * dx
    y = oy + t * dy
    z = oz + t * dz
    bx = min(max(int(math.floor(x / brick)), 0), nbx - 1)
    by = min(max(int(math.floor(y / brick)), 0), nby - 1)
    bz = min(max(int(math.floor(z / brick)), 0), nbz - 1)
    stx = 0
    sty = 0
    stz = 0
    nxt = math.inf
    nyt = math.inf
    nzt = math.inf
    dlx = math.inf
    dly = math.inf
    dlz = math.inf
    if dx > 0.0:
        stx = 1
        nxt = ((bx + 1) * brick - ox) / dx
        dlx = brick / dx
    elif dx < 0.0:
        stx = -1
        nxt = (bx * brick - ox) / dx
        dlx = -brick / dx
    if dy > 0.0:
        sty = 1
        nyt = ((by + 1) * brick - oy) / dy
        dly = brick / dy
    elif dy < 0.0:
        sty = -1
        nyt = (by * brick - oy) / dy
        dly = -brick / dy
    if dz > 0.0:
        stz = 1
        nzt = ((bz + 1) * brick - oz) / dz
        dlz = brick / dz
    elif dz < 0.0:
        stz = -1
        nzt = (bz * brick - oz) / dz
        dlz = -brick / dz
    eps = 1e-7 * (1.0 + abs(t) + abs(tend))
    tcur = t
    s = math.inf
    inrun = False
    while tcur <= tend:
        if occ[bz, by, bx]:
            if not inrun:
                s = tcur
                inrun = True
        elif inrun:
            return s - eps, tcur + eps
        # advance to the next brick
        if nxt <= nyt and nxt <= nzt:
            tcur = nxt
            bx += stx
            nxt += dlx
            if bx < 0 or bx >= nbx:
                break
        elif nyt <= nzt:
            tcur = nyt
            by += sty
            nyt += dly
            if by < 0 or by >= nby:
                break
        else:
            tcur = nzt
            bz += stz
            nzt += dlz
            if bz < 0 or bz >= nbz:
                break
    if inrun:
        return s - eps, tend + eps
    return math.inf, math.inf


@njit(cache=True, error_model="numpy")
def _integrate_ray(p, mode, data, shaded, fparams, hx, hy, hz, vscale, sx, sy, sz, po, pd, tlo,
                   thi, ds, max_depth, alpha_tol, op_x, op_a, col_x, col_rgb,
                   unit_distance, termination, occ, brick, skip, ka, kd, ks,
                   ns, ambient, light_dirs, light_cols, gtol, out, counters):
    """Integrate ray ``p`` of :func:`render_rays` into ``out[p]`` and ``counters[p]``."""
    nz, ny, nx = data.shape
    ox = po[p, 0]
    oy = po[p, 1]
    oz = po[p, 2]
    dx = pd[p, 0]
    dy = pd[p, 1]
    dz = pd[p, 2]
    vx = -dx * sx
    vy = -dy * sy
    vz = -dz * sz
    cr = 0.0
    cg = 0.0
    cb = 0.0
    ca = 0.0
    n_samples = 0
    # explicit stack of pieces (a, b, f(a), f(b), depth), the front piece on top
    sa = np.empty(max_depth + 2)
    sb_ = np.empty(max_depth + 2)
    sfa = np.empty(max_depth + 2)
    sfb = np.empty(max_depth + 2)
    sd = np.empty(max_depth + 2, dtype=np.int64)
    hv = np.empty((light_dirs.shape[0], 3))
    if shaded:
        shading.half_vectors(light_dirs, dx * sx, dy * sy, dz * sz, hv)
    tb0, tb1 = geometry.ray_box(ox, oy, oz, dx, dy, dz, nx, ny, nz)
    ta_ = max(tb0, tlo[p])
    te_ = min(tb1, thi[p])
    done = not (tb1 > tb0 and te_ >= ta_)
    nseg = int(math.ceil((tb1 - tb0) / ds)) if not done else 0
    k = 0
    tcur = ta_
    t_prev = math.nan
    f_prev = 0.0
    while not done:
        if skip:
            rs, re = occupied_run(ox, oy, oz, dx, dy, dz, tcur, te_, occ, brick)
            if rs == math.inf:
                break
        else:
            rs = tcur
            re = te_
        k = max(k, int(math.floor((max(rs, tb0) - tb0) / ds)))
        while k < nseg:
            ta = tb0 + k * ds
            if ta > re:
                break
            tb = min(ta + ds, tb1)
            # field values at the segment ends (the start is shared with the previous one)
            if ta == t_prev:
                fa = f_prev
            else:
                fa = sample_field(mode, data, 0, ox + ta * dx, oy + ta * dy,
                                  oz + ta * dz, fparams, hx, hy, hz, vscale, sx, sy, sz)[0]
            fb = sample_field(mode, data, 0, ox + tb * dx, oy + tb * dy, oz + tb * dz,
                              fparams, hx, hy, hz, vscale, sx, sy, sz)[0]
            t_prev = tb
            f_prev = fb
            top = 0
            sa[0] = ta
            sb_[0] = tb
            sfa[0] = fa
            sfb[0] = fb
            sd[0] = 0
            while top >= 0:
                a = sa[top]
                b = sb_[top]
                fa_ = sfa[top]
                fb_ = sfb[top]
                d = sd[top]
                top -= 1
                m = 0.5 * (a + b)
                xm = ox + m * dx
                ym = oy + m * dy
                zm = oz + m * dz
                fm = sample_field(mode, data, 0, xm, ym, zm, fparams, hx, hy, hz,
                                  vscale, sx, sy, sz)[0]
                n_samples += 1
                am = transfer.piecewise_linear(op_x, op_a, 0, fm)
                if d < max_depth:
                    # the piece is halved while it would add much to the ray's opacity
                    # (an opaque region's colour is that at its front, not deeper) or
                    # the opacity varies over the values seen at its ends and midpoint
                    heavy = False
                    if am > 0.0:
                        heavy = (1.0 - ca) * transfer.correct_opacity(
                            am, (b - a) / unit_distance) > alpha_tol
                    amin, amax = transfer.piecewise_linear_range(
                        op_x, op_a, 0, min(fa_, fm, fb_), max(fa_, fm, fb_))
                    if heavy or amax - amin > alpha_tol:
                        top += 1
                        sa[top] = m
                        sb_[top] = b
                        sfa[top] = fm
                        sfb[top] = fb_
                        sd[top] = d + 1
                        top += 1
                        sa[top] = a
                        sb_[top] = m
                        sfa[top] = fa_
                        sfb[top] = fm
                        sd[top] = d + 1
                        continue
                if am > 0.0:
                    a_ = transfer.correct_opacity(am, (b - a) / unit_distance)
                    rr = transfer.piecewise_linear(col_x, col_rgb, 0, fm)
                    gg = transfer.piecewise_linear(col_x, col_rgb, 1, fm)
                    bb = transfer.piecewise_linear(col_x, col_rgb, 2, fm)
                    if shaded:
                        _, gx, gy, gz = sample_field(mode, data, shaded, xm, ym, zm,
                                                     fparams, hx, hy, hz, vscale,
                                                     sx, sy, sz)
                        rr, gg, bb = shading.phong(rr, gg, bb, gx, gy, gz, gtol * gtol,
                                                   vx, vy, vz, ka * ambient, kd, ks, ns, 0,
                                                   light_dirs, hv, light_cols)
                    cr, cg, cb, ca = compositing.over_front_to_back(cr, cg, cb, ca, rr, gg,
                                                                    bb, a_)
                    if compositing.terminated(ca, termination):
                        done = True
                        break
            k += 1
            if done:
                break
        if k >= nseg:
            break
        tcur = max(re, tb0 + k * ds)
        if tcur > te_:
            break
    out[p, 0] = cr
    out[p, 1] = cg
    out[p, 2] = cb
    out[p, 3] = ca
    counters[p] = n_samples


@njit(cache=True, parallel=True)
def render_rays(mode, data, shaded, fparams, hx, hy, hz, vscale, sx, sy, sz,
                po, pd, tlo, thi, ds, max_depth, alpha_tol, op_x, op_a, col_x, col_rgb,
                unit_distance, termination, occ, brick, skip, ka, kd, ks, ns, ambient,
                light_dirs, light_cols, gtol, order, out, counters):
    """Integrate every ray: midpoint quadrature, adaptive in depth, exact empty-space skipping.

    Segments of length ``ds`` start at the ray's entry into the voxel-centre box (the last one
    ends at the exit). A piece (first the segment) is halved, recursively, at most
    ``max_depth`` times, while it would add more than ``alpha_tol`` to the ray's opacity or
    the transfer-function opacity varies by more than ``alpha_tol`` over the range of the
    field values at its ends and midpoint (a ramp crossed between samples). Every accepted
    piece is represented by its
    midpoint, with its opacity corrected for its length.

    Only segments meeting an occupied brick of ``occ`` (when ``skip``) and the per-ray
    parameter range ``[tlo, thi]`` (depth bounds from occupied bricks) are integrated;
    everything else has exactly zero opacity, so the image does not depend on either.
    ``po``/``pd`` are index-space origins and directions with ``t`` in world units; ``data``
    is float64 (grid mode); ``ns`` is taken with ``pow`` (no repeated squaring: float64
    throughout); ``out`` receives premultiplied RGBA per ray and ``counters`` the samples
    taken per ray.
    """
    for r in prange(order.shape[0]):  # the parallel loop only calls: cheap to compile
        _integrate_ray(order[r], mode, data, shaded, fparams, hx, hy, hz, vscale, sx, sy, sz, po,
                       pd, tlo, thi, ds, max_depth, alpha_tol, op_x, op_a, col_x, col_rgb,
                       unit_distance, termination, occ, brick, skip, ka, kd, ks, ns, ambient,
                       light_dirs, light_cols, gtol, out, counters)
