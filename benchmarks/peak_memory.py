"""Peak memory of each renderer rendering one paper scene at 2048x2048 (issue 16, item 3).

Each renderer runs in a fresh subprocess: load the scenario's volume, ``prepare``, one warm-up
render at 64x64 (numba compilation, first-touch allocations), then the measured render at
``--size`` (default 2048) pixels square. Two figures per renderer:

``tracemalloc_peak_mib``
    Peak of the Python-heap and numpy allocations that ``tracemalloc`` traces during the
    measured render (numpy reports its array buffers to tracemalloc). Memory that numba's
    runtime (arrays allocated inside ``@njit`` code), VTK or VolPack allocate in C is not traced.
``rss_peak_delta_mib``
    Peak resident set size during the measured render minus the RSS just before it, sampled
    every 2 ms from ``/proc/self/statm`` in a background thread: every allocation, the native
    ones included (a spike shorter than 2 ms can be missed). Also ``rss_before_mib``, the RSS
    with the volume loaded and the renderer prepared and warmed up, and ``ru_maxrss_mib``, the
    process's lifetime peak (``getrusage``).

The output image alone is 2048 * 2048 * 4 float32 = 64 MiB.

Usage::

    python benchmarks/peak_memory.py [--scenario scenarios/paper2000/fuel.toml] [--size 2048]
        [--renderer NAME ...] [--param NAME:KEY=VALUE ...] [--out reports/property/peak.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))

MIB = 1024.0 * 1024.0
#: Parameters the measurement uses instead of the defaults, and why (stated in the output).
DEFAULT_OVERRIDES = {
    "reference": ({"supersampling": 1, "refine_threshold": 1.0},
                  "25 rays per pixel and adaptive refinement take tens of minutes at 2048^2; "
                  "one ray per pixel, no refinement"),
}


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


class _RssSampler(threading.Thread):
    def __init__(self, period_s: float = 0.002):
        super().__init__(daemon=True)
        self.period_s = period_s
        self.peak = _rss_bytes()
        self._done = threading.Event()

    def run(self) -> None:
        while not self._done.is_set():
            self.peak = max(self.peak, _rss_bytes())
            time.sleep(self.period_s)

    def stop(self) -> int:
        self._done.set()
        self.join()
        self.peak = max(self.peak, _rss_bytes())
        return self.peak


def measure_one(name: str, scenario_path: str, size: int, params: dict) -> dict:
    """Measure ``name`` in this process (the ``--child`` side)."""
    import tracemalloc

    import numpy as np
    from _bench_support import load_volume

    from vrbench.camera import Camera
    from vrbench.plugins import default_renderer_registry
    from vrbench.scenario import load_scenario

    scenario = load_scenario(scenario_path)
    volume = load_volume(scenario)
    cls = default_renderer_registry().get(name)
    reason = cls.unavailable_reason()
    if reason is not None:
        return {"renderer": name, "skipped": f"unavailable: {reason}"}
    renderer = cls()
    p = cls.make_params(params)
    prepared = renderer.prepare(volume, scenario, p)
    camera = Camera.looking_at_volume((0.48, -0.64, 0.6), volume.shape, volume.spacing,
                                      projection=scenario.camera.projection,
                                      fov_deg=scenario.camera.fov_deg, up=scenario.camera.up)
    renderer.render(prepared, camera, 64, 64)  # warm-up: compilation, first-touch allocations
    rss_before = _rss_bytes()
    sampler = _RssSampler()
    tracemalloc.start()
    sampler.start()
    t0 = time.perf_counter()
    out = renderer.render(prepared, camera, size, size)
    seconds = time.perf_counter() - t0
    peak_rss = sampler.stop()
    _, traced_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    image = out.image
    return {
        "renderer": name,
        "params": p.model_dump(mode="json"),
        "size": size,
        "render_s": round(seconds, 3),
        "tracemalloc_peak_mib": round(traced_peak / MIB, 1),
        "rss_before_mib": round(rss_before / MIB, 1),
        "rss_peak_delta_mib": round((peak_rss - rss_before) / MIB, 1),
        "ru_maxrss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1),
        "image_mib": round(image.nbytes / MIB, 1),
        "image_ok": bool(image.shape == (size, size, 4) and np.isfinite(image).all()),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default=str(REPO / "scenarios" / "paper2000" / "fuel.toml"))
    ap.add_argument("--size", type=int, default=2048)
    ap.add_argument("--renderer", action="append", help="renderer name (default: all)")
    ap.add_argument("--param", action="append", default=[],
                    help="NAME:KEY=VALUE, a parameter of renderer NAME (JSON value)")
    ap.add_argument("--out", help="write the results as JSON here")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--child-params", default="{}", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)

    if args.child:
        result = measure_one(args.child, args.scenario, args.size, json.loads(args.child_params))
        print(json.dumps(result))
        return 0

    from _bench_support import parse_key_values

    from vrbench.plugins import default_renderer_registry

    names = args.renderer or default_renderer_registry().names()
    given: dict[str, dict] = {}
    for item in args.param:
        name, _, kv = item.partition(":")
        given.setdefault(name, {}).update(parse_key_values([kv], "--param"))
    with open("/proc/loadavg") as f:
        load = f.read().split()[:3]
    results = []
    for name in names:
        params, why = DEFAULT_OVERRIDES.get(name, ({}, None))
        params = {**params, **given.get(name, {})}
        cmd = [sys.executable, __file__, "--child", name, "--scenario", args.scenario,
               "--size", str(args.size), "--child-params", json.dumps(params)]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            res = {"renderer": name, "error": proc.stderr.strip().splitlines()[-1:]}
        else:
            res = json.loads(proc.stdout.strip().splitlines()[-1])
        if why and name not in given:
            res["params_note"] = why
        results.append(res)
        print(json.dumps(res), flush=True)
    doc = {"scenario": str(Path(args.scenario).relative_to(REPO)) if
           Path(args.scenario).resolve().is_relative_to(REPO) else args.scenario,
           "size": args.size, "view_direction": [0.48, -0.64, 0.6], "magnification": 1.0,
           "loadavg_at_start": load, "machine": platform.machine(),
           "python": platform.python_version(), "results": results}
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
