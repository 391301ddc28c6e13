"""``composite`` alone on captured arguments: where its time goes and what moves it.

Renders each view once (1 thread) with ``composite`` wrapped to capture its arguments, then
re-runs ``composite`` on those arguments in one process, the variants interleaved round by
round (thread CPU time, the per-view minimum over ``--rounds``; median over views, ms).
Variants (the same captured encoding and tables unless said otherwise):

``base``
    the scratch arrays the render used (``take_scratch``'s flat arrays);
``fresh``
    new scratch arrays of the same sizes, plain ``np.empty`` / ``np.zeros``;
``align64``, ``align4k``
    scratch arrays whose starts are 64 bytes / 4 KiB aligned (numpy's default is 16 or 64);
``huge``
    scratch arrays 2 MiB aligned with ``madvise(MADV_HUGEPAGE)`` (each array's
    ``AnonHugePages`` is read from ``/proc/self/smaps`` and reported);
``offset``
    the image, links and colour cache staggered by 1 KiB + 64 B against each other (against
    4 KiB aliasing between them);
``flushed``
    the shade table with every entry of magnitude below ``1e-30`` set to 0 (no denormal
    operands; changes images by less than 1e-30; the count of such entries is reported);
``noskip``
    the view with ``skip_opaque`` off (the occluded voxels composited too: an upper bound on
    what the skip links save, and not the same image).

Every variant's intermediate image is compared with ``base``'s (max |A-B|)::

    python benchmarks/shearwarp_composite_micro.py aneurism skull --views 8 --rounds 20
"""

from __future__ import annotations

import argparse
import json
import mmap
import re
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

VARIANTS = ("base", "fresh", "align64", "align4k", "huge", "offset", "flushed", "noskip")
MADV_HUGEPAGE = 14


def aligned_empty(n: int, dtype, align: int, *, huge: bool = False, pad: int = 0):
    """A 1-D array of ``n`` elements whose first element lies ``pad`` bytes past an
    ``align``-byte boundary (``huge``: the block is ``madvise``d for transparent huge
    pages; its mmap is kept alive by the array's base)."""
    import numpy as np

    dt = np.dtype(dtype)
    nbytes = n * dt.itemsize + align + pad
    if huge:
        size = -(-nbytes // (2 << 20)) * (2 << 20) + (2 << 20)
        mm = mmap.mmap(-1, size, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
        raw = np.frombuffer(mm, dtype=np.uint8)
        addr = raw.ctypes.data
        start = (-addr) % (2 << 20)
        import ctypes

        libc = ctypes.CDLL(None)
        libc.madvise(ctypes.c_void_p(addr + start), ctypes.c_size_t(size - start),
                     MADV_HUGEPAGE)
    else:
        raw = np.empty(nbytes, dtype=np.uint8)
        addr = raw.ctypes.data
        start = (-addr) % align
    start += pad
    out = raw[start:start + n * dt.itemsize].view(dt)
    out[...] = 0
    return out


def anon_huge_kb(arr) -> int:
    """``AnonHugePages`` (kB) of the mapping holding ``arr``'s first byte."""
    addr = arr.ctypes.data
    text = Path("/proc/self/smaps").read_text()
    cur = None
    for line in text.splitlines():
        m = re.match(r"^([0-9a-f]+)-([0-9a-f]+) ", line)
        if m:
            lo, hi = int(m.group(1), 16), int(m.group(2), 16)
            cur = lo <= addr < hi
        elif cur and line.startswith("AnonHugePages:"):
            return int(line.split()[1])
    return -1


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenes", nargs="+")
    p.add_argument("--views", type=int, default=8)
    p.add_argument("--rounds", type=int, default=20)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)

    import numba
    import numpy as np
    from _bench_support import paper_scene
    from vrbench_renderers import _shearwarp_kernels as sk
    from vrbench_renderers import shearwarp as swmod

    numba.set_num_threads(1)
    captured = []
    real = sk.composite

    def capture(enc, view, img, bufs, links, dirties, counters, workers):
        real(enc, view, img, bufs, links, dirties, counters, workers)
        captured.append((enc, view, img, bufs, links, dirties, counters.copy()))
    out = {"views": args.views, "rounds": args.rounds, "scenes": {}}
    for scene in args.scenes:
        sc, vol, cams = paper_scene(scene, args.views)
        r = swmod.ShearWarpRenderer()
        prep = r.prepare(vol, sc, r.make_params({}))
        sk.composite = capture
        calls = []
        for cam in cams:
            captured.clear()
            prep.scratch = None  # each view its own scratch arrays (kept for the re-runs)
            r.render(prep, cam, args.size, args.size)
            calls.append(captured[0])
        sk.composite = real
        per_view = []
        for enc, view, img, bufs, links, dirties, counters in calls:
            arrays = {"base": (img, bufs, links, dirties)}

            def remake(maker, img=img, bufs=bufs, links=links, dirties=dirties):
                res = []
                for k, a in enumerate((img, bufs, links, dirties)):
                    flat = maker(a.size, a.dtype, k)
                    res.append(flat.reshape(a.shape))
                return tuple(res)
            arrays["fresh"] = remake(lambda n, dt, k: np.zeros(n, dt))
            arrays["align64"] = remake(lambda n, dt, k: aligned_empty(n, dt, 64))
            arrays["align4k"] = remake(lambda n, dt, k: aligned_empty(n, dt, 4096))
            arrays["huge"] = remake(lambda n, dt, k: aligned_empty(n, dt, 2 << 20, huge=True))
            arrays["offset"] = remake(lambda n, dt, k: aligned_empty(n, dt, 4096,
                                                                    pad=k * (1024 + 64)))
            shade = view.shade
            tiny = (np.abs(shade) < 1e-30) & (shade != 0)
            flushed = view._replace(shade=np.where(tiny, np.float32(0), shade))
            noskip = view._replace(skip_opaque=0)
            views = {v: view for v in VARIANTS}
            views["flushed"] = flushed
            views["noskip"] = noskip
            arrays["flushed"] = remake(lambda n, dt, k: np.zeros(n, dt))
            arrays["noskip"] = remake(lambda n, dt, k: np.zeros(n, dt))
            # warm all variants once (compiles nothing new: same types)
            res_img = {}
            for name in args.variants:
                i_, b_, l_, d_ = arrays[name]
                c_ = np.zeros_like(counters)
                real(enc, views[name], i_, b_, l_, d_, c_, 1)
                res_img[name] = (i_.copy(), c_.sum(axis=0))
            best = {name: float("inf") for name in args.variants}
            for _ in range(args.rounds):
                for name in args.variants:
                    i_, b_, l_, d_ = arrays[name]
                    c_ = np.zeros_like(counters)
                    t0 = time.thread_time()
                    real(enc, views[name], i_, b_, l_, d_, c_, 1)
                    t = time.thread_time() - t0
                    best[name] = min(best[name], t)
            diff = {name: float(np.abs(res_img[name][0] - res_img["base"][0]).max())
                    for name in args.variants}
            huge_kb = {name: [anon_huge_kb(a) for a in arrays[name]] for name in ("base",
                                                                                  "huge")}
            addr_mod4k = {name: [a.ctypes.data % 4096 for a in arrays[name]]
                          for name in args.variants}
            per_view.append({"ms": {k: v * 1e3 for k, v in best.items()}, "max_diff": diff,
                             "tiny_shade_entries": int(tiny.sum()),
                             "counters": [int(x) for x in res_img["base"][1][:sk.N_COUNTERS]],
                             "counters_noskip": [int(x) for x in
                                                 res_img.get("noskip",
                                                             res_img["base"])[1][:sk.N_COUNTERS]],
                             "anon_huge_kb": huge_kb, "addr_mod_4k": addr_mod4k})
        med = {name: float(np.median([pv["ms"][name] for pv in per_view]))
               for name in args.variants}
        rel = {name: float(np.median([pv["ms"][name] / pv["ms"]["base"] for pv in per_view]))
               for name in args.variants}
        out["scenes"][scene] = {"median_ms": med, "median_ratio_to_base": rel,
                                "per_view": per_view}
        print(scene, " ".join(f"{k}={v:.3f}" for k, v in med.items()))
        print("   ratio", " ".join(f"{k}={v:.3f}" for k, v in rel.items()))
        print("   max diff", {k: max(pv["max_diff"][k] for pv in per_view) for k in args.variants})
        print("   tiny shade entries", per_view[0]["tiny_shade_entries"],
              "huge kB", per_view[0]["anon_huge_kb"], "addr%4k", per_view[0]["addr_mod_4k"])
    if args.out:
        args.out.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
