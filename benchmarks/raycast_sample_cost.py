"""raycast's cost per sample: the frame's CPU time and the marching kernel's, per reconstructed
sample (issue 18's ns per sample per core).

Per scene (``scenarios/paper2000/<stem>.toml`` or a path to a scenario) raycast is prepared at
its defaults (``KEY=VALUE`` arguments after the scenes override them); each of 3 fixed views
(256², ``--magnification``) is rendered once untimed (compile, warm-up), then ``--repeats``
times, timing the whole ``render`` call and, inside it, the call of
``_raycast_kernels.render_view`` with the process's CPU time (run with
``NUMBA_NUM_THREADS=1`` for a per-core figure). Printed per view: the minimum frame and kernel
times, the samples reconstructed (the ``samples_reconstructed`` counter) and the kernel's and
the frame's nanoseconds per sample. Import another version with
``PYTHONPATH=<root>:<root>/plugins`` (and its own ``NUMBA_CACHE_DIR``) to compare two in turn.

Usage::

    NUMBA_NUM_THREADS=1 python benchmarks/raycast_sample_cost.py shockwave,neghip
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def main(argv=None) -> int:
    from _bench_support import default_data_dir, parse_key_values, view_directions
    from vrbench_renderers import _raycast_kernels as rk

    from vrbench.camera import Camera
    from vrbench.datasets import load_volume
    from vrbench.plugins import default_renderer_registry
    from vrbench.scenario import load_scenario

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", help="comma-separated scene stems or scenario paths")
    ap.add_argument("params", nargs="*", help="raycast KEY=VALUE")
    ap.add_argument("--magnification", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--views", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    kernel_s = [0.0]
    kernel = rk.render_view

    def timed_kernel(*a):
        t0 = time.process_time()
        result = kernel(*a)
        kernel_s[0] += time.process_time() - t0
        return result

    rk.render_view = timed_kernel
    cls = default_renderer_registry().get("raycast")
    params = cls.make_params(parse_key_values(args.params, "params"))
    renderer = cls()
    records = []
    print(f"loadavg {os.getloadavg()}", flush=True)
    for scene in args.scenes.split(","):
        path = Path(scene) if scene.endswith(".toml") else (
            HERE.parent / "scenarios" / "paper2000" / f"{scene}.toml")
        sc = load_scenario(path)
        vol = load_volume(sc.data, data_dir=default_data_dir())
        prepared = renderer.prepare(vol, sc, params)
        for i, d in enumerate(view_directions(args.views)):
            cam = Camera.looking_at_volume(d, vol.shape, vol.spacing,
                                           magnification=args.magnification,
                                           projection=sc.camera.projection,
                                           fov_deg=sc.camera.fov_deg, up=sc.camera.up)
            out = renderer.render(prepared, cam, 256, 256)
            frames, kernels = [], []
            for _ in range(args.repeats):
                kernel_s[0] = 0.0
                t0 = time.process_time()
                out = renderer.render(prepared, cam, 256, 256)
                frames.append(time.process_time() - t0)
                kernels.append(kernel_s[0])
            n = out.counters["samples_reconstructed"]
            rec = {"scene": path.stem, "view": i, "frame_s": min(frames),
                   "kernel_s": min(kernels), "samples": n,
                   "kernel_ns_per_sample": min(kernels) * 1e9 / max(n, 1.0),
                   "frame_ns_per_sample": min(frames) * 1e9 / max(n, 1.0),
                   "counters": out.counters}
            records.append(rec)
            print(f"{path.stem:15s} view {i}  frame {rec['frame_s'] * 1e3:7.2f} ms  kernel "
                  f"{rec['kernel_s'] * 1e3:7.2f} ms  samples {n:9.0f}  ns/sample kernel "
                  f"{rec['kernel_ns_per_sample']:6.1f} frame {rec['frame_ns_per_sample']:6.1f}",
                  flush=True)
    print(f"loadavg {os.getloadavg()}", flush=True)
    if args.out:
        args.out.write_text(json.dumps({"argv": sys.argv, "loadavg": os.getloadavg(),
                                        "records": records}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
