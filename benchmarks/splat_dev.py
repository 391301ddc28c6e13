"""Quick development comparison of splat variants against raycast on one or two paper scenes.

Per scene and view: raycast and each splat variant in turn (alternating order per view), one
untimed warm-up render and ``--repeats`` timed renders (the fastest counts; process CPU
time unless ``--wall``), at ``--threads`` numba threads. Error
is RMSE and FLIP (``vrbench.metrics.compare_images``) against ``reference`` images cached under
``$VRBENCH_CACHE/splat_dev_refs`` (computed once per scene, view count, size and reference
parameters). Prints one line per renderer; ``--out`` also writes JSON. Not the issue's
measurement (that is ``splat_vs_raycast.py``): a tool for comparing variants while developing.

Usage::

    python benchmarks/splat_dev.py --scenes aneurism --views 4 --threads 1 \
        --variant base: --variant r158:kernel_radius=1.58
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def _variant(text: str):
    name, _, rest = text.partition(":")
    from _bench_support import parse_key_values

    items = [kv for kv in rest.split(",") if kv]
    return name, parse_key_values(items, "--variant")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenes", default="aneurism,skull")
    p.add_argument("--views", type=int, default=4)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--repeats", type=int, default=1)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--variant", action="append", default=[], metavar="NAME:K=V,K=V")
    p.add_argument("--reference-ss", type=int, default=2)
    p.add_argument("--no-raycast", action="store_true")
    p.add_argument("--wall", action="store_true", help="wall time instead of CPU time")
    p.add_argument("--flip", action="store_true", help="also FLIP (slower)")
    p.add_argument("--out", type=Path)
    args = p.parse_args(argv)

    import numba
    from _bench_support import load_volume, view_directions
    from vrbench_renderers.raycast import RaycastRenderer
    from vrbench_renderers.reference import ReferenceRenderer
    from vrbench_renderers.splat import SplatRenderer

    from vrbench.camera import Camera
    from vrbench.metrics import compare_images, composite_over, root_mean_square_error
    from vrbench.scenario import load_scenario

    numba.set_num_threads(args.threads)
    # CPU time of the process: less disturbed by other processes than wall time on a loaded
    # machine (the renderers' own threads all count)
    clock = time.perf_counter if args.wall else time.process_time
    variants = dict(_variant(v) for v in (args.variant or ["splat:"]))
    cache = Path(os.environ.get("VRBENCH_CACHE", "/tmp/vrcache")) / "splat_dev_refs"
    cache.mkdir(parents=True, exist_ok=True)
    result = {"load_before": os.getloadavg(), "threads": args.threads, "scenes": {}}
    for scene in args.scenes.split(","):
        sc = load_scenario(HERE.parent / "scenarios" / "paper2000" / f"{scene}.toml")
        vol = load_volume(sc)
        cams = [Camera.looking_at_volume(d, vol.shape, vol.spacing, up=sc.camera.up)
                for d in view_directions(args.views)]
        refs = []
        for i, cam in enumerate(cams):
            f = cache / f"{scene}_{args.size}_ss{args.reference_ss}_v{i}.npy"
            if not f.exists():
                rr = ReferenceRenderer()
                prep = rr.prepare(vol, sc, rr.make_params({"supersampling": args.reference_ss}))
                np.save(f, np.asarray(rr.render(prep, cam, args.size, args.size).image))
            refs.append(np.load(f))
        rends = {} if args.no_raycast else {"raycast": (RaycastRenderer(), {})}
        for n, kv in variants.items():
            rends[n] = (SplatRenderer(), kv)
        preps = {}
        for n, (r, kv) in rends.items():
            t0 = time.perf_counter()
            preps[n] = r.prepare(vol, sc, r.make_params(kv))
            preps[n] = (preps[n], time.perf_counter() - t0)
        times = {n: [] for n in rends}
        errs = {n: [] for n in rends}
        flips = {n: [] for n in rends}
        counters = {n: [] for n in rends}
        names = list(rends)
        for i, cam in enumerate(cams):
            for n in (names if i % 2 == 0 else names[::-1]):
                r = rends[n][0]
                r.render(preps[n][0], cam, args.size, args.size)
                ts = []
                for _ in range(args.repeats):
                    t0 = clock()
                    out = r.render(preps[n][0], cam, args.size, args.size)
                    ts.append(clock() - t0)
                times[n].append(min(ts))
                img = np.asarray(out.image)
                if args.flip:
                    m = compare_images(img, refs[i], background=sc.background)
                    errs[n].append(m["rmse"])
                    flips[n].append(m["flip"])
                else:
                    errs[n].append(root_mean_square_error(
                        composite_over(img, sc.background), composite_over(refs[i],
                                                                           sc.background)))
                counters[n].append(out.counters)
        rec = {}
        base_t = statistics.median(times["raycast"]) if "raycast" in times else None
        base_e = statistics.median(errs["raycast"]) if "raycast" in errs else None
        for n in names:
            t = statistics.median(times[n])
            e = statistics.median(errs[n])
            rec[n] = {"params": rends[n][1], "prepare_s": preps[n][1], "median_s": t,
                      "times": times[n], "rmse_median": e, "rmse": errs[n],
                      "flip_median": statistics.median(flips[n]) if flips[n] else None,
                      "counters_view0": counters[n][0]}
            fp = counters[n][0].get("splat_footprint_pixels")
            print(f"{scene:9s} {n:14s} {t * 1e3:8.1f} ms"
                  + (f" x{t / base_t:6.2f}" if base_t else "")
                  + f"  rmse {e:.4f}" + (f" x{e / base_e:5.2f}" if base_e else "")
                  + (f" flip {rec[n]['flip_median']:.4f}" if flips[n] else "")
                  + (f"  fp_px {fp:.3g} vox {counters[n][0].get('voxels_projected'):.3g}"
                     if fp is not None else "")
                  + f"  prep {preps[n][1]:.1f}s", flush=True)
        result["scenes"][scene] = rec
    result["load_after"] = os.getloadavg()
    print("load", result["load_before"], result["load_after"])
    if args.out:
        args.out.write_text(json.dumps(result, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
