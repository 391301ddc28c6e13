"""The findings of 3D texture slicing (``texslice``): speed against the raycaster, and the quality
limits of the texture hardware the paper used (framebuffer precision, colour bleeding).

Four measurements, all through the plugin interface, in one process:

1. **Time per frame against the raycaster at the same sample count** (``--scenes``, default
   shockwave and fuel; ``--size`` pixels square; ``--views`` fixed random views): ``texslice``
   at its defaults (slices 1 voxel apart, 8 bits) against ``raycast`` at step 1 voxel with its
   accelerations (early termination, empty-space skipping) and ``raycast`` brute force
   (``skip_empty = false, termination = 1, refine = 1``: every lattice point of every ray, the
   work texture slicing does). Renderers take turns view by view
   (``_bench_support.time_renderers``), one untimed warm-up render each (the first is the
   compile), ``--repeats`` timed renders. Reported: median frame times, the median of the
   per-view ratios, texslice's fragments and raycast's reconstructed samples per frame, and
   texslice's fragments per second per core (``fragments / (frame time * threads)``).
2. **Error against framebuffer bits and slice count** on the same scenes: ``texslice`` at every
   ``framebuffer_bits`` in 8, 10, 12, 16, float and ``slice_spacing`` in 2, 1, 0.5, 0.25 voxels,
   RMSE (linear RGB over the scene's background, :func:`vrbench.metrics.compare_images`)
   against the ``reference`` renderer at its defaults and against the float framebuffer at the
   same spacing (the rounding error alone); also with ``opacity_weighted = true``.
3. **Colour bleeding** on a built scene: a thin opaque red layer (2 voxels) between transparent
   regions whose transfer-function colour is blue (the colour turns red where the opacity
   starts, so the post-classified reference shows no blue), seen nearly along the layer's
   normal; with
   and without opacity weighting (float framebuffer, and 8 bits): the blue share of the covered
   pixels' colour, the RMSE between the pair and against the (post-classified) reference. The
   pair is written as PNGs (``bleeding_pair.png``: not weighted left, weighted right).
4. The same pair on ``fuel`` (RMSE against the reference).

Usage::

    python benchmarks/texslice_findings.py --out reports/texslice/findings.json
    python benchmarks/texslice_findings.py --out reports/texslice/bleeding.json \
        --scenes fuel --skip timing,error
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

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench_support import (  # noqa: E402
    SCENARIO_DIR,
    load_volume,
    time_renderers,
    view_directions,
)

BITS = (8, 10, 12, 16, "float")
SPACINGS = (2.0, 1.0, 0.5, 0.25)


def _args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, help="JSON file to write (PNGs go next to it)")
    p.add_argument("--scenes", default="shockwave,fuel")
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--views", type=int, default=3, help="views of the timing")
    p.add_argument("--error-views", type=int, default=2, help="views of the error sweep")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--skip", default="", help="comma list of parts to skip: timing,error,bleeding")
    return p.parse_args(argv)


def _camera(volume, direction):
    from vrbench.camera import Camera

    return Camera.looking_at_volume(direction, volume.shape, volume.spacing)


def _rmse(image, reference, background) -> float:
    from vrbench.metrics import compare_images

    return float(compare_images(image, reference, background=background)["rmse"])


def _reference(volume, scenario, camera, size, cache: dict, key):
    if key not in cache:
        from vrbench_renderers.reference import ReferenceRenderer

        r = ReferenceRenderer()
        p = r.prepare(volume, scenario, r.make_params({}))
        t = time.perf_counter()
        cache[key] = r.render(p, camera, size, size).image
        print(f"  reference {key}: {time.perf_counter() - t:.1f} s", flush=True)
    return cache[key]


def timing(scene, volume, scenario, args, threads):
    from vrbench_renderers.raycast import RaycastRenderer
    from vrbench_renderers.texslice import TexsliceRenderer

    renderers = {"texslice": TexsliceRenderer(), "raycast": RaycastRenderer(),
                 "raycast-bruteforce": RaycastRenderer()}
    params = {"texslice": TexsliceRenderer.make_params({}),
              "raycast": RaycastRenderer.make_params({"step": 1.0}),
              "raycast-bruteforce": RaycastRenderer.make_params(
                  {"step": 1.0, "skip_empty": False, "termination": 1.0, "refine": 1})}
    cams = [_camera(volume, d) for d in view_directions(args.views)]
    t = time_renderers(renderers, volume, scenario, params, cams, args.size, args.size,
                       args.repeats)
    rec = {"views": args.views, "repeats": args.repeats, "size": args.size}
    for name, tm in t.items():
        rec[name] = {"median_frame_s": tm.median_frame_s, "prepare_s": tm.prepare_s,
                     "compile_s": tm.compile_s,
                     "per_view_median_s": [statistics.median(v) for v in tm.frame_s],
                     "counters": tm.counters}
    ts = rec["texslice"]["per_view_median_s"]
    for peer in ("raycast", "raycast-bruteforce"):
        ratios = [a / b for a, b in zip(ts, rec[peer]["per_view_median_s"], strict=True)]
        rec[f"texslice_over_{peer}_median_ratio"] = statistics.median(ratios)
    frags = [c["fragments"] for c in t["texslice"].counters]
    rec["texslice_fragments_per_frame"] = statistics.median(frags)
    rec["raycast_bruteforce_samples_per_frame"] = statistics.median(
        c["samples_reconstructed"] for c in t["raycast-bruteforce"].counters)
    rec["raycast_samples_per_frame"] = statistics.median(
        c["samples_reconstructed"] for c in t["raycast"].counters)
    rec["texslice_fragments_per_s_per_core"] = statistics.median(
        f / (s * threads) for f, s in zip(frags, ts, strict=True))
    rec["texslice_ns_per_fragment_per_core"] = 1e9 / rec["texslice_fragments_per_s_per_core"]
    rb = rec["raycast-bruteforce"]["per_view_median_s"]
    rbs = [c["samples_reconstructed"] for c in t["raycast-bruteforce"].counters]
    rec["raycast_bruteforce_ns_per_sample_per_core"] = statistics.median(
        s * threads / n * 1e9 for s, n in zip(rb, rbs, strict=True))
    print(f"  timing {scene}: texslice {rec['texslice']['median_frame_s'] * 1e3:.1f} ms, "
          f"raycast {rec['raycast']['median_frame_s'] * 1e3:.1f} ms, brute "
          f"{rec['raycast-bruteforce']['median_frame_s'] * 1e3:.1f} ms; "
          f"{rec['texslice_ns_per_fragment_per_core']:.1f} ns/fragment/core", flush=True)
    return rec


def error_sweep(scene, volume, scenario, args, refs):
    from vrbench_renderers.texslice import TexsliceRenderer

    r = TexsliceRenderer()
    bg = scenario.background
    rows = []
    for v, direction in enumerate(view_directions(args.error_views)):
        cam = _camera(volume, direction)
        ref = _reference(volume, scenario, cam, args.size, refs, (scene, v))
        for weighted in (False, True):
            for spacing in SPACINGS:
                if weighted and spacing != 1.0:
                    continue
                images = {}
                for bits in BITS[::-1]:  # float first
                    p = r.prepare(volume, scenario, r.make_params(
                        {"framebuffer_bits": bits, "slice_spacing": spacing,
                         "opacity_weighted": weighted}))
                    out = r.render(p, cam, args.size, args.size)
                    images[bits] = out.image
                    rows.append({"view": v, "opacity_weighted": weighted,
                                 "slice_spacing": spacing, "framebuffer_bits": bits,
                                 "slices": out.counters["slices"],
                                 "rmse_vs_reference": _rmse(out.image, ref, bg),
                                 "rmse_vs_float": _rmse(out.image, images["float"], bg),
                                 "mean_alpha": float(out.image[..., 3].mean())})
        print(f"  errors {scene} view {v} done", flush=True)
    return rows


def bleeding_scene():
    from vrbench.scenario import scenario_from_dict
    from vrbench.volume import Volume

    data = np.zeros((48, 40, 40), dtype=np.float32)
    data[22:24] = 1.0
    vol = Volume("built/red_layer", data, spacing=(1.0, 1.0, 1.0))
    sc = scenario_from_dict({
        "name": "built/red_layer", "data": {"dataset": "sphere_shell"},
        "classification": {"opacity": [[0.0, 0.0], [0.55, 0.0], [1.0, 0.9]],
                           "color": [[0.0, 0.0, 0.0, 1.0], [0.5, 0.0, 0.0, 1.0],
                                     [0.55, 1.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0]]}})
    return vol, sc


def bleeding(volume, scenario, name, args, outdir: Path, refs, direction):
    from vrbench_renderers.texslice import TexsliceRenderer

    from vrbench.imageio import write_png

    r = TexsliceRenderer()
    cam = _camera(volume, direction)
    bg = scenario.background
    ref = _reference(volume, scenario, cam, args.size, refs, (name, "bleeding"))
    rec = {"view": [float(x) for x in direction]}
    for bits in ("float", 8):
        imgs = {}
        for weighted in (False, True):
            p = r.prepare(volume, scenario, r.make_params(
                {"framebuffer_bits": bits, "opacity_weighted": weighted}))
            img = r.render(p, cam, args.size, args.size).image
            imgs[weighted] = img
            covered = img[..., 3] > 0.5
            blue = img[..., 2][covered] / img[..., 3][covered]
            rgb = img[..., :3][covered] / img[..., 3][covered][:, None]
            rec[f"{bits}_{'weighted' if weighted else 'plain'}"] = {
                "covered_pixels": int(covered.sum()),
                "mean_blue_share": float(blue.mean()) if blue.size else math.nan,
                "mean_colour": rgb.mean(0).tolist() if blue.size else None,
                "rmse_vs_reference": _rmse(img, ref, bg)}
        rec[f"{bits}_rmse_plain_vs_weighted"] = _rmse(imgs[False], imgs[True], bg)
        if bits == "float":
            write_png(outdir / f"{name.replace('/', '_')}_plain.png", imgs[False], bg)
            write_png(outdir / f"{name.replace('/', '_')}_weighted.png", imgs[True], bg)
            pair = np.concatenate([imgs[False], np.zeros((args.size, 8, 4), np.float32),
                                   imgs[True]], axis=1)
            pair[:, args.size:args.size + 8] = [1, 1, 1, 1]
            write_png(outdir / f"{name.replace('/', '_')}_pair.png", pair, bg)
    write_png(outdir / f"{name.replace('/', '_')}_reference.png", ref, bg)
    print(f"  bleeding {name}: {json.dumps(rec)[:400]}", flush=True)
    return rec


def main(argv=None):
    import numba

    from vrbench.scenario import load_scenario

    args = _args(argv)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    skip = set(filter(None, args.skip.split(",")))
    threads = numba.get_num_threads()
    result = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                          "numba_threads": threads,
                          "load_before": os.getloadavg()},
              "args": vars(args), "scenes": {}}
    refs: dict = {}
    for scene in args.scenes.split(","):
        sc = load_scenario(SCENARIO_DIR / f"{scene}.toml")
        vol = load_volume(sc)
        rec = result["scenes"][scene] = {"dims": list(vol.dims)}
        if "timing" not in skip:
            rec["timing"] = timing(scene, vol, sc, args, threads)
        if "error" not in skip:
            rec["errors"] = error_sweep(scene, vol, sc, args, refs)
        if "bleeding" not in skip and scene == "fuel":
            rec["bleeding"] = bleeding(vol, sc, "fuel", args, out.parent, refs,
                                       view_directions(1)[0])
    if "bleeding" not in skip:
        vol, sc = bleeding_scene()
        result["bleeding_built"] = bleeding(vol, sc, "built_red_layer", args, out.parent, refs,
                                            (0.15, 0.25, 1.0))
    result["machine"]["load_after"] = os.getloadavg()
    out.write_text(json.dumps(result, indent=1, default=float))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
