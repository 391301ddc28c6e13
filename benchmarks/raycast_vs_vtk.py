"""raycast against VTK's fixed-point CPU raycaster on three 256^3-class scenes.

Scenes (opaque iso-surfaces, Phong with a headlight):

- ``aneurism``: the rotational-angiography vessel tree, 256^3 uint8 (the paper's blood vessel);
- ``cthead``: the bone surface of the 256x256x113 uint16 CT head, spacing (1, 1, 2);
- ``marschner_lobb``: the Marschner-Lobb signal sampled at 256^3 (procedural).

The classification comes from ``scenarios/paper2000/<scene>.toml`` when that file exists (see
``--scenario-dir``), else from the built-in definition below; the JSON output records which.

Per scene, through the vrbench plugin interface (``default_renderer_registry().get(name)``), in
one process: ``prepare``; then for each of ``--views`` fixed random views one untimed warm-up
render and ``--repeats`` timed renders at ``--size`` pixels square, step ``--step`` voxels,
``--threads`` threads, the two renderers taking turns view by view
(``_bench_support.time_renderers``: a busy spell of a shared machine then slows both alike).
Reported: the median frame time of each renderer, the ratio vtk-fixedpoint / raycast of the
medians and the median of the per-view ratios, each renderer's RMSE and SSIM against the
``reference`` renderer (rendered once per view at the renderer's defaults, or
``--reference-param``; view 0 is also rendered at half the step and ramp tolerance and twice
the supersampling to show the reference has converged), and raycast's nanoseconds per
composited sample per core (``frame time * threads / counters['samples']``); with
``--raycast-param antialias=adaptive`` also the fraction of pixels re-traced. Finally raycast's
JIT compile time is measured in fresh subprocesses: *cold* (empty temporary ``NUMBA_CACHE_DIR``)
and *warm* (the same cache directory again, a cache hit).

Usage::

    python benchmarks/raycast_vs_vtk.py --out runs/raycast_vs_vtk.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

SCENES = ("aneurism", "cthead", "marschner_lobb")
RENDERERS = ("raycast", "vtk-fixedpoint")

# Built-in scene definitions (used when no scenarios/paper2000/<scene>.toml exists).
_PHONG = {"model": "phong"}
BUILTIN_SCENES = {
    "aneurism": {
        "name": "raycast_vs_vtk/aneurism",
        "description": "Blood vessel tree (rotational angiography), opaque iso-surface.",
        "data": {"dataset": "aneurism"},
        "classification": {"domain": [0.0, 255.0], "opacity": [[0.0, 0.0], [60.0, 0.0],
                                                                [80.0, 1.0], [255.0, 1.0]],
                           "color": [[0.0, 0.9, 0.3, 0.25], [255.0, 1.0, 0.85, 0.8]]},
        "shading": _PHONG,
    },
    "cthead": {
        "name": "raycast_vs_vtk/cthead",
        "description": "CT head, bone iso-surface (skull and teeth); stand-in for the skull.",
        "data": {"dataset": "cthead"},
        "classification": {"domain": [0.0, 4095.0],
                           "opacity": [[0.0, 0.0], [1400.0, 0.0], [1600.0, 1.0],
                                       [4095.0, 1.0]],
                           "color": [[0.0, 0.95, 0.9, 0.8], [4095.0, 1.0, 1.0, 0.95]]},
        "shading": _PHONG,
    },
    "marschner_lobb": {
        "name": "raycast_vs_vtk/marschner_lobb",
        "description": "Marschner-Lobb at 256^3, iso-surface rho = 0.5.",
        "data": {"dataset": "marschner_lobb", "params": {"resolution": 256}},
        "classification": {"domain": [0.0, 1.0], "opacity": [[0.45, 0.0], [0.5, 1.0]],
                           "color": [[0.0, 0.8, 0.8, 1.0], [1.0, 0.8, 0.8, 1.0]]},
        "shading": _PHONG,
    },
}

# The reference renderer's own defaults (adaptive in depth; see its module docstring), checked
# per scene on view 0 against half the step and ramp tolerance and twice the supersampling.
REFERENCE_PARAMS: dict = {}

# Which paper2000 file (stem) stands for which scene, first match wins.
PAPER_FILES = {"aneurism": ("aneurism", "blood", "blood_vessel", "vessel"),
               "cthead": ("cthead", "skull"),
               "marschner_lobb": ("marschner_lobb", "ml")}


def _parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True, help="JSON file to write")
    p.add_argument("--scenes", default=",".join(SCENES),
                   help=f"comma-separated subset of {', '.join(SCENES)}")
    p.add_argument("--size", type=int, default=256, help="image width = height (default 256)")
    p.add_argument("--views", type=int, default=3, help="number of fixed random views (3)")
    p.add_argument("--repeats", type=int, default=5, help="timed renders per view (5)")
    p.add_argument("--step", type=float, default=1.0, help="sample step in voxels (1)")
    p.add_argument("--threads", type=int, default=2, help="threads per renderer (2)")
    p.add_argument("--reference-param", action="append", default=[], metavar="KEY=VALUE",
                   help="parameter of the reference renderer (repeatable; values are JSON); "
                   "default: the renderer's defaults; the convergence check measures them)")
    p.add_argument("--raycast-param", action="append", default=[], metavar="KEY=VALUE",
                   help="parameter of the raycast renderer (repeatable; values are JSON), e.g. "
                   "antialias=adaptive aa_threshold=0.3")
    p.add_argument("--no-reference", action="store_true", help="skip the error columns")
    p.add_argument("--no-convergence-check", action="store_true",
                   help="skip rendering view 0 with the reference at half the step and twice "
                   "the supersampling (the check that the reference has converged)")
    p.add_argument("--no-compile", action="store_true", help="skip the compile-time runs")
    p.add_argument("--save-images", type=Path, default=None, metavar="DIR",
                   help="write PNG previews of view 0 (each renderer and the reference) here")
    p.add_argument("--data-dir", type=Path, default=None, help="datasets folder")
    p.add_argument("--scenario-dir", type=Path, default=HERE.parent / "scenarios" / "paper2000",
                   help="where to look for the paper's scenario files")
    return p.parse_args(argv)


def _kv(items, option="--reference-param") -> dict:
    from _bench_support import parse_key_values

    return parse_key_values(items, option)


def _scene_scenario(scene: str, scenario_dir: Path):
    """``(scenario, source_path_or_None)``: the paper's file when present, else built-in."""
    from vrbench.scenario import load_scenario, scenario_from_dict

    for stem in PAPER_FILES[scene]:
        path = scenario_dir / f"{stem}.toml"
        if path.is_file():
            scenario = load_scenario(path)
            if scene == "marschner_lobb":  # the paper samples at 41^3; this study at 256^3
                data = scenario.data.model_copy(update={"dataset": "marschner_lobb",
                                                        "params": {"resolution": 256}})
                scenario = scenario.model_copy(update={"data": data})
            return scenario, path
    return scenario_from_dict(BUILTIN_SCENES[scene], source=f"<built-in {scene}>"), None


def _cameras(volume, scenario, count):
    from _bench_support import view_directions

    from vrbench.camera import Camera

    return [Camera.looking_at_volume(d, volume.shape, volume.spacing,
                                     projection=scenario.camera.projection,
                                     fov_deg=scenario.camera.fov_deg, up=scenario.camera.up)
            for d in view_directions(count)]


_COMPILE_CHILD = r"""
import json, sys, time
t_import = time.perf_counter()
from vrbench.plugins import default_renderer_registry
from vrbench.datasets.procedural import marschner_lobb
from vrbench.scenario import scenario_from_dict
from vrbench.camera import Camera
cls = default_renderer_registry().get("raycast")
scenario = scenario_from_dict(json.loads(sys.argv[1]), source="<compile probe>")
volume = marschner_lobb(resolution=24)
camera = Camera.looking_at_volume((0.3, 0.5, 0.8), volume.shape, volume.spacing)
from vrbench.timing import time_prepare, warm_up
renderer = cls()
params = cls.make_params({"step": 1.0})
times = []
for _ in range(2):
    prepared, prepare_s = time_prepare(renderer, volume, scenario, params)
    _, render_s = warm_up(renderer, prepared, camera, 32, 32)
    times.append((prepare_s, render_s))
print(json.dumps({"first_prepare_s": times[0][0], "compile_s": times[0][1],
                  "second_prepare_s": times[1][0], "second_render_s": times[1][1],
                  "jit_overhead_s": sum(times[0]) - sum(times[1])}))
"""


def measure_compile(threads: int) -> dict:
    """raycast's JIT compile time: cold (fresh cache dir) and warm (cache hit), subprocesses."""
    probe = dict(BUILTIN_SCENES["marschner_lobb"])
    probe["data"] = {"dataset": "marschner_lobb", "params": {"resolution": 24}}
    result = {"probe": "marschner_lobb 24^3, shaded, 32x32, step 1; compile_s = the first render "
                       "after prepare (vrbench.timing); jit_overhead_s = (first prepare + first "
                       "render) - (second prepare + second render) in one process"}
    with tempfile.TemporaryDirectory(prefix="vrbench-numba-cache-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, NUMBA_NUM_THREADS=str(threads))
        for label in ("cold", "warm"):
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-c", _COMPILE_CHILD, json.dumps(probe)],
                                  env=env, capture_output=True, text=True, check=False)
            wall = time.perf_counter() - t0
            if proc.returncode != 0:
                result[label] = {"error": proc.stderr.strip()[-2000:]}
                continue
            rec = json.loads(proc.stdout.strip().splitlines()[-1])
            rec["process_wall_s"] = wall
            result[label] = rec
    return result


def _convergence(cls, ref, volume, scenario, params, camera, size, image) -> dict:
    """The reference at half the step and ramp tolerance, twice the supersampling, vs ``image``."""
    from vrbench.metrics import compare_images

    fields = type(params).model_fields
    update = {}
    if "step" in fields:
        update["step"] = params.step / 2
    if "supersampling" in fields:
        update["supersampling"] = params.supersampling * 2
    if "ramp_tolerance" in fields:
        update["ramp_tolerance"] = params.ramp_tolerance / 2
    finer = cls.make_params({**params.model_dump(), **update})
    t0 = time.perf_counter()
    fine = ref.render(ref.prepare(volume, scenario, finer), camera, size, size).image
    err = compare_images(image, fine, background=scenario.background)
    return {"finer_params": update, "finer_frame_s": time.perf_counter() - t0,
            "rmse": err["rmse"], "ssim": err["ssim"], "rmse_alpha": err["rmse_alpha"]}


def run_scene(scene, args, registry, reference_params) -> dict:
    from _bench_support import load_volume, renderer_params, time_renderers

    from vrbench.metrics import compare_images

    scenario, source = _scene_scenario(scene, args.scenario_dir)
    volume = load_volume(scenario, data_dir=args.data_dir)
    cameras = _cameras(volume, scenario, args.views)
    rec = {"scene": scene, "scenario": scenario.name,
           "scenario_source": str(source) if source else "built-in",
           "classification": scenario.classification.model_dump(mode="json"),
           "shape_zyx": list(volume.shape), "spacing": list(volume.spacing),
           "view_directions": [[float(x) for x in c.view_direction] for c in cameras],
           "renderers": {}}
    print(f"[{scene}] volume {volume.dims} spacing {volume.spacing}", flush=True)
    images = {}
    available, params_of, applied_of = {}, {}, {}
    for name in RENDERERS:
        entry = {}
        rec["renderers"][name] = entry
        try:
            cls = registry.get(name)
        except Exception as exc:  # a plugin failing to import: report, continue
            entry["unavailable"] = f"{type(exc).__name__}: {exc}"
            print(f"  {name}: not loadable: {exc}", flush=True)
            continue
        reason = cls.unavailable_reason()
        if reason:
            entry["unavailable"] = reason
            print(f"  {name}: unavailable: {reason}", flush=True)
            continue
        extra = _kv(args.raycast_param, "--raycast-param") if name == "raycast" else None
        params_of[name], applied_of[name] = renderer_params(cls, step=args.step,
                                                            threads=args.threads, extra=extra)
        available[name] = cls()
    # interleaved: the renderers take turns, so a busy spell slows both alike
    timings = time_renderers(available, volume, scenario, params_of, cameras, args.size,
                             args.size, args.repeats)
    for name, timing in timings.items():
        entry = rec["renderers"][name]
        params = params_of[name]
        images[name] = timing.images
        per_view = [statistics.median(v) for v in timing.frame_s]
        entry.update({
            "params": params.model_dump(mode="json"), "params_set": applied_of[name],
            "prepare_s": timing.prepare_s, "compile_s": timing.compile_s,
            "warm_up_s": timing.warm_up_s,
            "frame_s": timing.frame_s, "median_frame_s": timing.median_frame_s,
            "median_frame_s_per_view": per_view, "counters": timing.counters,
        })
        samples = [c.get("samples_reconstructed") for c in timing.counters]
        if all(s for s in samples):
            ns = [t * args.threads / s * 1e9 for t, s in zip(per_view, samples, strict=True)]
            entry["ns_per_sample_core"] = statistics.median(ns)
            entry["ns_per_sample_core_per_view"] = ns
        if any(c.get("raycast_rays_antialiased") for c in timing.counters):
            entry["fraction_antialiased_per_view"] = [
                c["raycast_rays_antialiased"] / (args.size * args.size) for c in timing.counters]
        hits = [c.get("rays_hit") for c in timing.counters]
        if all(h for h in hits):
            entry["us_per_hit_ray_core"] = statistics.median(
                t * args.threads / h * 1e6 for t, h in zip(per_view, hits, strict=True))
        print(f"  {name}: median {timing.median_frame_s * 1e3:.1f} ms "
              f"(prepare {timing.prepare_s:.2f} s, compile_s {timing.compile_s:.2f} s)",
              flush=True)
    if len(timings) == len(RENDERERS):  # per view: medians of the two turns, side by side
        a, b = (timings[n].frame_s for n in RENDERERS)
        rec["ratio_vtk_over_raycast_per_view"] = [
            statistics.median(vb) / statistics.median(va) for va, vb in zip(a, b, strict=True)]
        rec["paired_ratio_vtk_over_raycast"] = statistics.median(
            rec["ratio_vtk_over_raycast_per_view"])
    ref_images = None
    if not args.no_reference and images:
        try:
            cls = registry.get("reference")
            reason = cls.unavailable_reason()
        except Exception as exc:
            cls, reason = None, f"{type(exc).__name__}: {exc}"
        if reason:
            rec["reference"] = {"unavailable": reason}
        else:
            params = cls.make_params(reference_params)
            ref = cls()
            t0 = time.perf_counter()
            prepared = ref.prepare(volume, scenario, params)
            ref_images, ref_times = [], []
            for cam in cameras:
                t1 = time.perf_counter()
                ref_images.append(ref.render(prepared, cam, args.size, args.size).image)
                ref_times.append(time.perf_counter() - t1)
            rec["reference"] = {"params": params.model_dump(mode="json"),
                                "total_s": time.perf_counter() - t0, "frame_s": ref_times}
            print(f"  reference: {sum(ref_times):.1f} s for {len(cameras)} views", flush=True)
            if not args.no_convergence_check:
                rec["reference"]["convergence"] = _convergence(
                    cls, ref, volume, scenario, params, cameras[0], args.size, ref_images[0])
                conv = rec["reference"]["convergence"]
                print(f"  reference convergence (view 0, vs {conv['finer_params']}): RMSE "
                      f"{conv['rmse']:.2e}, SSIM {conv['ssim']:.5f}", flush=True)
            for name, imgs in images.items():
                errs = [compare_images(img, r, background=scenario.background)
                        for img, r in zip(imgs, ref_images, strict=True)]
                entry = rec["renderers"][name]
                entry["errors_per_view"] = [{k: e[k] for k in ("rmse", "ssim", "psnr", "flip")}
                                            for e in errs]
                entry["rmse"] = statistics.median(e["rmse"] for e in errs)
                entry["ssim"] = statistics.median(e["ssim"] for e in errs)
    if args.save_images:
        from vrbench.imageio import write_png

        args.save_images.mkdir(parents=True, exist_ok=True)
        views = dict(images)
        if ref_images is not None:
            views["reference"] = ref_images
        for name, imgs in views.items():
            write_png(args.save_images / f"{scene}-{name}.png", imgs[0], scenario.background)
    r, v = (rec["renderers"].get(n, {}).get("median_frame_s") for n in RENDERERS)
    if r and v:
        rec["ratio_vtk_over_raycast"] = v / r
    return rec


def _fmt(x, spec):
    return format(x, spec) if isinstance(x, int | float) else "-"


def print_table(results: dict) -> None:
    """The per-scene table: frame times, ratio, errors, ns/sample/core."""
    head = (f"{'scene':16s} {'raycast ms':>10s} {'vtk ms':>8s} {'vtk/rc':>7s} {'paired':>6s} "
            f"{'rc RMSE':>8s} {'rc SSIM':>7s} {'vtk RMSE':>8s} {'vtk SSIM':>8s} "
            f"{'ns/smp/core':>11s} {'us/ray/core':>11s} {'AA frac':>7s}")
    print("\n" + head + "\n" + "-" * len(head))
    for rec in results["scenes"]:
        rc = rec["renderers"].get("raycast", {})
        vt = rec["renderers"].get("vtk-fixedpoint", {})
        frac = rc.get("fraction_antialiased_per_view")
        aa_frac = statistics.mean(frac) if frac else None
        print(f"{rec['scene']:16s} {_fmt(rc.get('median_frame_s', 0) * 1e3 or None, '10.1f')} "
              f"{_fmt(vt.get('median_frame_s', 0) * 1e3 or None, '8.1f')} "
              f"{_fmt(rec.get('ratio_vtk_over_raycast'), '7.2f')} "
              f"{_fmt(rec.get('paired_ratio_vtk_over_raycast'), '6.2f')} "
              f"{_fmt(rc.get('rmse'), '8.4f')} {_fmt(rc.get('ssim'), '7.4f')} "
              f"{_fmt(vt.get('rmse'), '8.4f')} {_fmt(vt.get('ssim'), '8.4f')} "
              f"{_fmt(rc.get('ns_per_sample_core'), '11.1f')} "
              f"{_fmt(rc.get('us_per_hit_ray_core'), '11.2f')} "
              f"{_fmt(aa_frac, '7.3f')}")
    comp = results.get("compile")
    if comp:
        for label in ("cold", "warm"):
            c = comp.get(label, {})
            print(f"raycast compile {label}: "
                  + (f"JIT overhead {c['jit_overhead_s']:.2f} s (first prepare "
                     f"{c['first_prepare_s']:.2f} s, compile_s {c['compile_s']:.2f} s)"
                     if "jit_overhead_s" in c else c.get("error", "-")))


def main(argv=None) -> int:
    args = _parse_args(argv)
    # Threads must be fixed before numba starts its pool; VTK renders headless through EGL.
    os.environ.setdefault("NUMBA_NUM_THREADS", str(args.threads))
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    if args.data_dir:
        os.environ["VRBENCH_DATA"] = str(args.data_dir)
    from _bench_support import default_data_dir

    from vrbench.plugins import default_renderer_registry

    args.data_dir = args.data_dir or default_data_dir()
    scenes = [s.strip() for s in args.scenes.split(",") if s.strip()]
    unknown = sorted(set(scenes) - set(SCENES))
    if unknown:
        raise SystemExit(f"unknown scene(s) {unknown}; choose from {', '.join(SCENES)}")
    registry = default_renderer_registry()
    results = {
        "machine": {"platform": platform.platform(), "processor": platform.processor(),
                    "cpu_count": os.cpu_count(), "python": sys.version.split()[0],
                    "load_average_at_start": list(os.getloadavg())},
        "settings": {"size": args.size, "views": args.views, "repeats": args.repeats,
                     "step_voxels": args.step, "threads": args.threads,
                     "reference_params": {**REFERENCE_PARAMS, **_kv(args.reference_param)},
                     "raycast_params": _kv(args.raycast_param, "--raycast-param"),
                     "timing": "median over views x repeats, warm-up render excluded"},
        "scenes": [],
    }
    for scene in scenes:
        results["scenes"].append(run_scene(scene, args, registry,
                                           results["settings"]["reference_params"]))
    if not args.no_compile:
        results["compile"] = measure_compile(args.threads)
    print_table(results)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1, default=float))
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
