"""raycast with two parameter sets in one process: image difference and alternating CPU time.

Usage::

    NUMBA_NUM_THREADS=1 python benchmarks/raycast_param_ab.py neghip,fuel \\
        "gradient_source=on-the-fly" "gradient_source=volume" [MAG [ROUNDS [OUT.json]]]

Scenes are ``scenarios/paper2000/<stem>.toml`` stems or scenario paths; the parameter sets
are ``KEY=VALUE`` pairs separated by ``;``. Per scene both are prepared (prepare wall time
printed), 3 fixed views at 256² and magnification ``MAG`` (default 1) are rendered once with
each (the largest absolute image difference is printed), then ``ROUNDS`` (default 4) rounds
of 2 frames per view and set, the order swapped every round, timed by the process's CPU
time. Printed: the median frame time of A and B and B / A.
"""

import json
import os
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def main() -> int:
    import numpy as np
    from _bench_support import default_data_dir, view_directions

    from vrbench.camera import Camera
    from vrbench.datasets import load_volume
    from vrbench.plugins import default_renderer_registry
    from vrbench.scenario import load_scenario

    if len(sys.argv) < 4:
        raise SystemExit(__doc__)
    scenes = sys.argv[1].split(",")
    pa = dict(a.split("=", 1) for a in sys.argv[2].split(";") if a)
    pb = dict(a.split("=", 1) for a in sys.argv[3].split(";") if a)
    mag = float(sys.argv[4]) if len(sys.argv) > 4 else 1.0
    rounds = int(sys.argv[5]) if len(sys.argv) > 5 else 4
    cls = default_renderer_registry().get("raycast")
    r = cls()
    print("load", os.getloadavg(), flush=True)
    res = {}
    for scene in scenes:
        path = Path(scene) if scene.endswith(".toml") else (
            HERE.parent / "scenarios" / "paper2000" / f"{scene}.toml")
        sc = load_scenario(path)
        vol = load_volume(sc.data, data_dir=default_data_dir())
        t0 = time.perf_counter()
        a = r.prepare(vol, sc, cls.make_params(pa))
        ta = time.perf_counter() - t0
        t0 = time.perf_counter()
        b = r.prepare(vol, sc, cls.make_params(pb))
        tb = time.perf_counter() - t0
        cams = [Camera.looking_at_volume(d, vol.shape, vol.spacing, magnification=mag,
                                         projection=sc.camera.projection,
                                         fov_deg=sc.camera.fov_deg, up=sc.camera.up)
                for d in view_directions(3)]
        md = 0.0
        for c in cams:
            ia = np.asarray(r.render(a, c, 256, 256).image)
            ib = np.asarray(r.render(b, c, 256, 256).image)
            md = max(md, float(np.abs(ia - ib).max()))
        ta_s, tb_s = [], []
        for rd in range(rounds):
            order = ((a, ta_s), (b, tb_s)) if rd % 2 == 0 else ((b, tb_s), (a, ta_s))
            for c in cams:
                for prep, times in order:
                    for _ in range(2):
                        t0 = time.process_time()
                        r.render(prep, c, 256, 256)
                        times.append(time.process_time() - t0)
        ma, mb = statistics.median(ta_s) * 1e3, statistics.median(tb_s) * 1e3
        print(f"{path.stem:16s} mag {mag:g} maxdiff {md:.3g}  A {ma:7.2f} ms  B {mb:7.2f} ms  "
              f"B/A {mb / ma:.3f}  prepare A {ta:.2f} s B {tb:.2f} s", flush=True)
        res[path.stem] = {"maxdiff": md, "a_ms": ma, "b_ms": mb, "ratio": mb / ma,
                          "prepare_a_s": ta, "prepare_b_s": tb}
    print("load", os.getloadavg(), flush=True)
    if len(sys.argv) > 6:
        Path(sys.argv[6]).write_text(json.dumps({"argv": sys.argv, "results": res,
                                                 "loadavg": os.getloadavg()}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
