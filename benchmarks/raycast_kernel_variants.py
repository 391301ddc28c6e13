"""Time variants of raycast's kernel module against each other in one process (kernel-variant
timing, issue 18).

Each argument after the scenes and the magnification is a copy of
``plugins/vrbench_renderers/_raycast_kernels.py`` with one change (a file ``NAME.py`` in any
folder; it is imported as module ``NAME``, so give the copies distinct names and run with a
fresh ``NUMBA_CACHE_DIR``: numba's disk cache keys a kernel on its own file only). Per scene
(``scenarios/paper2000/<stem>.toml`` or a path) raycast is prepared once at its defaults; each
variant renders 3 fixed views untimed (compile; the images are compared with the first
variant's, largest absolute difference printed), then ``ROUNDS`` (environment, default 6)
rounds of 2 timed renders per view and variant, the order of the variants reversed every other
round (``ROUNDS=0``: compile and compare only). Timed by the process's CPU time (run with
``NUMBA_NUM_THREADS=1``), or by the wall clock with ``CLOCK=wall`` (to compare how variants
use several threads): printed per variant
are the median, 25th percentile and minimum frame time, each as a ratio to the first variant,
and the minimum per reconstructed sample.

Usage::

    NUMBA_NUM_THREADS=1 NUMBA_CACHE_DIR=$(mktemp -d) python benchmarks/raycast_kernel_variants.py \\
        shockwave,neghip 1 /tmp/var/k0.py /tmp/var/k1.py
"""

from __future__ import annotations

import importlib
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def main() -> None:
    import vrbench_renderers
    from _bench_support import default_data_dir, view_directions

    from vrbench.camera import Camera
    from vrbench.datasets import load_volume
    from vrbench.plugins import default_renderer_registry
    from vrbench.scenario import load_scenario

    if len(sys.argv) < 4:
        raise SystemExit(__doc__)
    scenes, mag, files = sys.argv[1].split(","), float(sys.argv[2]), sys.argv[3:]
    mods = []
    for f in files:
        sys.path.insert(0, os.path.dirname(os.path.abspath(f)))
        mods.append(importlib.import_module(Path(f).stem))
    cls = default_renderer_registry().get("raycast")
    r = cls()
    clock = time.perf_counter if os.environ.get("CLOCK") == "wall" else time.process_time
    rounds = int(os.environ.get("ROUNDS", "6"))
    print(f"loadavg {Path('/proc/loadavg').read_text().strip()}")

    def use(m):
        vrbench_renderers._raycast_kernels = m
        sys.modules["vrbench_renderers._raycast_kernels"] = m

    for s in scenes:
        path = s if s.endswith(".toml") else HERE.parent / "scenarios" / "paper2000" / f"{s}.toml"
        sc = load_scenario(path)
        vol = load_volume(sc.data, data_dir=default_data_dir())
        pr = r.prepare(vol, sc, cls.make_params({}))
        cams = [Camera.looking_at_volume(d, vol.shape, vol.spacing, magnification=mag,
                                         projection=sc.camera.projection,
                                         fov_deg=sc.camera.fov_deg, up=sc.camera.up)
                for d in view_directions(3)]
        outs = {}
        for i, m in enumerate(mods):
            use(m)
            t0 = time.perf_counter()
            outs[i] = [r.render(pr, c, 256, 256) for c in cams]
            print(f"  {s} {files[i]}: first renders {time.perf_counter() - t0:.1f} s")
        for i in range(1, len(mods)):
            d = max(float(np.abs(a.image - b.image).max())
                    for a, b in zip(outs[0], outs[i], strict=True))
            print(f"  {s} max abs difference {files[i]} vs {files[0]}: {d:.3g}")
        times = {i: [] for i in range(len(mods))}
        for rnd in range(rounds):
            order = list(range(len(mods)))
            for c in cams:
                for i in (order if rnd % 2 == 0 else order[::-1]):
                    use(mods[i])
                    for _ in range(2):
                        t0 = clock()
                        r.render(pr, c, 256, 256)
                        times[i].append(clock() - t0)
        if rounds == 0:  # ROUNDS=0: compile times and image differences only
            continue
        samples = sum(o.counters["samples_reconstructed"] for o in outs[0]) / len(cams)
        t_ref = {q: f(times[0]) for q, f in (("med", np.median), ("p25", lambda t:
                                                                   np.percentile(t, 25)),
                                               ("min", min))}
        for i in range(len(mods)):
            med, p25, mn = np.median(times[i]), np.percentile(times[i], 25), min(times[i])
            print(f"  {s:14s} mag {mag:g} {Path(files[i]).name:14s} median {med * 1e3:7.2f} ms "
                  f"({med / t_ref['med']:.3f}), p25 {p25 * 1e3:7.2f} ({p25 / t_ref['p25']:.3f}), "
                  f"min {mn * 1e3:7.2f} ({mn / t_ref['min']:.3f}), {mn / samples * 1e9:5.1f} "
                  f"ns/sample at the minimum")
    print(f"loadavg {Path('/proc/loadavg').read_text().strip()}")


if __name__ == "__main__":
    main()
