"""raycast's frame time and CPU time per frame at its default thread count, to compare OpenMP
wait policies: run it twice, alternating, with and without ``OMP_WAIT_POLICY=PASSIVE`` in the
environment (libgomp reads it when numba loads its thread pool). Shockwave and neghip at
256², 2 fixed views, one untimed render each, then 16 timed renders; prints the policy, the
1-minute load average and per scene the median wall and CPU milliseconds per frame.

Usage::

    for i in 1 2; do python benchmarks/raycast_wait_policy_probe.py
                     OMP_WAIT_POLICY=PASSIVE python benchmarks/raycast_wait_policy_probe.py; done
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def main() -> None:
    from _bench_support import default_data_dir, view_directions

    from vrbench.camera import Camera
    from vrbench.datasets import load_volume
    from vrbench.plugins import default_renderer_registry
    from vrbench.scenario import load_scenario

    cls = default_renderer_registry().get("raycast")
    r = cls()
    out = {}
    for s in ("shockwave", "neghip"):
        sc = load_scenario(HERE.parent / "scenarios" / "paper2000" / f"{s}.toml")
        vol = load_volume(sc.data, data_dir=default_data_dir())
        pr = r.prepare(vol, sc, cls.make_params({}))
        cams = [Camera.looking_at_volume(d, vol.shape, vol.spacing) for d in view_directions(2)]
        for c in cams:
            r.render(pr, c, 256, 256)
        wall, cpu = [], []
        for i in range(16):
            t0, c0 = time.perf_counter(), time.process_time()
            r.render(pr, cams[i % 2], 256, 256)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        out[s] = {"wall_ms": float(np.median(wall)) * 1e3, "cpu_ms": float(np.median(cpu)) * 1e3}
    print(os.environ.get("OMP_WAIT_POLICY", "default"),
          Path("/proc/loadavg").read_text().split()[0], json.dumps(out))


if __name__ == "__main__":
    main()
