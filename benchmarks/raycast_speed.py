"""raycast against VTK's fixed-point raycaster on the paper scenes and held-out scenes (issue 18).

Scenes: every scenario of ``scenarios/paper2000`` (sweep files excepted) and of
``scenarios/heldout`` (volumes no other scenario uses); ``--scenes`` picks some by file stem.
Per scene and magnification (``--mags``, default 1 and 2) the two renderers are prepared once
and take turns view by view (``_bench_support.time_renderers``: per view each renderer gets an
untimed warm-up render, then ``--repeats`` timed ones; the order is reversed every other
view), at ``--size`` pixels square, ``--threads`` threads, each renderer at its defaults, so a
busy spell of a shared machine slows both alike. The fixed views are those of
``_bench_support.view_directions`` (seed 2000).

Reported per scene and magnification: each renderer's median frame time, the ratio raycast /
VTK of the medians, raycast's cost per reconstructed sample per core (``frame time x threads /
samples_reconstructed``, per view, then the median) and per shaded sample where the scene is
shaded, and, unless ``--no-reference``, the RMSE of both renderers against the ``reference``
renderer on the first ``--reference-views`` views at the magnifications ``--reference-mags``
(default: view 0 at magnification 1; the reference at its defaults, or ``--reference-param``).
Reference images are kept in ``--reference-dir`` under a key made of the scenario, the
camera, the size and :func:`vrbench.reference_cache.renderer_version` of the reference (a hash
of the source it runs), so a changed reference is rendered again.

Usage::

    python benchmarks/raycast_speed.py --out reports/raycast_speed/vs_vtk.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import statistics
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

from vrbench.commands.scenarios import is_sweep

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

REPO = HERE.parent
SCENARIO_DIRS = (REPO / "scenarios" / "paper2000", REPO / "scenarios" / "heldout")
RENDERERS = ("raycast", "vtk-fixedpoint")


def scenario_files(stems: list[str] | None) -> list[Path]:
    """The scenario files of the paper and held-out folders, optionally only ``stems``."""
    files = [p for d in SCENARIO_DIRS for p in sorted(d.glob("*.toml"))
             if not is_sweep(tomllib.loads(p.read_text()))]
    if stems:
        known = {p.stem: p for p in files}
        missing = [s for s in stems if s not in known]
        if missing:
            raise SystemExit(f"unknown scene(s) {missing}; choose from {sorted(known)}")
        files = [known[s] for s in stems]
    return files


def cameras_for(volume, scenario, count: int, magnification: float):
    """The ``count`` fixed views of the benchmarks at ``magnification``."""
    from _bench_support import view_directions

    from vrbench.camera import Camera

    return [Camera.looking_at_volume(d, volume.shape, volume.spacing,
                                     magnification=magnification,
                                     projection=scenario.camera.projection,
                                     fov_deg=scenario.camera.fov_deg, up=scenario.camera.up)
            for d in view_directions(count)]


def reference_image(ref_cls, params, volume, scenario, camera, size, cache_dir: Path):
    """The reference renderer's image of ``camera``, from ``cache_dir`` when present there."""
    from vrbench.reference_cache import renderer_version

    key = json.dumps({"scenario": scenario.model_dump(mode="json"),
                      "camera": camera.describe(),
                      "size": size, "params": params.model_dump(mode="json"),
                      "version": renderer_version(ref_cls)}, sort_keys=True, default=str)
    path = cache_dir / f"{hashlib.sha256(key.encode()).hexdigest()[:24]}.npy"
    if path.is_file():
        return np.load(path), 0.0
    ref = ref_cls()
    t0 = time.perf_counter()
    image = np.asarray(ref.render(ref.prepare(volume, scenario, params), camera, size,
                                  size).image)
    seconds = time.perf_counter() - t0
    cache_dir.mkdir(parents=True, exist_ok=True)
    np.save(path, image)
    return image, seconds


def run_case(path: Path, mag: float, args, registry) -> dict:
    from _bench_support import load_volume, parse_key_values, renderer_params, time_renderers

    from vrbench.metrics import compare_images
    from vrbench.scenario import load_scenario

    scenario = load_scenario(path)
    volume = load_volume(scenario, data_dir=args.data_dir)
    cameras = cameras_for(volume, scenario, args.views, mag)
    rec = {"scene": path.stem, "scenario": scenario.name, "file": str(path.relative_to(REPO)),
           "magnification": mag, "shape_zyx": list(volume.shape),
           "shaded": scenario.shading.model != "none", "renderers": {}}
    available, params_of = {}, {}
    for name in RENDERERS:
        cls = registry.get(name)
        reason = cls.unavailable_reason()
        if reason:
            rec["renderers"][name] = {"unavailable": reason}
            continue
        extra = parse_key_values(args.raycast_param, "--raycast-param") if name == "raycast" \
            else None
        params_of[name], _ = renderer_params(cls, threads=args.threads, extra=extra)
        available[name] = cls()
    timings = time_renderers(available, volume, scenario, params_of, cameras, args.size,
                             args.size, args.repeats)
    for name, timing in timings.items():
        per_view = [statistics.median(v) for v in timing.frame_s]
        entry = {"params": params_of[name].model_dump(mode="json"),
                 "compile_s": timing.compile_s, "frame_s": timing.frame_s,
                 "median_frame_s": timing.median_frame_s,
                 "median_frame_s_per_view": per_view, "counters": timing.counters}
        for counter, label in (("samples_reconstructed", "ns_per_sample_core"),
                               ("samples_shaded", "ns_per_shaded_sample_core")):
            counts = [c.get(counter) for c in timing.counters]
            if all(counts):
                entry[label] = statistics.median(
                    t * args.threads / s * 1e9 for t, s in zip(per_view, counts, strict=True))
        rec["renderers"][name] = entry
    if len(timings) == len(RENDERERS):
        rc, vtk = (timings[n] for n in RENDERERS)
        rec["ratio_raycast_over_vtk"] = rc.median_frame_s / vtk.median_frame_s
        rec["ratio_raycast_over_vtk_per_view"] = [
            statistics.median(a) / statistics.median(b)
            for a, b in zip(rc.frame_s, vtk.frame_s, strict=True)]
    if not args.no_reference and timings and mag in args.reference_mags:
        ref_cls = registry.get("reference")
        ref_params = ref_cls.make_params(parse_key_values(args.reference_param,
                                                          "--reference-param"))
        errors = {name: [] for name in timings}
        ref_s = []
        for view, camera in enumerate(cameras[:args.reference_views]):
            ref, seconds = reference_image(ref_cls, ref_params, volume, scenario, camera,
                                           args.size, args.reference_dir)
            ref_s.append(seconds)
            for name, timing in timings.items():
                err = compare_images(timing.images[view], ref, background=scenario.background)
                errors[name].append(err["rmse"])
        rec["reference_params"] = ref_params.model_dump(mode="json")
        rec["reference_render_s"] = ref_s
        for name, values in errors.items():
            rec["renderers"][name]["rmse_per_view"] = values
            rec["renderers"][name]["rmse"] = float(np.mean(values))
    return rec


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True, help="JSON file to write")
    p.add_argument("--scenes", default="", help="comma-separated file stems (default: all)")
    p.add_argument("--mags", default="1,2", help="magnifications (default 1,2)")
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--views", type=int, default=3)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--raycast-param", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--no-reference", action="store_true", help="skip the error columns")
    p.add_argument("--reference-views", type=int, default=1,
                   help="views compared with the reference (default 1: the first)")
    p.add_argument("--reference-mags", default="1",
                   help="magnifications compared with the reference (default 1)")
    p.add_argument("--reference-param", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--reference-dir", type=Path,
                   default=Path(os.environ.get("VRBENCH_CACHE", "/tmp")) / "raycast_speed_ref")
    p.add_argument("--data-dir", type=Path, default=None)
    args = p.parse_args()
    args.reference_mags = {float(m) for m in args.reference_mags.split(",") if m}

    from vrbench.plugins import default_renderer_registry

    registry = default_renderer_registry()
    t_start = time.perf_counter()
    result = {"command": " ".join(sys.argv), "uptime_before": _uptime(),
              "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
              "size": args.size, "threads": args.threads, "views": args.views,
              "repeats": args.repeats, "cases": []}
    mags = [float(m) for m in args.mags.split(",")]
    for path in scenario_files([s for s in args.scenes.split(",") if s]):
        for mag in mags:
            rec = run_case(path, mag, args, registry)
            result["cases"].append(rec)
            rc = rec["renderers"].get("raycast", {})
            vt = rec["renderers"].get("vtk-fixedpoint", {})
            print(f"{rec['scene']:16s} mag {mag:g}: raycast "
                  f"{rc.get('median_frame_s', 0) * 1e3:7.2f} ms, vtk "
                  f"{vt.get('median_frame_s', 0) * 1e3:7.2f} ms, ratio "
                  f"{rec.get('ratio_raycast_over_vtk', float('nan')):.3f}, "
                  f"{rc.get('ns_per_sample_core', float('nan')):.1f} ns/sample, rmse "
                  f"{rc.get('rmse', float('nan')):.4f} vs {vt.get('rmse', float('nan')):.4f}",
                  flush=True)
    result["uptime_after"] = _uptime()
    result["wall_s"] = time.perf_counter() - t_start
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(f"wrote {args.out} ({result['wall_s']:.0f} s)")


def _uptime() -> str:
    try:
        return Path("/proc/loadavg").read_text().strip()
    except OSError:
        return "unknown"


if __name__ == "__main__":
    main()
