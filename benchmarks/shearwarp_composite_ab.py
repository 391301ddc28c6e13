"""A/B of ``composite`` alone: two versions of the shearwarp kernels on the same captured calls.

Both versions are written as their own modules (as :mod:`shearwarp_ab` does). Version
``--first`` renders each view once (1 thread) with its ``composite`` wrapped to capture the
arguments; then both versions' ``composite`` run on those arguments (the ``Encoded`` and
``View`` tuples rebuilt with each module's own classes, each version its own scratch arrays
of the same shapes), alternating call by call for ``--rounds`` rounds, in thread CPU time.
Reported per scene: the median over views of each version's per-view minimum (ms), the
median per-view ratio B / A, and the largest difference of the two intermediate images
(0: bit-identical) and of the counters. Without the warp, the tables and Python around it,
this resolves effects of a few per cent that whole-frame A/B runs do not. Both versions
share one set of scratch arrays (``--own-scratch``: each its own).

Two copies in one process are *not* a fair comparison: code numba compiles in the process
runs slower than the same code loaded from numba's cache (the two machine codes of
``composite_band`` differ: another stack frame and register allocation), and of two copies
the one compiled first runs faster even when both come from the cache. ``--processes N``
avoids both: each child process loads one version (``--only``) from the cache in
``--folder`` (warmed by one untimed process per version), alternating A B / B A for N pairs,
as a render in a fresh process would run::

    python benchmarks/shearwarp_composite_ab.py --a HEAD~1 --b HEAD --processes 4 \
        --folder /tmp/cab --out reports/shearwarp/composite_ab.json
    python benchmarks/shearwarp_composite_ab.py --a HEAD --b HEAD --first a   # in-process A/A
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


DRIVER_OPTIONS = ("--processes", "--out", "--folder", "--only")


def child_arguments(argv: list[str]) -> list[str]:
    """The driver's command line less the options it sets per child (``DRIVER_OPTIONS``,
    as ``--opt value`` or ``--opt=value``)."""
    keep = []
    skip = False
    for item in argv:
        if skip:
            skip = False
            continue
        if item in DRIVER_OPTIONS:
            skip = True
            continue
        if item.startswith(tuple(o + "=" for o in DRIVER_OPTIONS)):
            continue
        keep.append(item)
    return keep


def _processes(args, argv) -> int:
    """The ``--processes`` driver: child processes of this script with ``--only``."""
    import subprocess

    folder = args.folder or Path(tempfile.mkdtemp(prefix="shearwarp_cab_"))
    keep = child_arguments(argv)

    def child(tag: str, out: Path | None):
        cmd = [sys.executable, str(Path(__file__).resolve()), *keep, "--only", tag,
               "--folder", str(folder)]
        if out is not None:
            cmd += ["--out", str(out)]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        return json.loads(out.read_text()) if out is not None else None

    for tag in ("a", "b"):  # compile into the cache (a process that compiles runs slower)
        child(tag, None)
    runs: dict[str, list] = {"a": [], "b": []}
    tmp = Path(tempfile.mkdtemp(prefix="shearwarp_cab_runs_"))
    for i in range(args.processes):
        for tag in (("a", "b") if i % 2 == 0 else ("b", "a")):
            load = os.getloadavg()[0]
            res = child(tag, tmp / f"{i}_{tag}.json")
            med = {sc: statistics.median(v[f"{tag}_s"]) for sc, v in res["scenes"].items()}
            runs[tag].append({"loadavg": load, "median_s": med})
            print(f"pair {i} {tag.upper()} load {load:.2f} "
                  + " ".join(f"{sc} {t * 1e3:.3f} ms" for sc, t in med.items()), flush=True)
    out = {"a": args.a, "b": args.b, "processes": args.processes, "views": args.views,
           "rounds": args.rounds, "runs": runs, "scenes": {}}
    for sc in runs["a"][0]["median_s"]:
        ma = statistics.median(r["median_s"][sc] for r in runs["a"])
        mb = statistics.median(r["median_s"][sc] for r in runs["b"])
        out["scenes"][sc] = {"a_ms": ma * 1e3, "b_ms": mb * 1e3, "ratio_b_over_a": mb / ma}
        print(f"{sc:15s} A {ma * 1e3:6.3f} ms  B {mb * 1e3:6.3f} ms  B/A {mb / ma:.3f} "
              f"(medians over {args.processes} processes each)", flush=True)
    if args.out:
        args.out.write_text(json.dumps(out, indent=1))
    return 0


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
    p.add_argument("--processes", type=int, default=0,
                   help="N > 0: run N pairs of child processes, each loading one version "
                        "(--only) from numba's cache in --folder (warmed by one untimed "
                        "process per version first), alternating a b / b a; reports the "
                        "median over processes of each version's median and the ratio")
    p.add_argument("--own-scratch", dest="shared_scratch", action="store_false",
                   help="each version its own scratch arrays (default: both share one set)")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    if args.processes:
        return _processes(args, argv if argv is not None else sys.argv[1:])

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
