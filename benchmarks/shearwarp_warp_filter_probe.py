"""Probe: would a cubic warp filter bring shearwarp's error below VolPack's? (numpy, slow)

Renders shearwarp (defaults) and captures its intermediate (base-plane) image and warp
coefficients (by wrapping ``_shearwarp_kernels.warp``), then warps the same intermediate image
again in numpy with 4 x 4-tap separable cubic filters: Catmull-Rom (Keys a = -0.5), Keys
a = -0.75 and Mitchell-Netravali (B = C = 1/3). Negative lobes are clamped (alpha to [0, 1],
colour to >= 0). Prints RMSE and FLIP against the cached reference per view, with VolPack's
and the bilinear warp's for comparison. Only views whose reference is cached are compared.

Usage::

    python benchmarks/shearwarp_warp_filter_probe.py --scenes fuel marschner_lobb --views 8 \
        --reference-cache /tmp/vrcache-sw12c/references /tmp/vrcache-sw13b/references
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def cubic(t, kind: str, a: float = -0.5):
    """Weights of a cubic filter at offsets ``t`` (support [-2, 2])."""
    t = np.abs(t)
    if kind == "keys":
        return np.where(t < 1, (a + 2) * t**3 - (a + 3) * t**2 + 1,
                        np.where(t < 2, a * t**3 - 5 * a * t**2 + 8 * a * t - 4 * a, 0.0))
    b = c = 1.0 / 3.0  # Mitchell-Netravali
    return np.where(t < 1, ((12 - 9 * b - 6 * c) * t**3 + (-18 + 12 * b + 6 * c) * t**2
                            + (6 - 2 * b)) / 6,
                    np.where(t < 2, ((-b - 6 * c) * t**3 + (6 * b + 30 * c) * t**2
                                     + (-12 * b - 48 * c) * t + (8 * b + 24 * c)) / 6, 0.0))


def warp_cubic(img, coef, height, width, kind, a=-0.5):
    """The affine warp of ``img`` (as ``_shearwarp_kernels.warp``) with a 4 x 4 cubic."""
    col, row = np.meshgrid(np.arange(width), np.arange(height))
    x = coef[0] * col + coef[1] * row + coef[2]
    y = coef[3] * col + coef[4] * row + coef[5]
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    hi, wi = img.shape[:2]
    pad = np.zeros((hi + 6, wi + 6, 4))
    pad[3:-3, 3:-3] = img
    out = np.zeros((height, width, 4))
    for dy in range(-1, 3):
        wy = cubic(y - (y0 + dy), kind, a)
        yy = np.clip(y0 + dy + 3, 0, hi + 5)
        for dx in range(-1, 3):
            wx = cubic(x - (x0 + dx), kind, a)
            xx = np.clip(x0 + dx + 3, 0, wi + 5)
            out += (wx * wy)[..., None] * pad[yy, xx]
    out[..., 3] = np.clip(out[..., 3], 0, 1)
    out[..., :3] = np.clip(out[..., :3], 0, None)
    return out


def main(argv=None) -> int:
    from _bench_support import paper_scene
    from shearwarp_vs_volpack import _reference_images
    from vrbench_renderers import _shearwarp_kernels as sk

    from vrbench.metrics import compare_images
    from vrbench.plugins import default_renderer_registry

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", nargs="*", default=["fuel", "marschner_lobb"])
    p.add_argument("--views", type=int, default=8)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--reference-cache", type=Path, nargs="+", required=True)
    args = p.parse_args(argv)

    captured = {}
    bilinear_warp = sk.warp

    def capturing_warp(img, coef, out, *rest):
        captured["img"], captured["coef"] = img.copy(), coef.copy()
        bilinear_warp(img, coef, out, *rest)

    sk.warp = capturing_warp
    registry = default_renderer_registry()
    for scene in args.scenes:
        scenario, volume, cams = paper_scene(scene, args.views)
        refs = _reference_images(volume, scenario, cams, args.size, args.reference_cache, True)
        sw, vp = registry.get("shearwarp"), registry.get("volpack")
        rs, rv = sw(), vp()
        ps = rs.prepare(volume, scenario, sw.make_params({}))
        pv = rv.prepare(volume, scenario, vp.make_params({}))
        for v, (cam, ref) in enumerate(zip(cams, refs, strict=True)):
            if ref is None:
                continue
            n = args.size
            images = {"volpack": rv.render(pv, cam, n, n).image,
                      "bilinear": rs.render(ps, cam, n, n).image}
            img, coef = captured["img"], captured["coef"]
            images["catmull-rom"] = warp_cubic(img, coef, n, n, "keys", -0.5)
            images["keys-0.75"] = warp_cubic(img, coef, n, n, "keys", -0.75)
            images["mitchell"] = warp_cubic(img, coef, n, n, "mitchell")
            line = f"{scene:14s} v{v:02d}"
            for name, image in images.items():
                e = compare_images(image, ref, background=scenario.background)
                line += f" | {name} {e['rmse']:.5f} {e['flip']:.5f}"
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
