"""shearwarp against VolPack (the ``volpack`` peer) on the six paper scenes, one run, alternating.

Scenes: ``scenarios/paper2000/{aneurism,neghip,skull,fuel,shockwave,marschner_lobb}.toml`` as
they are (their transfer functions, shading and lights), at ``--size`` pixels square (256),
over the first ``--views`` of the sweep's 24 random views (``vrbench.views.random_views``).

Per scene, in one process, through the plugin interface: each renderer is prepared once
(``prepare_s``: shearwarp's classification and run-length encoding, VolPack's quantisation,
normals and ``vpClassifyVolume``); then per view, the renderers take turns (order reversed
every other view, ``_bench_support.time_renderers``): one untimed warm-up render (the first
is ``compile_s``) and ``--repeats`` timed renders. shearwarp runs twice, at 1 and at 2 numba
threads (``shearwarp-1t``, ``shearwarp-2t``); VolPack 1.0 is single-threaded. Reported per
scene: median frame times, the per-view paired ratios shearwarp / volpack, shearwarp's ns per
composited voxel per core (``frame * threads / voxels_composited``), the memory of the three
encodings against the raw float32 volume, and with references (``--error-views``, default
all views) RMSE and FLIP of each renderer against the ``reference`` renderer at its defaults
(cached under ``$VRBENCH_CACHE/references``).

``--cached-references-only`` compares only the views whose reference is already cached (the
JSON's ``error_views`` lists them) and renders none, which keeps a full run to minutes.
``--reference-cache`` may name several caches (searched in order; a missing reference is
rendered into the first). ``--no-timing`` measures errors only: each renderer (shearwarp at
one thread, VolPack) is prepared once and renders each view once, nothing is timed and the
JSON has no frame times or ratios.

Usage::

    python benchmarks/shearwarp_vs_volpack.py --views 24 --out reports/shearwarp/bench.json
    python benchmarks/shearwarp_vs_volpack.py --views 24 --cached-references-only \
        --reference-cache /tmp/vrcache-swperf12/references --out reports/shearwarp/quiet.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

SCENES = ("aneurism", "neghip", "skull", "fuel", "shockwave", "marschner_lobb")


class Threaded:
    """A renderer run at a fixed numba thread count (set before every prepare and render)."""

    def __init__(self, renderer, threads: int):
        self.renderer, self.threads = renderer, threads

    def _set(self):
        import numba

        numba.set_num_threads(self.threads)

    def prepare(self, volume, scenario, params):
        self._set()
        return self.renderer.prepare(volume, scenario, params)

    def render(self, prepared, camera, width, height):
        self._set()
        return self.renderer.render(prepared, camera, width, height)


def _parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", nargs="*", default=list(SCENES), choices=SCENES)
    p.add_argument("--views", type=int, default=24)
    p.add_argument("--error-views", type=int, default=None,
                   help="compare the first N views with the reference (default: all)")
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                   help="shearwarp parameter (repeatable; values are JSON)")
    p.add_argument("--no-reference", action="store_true")
    p.add_argument("--reference-cache", type=Path, nargs="+", default=None, metavar="DIR",
                   help="reference image cache(s), searched in order; missing references "
                        "are rendered into the first (default: $VRBENCH_CACHE/references)")
    p.add_argument("--no-timing", action="store_true",
                   help="errors only: render each view once per renderer, time nothing")
    p.add_argument("--cached-references-only", action="store_true",
                   help="compare only the views whose reference is already in the cache "
                        "(render none; the JSON says which views were compared)")
    p.add_argument("--out", type=Path, required=True)
    return p.parse_args(argv)


def _reference_images(volume, scenario, cameras, size, cache_dir=None, cached_only=False):
    """The reference images of ``cameras`` (``None`` for a view not cached, with
    ``cached_only``), rendered and cached where missing. ``cache_dir`` is one directory or a
    list searched in order (a rendered image goes into the first)."""
    if isinstance(cache_dir, (list, tuple)):
        images = [None] * len(cameras)
        for d in [*cache_dir, None] if not cached_only else cache_dir:
            todo = [v for v, img in enumerate(images) if img is None]
            if not todo:
                break
            # the pass after the caches renders what none holds, into the first one
            found = _reference_images(volume, scenario, [cameras[v] for v in todo], size,
                                      cache_dir[0] if d is None and cache_dir else d,
                                      d is not None)
            for v, img in zip(todo, found, strict=True):
                images[v] = img
        return images
    from vrbench.plugins import default_renderer_registry
    from vrbench.reference_cache import (
        ReferenceCache,
        reference_key,
        renderer_version,
        volume_identity,
    )

    cls = default_renderer_registry().get("reference")
    ref = cls()
    params = cls.make_params({})
    cache = ReferenceCache(cache_dir)
    prepared = None
    images = []
    for cam in cameras:
        key = reference_key(scenario=scenario, volume_id=volume_identity(volume),
                            camera=cam.describe(), width=size, height=size,
                            renderer="reference", params=params.model_dump(mode="json"),
                            renderer_version=renderer_version(cls))
        hit = cache.get(key)
        if hit is not None:
            images.append(hit[0])
            continue
        if cached_only:
            images.append(None)
            continue
        if prepared is None:
            prepared = ref.prepare(volume, scenario, params)
        img = ref.render(prepared, cam, size, size).image
        cache.put(key, img)
        images.append(img)
    return images


def run_scene(scene, args) -> dict:
    from _bench_support import paper_scene, parse_key_values, time_renderers

    from vrbench.plugins import default_renderer_registry

    registry = default_renderer_registry()
    scenario, volume, cameras = paper_scene(scene, args.views)
    sw, vp = registry.get("shearwarp"), registry.get("volpack")
    sw_params = sw.make_params(parse_key_values(args.param, "--param"))
    renderers = {"shearwarp-1t": Threaded(sw(), 1), "volpack": Threaded(vp(), 1),
                 "shearwarp-2t": Threaded(sw(), 2)}
    params = {"shearwarp-1t": sw_params, "shearwarp-2t": sw_params,
              "volpack": vp.make_params({})}
    print(f"[{scene}] {volume.dims} spacing {volume.spacing}", flush=True)
    rec = {"scene": scene, "shape_zyx": list(volume.shape), "spacing": list(volume.spacing),
           "views": len(cameras), "renderers": {}}
    if args.no_timing:
        timings = _render_once({k: renderers[k] for k in ("shearwarp-1t", "volpack")},
                               volume, scenario, params, cameras, args.size)
        for name in timings:
            rec["renderers"][name] = {"params": params[name].model_dump(mode="json")}
        _add_errors(rec, timings, volume, scenario, cameras, args)
        return rec
    timings = time_renderers(renderers, volume, scenario, params, cameras, args.size,
                             args.size, args.repeats)
    prep = sw().prepare(volume, scenario, sw_params)
    rec["shearwarp_encoding_bytes"] = prep.nbytes
    rec["raw_float32_bytes"] = int(volume.data.size * 4)
    rec["non_transparent_voxels"] = prep.non_transparent
    for name, t in timings.items():
        per_view = [statistics.median(v) for v in t.frame_s]
        entry = {"prepare_s": t.prepare_s, "compile_s": t.compile_s,
                 "median_frame_s": t.median_frame_s, "median_frame_s_per_view": per_view,
                 "params": params[name].model_dump(mode="json")}
        if name.startswith("shearwarp"):
            threads = renderers[name].threads
            comp = [c["voxels_composited"] for c in t.counters]
            entry["ns_per_composited_voxel_core"] = statistics.median(
                s * threads / c * 1e9 for s, c in zip(per_view, comp, strict=True) if c)
            entry["counters"] = t.counters
        rec["renderers"][name] = entry
        print(f"  {name}: median {t.median_frame_s * 1e3:.2f} ms, prepare {t.prepare_s:.2f} s",
              flush=True)
    vpv = rec["renderers"]["volpack"]["median_frame_s_per_view"]
    for name in ("shearwarp-1t", "shearwarp-2t"):
        ratios = [a / b for a, b in zip(rec["renderers"][name]["median_frame_s_per_view"], vpv,
                                        strict=True)]
        rec[f"ratio_{name}_over_volpack_per_view"] = ratios
        rec[f"paired_ratio_{name}_over_volpack"] = statistics.median(ratios)
        print(f"  {name} / volpack: median paired ratio {statistics.median(ratios):.3f}",
              flush=True)
    _add_errors(rec, timings, volume, scenario, cameras, args)
    return rec


def _render_once(renderers, volume, scenario, params, cameras, size) -> dict:
    """Each renderer prepared once and rendering each view once (``--no-timing``): objects
    with the rendered ``images`` per view, as :class:`_bench_support.Timing` has them."""
    from types import SimpleNamespace

    out = {}
    for name, renderer in renderers.items():
        prepared = renderer.prepare(volume, scenario, params[name])
        out[name] = SimpleNamespace(images=[
            np.asarray(renderer.render(prepared, cam, size, size).image) for cam in cameras])
    return out


def _add_errors(rec, timings, volume, scenario, cameras, args) -> None:
    """RMSE and FLIP against the reference of shearwarp at one thread and VolPack, per view
    and their medians, into ``rec`` (nothing with ``--no-reference``)."""
    from vrbench.metrics import compare_images

    if not args.no_reference:
        n = args.error_views or len(cameras)
        t0 = time.perf_counter()
        refs = _reference_images(volume, scenario, cameras[:n], args.size,
                                 args.reference_cache, args.cached_references_only)
        rec["reference_s"] = time.perf_counter() - t0
        compared = [v for v, r in enumerate(refs) if r is not None]
        rec["error_views"] = compared
        if not compared:
            print("  no cached reference for these views: errors absent", flush=True)
        for name in ("shearwarp-1t", "volpack") if compared else ():
            errs = [compare_images(timings[name].images[v], refs[v],
                                   background=scenario.background) for v in compared]
            entry = rec["renderers"][name]
            entry["errors_per_view"] = [{k: e[k] for k in ("rmse", "flip", "ssim")}
                                        for e in errs]
            entry["rmse"] = statistics.median(e["rmse"] for e in errs)
            entry["flip"] = statistics.median(e["flip"] for e in errs)
            print(f"  {name}: RMSE {entry['rmse']:.4f} FLIP {entry['flip']:.4f} "
                  f"({len(compared)} views)", flush=True)


def main(argv=None) -> int:
    args = _parse_args(argv)
    load = os.getloadavg()
    uptime = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    results = {"settings": {k: ([str(p) for p in v] if k == "reference_cache" and v else
                                (str(v) if isinstance(v, Path) else v))
                            for k, v in vars(args).items()},
               "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                           "loadavg_start": load, "uptime_start": uptime},
               "scenes": []}
    print(f"load average at start: {load}", flush=True)
    for scene in args.scenes:
        results["scenes"].append(run_scene(scene, args))
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(results, indent=1))
    results["machine"]["loadavg_end"] = os.getloadavg()
    results["machine"]["uptime_end"] = subprocess.run(["uptime"], capture_output=True,
                                                      text=True).stdout.strip()
    args.out.write_text(json.dumps(results, indent=1))
    print(f"load average at end: {results['machine']['loadavg_end']}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
