"""Shared helpers of the benchmark suite and the performance scripts (not part of vrbench).

Loading a scenario's volume, choosing a renderer's parameters by meaning (step length,
threads), the fixed view directions, and timing renderers side by side with the steps of
vrbench's one timing protocol (:mod:`vrbench.timing`): prepare, then per view a warm-up render
each and the timed renders. The first view's warm-up is ``compile_s``, as in the runner.
"""

from __future__ import annotations

import json
import os
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SCENARIO_DIR = REPO / "scenarios" / "paper2000"

# Parameter names renderers use for the same idea; the first one a Params model has is set.
STEP_NAMES = ("step", "step_voxels", "sample_step", "sample_distance", "dt")
THREAD_NAMES = ("threads", "n_threads", "num_threads", "nthreads")


def parse_key_values(items, option: str) -> dict[str, Any]:
    """``KEY=VALUE`` command-line items as a dict; values are JSON when they parse as JSON."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"{option} expects KEY=VALUE, got {item!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def default_data_dir() -> Path:
    """``$VRBENCH_DATA``, else ``../shared/datasets`` next to the repository, else vrbench's."""
    from vrbench.config import data_dir

    if os.environ.get("VRBENCH_DATA"):
        return data_dir()
    shared = REPO.parent / "shared" / "datasets"
    return shared if shared.is_dir() else data_dir()


class MissingData(Exception):
    """The volume a scenario needs is not in the data directory (callers skip)."""


def load_volume(scenario, *, data_dir: Path | None = None):
    """The :class:`vrbench.volume.Volume` a scenario's ``data`` section names.

    Through :func:`vrbench.datasets.load_volume`; a missing data file raises
    :class:`MissingData` (the benchmarks skip), every other dataset error propagates.
    """
    from vrbench.datasets import MissingDatasetError
    from vrbench.datasets import load_volume as _load

    try:
        return _load(scenario.data, data_dir=data_dir or default_data_dir())
    except (MissingDatasetError, FileNotFoundError) as exc:
        raise MissingData(str(exc)) from exc


def paper_scene(scene: str, views: int):
    """``(scenario, volume, cameras)`` of ``scenarios/paper2000/<scene>.toml``: cameras looking
    at the whole volume along the first ``views`` of the sweeps' 24 random views."""
    from vrbench.camera import Camera
    from vrbench.scenario import load_scenario
    from vrbench.views import random_views

    scenario = load_scenario(SCENARIO_DIR / f"{scene}.toml")
    volume = load_volume(scenario)
    cameras = [Camera.looking_at_volume(d, volume.shape, volume.spacing, up=scenario.camera.up)
               for d in random_views(24)[:views]]
    return scenario, volume, cameras


def view_directions(count: int, *, seed: int = 2000) -> list[np.ndarray]:
    """``count`` fixed pseudo-random unit view directions (uniform on the sphere)."""
    rng = np.random.default_rng(seed)
    dirs = rng.normal(size=(count, 3))
    return [d / np.linalg.norm(d) for d in dirs]


def renderer_params(cls, *, step: float | None = None, threads: int | None = None,
                    extra: dict[str, Any] | None = None):
    """Validated params for ``cls`` with the step length and thread count set where it has them.

    Returns ``(params, applied)``: ``applied`` maps the field names set to their values.
    """
    fields = set(getattr(cls.Params, "model_fields", {}))
    values: dict[str, Any] = {}
    for names, value in ((STEP_NAMES, step), (THREAD_NAMES, threads)):
        if value is None:
            continue
        for n in names:
            if n in fields:
                values[n] = value
                break
    values.update(extra or {})
    return cls.make_params(values), values


@dataclass
class Timing:
    """What :func:`time_renderers` measured for one renderer on one scene.

    ``compile_s`` is the first warm-up render after prepare (:mod:`vrbench.timing`);
    ``warm_up_s`` holds every view's warm-up render, the first one being ``compile_s``.
    """

    prepare_s: float
    warm_up_s: list[float] = field(default_factory=list)  # per view; [0] is compile_s
    frame_s: list[list[float]] = field(default_factory=list)  # per view, timed repeats
    counters: list[dict] = field(default_factory=list)  # per view, from the last repeat
    images: list[np.ndarray] = field(default_factory=list)  # per view

    @property
    def compile_s(self) -> float | None:
        """The first render after prepare (``None`` before any view was timed)."""
        return self.warm_up_s[0] if self.warm_up_s else None

    @property
    def median_frame_s(self) -> float:
        """Median over all views and repeats."""
        return statistics.median(t for view in self.frame_s for t in view)


def time_renderers(renderers: dict, volume, scenario, params: dict, cameras, width, height,
                   repeats: int) -> dict[str, Timing]:
    """Time several renderers on one scene, taking turns view by view.

    Each renderer is prepared once. Then, per view, each renderer in turn (the order reversed
    every other view) gets one untimed warm-up render, which also wakes its thread pool and
    warms the caches, and ``repeats`` timed renders in a row. Turns of a view, not single
    renders: back-to-back renders of different renderers would let one's idle-spinning
    worker threads (numba's OpenMP pool spins for a while after a parallel region) slow the
    other. Turns per view still give both renderers the same spells of a shared machine.
    ``renderers`` and ``params`` map a name to an instance and to its validated params.
    """
    from vrbench.timing import time_frames, time_prepare, warm_up

    names = list(renderers)
    timings, prepared = {}, {}
    for name in names:
        prepared[name], prepare_s = time_prepare(renderers[name], volume, scenario,
                                                 params[name])
        timings[name] = Timing(prepare_s=prepare_s)
    for view, camera in enumerate(cameras):
        for name in (names if view % 2 == 0 else names[::-1]):
            renderer, state, timing = renderers[name], prepared[name], timings[name]
            _, seconds = warm_up(renderer, state, camera, width, height)
            timing.warm_up_s.append(seconds)
            out, frames = time_frames(renderer, state, camera, width, height, repeats)
            timing.frame_s.append(list(frames.times))
            timing.counters.append({k: float(v) for k, v in (out.counters or {}).items()})
            timing.images.append(np.asarray(out.image))
    return timings
