"""raycast and vtk-fixedpoint at 1 and 2 threads: how much each gains from its second thread.

Per scene (``scenarios/paper2000/<stem>.toml`` or a scenario path), both renderers are
prepared at their defaults; every view (3 fixed views, 256², ``--magnification``) is rendered
once untimed; then, ``--rounds`` times, for threads 1 and 2 (the order swapped every round)
and each renderer in turn, ``--repeats`` frames per view are timed by wall clock and by the
process's CPU time. raycast's threads are numba's (``numba.set_num_threads``; start the
process with ``NUMBA_NUM_THREADS`` >= 2), VTK's its ``threads`` parameter. Printed per scene
and renderer: median wall and CPU ms at 1 and 2 threads and the speed-up wall(1) / wall(2).
On a machine whose other core is busy the 2-thread figures say little: state the load.

Usage::

    python benchmarks/raycast_thread_scaling.py shockwave,neghip --out /tmp/scaling.json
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


def main(argv=None) -> int:
    import numba
    from _bench_support import default_data_dir, view_directions

    from vrbench.camera import Camera
    from vrbench.datasets import load_volume
    from vrbench.plugins import default_renderer_registry
    from vrbench.scenario import load_scenario

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", help="comma-separated scene stems or scenario paths")
    ap.add_argument("--magnification", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    if numba.config.NUMBA_NUM_THREADS < 2:
        raise SystemExit("raycast_thread_scaling: numba has fewer than 2 threads; unset "
                         "NUMBA_NUM_THREADS or set it to 2")
    reg = default_renderer_registry()
    loads = [os.getloadavg()]
    print(f"loadavg {loads[0]}", flush=True)
    records = []
    for scene in args.scenes.split(","):
        path = Path(scene) if scene.endswith(".toml") else (
            HERE.parent / "scenarios" / "paper2000" / f"{scene}.toml")
        sc = load_scenario(path)
        vol = load_volume(sc.data, data_dir=default_data_dir())
        cams = [Camera.looking_at_volume(d, vol.shape, vol.spacing,
                                         magnification=args.magnification,
                                         projection=sc.camera.projection,
                                         fov_deg=sc.camera.fov_deg, up=sc.camera.up)
                for d in view_directions(3)]
        setups = {}
        for name in ("raycast", "vtk-fixedpoint"):
            cls = reg.get(name)
            r = cls()
            for t in (1, 2):
                extra = {"threads": t} if name != "raycast" else {}
                prep = r.prepare(vol, sc, cls.make_params(extra))
                setups[name, t] = (r, prep)
        times = {key: ([], []) for key in setups}
        for key, (r, prep) in setups.items():
            numba.set_num_threads(key[1])
            for cam in cams:
                r.render(prep, cam, 256, 256)
        for rnd in range(args.rounds):
            for t in ((1, 2) if rnd % 2 == 0 else (2, 1)):
                numba.set_num_threads(t)
                for name in ("raycast", "vtk-fixedpoint"):
                    r, prep = setups[name, t]
                    wall, cpu = times[name, t]
                    for cam in cams:
                        for _ in range(args.repeats):
                            w0, c0 = time.perf_counter(), time.process_time()
                            r.render(prep, cam, 256, 256)
                            wall.append(time.perf_counter() - w0)
                            cpu.append(time.process_time() - c0)
        rec = {"scene": path.stem, "magnification": args.magnification}
        for name in ("raycast", "vtk-fixedpoint"):
            w1, c1 = (statistics.median(x) * 1e3 for x in times[name, 1])
            w2, c2 = (statistics.median(x) * 1e3 for x in times[name, 2])
            rec[name] = {"wall_ms_1": w1, "cpu_ms_1": c1, "wall_ms_2": w2, "cpu_ms_2": c2,
                         "speedup": w1 / w2}
            print(f"{path.stem:15s} mag {args.magnification:g} {name:15s} 1 thread "
                  f"{w1:7.2f} ms wall {c1:7.2f} cpu | 2 threads {w2:7.2f} ms wall {c2:7.2f} cpu"
                  f" | speed-up {w1 / w2:.2f}", flush=True)
        records.append(rec)
    loads.append(os.getloadavg())
    print(f"loadavg {loads[-1]}", flush=True)
    if args.out:
        args.out.write_text(json.dumps({"argv": sys.argv, "loadavg": loads,
                                        "records": records}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
