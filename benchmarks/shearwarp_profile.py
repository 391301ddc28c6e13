"""Function-level ``perf`` profile of shearwarp's steady-state render loop (numba JIT code).

numba's compiled code has no symbols ``perf`` can see. This script renders a paper scene's 24
views once (compiling), then writes ``/tmp/perf-<pid>.map`` with the address of every function
in the compiled libraries of ``_shearwarp_kernels`` and ``vrbench.kernels.sampling`` (sizes are
the gaps to the next address), touches ``--ready`` and renders in a loop for ``--seconds``.
Compile with an empty cache: libraries loaded from numba's on-disk cache list no functions.
Functions inlined into their caller (``inline="always"``) are counted in the caller::

    NUMBA_CACHE_DIR=$(mktemp -d) python benchmarks/shearwarp_profile.py skull --seconds 30 &
    while [ ! -f /tmp/shearwarp_profile.ready ]; do sleep 1; done
    perf record -e cpu-clock -F 4000 -p $(cat /tmp/shearwarp_profile.ready) -o perf.data -- sleep 15
    perf report -i perf.data --no-children --sort sym
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def _perf_map(modules) -> list[tuple[int, str]]:
    entries = []
    for mod in modules:
        tag = mod.__name__.rsplit(".", 1)[-1]
        for name in dir(mod):
            disp = getattr(mod, name)
            for cres in getattr(disp, "overloads", {}).values():
                lib = cres.library
                for fn in lib.get_defined_functions():
                    try:
                        addr = lib.get_pointer_to_function(fn.name)
                    except Exception:  # noqa: BLE001 - declarations, foreign symbols
                        continue
                    if addr:
                        m = re.search(tag + r"\d+(\w+?)B\d", fn.name)
                        entries.append((addr, m.group(1) if m else fn.name[:60]))
    return sorted(set(entries))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scene")
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--ready", type=Path, default=Path("/tmp/shearwarp_profile.ready"))
    args = p.parse_args(argv)

    import numba
    from _bench_support import load_volume
    from vrbench_renderers import _shearwarp_kernels as sk
    from vrbench_renderers.shearwarp import ShearWarpRenderer

    import vrbench.kernels.sampling as sampling
    from vrbench.camera import Camera
    from vrbench.scenario import load_scenario
    from vrbench.views import random_views

    numba.set_num_threads(args.threads)
    sc = load_scenario(HERE.parent / "scenarios" / "paper2000" / f"{args.scene}.toml")
    vol = load_volume(sc)
    r = ShearWarpRenderer()
    prep = r.prepare(vol, sc, r.make_params({}))
    cams = [Camera.looking_at_volume(d, vol.shape, vol.spacing, up=sc.camera.up)
            for d in random_views(24)]
    for c in cams:
        r.render(prep, c, args.size, args.size)
    entries = _perf_map([sk, sampling])
    if not entries:
        print("no compiled functions listed: run with an empty NUMBA_CACHE_DIR", file=sys.stderr)
    with open(f"/tmp/perf-{os.getpid()}.map", "w") as f:
        for k, (addr, name) in enumerate(entries):
            size = min(entries[k + 1][0] - addr if k + 1 < len(entries) else 1 << 16, 1 << 20)
            f.write(f"{addr:x} {size:x} {name}\n")
    args.ready.write_text(str(os.getpid()))
    t0, n = time.time(), 0
    while time.time() - t0 < args.seconds:
        r.render(prep, cams[n % len(cams)], args.size, args.size)
        n += 1
    args.ready.unlink(missing_ok=True)
    print(f"{n} frames in {args.seconds:g} s ({len(entries)} functions mapped)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
