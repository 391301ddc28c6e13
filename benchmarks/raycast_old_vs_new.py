"""raycast of two code versions side by side: the same images, and frame times in the same run.

Two worker processes, one per code version (``--old`` and ``--new`` are repository roots; each
worker runs with ``PYTHONPATH=<root>:<root>/plugins`` so it imports that version's vrbench and
``vrbench_renderers``), take turns over a pipe. Per scene (``scenarios/paper2000/*.toml`` by
default) each worker prepares ``raycast`` at its defaults and renders every view once untimed
(the JIT compile and warm-up); then, ``--rounds`` times, per view, each worker in turn (the
order swapped every other turn) renders ``--repeats`` timed frames. A busy spell of a shared
machine therefore slows both alike. Compile time is never timed.

Reported per scene: the largest absolute difference between the two versions' images over
all views (the images of the untimed first render), each version's median frame time and the
ratio new / old of the medians, with the spread of the per-round ratios. ``--clock cpu``
times the worker's CPU time instead of wall time.

Usage::

    python benchmarks/raycast_old_vs_new.py --old /work/wt-old --new . --out /tmp/ovn.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCENES = ("aneurism", "neghip", "skull", "fuel", "shockwave", "marschner_lobb")


def _worker() -> None:
    """Serve JSON commands on stdin, one per line; answer one JSON line each on stdout."""
    sys.path.insert(0, str(HERE))
    import numpy as np
    from _bench_support import default_data_dir, view_directions

    from vrbench.camera import Camera
    from vrbench.datasets import load_volume
    from vrbench.plugins import default_renderer_registry
    from vrbench.scenario import load_scenario

    cls = default_renderer_registry().get("raycast")
    renderer = cls()
    state = {}
    for line in sys.stdin:
        cmd = json.loads(line)
        if cmd["cmd"] == "quit":
            break
        if cmd["cmd"] == "load":
            sc = load_scenario(cmd["scenario"])
            vol = load_volume(sc.data, data_dir=default_data_dir())
            params = cls.make_params(cmd.get("params", {}))
            prepared = renderer.prepare(vol, sc, params)
            cams = [Camera.looking_at_volume(d, vol.shape, vol.spacing,
                                             projection=cmd.get("projection",
                                                                sc.camera.projection),
                                             fov_deg=cmd.get("fov_deg", sc.camera.fov_deg),
                                             up=sc.camera.up,
                                             magnification=cmd.get("magnification", 1.0))
                    for d in view_directions(cmd["views"])]
            size = cmd["size"]
            t0 = time.perf_counter()
            counters = []
            for i, cam in enumerate(cams):
                out = renderer.render(prepared, cam, size, size)
                np.save(Path(cmd["image_dir"]) / f"view{i}.npy", np.asarray(out.image))
                counters.append({k: float(v) for k, v in out.counters.items()})
            state = {"prepared": prepared, "cams": cams, "size": size}
            reply = {"first_s": time.perf_counter() - t0, "counters": counters}
        elif cmd["cmd"] == "render":
            cam = state["cams"][cmd["view"]]
            times = []
            clock = time.process_time if cmd.get("clock") == "cpu" else time.perf_counter
            for _ in range(cmd["repeats"]):
                t0 = clock()
                renderer.render(state["prepared"], cam, state["size"], state["size"])
                times.append(clock() - t0)
            reply = {"times": times}
        else:
            reply = {"error": f"unknown command {cmd['cmd']!r}"}
        print(json.dumps(reply), flush=True)


class _Worker:
    def __init__(self, root: Path, numba_cache: Path | None = None):
        env = dict(os.environ)
        env["PYTHONPATH"] = f"{root}:{root / 'plugins'}"
        if numba_cache is not None:
            env["NUMBA_CACHE_DIR"] = str(numba_cache)
        self.proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--worker"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     env=env, cwd=str(root))

    def ask(self, **cmd):
        self.proc.stdin.write(json.dumps(cmd) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError("worker died")
        reply = json.loads(line)
        if "error" in reply:
            raise RuntimeError(reply["error"])
        return reply

    def close(self):
        try:
            self.ask(cmd="quit")
        except (RuntimeError, BrokenPipeError, ValueError):
            pass
        self.proc.wait(timeout=30)


def main(argv=None) -> int:
    import numpy as np

    if "--worker" in (sys.argv[1:] if argv is None else argv):
        _worker()
        return 0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", type=Path, required=True)
    ap.add_argument("--new", type=Path, required=True)
    ap.add_argument("--scenes", nargs="*", default=list(SCENES))
    ap.add_argument("--scenario-dir", type=Path, default=HERE.parent / "scenarios" / "paper2000")
    ap.add_argument("--views", type=int, default=3)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--clock", choices=["wall", "cpu"], default="wall",
                    help="wall: perf_counter; cpu: the worker's process CPU time (all its "
                    "threads; less sensitive to being descheduled on a busy machine)")
    ap.add_argument("--new-numba-cache", type=Path, default=None,
                    help="NUMBA_CACHE_DIR of the new version's worker (numba keys a cached "
                    "kernel on its own file only: after editing a module it calls, use a "
                    "fresh folder)")
    ap.add_argument("--magnification", type=float, default=1.0,
                    help="camera magnification of every view (2: the volume twice as large "
                    "on the image, four times the rays through it)")
    ap.add_argument("--projection", choices=["orthographic", "perspective"], default=None)
    ap.add_argument("--param", action="append", default=[], help="raycast KEY=VALUE")
    ap.add_argument("--image-dir", type=Path, default=Path("/tmp/raycast_old_vs_new"))
    ap.add_argument("--no-timing", action="store_true",
                    help="compare images and counters only (--rounds 0)")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.no_timing:
        args.rounds = 0
    params = {}
    for item in args.param:
        k, _, v = item.partition("=")
        params[k] = json.loads(v)
    workers = {"old": _Worker(args.old.resolve()),
               "new": _Worker(args.new.resolve(), args.new_numba_cache)}
    results = {}
    try:
        for scene in args.scenes:
            load = {"cmd": "load", "scenario": str((args.scenario_dir / f"{scene}.toml")
                                                  .resolve()),
                    "views": args.views, "size": args.size, "params": params,
                    "magnification": args.magnification}
            if args.projection:
                load["projection"] = args.projection
                if args.projection == "perspective":
                    load["fov_deg"] = 30.0
            first = {}
            for name, w in workers.items():
                d = args.image_dir / scene / name
                d.mkdir(parents=True, exist_ok=True)
                first[name] = w.ask(**load, image_dir=str(d))
            diff = 0.0
            for i in range(args.views):
                a = np.load(args.image_dir / scene / "old" / f"view{i}.npy")
                b = np.load(args.image_dir / scene / "new" / f"view{i}.npy")
                diff = max(diff, float(np.max(np.abs(a.astype(np.float64) - b))))
            times = {"old": [], "new": []}
            round_ratios = []
            turn = 0
            for _ in range(args.rounds):
                per_round = {"old": [], "new": []}
                for v in range(args.views):
                    order = ["old", "new"] if turn % 2 == 0 else ["new", "old"]
                    turn += 1
                    for name in order:
                        t = workers[name].ask(cmd="render", view=v, repeats=args.repeats,
                                              clock=args.clock)["times"]
                        times[name] += t
                        per_round[name] += t
                round_ratios.append(statistics.median(per_round["new"])
                                    / statistics.median(per_round["old"]))
            equal = first["old"]["counters"] == first["new"]["counters"]
            samples = {k: statistics.mean(c["samples_reconstructed"]
                                          for c in first[k]["counters"]) for k in first}
            results[scene] = {
                "max_abs_diff": diff, "round_ratios": round_ratios, "counters_equal": equal,
                "counters": {k: first[k]["counters"] for k in first},
                "mean_samples": samples,
                "first_render_s": {k: first[k]["first_s"] for k in first}}
            flag = "" if equal else "  COUNTERS DIFFER"
            if args.rounds == 0:
                print(f"{scene:15s} maxdiff {diff:.3g}  samples/frame {samples['new']:.0f}{flag}",
                      flush=True)
                continue
            med = {k: statistics.median(v) for k, v in times.items()}
            ns = {k: med[k] * 1e9 / max(samples[k], 1.0) for k in med}
            results[scene].update({"median_s": med, "ratio_new_old": med["new"] / med["old"],
                                   "ns_per_sample_frame": ns})
            print(f"{scene:15s} maxdiff {diff:.3g}  old {med['old'] * 1e3:7.2f} ms  new "
                  f"{med['new'] * 1e3:7.2f} ms  new/old {med['new'] / med['old']:.3f}  "
                  f"ns/sample (frame) {ns['old']:.1f} -> {ns['new']:.1f}  rounds "
                  + " ".join(f"{r:.3f}" for r in round_ratios) + flag, flush=True)
    finally:
        for w in workers.values():
            w.close()
    if args.out:
        args.out.write_text(json.dumps({"args": {k: str(v) for k, v in vars(args).items()},
                                        "uptime": os.getloadavg(), "results": results},
                                       indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
