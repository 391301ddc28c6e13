"""Frame time of every available renderer on every paper scenario (pytest-benchmark).

One view, magnification 1, ``--bench-size`` pixels square (256 by default), the renderer's
default parameters. The volume is prepared and a warm-up render is done *before* timing, so
JIT compile and caches are excluded from the timed rounds; the warm-up and prepare times are
stored in ``benchmark.extra_info`` (``compile_s`` = warm-up render minus the median frame).
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from _bench_support import view_directions

ROUNDS = 5


def test_render(benchmark, scene, renderer_class, image_size):
    from vrbench.camera import Camera

    scenario, volume = scene
    renderer = renderer_class()
    params = renderer_class.make_params({})
    camera = Camera.looking_at_volume(
        view_directions(1)[0], volume.shape, volume.spacing,
        projection=scenario.camera.projection, fov_deg=scenario.camera.fov_deg,
        up=scenario.camera.up)

    t0 = time.perf_counter()
    prepared = renderer.prepare(volume, scenario, params)
    prepare_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    first = renderer.render(prepared, camera, image_size, image_size)
    first_render_s = time.perf_counter() - t0

    out = benchmark.pedantic(renderer.render, args=(prepared, camera, image_size, image_size),
                             warmup_rounds=1, rounds=ROUNDS, iterations=1)

    median_s = statistics.median(benchmark.stats.stats.data) if benchmark.stats else None
    benchmark.extra_info.update({
        "scenario": scenario.name,
        "renderer": renderer_class.name,
        "width": image_size,
        "height": image_size,
        "view_direction": [float(x) for x in camera.view_direction],
        "params": params.model_dump(mode="json"),
        "prepare_s": prepare_s,
        "first_render_s": first_render_s,
        "compile_s": max(0.0, first_render_s - median_s) if median_s is not None else None,
        "counters": {k: float(v) for k, v in (out.counters or {}).items()},
    })
    image = np.asarray(out.image)
    assert image.shape == (image_size, image_size, 4) and image.dtype == np.float32
    assert np.isfinite(image).all()
    np.testing.assert_array_equal(np.asarray(first.image), image)  # renders are repeatable
