"""Frame time of every available renderer on every paper scenario (pytest-benchmark).

One view, magnification 1, ``--bench-size`` pixels square (256 by default), the renderer's
default parameters. Timed by vrbench's one protocol (:mod:`vrbench.timing`): ``prepare``, one
warm-up render (``compile_s``: the first render after prepare, JIT compile included), then the
timed rounds, here pytest-benchmark's. ``prepare_s``, ``compile_s`` and the rounds' median,
min and spread are stored in ``benchmark.extra_info``.
"""

from __future__ import annotations

import numpy as np
from _bench_support import view_directions

from vrbench.timing import FrameTimes, time_prepare, warm_up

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

    prepared, prepare_s = time_prepare(renderer, volume, scenario, params)
    first, compile_s = warm_up(renderer, prepared, camera, image_size, image_size)

    out = benchmark.pedantic(renderer.render, args=(prepared, camera, image_size, image_size),
                             warmup_rounds=0, rounds=ROUNDS, iterations=1)

    frames = FrameTimes(tuple(benchmark.stats.stats.data)) if benchmark.stats else None
    benchmark.extra_info.update({
        "scenario": scenario.name,
        "renderer": renderer_class.name,
        "width": image_size,
        "height": image_size,
        "view_direction": [float(x) for x in camera.view_direction],
        "params": params.model_dump(mode="json"),
        "prepare_s": prepare_s,
        "compile_s": compile_s,
        **(frames.columns() if frames is not None else {}),
        "counters": {k: float(v) for k, v in (out.counters or {}).items()},
    })
    image = np.asarray(out.image)
    assert image.shape == (image_size, image_size, 4) and image.dtype == np.float32
    assert np.isfinite(image).all()
    np.testing.assert_array_equal(np.asarray(first.image), image)  # renders are repeatable
