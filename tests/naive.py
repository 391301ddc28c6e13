"""A slow, obviously correct numpy raycaster: the oracle for the numba raycaster on tiny inputs.

It follows the same written conventions as :mod:`vrbench_renderers.raycast` (sample lattice
``t = k * ds`` from the ray origin inside the voxel-centre box, trilinear values, ``np.gradient``
central differences, the interpolated 4096-entry table, opacity correction, two-sided Phong,
front-to-back compositing with early termination) in float64, one ray at a time, with no
acceleration structure.
"""

from __future__ import annotations

import numpy as np

from vrbench.camera import world_to_index_transform
from vrbench.classification import build_lookup_table, shading_arrays


def trilinear(field: np.ndarray, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Trilinear interpolation of ``field[z, y, x, ...]`` at index coordinates (arrays)."""
    nz, ny, nx = field.shape[:3]
    i = np.clip(np.floor(x).astype(int), 0, nx - 2)
    j = np.clip(np.floor(y).astype(int), 0, ny - 2)
    k = np.clip(np.floor(z).astype(int), 0, nz - 2)
    fx, fy, fz = x - i, y - j, z - k
    extra = (None,) * (field.ndim - 3)
    fx, fy, fz = fx[(...,) + extra], fy[(...,) + extra], fz[(...,) + extra]
    out = 0.0
    for dk in (0, 1):
        wz = fz if dk else 1 - fz
        for dj in (0, 1):
            wy = fy if dj else 1 - fy
            for di in (0, 1):
                wx = fx if di else 1 - fx
                out = out + wx * wy * wz * field[k + dk, j + dj, i + di]
    return out


def gradient_volume(data: np.ndarray, spacing) -> np.ndarray:
    """Central differences in world units (one-sided at the borders), shape (nz, ny, nx, 3) xyz."""
    sx, sy, sz = spacing
    gz, gy, gx = np.gradient(data.astype(np.float64), sz, sy, sx)
    return np.stack([gx, gy, gz], axis=-1)


def box_interval(o: np.ndarray, d: np.ndarray, n: np.ndarray) -> tuple[float, float]:
    """Parameter interval of the ray ``o + t d`` (index space) inside ``[0, n-1]^3``, t >= 0."""
    t0, t1 = 0.0, np.inf
    for a in range(3):
        if d[a] == 0.0:
            if not 0.0 <= o[a] <= n[a] - 1:
                return 1.0, 0.0
            continue
        lo, hi = sorted(((0.0 - o[a]) / d[a], (n[a] - 1 - o[a]) / d[a]))
        t0, t1 = max(t0, lo), min(t1, hi)
    return t0, t1


def render_naive(volume, scenario, camera, width, height, *, step=1.0, termination=0.98,
                 refine=1, refine_threshold=0.2):
    """Render like ``raycast`` (no jitter, no skipping, no film filter); float64 (H, W, 4).

    ``refine``: where the table's opacity changes by ``jump > refine_threshold`` between
    consecutive lattice points (the points before the first and after the last one in the box
    count as opacity 0), the interval between them is cut into ``m = min(refine, ceil(jump /
    refine_threshold))`` equal parts, sampled at their centres (those inside the box), each
    for ``ds / m``. Each lattice point stands for the half-step on either side of it that is
    not refined (a whole step between unrefined intervals, as without refinement), and a fully
    opaque point (opacity 1) whose half-step before it counts ends the ray there.
    """
    lut = build_lookup_table(scenario.classification, volume)
    table = lut.rgba.astype(np.float64)
    index = np.arange(table.shape[0], dtype=np.float64)
    data = volume.data.astype(np.float64)
    grad = gradient_volume(volume.data, volume.spacing) if scenario.shaded else None
    sh = shading_arrays(scenario, camera)
    span = max(abs(volume.value_range[1] - volume.value_range[0]), np.abs(data).max(), 1e-30)
    gtol = 1e-12 * span / volume.voxel
    scale, offset = world_to_index_transform(volume.shape, volume.spacing)
    nz, ny, nx = volume.shape
    n = np.array([nx, ny, nz], dtype=np.float64)
    ds = step * volume.voxel
    exponent = ds / lut.unit_distance
    origins, dirs = camera.pixel_rays(width, height)
    image = np.zeros((height, width, 4))

    def classify(o, d, t):
        x, y, z = (o[a] + t * d[a] for a in range(3))
        v = trilinear(data, x, y, z)
        u = np.clip((v - lut.lo) * lut.scale, 0, table.shape[0] - 1)
        return np.stack([np.interp(u, index, table[:, c]) for c in range(4)], axis=-1), (x, y, z)

    def parts(jump):  # sub-steps of an interval whose opacity changes by jump
        if refine > 1 and jump > refine_threshold:
            return min(refine, int(np.ceil(jump / refine_threshold)))
        return 1

    for row in range(height):
        for col in range(width):
            o = origins[row, col] * scale + offset
            d = dirs[row, col] * scale
            t0, t1 = box_interval(o, d, n)
            if t0 > t1:
                continue
            ks = np.arange(int(np.ceil(t0 / ds)), int(np.floor(t1 / ds)) + 1)
            if ks.size == 0:
                continue
            lattice_alpha = classify(o, d, ks * ds)[0][:, 3]
            # m[i]: parts of the interval before lattice point i; m[-1]: the one past the last
            padded = np.concatenate([[0.0], lattice_alpha, [0.0]])
            m = [parts(abs(padded[i + 1] - padded[i])) for i in range(ks.size + 1)]
            t_list, exp_list = [], []
            for i in range(ks.size + 1):
                if m[i] > 1:  # the refined interval (k - 1, k]: centres of its parts
                    k = ks[0] + i
                    ts = (k - 1 + (np.arange(m[i]) + 0.5) / m[i]) * ds
                    ts = ts[(ts >= t0) & (ts <= t1)]
                    t_list += list(ts)
                    exp_list += [exponent / m[i]] * ts.size
                if i < ks.size:  # lattice point i: its unrefined half-steps
                    weight = 0.5 * (m[i] == 1) + 0.5 * (m[i + 1] == 1)
                    if weight > 0:
                        t_list.append(ks[i] * ds)
                        exp_list.append(exponent * weight)
                        if m[i] == 1 and lattice_alpha[i] == 1.0:
                            break  # opaque: the ray ends here
            t = np.array(t_list)
            rgba, (x, y, z) = classify(o, d, t)
            alpha = 1.0 - (1.0 - rgba[:, 3]) ** np.array(exp_list)
            color = rgba[:, :3]
            if sh.shaded:
                g = trilinear(grad, x, y, z)
                view = -dirs[row, col]
                gn = np.linalg.norm(g, axis=-1)
                zero = gn <= gtol
                nrm = g / np.where(zero, 1.0, gn)[:, None]
                nrm *= np.where(nrm @ view < 0, -1.0, 1.0)[:, None]
                diffuse = np.full((t.size, 3), sh.ka * sh.ambient)
                spec = np.zeros((t.size, 3))
                for light, il in zip(sh.light_dirs, sh.light_colors, strict=True):
                    h = (light + view) / np.linalg.norm(light + view)
                    diffuse += sh.kd * np.maximum(nrm @ light, 0)[:, None] * il
                    spec += sh.ks * (np.maximum(nrm @ h, 0) ** sh.ns)[:, None] * il
                shaded = color * diffuse + spec
                color = np.where(zero[:, None], color * sh.ka * sh.ambient, shaded)
            acc = np.zeros(4)
            for a, c in zip(alpha, color, strict=True):
                if a <= 0:
                    continue
                w = (1 - acc[3]) * a
                acc[:3] += w * c
                acc[3] += w
                if acc[3] >= termination:
                    break
            image[row, col] = acc
    return image
