"""splat against raycast at 1 and 2 numba threads: wall and process CPU time, one process.

A quick check of the splatter's thread scaling and its ratio to the raycaster, cheaper than
``splat_vs_raycast.py`` (no references, no error): per scene, ``--views`` fixed random views at
``--size``; the thread counts 1, 2, 1, 2 in turn, in each round per renderer one untimed
warm-up render of every view, then ``--repeats`` passes over the views; per round the median
wall and CPU time of a frame. Prints one line per (renderer, threads) with its rounds;
``--out`` writes JSON.

Usage::

    python benchmarks/splat_threads.py --scenes aneurism,skull --out /tmp/threads.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
FAST = "kernel_radius=1.3,gaussian_sigma=0.45,relevance=kernel,slab_width=0.7"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenes", default="aneurism,skull")
    p.add_argument("--views", type=int, default=4)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--params", default=FAST, help="splat parameters K=V,K=V")
    p.add_argument("--out", type=Path)
    args = p.parse_args(argv)

    import numba
    from _bench_support import load_volume, parse_key_values, view_directions
    from vrbench_renderers.raycast import RaycastRenderer
    from vrbench_renderers.splat import SplatRenderer

    from vrbench.camera import Camera
    from vrbench.scenario import load_scenario

    kv = parse_key_values([x for x in args.params.split(",") if x], "--params")
    result = {"load_before": os.getloadavg(), "params": kv, "scenes": {}}
    for scene in args.scenes.split(","):
        sc = load_scenario(HERE.parent / "scenarios" / "paper2000" / f"{scene}.toml")
        vol = load_volume(sc)
        cams = [Camera.looking_at_volume(d, vol.shape, vol.spacing, up=sc.camera.up)
                for d in view_directions(args.views)]
        rends = {"splat": SplatRenderer(), "raycast": RaycastRenderer()}
        preps = {"splat": rends["splat"].prepare(vol, sc, rends["splat"].make_params(kv)),
                 "raycast": rends["raycast"].prepare(vol, sc,
                                                     rends["raycast"].make_params({}))}
        rec = {}
        for threads in (1, 2, 1, 2):
            numba.set_num_threads(threads)
            for name, r in rends.items():
                for cam in cams:
                    r.render(preps[name], cam, args.size, args.size)
                wall, cpu = [], []
                for _ in range(args.repeats):
                    for cam in cams:
                        t0, c0 = time.perf_counter(), time.process_time()
                        r.render(preps[name], cam, args.size, args.size)
                        wall.append(time.perf_counter() - t0)
                        cpu.append(time.process_time() - c0)
                rec.setdefault(f"{name}@{threads}", []).append(
                    {"wall_median_s": statistics.median(wall),
                     "cpu_median_s": statistics.median(cpu)})
        for key, rounds in rec.items():
            print(f"{scene:9s} {key:10s} " + " | ".join(
                f"wall {x['wall_median_s'] * 1e3:6.1f} ms cpu {x['cpu_median_s'] * 1e3:6.1f} ms"
                for x in rounds), flush=True)
        result["scenes"][scene] = rec
    result["load_after"] = os.getloadavg()
    print("load", result["load_before"], result["load_after"])
    if args.out:
        args.out.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
