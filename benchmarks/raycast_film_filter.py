"""Time the film's reconstruction filter (``vrbench.kernels.film.filter_image``) as raycast applies
it: pbrt-v4's Gaussian (sigma 0.5, radius 1.5: 3 taps) on float32 RGBA images of ``--sizes``
pixels square. Per size: one untimed call (compile or cache load), then ``--repeats`` timed
calls, each timed by the wall clock and by the process's CPU time (on a busy machine the wall
clock also counts the spells the process waits for a core; CPU time counts every thread's
work); reported per clock: median, minimum and the 90th percentile in milliseconds, with
``/proc/loadavg`` before and after and the file of the filter module measured.

Usage::

    python benchmarks/raycast_film_filter.py --out reports/raycast_speed/film_filter.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--sizes", default="256,512")
    p.add_argument("--repeats", type=int, default=200)
    args = p.parse_args()

    from vrbench.kernels import film
    from vrbench.kernels.film import filter_image, gaussian_taps

    taps = gaussian_taps(0.5, 1.5)
    result = {"loadavg_before": Path("/proc/loadavg").read_text().strip(), "taps": list(taps),
              "module": film.__file__, "sizes": {}}
    for size in (int(s) for s in args.sizes.split(",")):
        img = np.random.default_rng(0).random((size, size, 4)).astype(np.float32)
        filter_image(img, taps)
        wall, cpu = [], []
        for _ in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            filter_image(img, taps)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        entry = {}
        for clock, times in (("wall", wall), ("cpu", cpu)):
            ms = np.asarray(times) * 1e3
            entry[clock] = {"median_ms": float(np.median(ms)), "min_ms": float(ms.min()),
                            "p90_ms": float(np.percentile(ms, 90))}
            print(f"{size}^2 {clock:4s}: median {np.median(ms):.3f} ms, min {ms.min():.3f} ms, "
                  f"p90 {np.percentile(ms, 90):.3f} ms")
        result["sizes"][size] = entry
    result["loadavg_after"] = Path("/proc/loadavg").read_text().strip()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
