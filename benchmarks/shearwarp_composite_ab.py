"""A/B of ``composite`` alone: two versions of the shearwarp kernels on the same captured calls.

Both versions are written as their own modules (as :mod:`shearwarp_ab` does). Version
``--first`` renders each view once (1 thread) with its ``composite`` wrapped to capture the
arguments; then both versions' ``composite`` run on those arguments (the ``Encoded`` and
``View`` tuples rebuilt with each module's own classes, each version its own scratch arrays
of the same shapes), alternating call by call for ``--rounds`` rounds, in thread CPU time.
Reported per scene: the median over views of each version's per-view minimum (ms), the
median per-view ratio B / A, and the largest difference of the two intermediate images
(0: bit-identical) and of the counters. Without the warp, the tables and Python around it,
this resolves effects of a few per cent that whole-frame A/B runs do not; the order bias
of :mod:`shearwarp_ab` (the version that runs first is faster) still applies, so run both
``--first a`` and ``--first b`` and take the geometric mean::

    python benchmarks/shearwarp_composite_ab.py --a HEAD --b worktree --first a
    python benchmarks/shearwarp_composite_ab.py --a HEAD --b worktree --first b
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def _write_if_changed(rev, tag, folder, write_version):
    """:func:`shearwarp_ab.write_version`, leaving the files (and so numba's cache of them)
    alone where their text is unchanged."""
    import shutil

    tmp = Path(tempfile.mkdtemp(prefix="shearwarp_cab_new_"))
    name = write_version(rev, tag, tmp)
    for f in tmp.iterdir():
        dst = folder / f.name
        if not dst.exists() or dst.read_text() != f.read_text():
            shutil.copyfile(f, dst)
    shutil.rmtree(tmp)
    return name


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--a", default="HEAD", help="git revision of A, or 'worktree'")
    p.add_argument("--b", default="worktree", help="git revision of B, or 'worktree'")
    p.add_argument("--scenes", nargs="*", default=["aneurism", "skull"])
    p.add_argument("--views", type=int, default=8)
    p.add_argument("--rounds", type=int, default=15)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--first", choices=("a", "b"), default="a")
    p.add_argument("--only", choices=("a", "b"), default=None,
                   help="load and time this version alone (one copy per process, as in a "
                        "render: compare separate processes, alternated)")
    p.add_argument("--folder", type=Path, default=None,
                   help="where to write the versions (reuse one to keep numba's cache, so "
                        "that separate processes load the same compiled code)")
    p.add_argument("--own-scratch", dest="shared_scratch", action="store_false",
                   help="each version its own scratch arrays (default: both share one set)")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)

    import importlib

    import numba
    import numpy as np
    from _bench_support import paper_scene
    from shearwarp_ab import write_version

    numba.set_num_threads(1)
    folder = args.folder or Path(tempfile.mkdtemp(prefix="shearwarp_cab_"))
    folder.mkdir(parents=True, exist_ok=True)
    tags = (args.only,) if args.only else ("a", "b")
    names = {k: _write_if_changed(getattr(args, k), k, folder, write_version) for k in tags}
    sys.path.insert(0, str(folder))
    mods = {k: importlib.import_module(names[k]) for k in tags}
    kern = {k: importlib.import_module(f"_shearwarp_kernels_{k}") for k in mods}
    order = (args.only,) if args.only else (args.first, "b" if args.first == "a" else "a")
    load = os.getloadavg()
    out = {"a": args.a, "b": args.b, "first": args.first, "loadavg_start": load,
           "views": args.views, "rounds": args.rounds, "scenes": {}}
    print(f"A = {args.a}, B = {args.b}, first {args.first}, load average {load}", flush=True)
    for scene in args.scenes:
        sc, vol, cams = paper_scene(scene, args.views)
        # both versions render every view once (compiling), the first one capturing
        calls = []
        for k in order:
            m = mods[k]
            r = m.ShearWarpRenderer()
            prep = r.prepare(vol, sc, r.make_params({}))
            real = kern[k].composite
            if k == order[0]:
                def capture(*a, real=real, calls=calls):
                    real(*a)
                    calls.append(a)
                kern[k].composite = capture
            try:
                for cam in cams:
                    prep.scratch = None  # each view its own scratch arrays
                    r.render(prep, cam, args.size, args.size)
            finally:
                kern[k].composite = real
        per = {k: [] for k in order}
        diff = 0.0
        cdiff = 0
        for enc, view, img, bufs, links, dirties, counters, _workers in calls:
            # one set of scratch arrays for both (each call resets what it reads): no
            # difference in data placement between the versions
            scratch = (np.zeros_like(img), np.zeros_like(bufs), np.zeros_like(links),
                       np.zeros_like(dirties)) if args.shared_scratch else None
            setups = {}
            for k in order:
                sk = kern[k]
                setups[k] = (sk.Encoded(*enc), sk.View(*view)) + (
                    scratch or (np.zeros_like(img), np.zeros_like(bufs),
                                np.zeros_like(links), np.zeros_like(dirties)))
            res = {}
            for k in order:
                e, v, i_, b_, l_, d_ = setups[k]
                c_ = np.zeros_like(counters)
                kern[k].composite(e, v, i_, b_, l_, d_, c_, 1)
                res[k] = (i_.copy(), c_.sum(axis=0))
                if b_.any():
                    raise SystemExit(f"version {k} left its slice buffers dirty")
            if len(order) == 2:
                diff = max(diff, float(np.abs(res["a"][0] - res["b"][0]).max()))
                cdiff = max(cdiff, int(np.abs(res["a"][1] - res["b"][1]).max()))
            best = {k: float("inf") for k in order}
            for rnd in range(args.rounds):
                for k in (order if rnd % 2 == 0 else order[::-1]):
                    e, v, i_, b_, l_, d_ = setups[k]
                    c_ = np.zeros_like(counters)
                    t0 = time.thread_time()
                    kern[k].composite(e, v, i_, b_, l_, d_, c_, 1)
                    best[k] = min(best[k], time.thread_time() - t0)
            for k in order:
                per[k].append(best[k])
        if len(order) == 1:
            k = order[0]
            out["scenes"][scene] = {f"{k}_s": per[k]}
            print(f"{scene:15s} {k.upper()} {statistics.median(per[k]) * 1e3:6.3f} ms", flush=True)
            continue
        ratio = statistics.median(b / a for a, b in zip(per["a"], per["b"], strict=True))
        out["scenes"][scene] = {"a_s": per["a"], "b_s": per["b"], "ratio_b_over_a": ratio,
                                "max_abs_difference": diff, "max_counter_difference": cdiff}
        print(f"{scene:15s} A {statistics.median(per['a']) * 1e3:6.3f} ms  "
              f"B {statistics.median(per['b']) * 1e3:6.3f} ms  B/A {ratio:.3f}  "
              f"max |A-B| {diff:.2e}  counters {cdiff}", flush=True)
    out["loadavg_end"] = os.getloadavg()
    if args.out:
        args.out.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
