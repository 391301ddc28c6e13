"""Where shearwarp's and VolPack's errors against the reference come from, pixel by pixel.

For each scene and each view whose reference is cached (``--reference-cache``; nothing is
rendered with the reference renderer), renders ``shearwarp`` (its defaults plus ``--param``)
and ``volpack`` (defaults) once, composites all three images over the scene's background and
splits the error by region of the reference image:

``background``
    reference and test both (nearly) empty: alpha below 0.02.
``silhouette``
    pixels within ``--edge`` pixels of the reference's alpha = 0.5 contour (the outline),
``interior``
    the rest of the covered image.

Per region: the pixel count, its share of the squared error (RMSE^2 = sum of the shares
times the mean), its mean FLIP, the signed mean difference of luminance (test - reference,
linear; < 0: darker) and of alpha. With ``--images DIR`` the composited images and the
signed luminance difference (grey 0.5 = equal, full scale +-``--diff-scale``) are written as
PNG for looking at.

Usage::

    python benchmarks/shearwarp_error_analysis.py --scenes fuel marschner_lobb \
        --reference-cache /tmp/vrcache-sw12c/references --images /tmp/diff --out e.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

SCENES = ("aneurism", "neghip", "skull", "fuel", "shockwave", "marschner_lobb")
LUMA = np.array([0.2126, 0.7152, 0.0722])


def _regions(ref_alpha: np.ndarray, test_alpha: np.ndarray, edge: int) -> dict:
    from scipy import ndimage

    inside = ref_alpha >= 0.5
    outline = inside ^ ndimage.binary_erosion(inside)
    near = ndimage.binary_dilation(outline, iterations=edge) if outline.any() else outline
    empty = (ref_alpha < 0.02) & (test_alpha < 0.02)
    return {"background": empty & ~near, "silhouette": near, "interior": ~empty & ~near}


def analyse(test_rgba, ref_rgba, background, edge: int) -> dict:
    """Error split by region (see the module docstring) of one test image."""
    import flip_evaluator

    from vrbench.metrics import composite_over, linear_to_srgb

    t = composite_over(np.asarray(test_rgba, dtype=np.float64), background)
    r = composite_over(np.asarray(ref_rgba, dtype=np.float64), background)
    d2 = ((t - r) ** 2).mean(axis=-1)
    flip_map, flip_mean, _ = flip_evaluator.evaluate(
        np.ascontiguousarray(np.clip(linear_to_srgb(r), 0, 1), dtype=np.float32),
        np.ascontiguousarray(np.clip(linear_to_srgb(t), 0, 1), dtype=np.float32), "LDR",
        applyMagma=False, computeMeanError=True, parameters={"ppd": 67.0})
    flip_map = np.asarray(flip_map).reshape(d2.shape[0], d2.shape[1], -1)[..., 0]
    dl = (t - r) @ LUMA
    da = np.asarray(test_rgba)[..., 3] - np.asarray(ref_rgba)[..., 3]
    out = {"rmse": float(np.sqrt(d2.mean())), "flip": float(flip_mean),
           "luma_bias": float(dl.mean()), "regions": {}}
    total = d2.sum()
    for name, m in _regions(np.asarray(ref_rgba)[..., 3], np.asarray(test_rgba)[..., 3],
                            edge).items():
        n = int(m.sum())
        out["regions"][name] = {
            "pixels": n,
            "share_of_squared_error": float(d2[m].sum() / total) if total else 0.0,
            "share_of_flip": float(flip_map[m].sum() / flip_map.sum()) if flip_map.sum() else 0.0,
            "rmse": float(np.sqrt(d2[m].mean())) if n else None,
            "mean_flip": float(flip_map[m].mean()) if n else None,
            "luma_bias": float(dl[m].mean()) if n else None,
            "alpha_bias": float(da[m].mean()) if n else None}
    out["_maps"] = (t, r, dl, flip_map)
    return out


def _png(path: Path, rgb: np.ndarray) -> None:
    from PIL import Image

    Image.fromarray((np.clip(rgb, 0, 1) * 255 + 0.5).astype(np.uint8)).save(path)


def main(argv=None) -> int:
    from _bench_support import paper_scene, parse_key_values
    from shearwarp_vs_volpack import _reference_images

    from vrbench.metrics import linear_to_srgb
    from vrbench.plugins import default_renderer_registry

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", nargs="*", default=list(SCENES), choices=SCENES)
    p.add_argument("--views", type=int, default=24, help="look at the first N random views "
                   "(only those with a cached reference are compared)")
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--param", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--reference-cache", type=Path, nargs="+", required=True,
                   help="reference image cache(s), searched in order (read only)")
    p.add_argument("--edge", type=int, default=2, help="silhouette half-width in pixels")
    p.add_argument("--images", type=Path, default=None)
    p.add_argument("--diff-scale", type=float, default=0.05)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)

    registry = default_renderer_registry()
    results = {"settings": {k: ([str(p) for p in v] if isinstance(v, list) and v
                                and isinstance(v[0], Path) else
                                (str(v) if isinstance(v, Path) else v))
                            for k, v in vars(args).items()}, "scenes": []}
    for scene in args.scenes:
        scenario, volume, cams = paper_scene(scene, args.views)
        refs = _reference_images(volume, scenario, cams, args.size, args.reference_cache, True)
        views = [v for v, r in enumerate(refs) if r is not None]
        rec = {"scene": scene, "views": views, "renderers": {}}
        for name, params in (("shearwarp", parse_key_values(args.param, "--param")),
                             ("volpack", {})):
            cls = registry.get(name)
            renderer = cls()
            prepared = renderer.prepare(volume, scenario, cls.make_params(params))
            per_view = []
            for v in views:
                img = renderer.render(prepared, cams[v], args.size, args.size).image
                a = analyse(img, refs[v], scenario.background, args.edge)
                t, r, dl, fm = a.pop("_maps")
                if args.images:
                    args.images.mkdir(parents=True, exist_ok=True)
                    stem = args.images / f"{scene}_v{v:02d}"
                    _png(Path(f"{stem}_reference.png"), linear_to_srgb(r))
                    _png(Path(f"{stem}_{name}.png"), linear_to_srgb(t))
                    _png(Path(f"{stem}_{name}_dluma.png"),
                         np.repeat((0.5 + 0.5 * dl / args.diff_scale)[..., None], 3, -1))
                    _png(Path(f"{stem}_{name}_flip.png"), np.repeat(fm[..., None], 3, -1))
                per_view.append({"view": v, **a})
            rec["renderers"][name] = per_view
            for a in per_view:
                regs = "  ".join(f"{k[:4]} n={g['pixels']} e2={g['share_of_squared_error']:.2f}"
                                 f" fl={g['share_of_flip']:.2f} dl={g['luma_bias'] or 0:+.4f}"
                                 for k, g in a["regions"].items())
                print(f"{scene} v{a['view']:02d} {name:9s} RMSE {a['rmse']:.5f} "
                      f"FLIP {a['flip']:.5f} dl {a['luma_bias']:+.5f} | {regs}", flush=True)
        results["scenes"].append(rec)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
