"""Old against new ``splat`` in one process: 1-thread CPU time (or ``--threads``, ``--wall``),
alternating, per view.

The old renderer is loaded from another checkout's ``plugins/vrbench_renderers`` (``--old``,
e.g. ``/work/main``): its ``splat.py`` and ``_splat_kernels.py`` are copied into a temporary
package so both versions run side by side (their numba caches apart). Per scene and view: one
untimed warm-up render of each, then ``--repeats`` rounds in which old and new take turns (the
order flips every round); the fastest process CPU time of each counts, and the table gives the
median over views of each and of the per-view ratio new / old, and the RMSE of each against
the ``reference`` images of ``splat_dev.py`` (``$VRBENCH_CACHE/splat_dev_refs``) when cached.

Usage::

    python benchmarks/splat_ab.py --old /work/main --scenes aneurism,skull --views 4 \\
        --params kernel_radius=1.58,gaussian_sigma=0.45,relevance=kernel,slab_width=0.7
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
FAST = "kernel_radius=1.58,gaussian_sigma=0.45,relevance=kernel,slab_width=0.7"


def load_old(checkout: Path, into: Path):
    """The ``SplatRenderer`` class of ``checkout`` as the package ``splat_old`` under ``into``."""
    src = checkout / "plugins" / "vrbench_renderers"
    pkg = into / "splat_old"
    pkg.mkdir(parents=True, exist_ok=True)
    (pkg / "__init__.py").write_text("")
    shutil.copy(src / "_splat_kernels.py", pkg / "_splat_kernels.py")
    text = (src / "splat.py").read_text().replace(
        "from vrbench_renderers import _splat_kernels", "from splat_old import _splat_kernels")
    (pkg / "splat.py").write_text(text)
    sys.path.insert(0, str(into))
    return importlib.import_module("splat_old.splat").SplatRenderer


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--old", type=Path, required=True, help="checkout with the old splat")
    p.add_argument("--scenes", default="aneurism,skull")
    p.add_argument("--views", type=int, default=4)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--params", default=FAST, help="splat parameters K=V,K=V of both")
    p.add_argument("--new-params", default="", help="extra parameters of the new one only")
    p.add_argument("--threads", type=int, default=1, help="numba threads (default 1)")
    p.add_argument("--wall", action="store_true", help="wall time instead of process CPU time "
                   "(for --threads > 1, where CPU time adds the threads up)")
    p.add_argument("--out", type=Path)
    args = p.parse_args(argv)
    clock = time.perf_counter if args.wall else time.process_time

    import numba
    from _bench_support import load_volume, parse_key_values, view_directions
    from vrbench_renderers.splat import SplatRenderer

    from vrbench.camera import Camera
    from vrbench.metrics import composite_over, root_mean_square_error
    from vrbench.scenario import load_scenario

    numba.set_num_threads(args.threads)
    keep = Path(os.environ.get("VRBENCH_CACHE", "/tmp/vrcache")) / "splat_ab_old"
    old_cls = load_old(args.old, keep if keep.parent.exists() else Path(tempfile.mkdtemp()))
    kv = parse_key_values([x for x in args.params.split(",") if x], "--params")
    kv_new = {**kv, **parse_key_values([x for x in args.new_params.split(",") if x],
                                       "--new-params")}
    refs_dir = Path(os.environ.get("VRBENCH_CACHE", "/tmp/vrcache")) / "splat_dev_refs"
    result = {"load_before": os.getloadavg(), "old": str(args.old), "params": kv,
              "threads": args.threads, "clock": "wall" if args.wall else "process CPU",
              "new_params": kv_new, "scenes": {}}
    for scene in args.scenes.split(","):
        sc = load_scenario(HERE.parent / "scenarios" / "paper2000" / f"{scene}.toml")
        vol = load_volume(sc)
        cams = [Camera.looking_at_volume(d, vol.shape, vol.spacing, up=sc.camera.up)
                for d in view_directions(args.views)]
        rends = {"old": old_cls(), "new": SplatRenderer()}
        preps = {"old": rends["old"].prepare(vol, sc, rends["old"].make_params(kv)),
                 "new": rends["new"].prepare(vol, sc, rends["new"].make_params(kv_new))}
        times = {n: [] for n in rends}
        errs = {n: [] for n in rends}
        for i, cam in enumerate(cams):
            best = {}
            imgs = {}
            for n in rends:
                imgs[n] = np.asarray(rends[n].render(preps[n], cam, args.size,
                                                     args.size).image)
                best[n] = float("inf")
            for rep in range(args.repeats):
                for n in (("old", "new") if (rep + i) % 2 == 0 else ("new", "old")):
                    t0 = clock()
                    rends[n].render(preps[n], cam, args.size, args.size)
                    best[n] = min(best[n], clock() - t0)
            ref = refs_dir / f"{scene}_{args.size}_ss2_v{i}.npy"
            for n in rends:
                times[n].append(best[n])
                if ref.exists():
                    errs[n].append(root_mean_square_error(
                        composite_over(imgs[n], sc.background),
                        composite_over(np.load(ref), sc.background)))
        ratio = statistics.median(t / o for t, o in zip(times["new"], times["old"], strict=True))
        rec = {n: {"cpu_s": times[n], "median_cpu_s": statistics.median(times[n]),
                   "rmse": errs[n], "rmse_median": statistics.median(errs[n]) if errs[n]
                   else None} for n in rends}
        rec["median_ratio_new_over_old"] = ratio
        result["scenes"][scene] = rec
        print(f"{scene:9s} old {rec['old']['median_cpu_s'] * 1e3:7.1f} ms  new "
              f"{rec['new']['median_cpu_s'] * 1e3:7.1f} ms  new/old {ratio:5.3f}"
              + (f"  rmse old {rec['old']['rmse_median']:.5f} new "
                 f"{rec['new']['rmse_median']:.5f}" if errs["old"] else ""), flush=True)
    result["load_after"] = os.getloadavg()
    print("load", result["load_before"], result["load_after"])
    if args.out:
        args.out.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
