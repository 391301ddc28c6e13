"""splat against raycast on the paper's six scenes: frame time, error, and the splatter's options.

Per scene (``scenarios/paper2000/<scene>.toml``), in one process, through
``_bench_support.time_renderers`` (vrbench's timing protocol: prepare, then per view one
untimed warm-up render and ``--repeats`` timed renders, the renderers taking turns view by
view): ``raycast`` at its defaults and the ``splat`` variants of ``--variants``:

- ``splat``: the defaults (image-aligned, kernel radius 2.0, slab 1 voxel, early splat
  elimination, relevance 'exact');
- ``splat-r1.58``: kernel radius 1.58 (the paper's faster option);
- ``splat-kernel``: relevance 'kernel' (the shorter relevant-voxel list);
- ``splat-no-ese``: early splat elimination off (its speed-up on opaque scenes);
- ``splat-object``: the object-aligned sheets;
- ``splat-fast``: the target configuration ``FAST`` (kernel radius 1.3, sigma 0.45, relevance
  'kernel', slab 0.7), and ``splat-fast-r1.58``, ``-r2.0``, ``-no-ese``, ``-object``, each
  changing one thing of it; the ``...-d0.85`` and ``...-d0.7`` variants shorten the kernel along
  the view (``kernel_depth``).

Reported per renderer: median frame time over views and repeats, the ratio to raycast's median,
the RMSE (linear RGB over the scene's background, ``vrbench.metrics.compare_images``) against
the ``reference`` renderer at ``--reference-param`` (default: its defaults), and for the
splatters the counters and the nanoseconds per footprint pixel per core
(``frame time * threads / splat_footprint_pixels``). ``--popping-scene`` adds the popping
measurement: a rotation about the up axis from 40 to 50 degrees between +x and +y in steps of
``--popping-step`` degrees at 128^2, each frame's mean luminance, and per sheets option the
largest and the median relative luminance change between consecutive frames and their ratio
(a pop stands out of the smooth change of the rotation).

Usage::

    python benchmarks/splat_vs_raycast.py --out reports/splat/splat_vs_raycast.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

SCENES = ("aneurism", "skull", "fuel", "neghip", "shockwave", "marschner_lobb")
# the configuration the target is measured with (FAST); the others change one thing
# (kernel radius 1.3: at 256^2 a pixel spans about 1.7 voxels of the paper scenes, and 1.3 was
# faster than 1.58 at no larger error there; reports/splat/README.md)
FAST = {"kernel_radius": 1.3, "gaussian_sigma": 0.45, "relevance": "kernel",
        "slab_width": 0.7}
VARIANTS = {
    "splat": {},
    "splat-fast": FAST,
    "splat-fast-r1.58": {**FAST, "kernel_radius": 1.58},
    "splat-fast-r2.0": {**FAST, "kernel_radius": 2.0},
    "splat-fast-no-ese": {**FAST, "early_splat_elimination": False},
    "splat-fast-object": {**FAST, "sheets": "object-aligned"},
    "splat-fast-s0.55": {**FAST, "gaussian_sigma": 0.55},
    "splat-fast-resampled-grad": {**FAST, "gradient_grid": "resampled"},
    "splat-fast-s0.55-slab0.6": {**FAST, "gaussian_sigma": 0.55, "slab_width": 0.6},
    "splat-fast-r1.2-s0.5": {**FAST, "kernel_radius": 1.2, "gaussian_sigma": 0.5},
    # the kernel's cylinder shortened along the view (kernel_depth): fewer slabs per voxel
    "splat-fast-s0.55-slab0.6-d0.85": {**FAST, "gaussian_sigma": 0.55, "slab_width": 0.6,
                                       "kernel_depth": 0.85},
    "splat-fast-s0.55-slab0.6-d0.7": {**FAST, "gaussian_sigma": 0.55, "slab_width": 0.6,
                                      "kernel_depth": 0.7},
    "splat-fast-d0.85": {**FAST, "kernel_depth": 0.85},
    "splat-r1.58": {"kernel_radius": 1.58},
    "splat-kernel": {"relevance": "kernel"},
    "splat-no-ese": {"early_splat_elimination": False},
    "splat-object": {"sheets": "object-aligned"},
}


def _parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True, help="JSON file to write")
    p.add_argument("--scenes", default=",".join(SCENES))
    p.add_argument("--variants", default=",".join(VARIANTS),
                   help=f"comma-separated subset of {', '.join(VARIANTS)}")
    p.add_argument("--variant", action="append", default=[], metavar="NAME:KEY=V,KEY=V",
                   help="an extra splat variant (its own name and parameters)")
    p.add_argument("--threads", type=int, default=None, help="numba threads (default: "
                   "numba's)")
    p.add_argument("--popping-params", default="", metavar="KEY=V,KEY=V",
                   help="splat parameters of the popping rotation (both sheets options)")
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--views", type=int, default=24, help="fixed random views (24)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--reference-param", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--no-reference", action="store_true")
    cache = os.environ.get("VRBENCH_CACHE")
    p.add_argument("--reference-cache", type=Path,
                   default=Path(cache) / "splat_vs_raycast_refs" if cache else None,
                   help="folder keeping the reference images between runs (default: "
                   "$VRBENCH_CACHE/splat_vs_raycast_refs)")
    p.add_argument("--popping-scene", default="fuel", help="scene of the popping rotation "
                   "('' to skip)")
    p.add_argument("--popping-step", type=float, default=0.5)
    p.add_argument("--data-dir", type=Path, default=None)
    return p.parse_args(argv)


def _variants(args) -> dict:
    from _bench_support import parse_key_values

    out = {}
    for v in [v for v in args.variants.split(",") if v]:
        if v not in VARIANTS:
            raise SystemExit(f"unknown variant {v!r}; known: {', '.join(VARIANTS)} (or give "
                             "--variant NAME:KEY=V,...)")
        out[v] = VARIANTS[v]
    for text in args.variant:
        name, _, rest = text.partition(":")
        out[name] = parse_key_values([kv for kv in rest.split(",") if kv], "--variant")
    return out


def _references(scene, volume, scenario, cameras, args, reference_params, rec):
    """The reference images of the views, from ``--reference-cache`` where they were stored
    by an earlier run with the same scene, size, views and reference parameters."""
    import hashlib

    import numpy as np
    from vrbench_renderers.reference import ReferenceRenderer

    tag = hashlib.sha1(json.dumps([scene, args.size, args.views, reference_params],
                                  sort_keys=True).encode()).hexdigest()[:12]
    cache = args.reference_cache
    files = [cache / f"{scene}_{tag}_{i}.npy" for i in range(len(cameras))] if cache else []
    if files and all(f.exists() for f in files):
        rec["reference_cached"] = True
        return [np.load(f) for f in files]
    rr = ReferenceRenderer()
    prep = rr.prepare(volume, scenario, rr.make_params(reference_params))
    t0 = time.perf_counter()
    refs = [np.asarray(rr.render(prep, cam, args.size, args.size).image) for cam in cameras]
    rec["reference_s"] = time.perf_counter() - t0
    rec["reference_cached"] = False
    if cache:
        cache.mkdir(parents=True, exist_ok=True)
        for f, img in zip(files, refs, strict=True):
            np.save(f, img)
    return refs


def _cameras(volume, scenario, directions):
    from vrbench.camera import Camera

    return [Camera.looking_at_volume(d, volume.shape, volume.spacing, up=scenario.camera.up)
            for d in directions]


def _luminance(img) -> float:
    return float((0.2126 * img[..., 0] + 0.7152 * img[..., 1] + 0.0722 * img[..., 2]).mean())


def run_scene(scene, args, reference_params) -> dict:
    from _bench_support import load_volume, time_renderers, view_directions
    from vrbench_renderers.raycast import RaycastRenderer
    from vrbench_renderers.splat import SplatRenderer

    from vrbench.metrics import compare_images
    from vrbench.scenario import load_scenario

    scenario = load_scenario(HERE.parent / "scenarios" / "paper2000" / f"{scene}.toml")
    volume = load_volume(scenario, data_dir=args.data_dir)
    cameras = _cameras(volume, scenario, view_directions(args.views))
    renderers = {"raycast": RaycastRenderer()}
    params = {"raycast": RaycastRenderer.make_params({})}
    for v, kv in _variants(args).items():
        renderers[v] = SplatRenderer()
        params[v] = SplatRenderer.make_params(kv)
    timings = time_renderers(renderers, volume, scenario, params, cameras, args.size,
                             args.size, args.repeats)
    threads = _threads()
    rec = {"scene": scene, "shape_zyx": list(volume.shape), "spacing": list(volume.spacing),
           "renderers": {}}
    refs = []
    if not args.no_reference:
        refs = _references(scene, volume, scenario, cameras, args, reference_params, rec)
    base = timings["raycast"].median_frame_s
    for name, t in timings.items():
        r = {"params": params[name].model_dump(mode="json"), "prepare_s": t.prepare_s,
             "compile_s": t.compile_s, "median_frame_s": t.median_frame_s,
             "ratio_to_raycast": t.median_frame_s / base,
             "per_view_median_s": [statistics.median(v) for v in t.frame_s]}
        if refs:
            metrics = [compare_images(img, ref, background=scenario.background)
                       for img, ref in zip(t.images, refs, strict=True)]
            errs = [m["rmse"] for m in metrics]
            r["rmse_median"] = statistics.median(errs)
            r["rmse_per_view"] = errs
            flips = [m["flip"] for m in metrics]
            r["flip_median"] = statistics.median(flips)
            r["flip_per_view"] = flips
        if name != "raycast":
            c = {k: statistics.median(cv[k] for cv in t.counters) for k in t.counters[0]}
            r["counters_median"] = c
            px = [cv["splat_footprint_pixels"] for cv in t.counters]
            r["ns_per_footprint_pixel_core"] = statistics.median(
                statistics.median(v) * threads / max(p, 1) * 1e9
                for v, p in zip(t.frame_s, px, strict=True))
        rec["renderers"][name] = r
    if refs:
        rec["rmse_ratio_to_raycast"] = {
            n: r["rmse_median"] / rec["renderers"]["raycast"]["rmse_median"]
            for n, r in rec["renderers"].items()}
        rec["flip_ratio_to_raycast"] = {
            n: r["flip_median"] / rec["renderers"]["raycast"]["flip_median"]
            for n, r in rec["renderers"].items()}
    return rec


def popping(scene, args) -> dict:
    import numpy as np
    from _bench_support import load_volume
    from vrbench_renderers.splat import SplatRenderer

    from vrbench.scenario import load_scenario

    scenario = load_scenario(HERE.parent / "scenarios" / "paper2000" / f"{scene}.toml")
    volume = load_volume(scenario, data_dir=args.data_dir)
    n = int(round(10.0 / args.popping_step)) + 1
    angles = [40.0 + i * args.popping_step for i in range(n)]
    dirs = [(math.cos(math.radians(a)), math.sin(math.radians(a)), 0.3) for a in angles]
    cameras = _cameras(volume, scenario, dirs)
    out = {"scene": scene, "angles_deg": angles, "elevation_z": 0.3, "size": 128}
    for sheets in ("image-aligned", "object-aligned"):
        from _bench_support import parse_key_values

        kv = parse_key_values([x for x in args.popping_params.split(",") if x],
                              "--popping-params")
        r = SplatRenderer()
        prep = r.prepare(volume, scenario, r.make_params({**kv, "sheets": sheets}))
        images = [np.asarray(r.render(prep, cam, 128, 128).image) for cam in cameras]
        lum_img = [0.2126 * im[..., 0] + 0.7152 * im[..., 1] + 0.0722 * im[..., 2]
                   for im in images]
        lum = [float(x.mean()) for x in lum_img]
        rel = [abs(b - a) / max(a, 1e-12) for a, b in zip(lum, lum[1:], strict=False)]
        # per-pixel change: RMS of the luminance difference of consecutive frames, relative
        # to the frames' mean luminance
        rms = [float(np.sqrt(np.mean((b - a) ** 2))) / max(0.5 * (la + lb), 1e-12)
               for a, b, la, lb in zip(lum_img, lum_img[1:], lum, lum[1:], strict=False)]
        across = next(i for i in range(len(angles) - 1) if angles[i] < 45.0 <= angles[i + 1])
        mid = [a + args.popping_step / 2 for a in angles[:-1]]
        out[sheets] = {"mean_luminance": lum, "max_rel_change": max(rel),
                       "median_rel_change": statistics.median(rel),
                       "max_over_median": max(rel) / max(statistics.median(rel), 1e-12),
                       "angle_of_max_change": mid[rel.index(max(rel))],
                       "rel_change_across_45": rel[across],
                       "pixel_rms_change": rms,
                       "pixel_rms_change_across_45": rms[across],
                       "pixel_rms_change_median": statistics.median(rms),
                       "pixel_rms_across_45_over_median":
                           rms[across] / max(statistics.median(rms), 1e-12),
                       "angle_of_max_pixel_rms_change": mid[rms.index(max(rms))]}
    return out


def _threads() -> int:
    import numba

    return int(numba.get_num_threads())


def main(argv=None) -> int:
    from _bench_support import parse_key_values

    args = _parse_args(argv)
    if args.threads:
        import numba

        numba.set_num_threads(args.threads)
    reference_params = parse_key_values(args.reference_param, "--reference-param")
    result = {"benchmark": "splat_vs_raycast", "size": args.size, "views": args.views,
              "repeats": args.repeats, "reference_params": reference_params,
              "threads": _threads(), "machine": platform.node(), "cpu_count": os.cpu_count(),
              "load_before": os.getloadavg(), "scenes": []}
    for scene in [x for x in args.scenes.split(",") if x]:
        t0 = time.perf_counter()
        rec = run_scene(scene, args, reference_params)
        rec["wall_s"] = time.perf_counter() - t0
        rec["load_after"] = os.getloadavg()
        result["scenes"].append(rec)
        for n, r in rec["renderers"].items():
            print(f"{scene:15s} {n:20s} {r['median_frame_s'] * 1e3:9.1f} ms "
                  f"x{r['ratio_to_raycast']:6.2f}  rmse {r.get('rmse_median', float('nan')):.4f}"
                  f" x{rec.get('rmse_ratio_to_raycast', {}).get(n, float('nan')):5.2f}  flip "
                  f"{r.get('flip_median', float('nan')):.4f}"
                  f" x{rec.get('flip_ratio_to_raycast', {}).get(n, float('nan')):5.2f}",
                  flush=True)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1))
    if args.popping_scene:
        result["popping"] = popping(args.popping_scene, args)
        for k in ("image-aligned", "object-aligned"):
            v = result["popping"][k]
            print(f"popping {args.popping_scene} {k:15s} mean luminance change across 45: "
                  f"{v['rel_change_across_45']:.4f} (median step {v['median_rel_change']:.4f});"
                  f" per-pixel RMS change across 45: {v['pixel_rms_change_across_45']:.4f} "
                  f"(median {v['pixel_rms_change_median']:.4f}, largest at "
                  f"{v['angle_of_max_pixel_rms_change']:.2f} deg)", flush=True)
    result["load_after"] = os.getloadavg()
    args.out.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
