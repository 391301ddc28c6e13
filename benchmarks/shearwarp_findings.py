"""The paper's shear-warp findings as numbers: error against view angle and magnification.

One scene (``--scene``, default the paper's Marschner-Lobb, ``scenarios/paper2000``), rendered
by ``shearwarp`` (defaults, and ``upsample`` 2 and 4 for the magnification series) and by
``raycast`` (defaults) beside it, each compared with the ``reference`` renderer (defaults,
cached under ``$VRBENCH_CACHE/references``) by RMSE and FLIP:

- *angle*: views in the x-y plane at ``--angles`` degrees from the +x axis (axis-on through
  45 degrees; 44.5 and 45.5 lie either side of the principal-axis switch), magnification 1;
- *magnification*: ``--magnifications`` at the sweep's view ``random-00``.

Usage::

    python benchmarks/shearwarp_findings.py --out reports/shearwarp/findings.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def _args(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="marschner_lobb")
    p.add_argument("--size", type=int, default=128)
    p.add_argument("--angles", type=float, nargs="*",
                   default=[0, 10, 20, 30, 40, 44.5, 45, 45.5])
    p.add_argument("--magnifications", type=float, nargs="*", default=[1, 2, 4, 8])
    p.add_argument("--out", type=Path, required=True)
    return p.parse_args(argv)


def main(argv=None) -> int:
    from _bench_support import load_volume
    from shearwarp_vs_volpack import _reference_images

    from vrbench.camera import Camera
    from vrbench.metrics import compare_images
    from vrbench.plugins import default_renderer_registry
    from vrbench.scenario import load_scenario
    from vrbench.views import random_views

    args = _args(argv)
    registry = default_renderer_registry()
    scenario = load_scenario(HERE.parent / "scenarios" / "paper2000" / f"{args.scene}.toml")
    volume = load_volume(scenario)
    sw, rc = registry.get("shearwarp"), registry.get("raycast")
    settings = {"shearwarp": (sw, {}), "shearwarp-up2": (sw, {"upsample": 2}),
                "shearwarp-up4": (sw, {"upsample": 4}), "raycast": (rc, {})}
    prepared = {name: (cls(), None, cls.make_params(p)) for name, (cls, p) in settings.items()}
    prepared = {name: (r, r.prepare(volume, scenario, prm), prm)
                for name, (r, _, prm) in prepared.items()}

    def camera(direction, mag):
        return Camera.looking_at_volume(direction, volume.shape, volume.spacing,
                                        magnification=mag, up=scenario.camera.up)

    def measure(cams, names):
        refs = _reference_images(volume, scenario, cams, args.size)
        rows = []
        for cam, ref in zip(cams, refs, strict=True):
            row = {}
            for name in names:
                r, state, _ = prepared[name]
                out = r.render(state, cam, args.size, args.size)
                e = compare_images(out.image, ref, background=scenario.background)
                row[name] = {"rmse": e["rmse"], "flip": e["flip"]}
                if "shearwarp_principal_axis" in out.counters:
                    row[name]["principal_axis"] = out.counters["shearwarp_principal_axis"]
            rows.append(row)
        return rows

    results = {"scene": args.scene, "size": args.size, "loadavg": os.getloadavg(),
               "params": {n: p.model_dump(mode="json") for n, (_, _, p) in prepared.items()}}
    angle_cams = [camera((math.cos(math.radians(a)), math.sin(math.radians(a)), 0.0), 1.0)
                  for a in args.angles]
    rows = measure(angle_cams, ["shearwarp", "raycast"])
    results["angle"] = [{"angle_deg": a, **row} for a, row in zip(args.angles, rows, strict=True)]
    for r in results["angle"]:
        print(f"angle {r['angle_deg']:5.1f}: shearwarp RMSE {r['shearwarp']['rmse']:.4f} "
              f"FLIP {r['shearwarp']['flip']:.4f} (axis {r['shearwarp']['principal_axis']:.0f})"
              f" | raycast RMSE {r['raycast']['rmse']:.4f} FLIP {r['raycast']['flip']:.4f}",
              flush=True)
    view0 = random_views(24)[0]
    mag_cams = [camera(view0, m) for m in args.magnifications]
    rows = measure(mag_cams, list(settings))
    results["magnification"] = [{"magnification": m, **row}
                                for m, row in zip(args.magnifications, rows, strict=True)]
    for r in results["magnification"]:
        print(f"mag {r['magnification']:3.0f}: " + " | ".join(
            f"{n} RMSE {r[n]['rmse']:.4f} FLIP {r[n]['flip']:.4f}" for n in settings),
            flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
