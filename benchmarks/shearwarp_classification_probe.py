"""Probe: which classification / shading variant of the shear-warp brings its error below VolPack's?

A dense numpy shear-warp (the algorithm of ``vrbench_renderers.shearwarp``, float64, the same
factorisation, intermediate image and warp: the renderer's own ``_warp_coefficients`` and
numba ``warp``) with switches for how a slice sample is formed:

``pre``
    the renderer's model: every voxel classified (and shaded with its central-difference
    normal, unquantised), opacity corrected per voxel, opacity-weighted voxels interpolated
    bilinearly in the slice.
``post``
    post-classification in the slice: the data value and the central-difference gradient
    (at the grid points) are interpolated bilinearly to the sample point, the value is
    classified, the sample shaded with the normalised interpolated gradient, its opacity
    corrected for the slice distance.
``preint``
    pre-integrated post-classification (Engel, Kraus and Ertl 2001): the interpolated values
    of this slice's and the previous slice's sample at the same intermediate pixel (the two
    ends of the ray segment between them) give the segment's opacity
    ``1 - exp(-l (T(s_b) - T(s_f)) / (s_b - s_f))`` (``T``: the integral of the extinction
    ``-ln(1 - alpha)`` over the value, ``l`` the segment's length in unit distances) and its
    colour, the extinction-weighted mean colour over the values (no self-attenuation
    within the segment); shaded with the interpolated gradient at this slice's sample.
``pre-phong``
    pre-classified opacity and colour (``pre``, unshaded), shaded per sample (Phong shading
    instead of Gouraud) with the bilinearly interpolated gradient; ``pre-phong-aw`` with the
    gradients weighted by the voxels' corrected opacities.
``post-fine``
    the segment between the previous and this slice's sample at an intermediate pixel cut
    into 8 steps, value and gradient interpolated linearly along it, each step post-classified,
    shaded, corrected for its length and composited (the exact integral of that
    reconstruction, to the step size).
``post-cubic``
    ``post`` with the data value interpolated in the slice by the separable Catmull-Rom cubic
    (4 x 4 voxels, clamped at the slice's border) instead of bilinearly.
``post-opacity``
    the sample's opacity from the interpolated value (post), its colour the pre-classified,
    opacity-weighted interpolated colour divided by the interpolated pre-classified opacity.

Prints RMSE and FLIP against the cached reference per view and the medians, with the numba
renderer's and VolPack's for comparison; ``--out`` writes them as JSON. Only views whose
reference is cached are compared (nothing is rendered by the reference renderer).

Usage::

    python benchmarks/shearwarp_classification_probe.py --scenes fuel marschner_lobb --views 8 \
        --reference-cache /tmp/vrcache-sw12c/references /tmp/vrcache-sw13b/references
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

VARIANTS = ("pre", "post", "post-opacity", "preint", "pre-phong", "pre-phong-aw", "post-fine",
            "post-cubic")


def _lookup(lut, values):
    """:func:`vrbench.kernels.transfer.lookup` in numpy (float64), colour 0 where opacity is."""
    n = lut.rgba.shape[0]
    u = np.clip((values - lut.lo) * lut.scale, 0.0, n - 1)
    li = np.minimum(u.astype(int), n - 2)
    f = (u - li)[..., None]
    out = lut.rgba[li].astype(np.float64) * (1 - f) + lut.rgba[li + 1] * f
    out[..., :3] *= (out[..., 3] > 0)[..., None]
    return out


def _phong(colour, grad, camera, sh):
    """Eq. 9, two-sided, float64; ``grad`` (..., 3) any length (0: ambient only)."""
    gn = np.linalg.norm(grad, axis=-1, keepdims=True)
    has = gn[..., 0] > 1e-12
    normal = np.where(has[..., None], grad / np.maximum(gn, 1e-300), 0.0)
    v = np.asarray(camera.view_direction, dtype=np.float64)
    n = np.where((normal @ v < 0)[..., None], -normal, normal)
    amb = sh.ka * sh.ambient
    diff = np.full(colour.shape, amb)
    spec = np.zeros(colour.shape)
    for ld, lc in zip(sh.light_dirs, sh.light_colors, strict=True):
        h = ld + v
        h = h / np.linalg.norm(h)
        diff += sh.kd * np.maximum(n @ ld, 0)[..., None] * lc
        spec += sh.ks * (np.maximum(n @ h, 0) ** sh.ns)[..., None] * lc
    return np.where(has[..., None], colour * diff + spec, colour * amb)


def _bilinear(field, w, i0, j0, fa, fb):
    """Bilinear sample of slice ``w`` of ``field`` (nc, nb + 1, na + 1, ...) (zero-padded)."""
    if field.ndim == 4:
        fa, fb = fa[..., None], fb[..., None]
    return ((1 - fa) * (1 - fb) * field[w, j0, i0] + fa * (1 - fb) * field[w, j0, i0 + 1]
            + (1 - fa) * fb * field[w, j0 + 1, i0] + fa * fb * field[w, j0 + 1, i0 + 1])


def _preintegration_tables(lut, n=8192):
    """Cumulative integrals over the value of the extinction ``tau = -ln(1 - alpha)`` (per unit
    distance) and of ``tau * colour``, on ``n`` values over the table's domain."""
    m = lut.rgba.shape[0]
    grid = lut.lo + np.linspace(0.0, (m - 1) / lut.scale, n)
    cls = _lookup(lut, grid)
    tau = -np.log1p(-np.minimum(cls[:, 3], 1 - 1e-6))
    d = np.diff(grid)
    T = np.concatenate([[0.0], np.cumsum(0.5 * (tau[1:] + tau[:-1]) * d)])
    kt = tau[:, None] * cls[:, :3]
    K = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (kt[1:] + kt[:-1]) * d[:, None], 0)])
    return T, K, grid


def _preintegrated(lut, T, K, grid, sf, sb, length):
    """Opacity and colour (not opacity-weighted) of a segment ``length`` unit distances long
    along which the value goes linearly from ``sf`` to ``sb``."""
    cls_b = _lookup(lut, sb)
    cls_m = _lookup(lut, 0.5 * (sf + sb))
    tf, tb = np.interp(sf, grid, T), np.interp(sb, grid, T)
    kf = np.stack([np.interp(sf, grid, K[:, k]) for k in range(3)], -1)
    kb = np.stack([np.interp(sb, grid, K[:, k]) for k in range(3)], -1)
    ds = sb - sf
    close = np.abs(ds) < 1e-6 * max(1.0, 1.0 / lut.scale)
    safe = np.where(close, 1.0, ds)
    tau = np.where(close, -np.log1p(-np.minimum(cls_m[..., 3], 1 - 1e-6)), (tb - tf) / safe)
    alpha = 1 - np.exp(-length * np.maximum(tau, 0.0))
    dt = (tb - tf)[..., None]
    col = np.where(close[..., None] | (np.abs(dt) < 1e-12), cls_m[..., :3],
                   (kb - kf) / np.where(np.abs(dt) < 1e-12, 1.0, dt))
    del cls_b
    return alpha, col


def _catmull_rom(plane, i0, j0, fa, fb):
    """Separable Catmull-Rom interpolation of the 2-D ``plane`` (nb, na) at ``(i0 + fa,
    j0 + fb)``, taps clamped to the plane."""
    def weights(t):
        return ((-t**3 + 2 * t**2 - t) / 2, (3 * t**3 - 5 * t**2 + 2) / 2,
                (-3 * t**3 + 4 * t**2 + t) / 2, (t**3 - t**2) / 2)

    nb, na = plane.shape
    wa, wb = weights(fa), weights(fb)
    out = np.zeros(fa.shape)
    for dj in range(4):
        jj = np.clip(j0 + dj - 1, 0, nb - 1)
        for di in range(4):
            ii = np.clip(i0 + di - 1, 0, na - 1)
            out += wb[dj] * wa[di] * plane[jj, ii]
    return out


def render_variant(volume, scenario, camera, width, height, variant, *,
                   min_voxel_opacity=0.002, max_ray_opacity=0.99):
    """The shear-warp image (float32 (H, W, 4)) with slice samples formed as ``variant``."""
    from vrbench_renderers import _shearwarp_kernels as sk
    from vrbench_renderers.shearwarp import AXES, TRANSPOSE, ShearWarpRenderer, principal_axis

    from vrbench.camera import Camera, world_to_index_transform
    from vrbench.classification import build_lookup_table, shading_arrays

    lut = build_lookup_table(scenario.classification, volume)
    sh = shading_arrays(scenario, camera)
    data = volume.data.astype(np.float64)
    spacing = np.asarray(volume.spacing, dtype=np.float64)
    gz, gy, gx = np.gradient(data, spacing[2], spacing[1], spacing[0])
    grad = np.stack([gx, gy, gz], axis=-1)
    fwd = np.asarray(camera.forward, dtype=np.float64)
    r = fwd / spacing
    c = principal_axis(r)
    a_ax, b_ax = AXES[c]
    exponent = spacing[c] / abs(fwd[c]) / lut.unit_distance
    order = TRANSPOSE[c]

    def axis_order(x):
        x = np.transpose(x, order + tuple(range(3, x.ndim)))
        pad = np.zeros((x.shape[0], x.shape[1] + 1, x.shape[2] + 1) + x.shape[3:])
        pad[:, :x.shape[1], :x.shape[2]] = x
        return pad

    rgba = _lookup(lut, data)
    alpha = np.where(rgba[..., 3] > min_voxel_opacity, rgba[..., 3], 0.0)
    colour = _phong(rgba[..., :3], grad, camera, sh) if sh.shaded else rgba[..., :3]
    alpha_c = 1 - (1 - alpha) ** exponent
    pre = axis_order(np.concatenate([colour * alpha_c[..., None], alpha_c[..., None]], -1))
    pre_u = axis_order(np.concatenate([rgba[..., :3] * alpha_c[..., None], alpha_c[..., None]],
                                      -1))
    grads_aw = axis_order(grad * alpha_c[..., None])
    vals = axis_order(data)
    grads = axis_order(grad)
    nc, nb, na = pre.shape[0], pre.shape[1] - 1, pre.shape[2] - 1
    si, sj = r[a_ax] / r[c], r[b_ax] / r[c]
    ua, vb = min(0.0, -si * (nc - 1)), min(0.0, -sj * (nc - 1))
    wi = int(np.floor((na - 1) + abs(si) * (nc - 1) + 1e-9)) + 2
    hi = int(np.floor((nb - 1) + abs(sj) * (nc - 1) + 1e-9)) + 2
    img = np.zeros((hi, wi, 4))
    prev = np.full((hi, wi), np.nan)
    prev_g = np.zeros((hi, wi, 3))
    if variant == "preint":
        T, K, grid = _preintegration_tables(lut)
    vv, uu = np.mgrid[0:hi, 0:wi].astype(np.float64)
    for w in (range(nc) if r[c] > 0 else range(nc - 1, -1, -1)):
        a = uu + ua + si * w
        b = vv + vb + sj * w
        ok = (a >= 0) & (a <= na - 1) & (b >= 0) & (b <= nb - 1)
        a, b = np.where(ok, a, 0.0), np.where(ok, b, 0.0)
        i0, j0 = np.minimum(a.astype(int), na - 1), np.minimum(b.astype(int), nb - 1)
        fa, fb = a - i0, b - j0
        if variant == "pre":
            s = _bilinear(pre, w, i0, j0, fa, fb)
        elif variant == "post-cubic":
            val = _catmull_rom(vals[w, :nb, :na], i0, j0, fa, fb)
            cls = _lookup(lut, val)
            sa = 1 - (1 - cls[..., 3]) ** exponent
            col = (_phong(cls[..., :3], _bilinear(grads, w, i0, j0, fa, fb), camera, sh)
                   if sh.shaded else cls[..., :3])
            s = np.concatenate([col * sa[..., None], sa[..., None]], -1)
        elif variant.startswith("pre-phong"):
            s = _bilinear(pre_u, w, i0, j0, fa, fb)
            g = _bilinear(grads_aw if variant.endswith("aw") else grads, w, i0, j0, fa, fb)
            col = s[..., :3] / np.maximum(s[..., 3:], 1e-300)
            s[..., :3] = _phong(col, g, camera, sh) * s[..., 3:] if sh.shaded else s[..., :3]
        elif variant == "post-fine":
            val = _bilinear(vals, w, i0, j0, fa, fb)
            g = _bilinear(grads, w, i0, j0, fa, fb)
            first = np.isnan(prev)
            sf = np.where(first, val, prev)
            gf = np.where(first[..., None], g, prev_g)
            prev = np.where(ok, val, np.nan)
            prev_g = g
            steps = 8
            acc = np.zeros(val.shape + (4,))
            for k in range(steps):
                t = (k + 0.5) / steps
                cls = _lookup(lut, sf + t * (val - sf))
                sa = 1 - (1 - cls[..., 3]) ** (exponent / steps)
                col = (_phong(cls[..., :3], gf + t * (g - gf), camera, sh) if sh.shaded
                       else cls[..., :3])
                acc[..., :3] += (1 - acc[..., 3:]) * col * sa[..., None]
                acc[..., 3] += (1 - acc[..., 3]) * sa
            s = acc
        elif variant == "preint":
            val = _bilinear(vals, w, i0, j0, fa, fb)
            sf = np.where(np.isnan(prev), val, prev)
            prev = np.where(ok, val, np.nan)
            sa, col = _preintegrated(lut, T, K, grid, sf, val, exponent)
            if sh.shaded:
                col = _phong(col, _bilinear(grads, w, i0, j0, fa, fb), camera, sh)
            s = np.concatenate([col * sa[..., None], sa[..., None]], -1)
        else:
            val = _bilinear(vals, w, i0, j0, fa, fb)
            cls = _lookup(lut, val)
            sa = 1 - (1 - cls[..., 3]) ** exponent
            if variant == "post":
                col = (_phong(cls[..., :3], _bilinear(grads, w, i0, j0, fa, fb), camera, sh)
                       if sh.shaded else cls[..., :3])
            else:
                sp = _bilinear(pre, w, i0, j0, fa, fb)
                col = sp[..., :3] / np.maximum(sp[..., 3:], 1e-300)
            s = np.concatenate([col * sa[..., None], sa[..., None]], -1)
        s = np.where(ok[..., None], s, 0.0)
        live = (s[..., 3] > 0) & (img[..., 3] < max_ray_opacity)
        img = np.where(live[..., None], img + (1 - img[..., 3])[..., None] * s, img)
    coef = ShearWarpRenderer._warp_coefficients(camera, volume, spacing, r, c, a_ax, b_ax, ua,
                                                vb, 1, width, height, Camera,
                                                world_to_index_transform)
    out = np.empty((height, width, 4), dtype=np.float32)
    sk.warp(np.ascontiguousarray(img, dtype=np.float32), coef, out, False)
    return out


def main(argv=None) -> int:
    from _bench_support import paper_scene
    from shearwarp_vs_volpack import _reference_images

    from vrbench.metrics import compare_images
    from vrbench.plugins import default_renderer_registry

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", nargs="*", default=["fuel", "marschner_lobb"])
    p.add_argument("--views", type=int, default=8)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=VARIANTS)
    p.add_argument("--reference-cache", type=Path, nargs="+", required=True)
    p.add_argument("--out", type=Path)
    args = p.parse_args(argv)

    registry = default_renderer_registry()
    result = {}
    for scene in args.scenes:
        scenario, volume, cams = paper_scene(scene, args.views)
        refs = _reference_images(volume, scenario, cams, args.size, args.reference_cache, True)
        sw, vp = registry.get("shearwarp"), registry.get("volpack")
        rs, rv = sw(), vp()
        ps = rs.prepare(volume, scenario, sw.make_params({}))
        pv = rv.prepare(volume, scenario, vp.make_params({}))
        per = {}
        for v, (cam, ref) in enumerate(zip(cams, refs, strict=True)):
            if ref is None:
                continue
            n = args.size
            images = {"volpack": rv.render(pv, cam, n, n).image,
                      "shearwarp": rs.render(ps, cam, n, n).image}
            for name in args.variants:
                images[name] = render_variant(volume, scenario, cam, n, n, name)
            line = f"{scene:14s} v{v:02d}"
            for name, image in images.items():
                e = compare_images(image, ref, background=scenario.background)
                per.setdefault(name, []).append({"view": v, "rmse": e["rmse"], "flip": e["flip"]})
                line += f" | {name} {e['rmse']:.5f} {e['flip']:.5f}"
            print(line, flush=True)
        med = {k: {"rmse": statistics.median(x["rmse"] for x in vs),
                   "flip": statistics.median(x["flip"] for x in vs)} for k, vs in per.items()}
        for k, m in med.items():
            print(f"{scene:14s} median {k:13s} RMSE {m['rmse']:.5f} FLIP {m['flip']:.5f}")
        result[scene] = {"per_view": per, "median": med}
    if args.out:
        args.out.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
