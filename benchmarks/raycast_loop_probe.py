"""Probe: what the simplest marching loops cost per sample on this machine (issue 18).

Not raycast: stripped-down orthographic loops over the same volumes, views (3 fixed views,
256²), table and cell bits as raycast, without empty-space skipping, refinement or shading,
each timed by the process's CPU time (minimum of 5 frames; run with ``NUMBA_NUM_THREADS=1``).
Variants: 0 trilinear + table + compositing + termination (issue 18's "naive" loop, float64
lattice positions); 1 = 0 + the cell-occupancy test; 2 = 0 with float32 incremental
positions; 3 = 0 without the compositing chain; 4 the trilinear value only; 5 nearest
sample + table + compositing; 6 positions and cell indices only; 7 = 0 marching two rays of a
row in lock-step; 8 = 0 with the trilinear sum and the lookup written out (no inlined calls).
Printed per variant and view: lattice points sampled, ms, ns per sample.

Usage::

    NUMBA_NUM_THREADS=1 python benchmarks/raycast_loop_probe.py shockwave 0,1,4,6,7,8
"""

import math
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _bench_support import default_data_dir, view_directions  # noqa: E402

from vrbench.camera import Camera, world_to_index_transform  # noqa: E402
from vrbench.classification import build_lookup_table  # noqa: E402
from vrbench.datasets import load_volume  # noqa: E402
from vrbench.kernels import compositing, geometry, occupancy, sampling, transfer  # noqa: E402
from vrbench.scenario import load_scenario  # noqa: E402


@njit(cache=False, inline="always")
def classify(dens, x, y, z, i0, j0, k0, lut, flo, fscale):
    v = sampling.trilinear(
        dens, i0, j0, k0, np.float32(x - i0), np.float32(y - j0), np.float32(z - k0)
    )
    return transfer.lookup(lut, v, flo, fscale)


@njit(cache=False)
def march(
    variant, dens, cells, lut, flo, fscale, ucols, vrows, cam, half, scale, offset, ds, image
):
    nz, ny, nx = dens.shape
    f0 = np.float32(0.0)
    f1 = np.float32(1.0)
    flo = np.float32(flo)
    fscale = np.float32(fscale)
    fterm = np.float32(0.98)
    ns = 0
    for row in range(vrows.shape[0]):
        for col in range(ucols.shape[0]):
            ox, oy, oz, d0, d1, d2 = geometry.pixel_ray(
                ucols[col], vrows[row], cam, half, 0, scale, offset
            )
            dx = d0 * scale[0]
            dy = d1 * scale[1]
            dz = d2 * scale[2]
            t0, t1 = geometry.ray_box(ox, oy, oz, dx, dy, dz, nx, ny, nz)
            cr = cg = cb = ca = f0
            if t0 <= t1:
                k = int(math.ceil(t0 / ds))
                kend = int(math.floor(t1 / ds))
                if variant == 0:
                    while k <= kend:
                        t = k * ds
                        x = ox + t * dx
                        y = oy + t * dy
                        z = oz + t * dz
                        i0 = sampling.cell_of(x, nx)
                        j0 = sampling.cell_of(y, ny)
                        k0 = sampling.cell_of(z, nz)
                        a, sr, sg, sb = classify(dens, x, y, z, i0, j0, k0, lut, flo, fscale)
                        ns += 1
                        cr, cg, cb, ca = compositing.over_front_to_back(
                            cr, cg, cb, ca, sr, sg, sb, a
                        )
                        if ca >= fterm:
                            break
                        k += 1
                elif variant == 1:  # + cell test
                    while k <= kend:
                        t = k * ds
                        x = ox + t * dx
                        y = oy + t * dy
                        z = oz + t * dz
                        i0 = sampling.cell_of(x, nx)
                        j0 = sampling.cell_of(y, ny)
                        k0 = sampling.cell_of(z, nz)
                        if occupancy.cell_is_occupied(cells, i0, j0, k0):
                            a, sr, sg, sb = classify(dens, x, y, z, i0, j0, k0, lut, flo, fscale)
                            ns += 1
                            cr, cg, cb, ca = compositing.over_front_to_back(
                                cr, cg, cb, ca, sr, sg, sb, a
                            )
                            if ca >= fterm:
                                break
                        k += 1
                elif variant == 2:  # float32 incremental positions
                    x = np.float32(ox + k * ds * dx)
                    y = np.float32(oy + k * ds * dy)
                    z = np.float32(oz + k * ds * dz)
                    fdx = np.float32(ds * dx)
                    fdy = np.float32(ds * dy)
                    fdz = np.float32(ds * dz)
                    while k <= kend:
                        i0 = sampling.cell_of(x, nx)
                        j0 = sampling.cell_of(y, ny)
                        k0 = sampling.cell_of(z, nz)
                        a, sr, sg, sb = classify(dens, x, y, z, i0, j0, k0, lut, flo, fscale)
                        ns += 1
                        cr, cg, cb, ca = compositing.over_front_to_back(
                            cr, cg, cb, ca, sr, sg, sb, a
                        )
                        if ca >= fterm:
                            break
                        x += fdx
                        y += fdy
                        z += fdz
                        k += 1
                elif variant == 3:  # no compositing chain, no termination
                    while k <= kend:
                        t = k * ds
                        x = ox + t * dx
                        y = oy + t * dy
                        z = oz + t * dz
                        i0 = sampling.cell_of(x, nx)
                        j0 = sampling.cell_of(y, ny)
                        k0 = sampling.cell_of(z, nz)
                        a, sr, sg, sb = classify(dens, x, y, z, i0, j0, k0, lut, flo, fscale)
                        ns += 1
                        cr += sr * a
                        cg += sg * a
                        cb += sb * a
                        ca += a
                        k += 1
                elif variant == 4:  # trilinear only
                    while k <= kend:
                        t = k * ds
                        x = ox + t * dx
                        y = oy + t * dy
                        z = oz + t * dz
                        i0 = sampling.cell_of(x, nx)
                        j0 = sampling.cell_of(y, ny)
                        k0 = sampling.cell_of(z, nz)
                        v = sampling.trilinear(
                            dens,
                            i0,
                            j0,
                            k0,
                            np.float32(x - i0),
                            np.float32(y - j0),
                            np.float32(z - k0),
                        )
                        ns += 1
                        ca += v
                        k += 1
                elif variant == 5:  # nearest + lut + compositing
                    while k <= kend:
                        t = k * ds
                        x = ox + t * dx
                        y = oy + t * dy
                        z = oz + t * dz
                        i0 = sampling.cell_of(x, nx)
                        j0 = sampling.cell_of(y, ny)
                        k0 = sampling.cell_of(z, nz)
                        v = dens[k0, j0, i0]
                        a, sr, sg, sb = transfer.lookup(lut, v, flo, fscale)
                        ns += 1
                        cr, cg, cb, ca = compositing.over_front_to_back(
                            cr, cg, cb, ca, sr, sg, sb, a
                        )
                        if ca >= fterm:
                            break
                        k += 1
                elif variant == 6:  # positions only
                    while k <= kend:
                        t = k * ds
                        x = ox + t * dx
                        y = oy + t * dy
                        z = oz + t * dz
                        i0 = sampling.cell_of(x, nx)
                        j0 = sampling.cell_of(y, ny)
                        k0 = sampling.cell_of(z, nz)
                        ns += 1
                        ca += np.float32(x - i0) + np.float32(y - j0) + np.float32(z - k0)
                        k += 1
                elif variant == 8:  # written out: no inlined calls
                    n = lut.shape[0]
                    umax = np.float32(n - 1)
                    while k <= kend:
                        t = k * ds
                        x = ox + t * dx
                        y = oy + t * dy
                        z = oz + t * dz
                        i0 = sampling.cell_of(x, nx)
                        j0 = sampling.cell_of(y, ny)
                        k0 = sampling.cell_of(z, nz)
                        fx = np.float32(x - i0)
                        fy = np.float32(y - j0)
                        fz = np.float32(z - k0)
                        gx = f1 - fx
                        gy = f1 - fy
                        gz = f1 - fz
                        w00 = gy * gz
                        w10 = fy * gz
                        w01 = gy * fz
                        w11 = fy * fz
                        v = (
                            gx * w00 * dens[k0, j0, i0]
                            + fx * w00 * dens[k0, j0, i0 + 1]
                            + gx * w10 * dens[k0, j0 + 1, i0]
                            + fx * w10 * dens[k0, j0 + 1, i0 + 1]
                            + gx * w01 * dens[k0 + 1, j0, i0]
                            + fx * w01 * dens[k0 + 1, j0, i0 + 1]
                            + gx * w11 * dens[k0 + 1, j0 + 1, i0]
                            + fx * w11 * dens[k0 + 1, j0 + 1, i0 + 1]
                        )
                        u = (v - flo) * fscale
                        if u < f0:
                            u = f0
                        if u > umax:
                            u = umax
                        li = min(int(u), n - 2)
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
                        ns += 1
                        cr, cg, cb, ca = compositing.over_front_to_back(
                            cr, cg, cb, ca, sr, sg, sb, a
                        )
                        if ca >= fterm:
                            break
                        k += 1
            image[row, col, 0] = cr
            image[row, col, 1] = cg
            image[row, col, 2] = cb
            image[row, col, 3] = ca
    return ns


@njit(cache=False)
def march2(dens, lut, flo, fscale, ucols, vrows, cam, half, scale, offset, ds, image):
    nz, ny, nx = dens.shape
    f0 = np.float32(0.0)
    flo = np.float32(flo)
    fscale = np.float32(fscale)
    fterm = np.float32(0.98)
    ns = 0
    for row in range(vrows.shape[0]):
        for c2 in range(ucols.shape[0] // 2):
            col = 2 * c2
            ox, oy, oz, d0, d1, d2 = geometry.pixel_ray(
                ucols[col], vrows[row], cam, half, 0, scale, offset
            )
            ox2, oy2, oz2, _, _, _ = geometry.pixel_ray(
                ucols[col + 1], vrows[row], cam, half, 0, scale, offset
            )
            dx = d0 * scale[0]
            dy = d1 * scale[1]
            dz = d2 * scale[2]
            t0, t1 = geometry.ray_box(ox, oy, oz, dx, dy, dz, nx, ny, nz)
            u0, u1 = geometry.ray_box(ox2, oy2, oz2, dx, dy, dz, nx, ny, nz)
            cr = cg = cb = ca = f0
            er = eg = eb = ea = f0
            k = int(math.ceil(t0 / ds))
            kend = int(math.floor(t1 / ds))
            if t0 > t1:
                kend = k - 1
            q = int(math.ceil(u0 / ds))
            qend = int(math.floor(u1 / ds))
            if u0 > u1:
                qend = q - 1
            while k <= kend and q <= qend:
                t = k * ds
                x = ox + t * dx
                y = oy + t * dy
                z = oz + t * dz
                i0 = sampling.cell_of(x, nx)
                j0 = sampling.cell_of(y, ny)
                k0 = sampling.cell_of(z, nz)
                t2 = q * ds
                x2 = ox2 + t2 * dx
                y2 = oy2 + t2 * dy
                z2 = oz2 + t2 * dz
                i2 = sampling.cell_of(x2, nx)
                j2 = sampling.cell_of(y2, ny)
                k2 = sampling.cell_of(z2, nz)
                a, sr, sg, sb = classify(dens, x, y, z, i0, j0, k0, lut, flo, fscale)
                a2, sr2, sg2, sb2 = classify(dens, x2, y2, z2, i2, j2, k2, lut, flo, fscale)
                ns += 2
                cr, cg, cb, ca = compositing.over_front_to_back(cr, cg, cb, ca, sr, sg, sb, a)
                er, eg, eb, ea = compositing.over_front_to_back(er, eg, eb, ea, sr2, sg2, sb2, a2)
                k += 1
                q += 1
                if ca >= fterm:
                    kend = k - 1
                if ea >= fterm:
                    qend = q - 1
            while k <= kend:
                t = k * ds
                x = ox + t * dx
                y = oy + t * dy
                z = oz + t * dz
                i0 = sampling.cell_of(x, nx)
                j0 = sampling.cell_of(y, ny)
                k0 = sampling.cell_of(z, nz)
                a, sr, sg, sb = classify(dens, x, y, z, i0, j0, k0, lut, flo, fscale)
                ns += 1
                cr, cg, cb, ca = compositing.over_front_to_back(cr, cg, cb, ca, sr, sg, sb, a)
                if ca >= fterm:
                    break
                k += 1
            while q <= qend:
                t2 = q * ds
                x2 = ox2 + t2 * dx
                y2 = oy2 + t2 * dy
                z2 = oz2 + t2 * dz
                i2 = sampling.cell_of(x2, nx)
                j2 = sampling.cell_of(y2, ny)
                k2 = sampling.cell_of(z2, nz)
                a2, sr2, sg2, sb2 = classify(dens, x2, y2, z2, i2, j2, k2, lut, flo, fscale)
                ns += 1
                er, eg, eb, ea = compositing.over_front_to_back(er, eg, eb, ea, sr2, sg2, sb2, a2)
                if ea >= fterm:
                    break
                q += 1
            image[row, col, 0] = cr
            image[row, col, 3] = ca
            image[row, col + 1, 0] = er
            image[row, col + 1, 3] = ea
    return ns


scene = sys.argv[1] if __name__ == "__main__" else None
if __name__ == "__main__":
    sc = load_scenario(HERE.parent / "scenarios" / "paper2000" / f"{scene}.toml")
    vol = load_volume(sc.data, data_dir=default_data_dir())
    lut = build_lookup_table(sc.classification, vol)
    alpha = np.ascontiguousarray(lut.rgba[:, 3])
    cells = occupancy.occupied_cell_bits(vol.data, alpha, lut.lo, lut.scale)
    ucols, vrows = Camera.ndc_axes(256, 256)
    scale, offset = world_to_index_transform(vol.shape, vol.spacing)
    scale = np.ascontiguousarray(scale, dtype=np.float64)
    offset = np.ascontiguousarray(offset, dtype=np.float64)
    img = np.zeros((256, 256, 4), np.float32)
    for variant in [int(v) for v in sys.argv[2].split(",")]:
        res = []
        for d in view_directions(3):
            camera = Camera.looking_at_volume(
                d, vol.shape, vol.spacing, projection="orthographic", up=sc.camera.up
            )
            cam = np.concatenate([camera.eye, camera.right, camera.up, camera.forward]).astype(
                np.float64
            )
            args = (
                variant,
                vol.data,
                cells,
                lut.rgba,
                float(lut.lo),
                float(lut.scale),
                ucols,
                vrows,
                cam,
                float(camera.half_extent),
                scale,
                offset,
                1.0,
                img,
            )
            fn = march2 if variant == 7 else march
            if variant == 7:
                args = args[1:2] + args[3:]
            t0 = time.perf_counter()
            fn(*args)
            tc = time.perf_counter() - t0
            best = 1e9
            for _ in range(5):
                t0 = time.process_time()
                n = fn(*args)
                best = min(best, time.process_time() - t0)
            res.append((n, best * 1e3, best * 1e9 / n))
        print(
            variant,
            f"compile+first {tc:.1f}s",
            " ".join(f"{r[0]} {r[1]:.2f}ms {r[2]:.1f}ns" for r in res),
            flush=True,
        )
