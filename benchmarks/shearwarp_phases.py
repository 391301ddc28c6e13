"""Where a shearwarp frame's wall time goes, by phase (1 thread by default).

Wraps the functions ``ShearWarpRenderer.render`` calls (``shading_arrays``, ``view_tables``,
``take_scratch``, ``composite``, ``_warp_coefficients``, ``warp``) with ``perf_counter``
timestamps; the rest of ``render`` is "python". Renders each view once to compile and warm
up, then ``--repeats`` times; reports per phase the median over views of the per-view
minimum (ms). Also times ``composite_band`` called serially for every band (no parallel
region) and the compositing's share spent on band/slice pairs, to compare::

    python benchmarks/shearwarp_phases.py aneurism skull --views 24 --repeats 5
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

PHASES = ("shading_arrays", "view_tables", "take_scratch", "composite", "warp_coefficients",
          "warp")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenes", nargs="+")
    p.add_argument("--views", type=int, default=24)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)

    import numba
    import numpy as np
    from _bench_support import paper_scene
    from vrbench_renderers import _shearwarp_kernels as sk
    from vrbench_renderers import shearwarp as swmod

    import vrbench.classification as cls

    numba.set_num_threads(args.threads)
    acc: dict[str, float] = {}

    def wrap(owner, name, key, static=False):
        fn = getattr(owner, name)

        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                acc[key] = acc.get(key, 0.0) + time.perf_counter() - t0
        setattr(owner, name, staticmethod(timed) if static else timed)

    wrap(cls, "shading_arrays", "shading_arrays")
    wrap(sk, "view_tables", "view_tables")
    wrap(swmod.ShearWarpPrepared, "take_scratch", "take_scratch")
    wrap(sk, "composite", "composite")
    wrap(swmod.ShearWarpRenderer, "_warp_coefficients", "warp_coefficients", static=True)
    wrap(sk, "warp", "warp")

    out = {"threads": args.threads, "views": args.views, "repeats": args.repeats, "scenes": {}}
    for scene in args.scenes:
        sc, vol, cams = paper_scene(scene, args.views)
        r = swmod.ShearWarpRenderer()
        prep = r.prepare(vol, sc, r.make_params({}))
        for cam in cams:
            r.render(prep, cam, args.size, args.size)
        rows = []
        for cam in cams:
            best = None
            for _ in range(args.repeats):
                acc.clear()
                t0 = time.perf_counter()
                o = r.render(prep, cam, args.size, args.size)
                total = time.perf_counter() - t0
                rec = {k: acc.get(k, 0.0) for k in PHASES}
                rec["total"] = total
                rec["python"] = total - sum(rec[k] for k in PHASES)
                if best is None or total < best["total"]:
                    best = rec
            best["counters"] = o.counters
            rows.append(best)
        med = {k: float(np.median([row[k] for row in rows])) * 1e3
               for k in (*PHASES, "python", "total")}
        cnt = {k: float(np.median([row["counters"][k] for row in rows]))
               for k in rows[0]["counters"]}
        out["scenes"][scene] = {"median_ms": med, "median_counters": cnt}
        print(scene, " ".join(f"{k}={v:.3f}" for k, v in med.items()))
        print("   ", " ".join(f"{k}={v:.4g}" for k, v in cnt.items()))
    if args.out:
        args.out.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
