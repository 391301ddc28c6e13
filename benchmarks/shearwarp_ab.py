"""A/B timing of two versions of the ``shearwarp`` plugin in one process, with its A/A control.

Each version (a git revision, or ``worktree`` for the files as they are) is written to a
temporary folder as its own pair of modules (``shearwarp_<tag>``, ``_shearwarp_kernels_<tag>``),
so both run side by side on the same prepared scenes. Per scene and view the two take turns
(order reversed every view, so each follows itself half the time): one warm-up render, then
the minimum of ``--repeats`` renders, in thread CPU time (``time.thread_time``) at one numba
thread (``--threads`` above 1: wall-clock time, ``time.perf_counter``, which a loaded machine
inflates). Reported: per-scene medians, the median over views of the per-view ratio B / A, and the
largest pixel difference of the two images (0: bit-identical).

The version that renders first in the process runs faster for the rest of it: in A/A runs
(``--a REV --b REV``, two copies of identical code) on this project's 2-core machine the copy
rendering first was 15-25 % faster on the small scenes (fuel, Marschner-Lobb), whichever copy
that was (``--first``), so JIT code placement, not the code, decides. Run both orders and take
the geometric mean of the two B / A ratios::

    python benchmarks/shearwarp_ab.py --a HEAD --b HEAD --first a --scenes fuel   # A/A control
    python benchmarks/shearwarp_ab.py --a HEAD~1 --b worktree --first a --out /tmp/ab_a.json
    python benchmarks/shearwarp_ab.py --a HEAD~1 --b worktree --first b --out /tmp/ab_b.json

Both copies are compiled in this process (new temporary modules), and code numba compiles in
the process can run slower than the same code loaded from its cache (on the paper scenes'
``composite``, 17-21 % for one commit, 0-5 % for the next), so these ratios describe freshly
compiled code. For what a render in a process with a warm cache runs, compare one version
per process: ``benchmarks/shearwarp_composite_ab.py --processes N``.

``--param-a`` / ``--param-b KEY=VALUE`` set parameters of one side only (the same revision
twice with ``--param-b classification=post`` times a parameter's cost).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

PLUGIN = "plugins/vrbench_renderers/shearwarp.py"
KERNELS = "plugins/vrbench_renderers/_shearwarp_kernels.py"
IMPORT = "from vrbench_renderers import _shearwarp_kernels as sk"


def _source(rev: str, path: str) -> str:
    if rev == "worktree":
        return (REPO / path).read_text()
    return subprocess.run(["git", "-C", str(REPO), "show", f"{rev}:{path}"], check=True,
                          capture_output=True, text=True).stdout


def write_version(rev: str, tag: str, folder: Path) -> str:
    """Write revision ``rev``'s plugin as modules ``shearwarp_<tag>`` in ``folder``."""
    plugin = _source(rev, PLUGIN)
    if IMPORT not in plugin:
        raise SystemExit(f"{rev}:{PLUGIN} does not import its kernels as {IMPORT!r}")
    (folder / f"shearwarp_{tag}.py").write_text(
        plugin.replace(IMPORT, f"import _shearwarp_kernels_{tag} as sk"))
    (folder / f"_shearwarp_kernels_{tag}.py").write_text(_source(rev, KERNELS))
    return f"shearwarp_{tag}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--a", default="HEAD", help="git revision of A, or 'worktree'")
    p.add_argument("--b", default="worktree", help="git revision of B, or 'worktree'")
    p.add_argument("--scenes", nargs="*",
                   default=["aneurism", "skull", "fuel", "marschner_lobb", "neghip",
                            "shockwave"])
    p.add_argument("--views", type=int, default=24)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--threads", type=int, default=1,
                   help="numba threads; above 1 the renders are timed in wall-clock time "
                        "(time.perf_counter), since thread CPU time misses the other threads")
    p.add_argument("--first", choices=("a", "b"), default="a",
                   help="which version prepares and renders first (see above)")
    p.add_argument("--folder", type=Path, default=None,
                   help="where to write the two versions (default: a new temporary folder; "
                        "reuse one to keep numba's cache between runs)")
    p.add_argument("--param-a", action="append", default=[], metavar="KEY=VALUE",
                   help="a shearwarp parameter of A (repeatable; values are JSON)")
    p.add_argument("--param-b", action="append", default=[], metavar="KEY=VALUE",
                   help="a shearwarp parameter of B (repeatable; values are JSON)")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    from _bench_support import parse_key_values

    overrides = {"a": parse_key_values(args.param_a, "--param-a"),
                 "b": parse_key_values(args.param_b, "--param-b")}

    import numba

    numba.set_num_threads(args.threads)
    clock = time.thread_time if args.threads == 1 else time.perf_counter
    folder = args.folder or Path(tempfile.mkdtemp(prefix="shearwarp_ab_"))
    folder.mkdir(parents=True, exist_ok=True)
    names = {"a": write_version(args.a, "a", folder), "b": write_version(args.b, "b", folder)}
    sys.path.insert(0, str(folder))
    import importlib

    import numpy as np
    from _bench_support import load_volume

    from vrbench.camera import Camera
    from vrbench.scenario import load_scenario
    from vrbench.views import random_views

    mods = {k: importlib.import_module(names[k]) for k in ("a", "b")}
    load = os.getloadavg()
    results = {"a": args.a, "b": args.b, "params_a": overrides["a"],
               "params_b": overrides["b"], "first": args.first, "threads": args.threads,
               "clock": clock.__name__, "loadavg_start": load,
               "scenes": {}}
    print(f"A = {args.a} {overrides['a']}, B = {args.b} {overrides['b']}, load average {load}",
          flush=True)
    for scene in args.scenes:
        sc = load_scenario(REPO / "scenarios" / "paper2000" / f"{scene}.toml")
        vol = load_volume(sc)
        rs = {k: m.ShearWarpRenderer() for k, m in mods.items()}
        order = (args.first, "b" if args.first == "a" else "a")
        ps = {k: rs[k].prepare(vol, sc, rs[k].make_params(overrides[k])) for k in order}
        cams = [Camera.looking_at_volume(d, vol.shape, vol.spacing, up=sc.camera.up)
                for d in random_views(24)[:args.views]]
        t = {"a": [], "b": []}
        diff = 0.0
        for vi, cam in enumerate(cams):
            images = {}
            for k in (order if vi % 2 == 0 else order[::-1]):
                rs[k].render(ps[k], cam, args.size, args.size)
                best = float("inf")
                for _ in range(args.repeats):
                    t0 = clock()
                    out = rs[k].render(ps[k], cam, args.size, args.size)
                    best = min(best, clock() - t0)
                t[k].append(best)
                images[k] = out.image
            diff = max(diff, float(np.abs(images["a"] - images["b"]).max()))
        ratio = statistics.median(b / a for a, b in zip(t["a"], t["b"], strict=True))
        results["scenes"][scene] = {"a_s": t["a"], "b_s": t["b"], "ratio_b_over_a": ratio,
                                    "max_abs_difference": diff}
        print(f"{scene:15s} A {statistics.median(t['a']) * 1e3:6.2f} ms  "
              f"B {statistics.median(t['b']) * 1e3:6.2f} ms  B/A {ratio:.3f}  "
              f"max |A-B| {diff:.2e}", flush=True)
    results["loadavg_end"] = os.getloadavg()
    if args.out:
        args.out.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
