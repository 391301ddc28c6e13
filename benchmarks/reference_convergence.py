"""How converged, and how affordable, the ``reference`` renderer is on the paper's scenes.

Per scenario of ``scenarios/paper2000`` (view 0 of the paper's 24 random views,
``vrbench.views.random_views(24, 2000)[0]``, magnification 1, ``--size`` pixels square):

- the reference frame time at its parameters (defaults, or ``--param KEY=VALUE``), after an
  untimed warm-up render (JIT compile excluded);
- its self-check :func:`vrbench_renderers.reference.convergence_error`: the RMSE of RGBA
  against a rendering with every resolution parameter refined by 2 (half the step, twice the
  supersampling, half the ramp tolerance);
- the RMSE of ``raycast`` at step 1 voxel against the reference, and the ratio
  raycast error / self-check (the brief asks for at least 10) and whether the self-check is
  within :data:`~vrbench_renderers.reference.REFERENCE_TOLERANCE`.

It prints a table and writes ``--out`` (JSON) plus a Markdown table next to it (``.md``).

Usage::

    python benchmarks/reference_convergence.py --out runs/reference_convergence.json
    python benchmarks/reference_convergence.py --out /tmp/rc.json --scenarios fuel,neghip \\
        --size 64
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

SCENARIOS = ("aneurism", "skull", "marschner_lobb", "fuel", "neghip", "shockwave")


def _parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True, help="JSON file to write (and .md)")
    p.add_argument("--scenarios", default=",".join(SCENARIOS),
                   help=f"comma-separated subset of {', '.join(SCENARIOS)}")
    p.add_argument("--size", type=int, default=256, help="image width = height (256)")
    p.add_argument("--view", type=int, default=0, help="index of the random view (0)")
    p.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                   help="reference parameter (repeatable; values are JSON)")
    p.add_argument("--no-self-check", action="store_true",
                   help="only time the reference and compare raycast (no finer rendering)")
    p.add_argument("--data-dir", type=Path, default=None, help="datasets folder")
    p.add_argument("--scenario-dir", type=Path, default=HERE.parent / "scenarios" / "paper2000")
    return p.parse_args(argv)


def _kv(items) -> dict:
    from _bench_support import parse_key_values

    return parse_key_values(items, "--param")


def _rmse(a, b) -> float:
    return float(np.sqrt(np.mean((np.asarray(a, np.float64) - np.asarray(b, np.float64)) ** 2)))


def run_scenario(name, args, params_in) -> dict:
    """Measure one scenario; returns its record (or ``{"skipped": reason}``)."""
    from _bench_support import MissingData, load_volume
    from vrbench_renderers.raycast import RaycastRenderer
    from vrbench_renderers.reference import (
        REFERENCE_TOLERANCE,
        ReferenceRenderer,
        convergence_error,
    )

    from vrbench.runner import make_camera
    from vrbench.scenario import load_scenario
    from vrbench.views import random_views

    scenario = load_scenario(args.scenario_dir / f"{name}.toml")
    try:
        volume = load_volume(scenario, data_dir=args.data_dir)
    except MissingData as exc:
        return {"skipped": str(exc)}
    direction = random_views(24, 2000)[args.view]
    camera = make_camera(scenario, volume, direction, 1.0)
    size = args.size
    ref = ReferenceRenderer()
    params = ref.make_params(params_in)
    prepared = ref.prepare(volume, scenario, params)
    ref.render(prepared, camera, 16, 16)  # compile outside the timing
    t0 = time.perf_counter()
    image, counters = ref.render_float64(prepared, camera, size, size)
    ref_s = time.perf_counter() - t0
    rec = {"scenario": scenario.name, "shape_zyx": list(volume.shape),
           "view_direction": [float(x) for x in direction], "size": size,
           "params": params.model_dump(mode="json"), "reference_s": ref_s,
           "counters": counters, "tolerance": REFERENCE_TOLERANCE}
    if not args.no_self_check:
        t0 = time.perf_counter()
        err, _, _ = convergence_error(volume, scenario, camera, size, size, params,
                                      return_images=True)
        rec["self_check_rmse"] = err
        rec["self_check_s"] = time.perf_counter() - t0 - ref_s  # finer rendering only, approx
    rc = RaycastRenderer()
    try:
        ray = rc.render(rc.prepare(volume, scenario, rc.make_params({"step": 1.0})), camera,
                        size, size).image
    except Exception as exc:  # raycast is developed separately; report, do not abort
        rec["raycast_error"] = f"{type(exc).__name__}: {exc}"
        rec["raycast_step1_rmse"] = float("nan")
        return rec
    rec["raycast_step1_rmse"] = _rmse(ray, image)
    if "self_check_rmse" in rec:
        rec["ratio"] = rec["raycast_step1_rmse"] / max(rec["self_check_rmse"], 1e-300)
        rec["within_tolerance"] = rec["self_check_rmse"] <= REFERENCE_TOLERANCE
        rec["ten_times_below"] = rec["ratio"] >= 10.0
    return rec


def _table(records) -> list[str]:
    head = ("| scenario | reference s/frame | self-check RMSE | raycast step 1 RMSE | ratio | "
            "<= tol | >= 10x |")
    rows = [head, "|" + "---|" * 7]
    for name, r in records.items():
        if "skipped" in r:
            rows.append(f"| {name} | skipped: {r['skipped']} | | | | | |")
            continue
        sc = r.get("self_check_rmse")
        if "raycast_error" in r:
            rows.append(f"| {name} | {r['reference_s']:.2f} | {sc or 0:.2e} | "
                        f"raycast failed | - | - | - |")
            continue
        if sc is None:
            check = "- | - | - | -"
        else:
            check = (f"{sc:.2e} | {r['raycast_step1_rmse']:.2e} | {r['ratio']:.1f} | "
                     f"{'yes' if r['within_tolerance'] else 'NO'} | "
                     f"{'yes' if r['ten_times_below'] else 'NO'}")
            rows.append(f"| {name} | {r['reference_s']:.2f} | {check} |")
            continue
        rows.append(f"| {name} | {r['reference_s']:.2f} | - | {r['raycast_step1_rmse']:.2e} "
                    f"| - | - | - |")
    return rows


def main(argv=None) -> int:
    """Run the measurements, print the table, write JSON and Markdown."""
    args = _parse_args(argv)
    if args.data_dir is not None:
        os.environ["VRBENCH_DATA"] = str(args.data_dir)
    params = _kv(args.param)
    records = {}
    for name in [s.strip() for s in args.scenarios.split(",") if s.strip()]:
        if not (args.scenario_dir / f"{name}.toml").is_file():
            raise SystemExit(f"unknown scenario {name!r}: no {name}.toml in {args.scenario_dir} "
                             f"(the paper's: {', '.join(SCENARIOS)})")
        print(f"{name} ...", flush=True)
        records[name] = run_scenario(name, args, params)
        print("\n".join(_table({name: records[name]})[2:]), flush=True)
    from numba import config as numba_config
    from vrbench_renderers.reference import REFERENCE_TOLERANCE
    result = {"settings": {"size": args.size, "view": args.view, "params": params,
                           "tolerance": REFERENCE_TOLERANCE,
                           "threads": int(numba_config.NUMBA_NUM_THREADS),
                           "machine": platform.platform(), "cpu_count": os.cpu_count(),
                           "loadavg": list(os.getloadavg())},
              "scenarios": records}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    md = [f"# reference convergence ({args.size}x{args.size}, view {args.view}, "
          f"magnification 1, {result['settings']['threads']} threads)", "",
          f"Parameters: {params or 'defaults'}; REFERENCE_TOLERANCE = {REFERENCE_TOLERANCE}.",
          "", *_table(records), ""]
    args.out.with_suffix(".md").write_text("\n".join(md))
    print("\n".join(_table(records)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
