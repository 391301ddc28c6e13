"""How evenly shearwarp's compositing splits over two threads: a load-independent model.

Two-thread wall-clock timings mean little on a shared, loaded machine (a parallel region waits
for whichever thread the scheduler holds back). This script measures instead what decides
the split: it renders each view once through the plugin (capturing the arguments of
``_shearwarp_kernels.composite``), then times ``composite_band`` of every band alone, in thread
CPU time at one thread (minimum of ``--repeats``), and reports the speed-up two threads could
reach on the compositing, ``sum / max(thread 0's bands, thread 1's bands)``, for two
assignments of bands to threads:

- ``contiguous``: thread 0 the first half of the bands, thread 1 the rest (what numba's OpenMP
  layer does with a ``prange`` over bands, ``parallel_chunksize(1)`` or not);
- ``interleaved``: thread ``k`` the bands ``k, k + 2, ...`` (what ``composite`` does since the
  round-7 change: a ``prange`` over the thread count).

It ignores everything outside the compositing (shade table, warp, Python), the cost of the
parallel region and contention between the threads for memory::

    python benchmarks/shearwarp_band_balance.py --views 12 --out reports/shearwarp/band_balance.json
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

SCENES = ("aneurism", "neghip", "skull", "fuel", "shockwave", "marschner_lobb")


def band_times(sk, args, repeats: int):
    """Thread CPU seconds of each band of one captured ``composite`` call (minimum of
    ``repeats``)."""
    enc, view, img, bufs, links, dirties, counters = args[:7]
    best = [float("inf")] * bufs.shape[0]
    for _ in range(repeats):
        for bi in range(bufs.shape[0]):
            t0 = time.thread_time()
            sk.composite_band(bi, enc, view, img, bufs, links, dirties, counters)
            best[bi] = min(best[bi], time.thread_time() - t0)
    return best


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", nargs="*", default=list(SCENES), choices=SCENES)
    p.add_argument("--views", type=int, default=12)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)

    import numba
    from _bench_support import load_volume
    from vrbench_renderers import _shearwarp_kernels as sk
    from vrbench_renderers.shearwarp import ShearWarpRenderer

    from vrbench.camera import Camera
    from vrbench.scenario import load_scenario
    from vrbench.views import random_views

    numba.set_num_threads(1)
    captured = []
    composite = sk.composite

    def capture(*a):
        captured.append(a)
        return composite(*a)

    sk.composite = capture
    results = {"loadavg_start": os.getloadavg(), "scenes": {}}
    try:
        for scene in args.scenes:
            sc = load_scenario(HERE.parent / "scenarios" / "paper2000" / f"{scene}.toml")
            vol = load_volume(sc)
            r = ShearWarpRenderer()
            prep = r.prepare(vol, sc, r.make_params({}))
            rows = []
            for d in random_views(24)[:args.views]:
                cam = Camera.looking_at_volume(d, vol.shape, vol.spacing, up=sc.camera.up)
                captured.clear()
                r.render(prep, cam, args.size, args.size)
                t = band_times(sk, captured[0], args.repeats)
                total, half = sum(t), (len(t) + 1) // 2
                rows.append({"bands": len(t), "composite_s": total,
                             "contiguous": total / max(sum(t[:half]), sum(t[half:])),
                             "interleaved": total / max(sum(t[0::2]), sum(t[1::2]))})
            summary = {k: statistics.median(row[k] for row in rows)
                       for k in ("bands", "composite_s", "contiguous", "interleaved")}
            summary["contiguous_min"] = min(row["contiguous"] for row in rows)
            summary["interleaved_min"] = min(row["interleaved"] for row in rows)
            results["scenes"][scene] = {"views": rows, "median": summary}
            print(f"{scene:15s} bands {summary['bands']:5.0f}  compositing "
                  f"{summary['composite_s'] * 1e3:5.2f} ms  two-thread speed-up: contiguous "
                  f"{summary['contiguous']:.2f} (worst {summary['contiguous_min']:.2f}), "
                  f"interleaved {summary['interleaved']:.2f} "
                  f"(worst {summary['interleaved_min']:.2f})", flush=True)
    finally:
        sk.composite = composite
    results["loadavg_end"] = os.getloadavg()
    if args.out:
        args.out.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
