"""The timing protocol, the one every vrbench measurement follows.

For one renderer on one scene (a prepared state) the protocol is

1. ``prepare`` once, timed: ``prepare_s``.
2. One warm-up render, timed: ``compile_s``. It is the wall time of the *first* render after
   ``prepare``: numba's compile (or loading its cache) of the render kernels, starting the
   thread pool and warming the caches, plus one frame's work. It is reported on its own and is
   never part of a frame time. ``compile_s`` means exactly this everywhere in vrbench (the
   runner's results, ``vrbench render``, the benchmark suite); an estimate such as "first
   render minus a later one" is not ``compile_s``.
3. ``repeats`` timed renders (at least one): the frame times, summarised by their median,
   minimum, maximum and spread (maximum minus minimum).

Every time is :func:`time.perf_counter` wall time in seconds around the one call.
:func:`measure` runs the whole protocol for one camera; the runner runs its steps separately
(one prepare and one warm-up per renderer, parameter point and scenario, then the repeats per
view, magnification and image size).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


def timed(fn: Callable[..., Any], *args: Any) -> tuple[Any, float]:
    """``(fn(*args), seconds)``: the result and the wall time of the call."""
    t0 = time.perf_counter()
    result = fn(*args)
    return result, time.perf_counter() - t0


def time_prepare(renderer, volume, scenario, params) -> tuple[Any, float]:
    """Step 1: ``(prepared, prepare_s)``."""
    return timed(renderer.prepare, volume, scenario, params)


def warm_up(renderer, prepared, camera, width: int, height: int) -> tuple[Any, float]:
    """Step 2: the first render after ``prepare``, ``(output, compile_s)``."""
    return timed(renderer.render, prepared, camera, width, height)


@dataclass(frozen=True)
class FrameTimes:
    """The wall times (seconds) of the timed renders of one case, and their summary."""

    times: tuple[float, ...]

    def __post_init__(self):
        if not self.times:
            raise ValueError("FrameTimes needs at least one timed render")

    @property
    def repeats(self) -> int:
        """Number of timed renders."""
        return len(self.times)

    @property
    def median(self) -> float:
        """Median frame time."""
        return float(statistics.median(self.times))

    @property
    def min(self) -> float:
        """Fastest frame."""
        return float(min(self.times))

    @property
    def max(self) -> float:
        """Slowest frame."""
        return float(max(self.times))

    @property
    def spread(self) -> float:
        """``max - min``."""
        return self.max - self.min

    def columns(self) -> dict[str, float | int]:
        """The results-table columns: ``time_median_s``, ``time_min_s``, ``time_max_s``,
        ``time_spread_s`` and ``repeats``."""
        return {"time_median_s": self.median, "time_min_s": self.min, "time_max_s": self.max,
                "time_spread_s": self.spread, "repeats": self.repeats}


def time_frames(renderer, prepared, camera, width: int, height: int,
                repeats: int) -> tuple[Any, FrameTimes]:
    """Step 3: ``repeats`` (at least 1) timed renders, ``(last output, FrameTimes)``."""
    times, out = [], None
    for _ in range(max(1, int(repeats))):
        out, seconds = timed(renderer.render, prepared, camera, width, height)
        times.append(seconds)
    return out, FrameTimes(tuple(times))


@dataclass(frozen=True)
class Measurement:
    """The whole protocol for one camera: preparation, warm-up and frame times."""

    prepared: Any
    prepare_s: float
    compile_s: float
    frames: FrameTimes
    output: Any  #: the last timed render's RenderOutput


def measure(renderer, volume, scenario, params, camera, width: int, height: int,
            repeats: int) -> Measurement:
    """Prepare, warm up and time ``repeats`` renders of one camera (steps 1 to 3)."""
    prepared, prepare_s = time_prepare(renderer, volume, scenario, params)
    _, compile_s = warm_up(renderer, prepared, camera, width, height)
    output, frames = time_frames(renderer, prepared, camera, width, height, repeats)
    return Measurement(prepared, prepare_s, compile_s, frames, output)
