"""Measuring the cases of one group: render, time, compare, write images, make result rows.

:func:`measure_group` runs the pending cases of one (renderer, parameter point, scenario)
under the protocol of :mod:`vrbench.timing`: ``prepare`` and one warm-up render (``compile_s``)
per group, on the smallest case, then ``repeats`` timed renders per case. Every case becomes
one results row (:mod:`vrbench.results`) with its :class:`~vrbench.results.CaseStatus`:
``skipped`` and ``unsupported`` groups are recorded without loading anything, and a renderer or
volume that raises gives ``failed`` rows, never an exception.
"""

from __future__ import annotations

import json
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from vrbench.camera import Camera
from vrbench.case_images import group_image_stem, slug, write_case_image
from vrbench.results import COUNTER_PREFIX, CaseStatus, canonical_json, empty_row
from vrbench.timing import time_frames, time_prepare, warm_up
from vrbench.volume import volume_write_error


def make_camera(scenario, volume, direction, magnification: float) -> Camera:
    """The camera of a view of ``volume`` under the scenario's projection and up vector."""
    cam = scenario.camera
    return Camera.looking_at_volume(direction, volume.shape, volume.spacing,
                                    magnification=magnification, projection=cam.projection,
                                    fov_deg=cam.fov_deg, up=cam.up)


#: How far alpha may leave [0, 1], and colour fall below 0, before an image is rejected:
#: the rounding of fixed-point peers, not more.
RANGE_TOLERANCE = 2e-3
#: How far premultiplied colour may exceed ``alpha * colour_gain``: two 8-bit steps (8-bit
#: peers quantise colour and alpha separately); straight colour exceeds it by far more.
PREMULTIPLIED_TOLERANCE = 2.0 / 255.0


def colour_gain(scenario) -> float:
    """The most a scene's shading can scale a transfer-function colour (each channel <= 1).

    1 for an unshaded scene; with Phong ``ka·Ia + Σ_lights (kd + ks)·max(colour)·intensity``
    (eq. 9 with N·L and (N·H)^ns at most 1). Premultiplied colour never exceeds
    ``alpha * colour_gain``.
    """
    if scenario is None or not scenario.shaded:
        return 1.0
    sh = scenario.shading
    lights = sum(max(light.color) * light.intensity for light in scenario.lights or [])
    return max(1.0, sh.ka * sh.ambient + (sh.kd + sh.ks) * lights)


def check_output(output, width: int, height: int, renderer: str,
                 gain: float = 1.0) -> np.ndarray:
    """The image of a renderer's ``render`` result, checked with :func:`check_image`.

    Raises ``TypeError`` unless ``output`` is a :class:`vrbench.renderer.RenderOutput`.
    """
    from vrbench.renderer import RenderOutput

    if not isinstance(output, RenderOutput):
        raise TypeError(f"renderer {renderer!r}: render() returned {type(output).__name__}; "
                        "it must return vrbench.renderer.RenderOutput(image, counters)")
    return check_image(output.image, width, height, renderer, gain)


def check_image(image, width: int, height: int, renderer: str,
                gain: float = 1.0) -> np.ndarray:
    """Validate a renderer's image strictly; returns it, never converted.

    It must be a float32 ndarray of shape ``(height, width, 4)`` (premultiplied RGBA), finite,
    with alpha in [0, 1] and every colour channel in [0, alpha * gain] (``gain``:
    :func:`colour_gain` of the scene), within :data:`RANGE_TOLERANCE` and
    :data:`PREMULTIPLIED_TOLERANCE`. Raises ``ValueError`` (``TypeError`` for a non-array)
    naming the renderer and the first fault.
    """
    if not isinstance(image, np.ndarray):
        raise TypeError(f"renderer {renderer!r} returned an image of type "
                        f"{type(image).__name__}; expected a float32 numpy array")
    arr = image
    if arr.shape != (height, width, 4):
        raise ValueError(f"renderer {renderer!r} returned an image of shape {arr.shape}; "
                         f"expected {(height, width, 4)} (height, width, RGBA)")
    if arr.dtype != np.float32:
        raise ValueError(f"renderer {renderer!r} returned a {arr.dtype} image; expected float32 "
                         "premultiplied RGBA in [0, 1] (images are not converted, since a cast "
                         "of e.g. 0..255 integers would give wrong errors)")
    if not np.isfinite(arr).all():
        bad = int((~np.isfinite(arr)).sum())
        raise ValueError(f"renderer {renderer!r} returned {bad} NaN or infinite pixel values")
    tol = RANGE_TOLERANCE
    alpha, colour = arr[..., 3], arr[..., :3]
    if alpha.min() < -tol or alpha.max() > 1 + tol:
        raise ValueError(f"renderer {renderer!r} returned alpha in [{alpha.min():.4g}, "
                         f"{alpha.max():.4g}]; alpha must lie in [0, 1]")
    if colour.min() < -tol:
        raise ValueError(f"renderer {renderer!r} returned negative colour ({colour.min():.4g}); "
                         "premultiplied colour must lie in [0, alpha]")
    excess = float((colour - gain * alpha[..., None]).max())
    if excess > PREMULTIPLIED_TOLERANCE:
        bound = "alpha" if gain == 1.0 else f"{gain:.4g} * alpha (the scene's shading gain)"
        raise ValueError(f"renderer {renderer!r} returned colour above {bound} by "
                         f"{excess:.4g}; colour must be premultiplied (each channel in "
                         f"[0, {bound}])")
    return arr


def counters_of(output) -> dict[str, float]:
    """A RenderOutput's counters as ``{str: float}``."""
    return {str(k): float(v) for k, v in dict(output.counters or {}).items()}


def error_text(exc: BaseException) -> str:
    """``"Type: message"`` of an exception (one line)."""
    msg = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


def base_row(group, case, plan) -> dict[str, Any]:
    """A results row of ``case`` with its identity filled in and nothing measured."""
    row = empty_row()
    data = group.scenario.data
    row.update(scenario=group.scenario.name, scenario_file=str(group.scenario_file),
               dataset=data.dataset or Path(data.file).name, renderer=group.renderer,
               params=group.params_json, view=case.view,
               view_direction=json.dumps(list(case.direction)),
               magnification=float(case.magnification), width=case.width, height=case.height,
               repeats=group.repeats, reference_renderer=plan.reference_renderer,
               reference_params=canonical_json(plan.reference_params))
    return row


#: What a renderer may raise and still have its case recorded as ``failed``: anything but a
#: ``KeyboardInterrupt`` (which stops the run). ``SystemExit`` from a plugin is a failure of
#: that plugin, not a request to end the benchmark.
CASE_ERRORS = (Exception, SystemExit, GeneratorExit)


def measure_group(group, todo: list, plan, registry, volume_for, refs, out: Path,
                  advance: Callable[[], None],
                  on_case: Callable[[dict[str, Any]], None] | None,
                  on_start: Callable[[int], None] | None = None) -> list[dict[str, Any]]:
    """Run the pending cases ``todo`` of ``group``; never raises for a renderer or a volume.

    ``volume_for(group)`` gives ``(volume, volume_id, error)``; ``refs`` is a
    :class:`vrbench.references.RunReferences`. ``on_start(i)`` is called before case
    ``todo[i]`` is measured (after the group's ``prepare`` and warm-up); a worker reports it
    so that its run process knows which case is in flight.
    """
    rows: list[dict[str, Any]] = []

    def finish(row: dict[str, Any]) -> None:
        rows.append(row)
        advance()
        if on_case:
            on_case(row)

    def all_cases(status: CaseStatus, *, error: str | None = None, reason: str | None = None,
                  **extra) -> list[dict[str, Any]]:
        for case in todo:
            row = base_row(group, case, plan)
            row.update(extra, status=status.value, error=error, reason=reason)
            if status is not CaseStatus.FAILED:
                row["repeats"] = 0
            finish(row)
        return rows

    if group.unavailable is not None:
        return all_cases(CaseStatus.SKIPPED, reason=group.unavailable)
    if group.unsupported:
        return all_cases(CaseStatus.UNSUPPORTED, reason="; ".join(group.unsupported))
    try:
        cls = registry.get(group.renderer)
    except CASE_ERRORS as exc:
        return all_cases(CaseStatus.FAILED, error=error_text(exc))
    volume, vol_id, vol_error = volume_for(group)
    if vol_error is not None:
        return all_cases(CaseStatus.FAILED, error=f"volume: {error_text(vol_error)}")
    from vrbench.planning import renderer_unsupported

    unsupported = renderer_unsupported(cls, group.scenario, volume.spacing)
    if unsupported:  # found only now that the volume (its spacing) is known
        return all_cases(CaseStatus.UNSUPPORTED, reason="; ".join(unsupported))

    try:
        renderer = cls()
        params = cls.make_params(group.params)
        prepared, prepare_s = time_prepare(renderer, volume, group.scenario, params)
    except CASE_ERRORS as exc:
        exc = volume_write_error(exc, group.renderer, "prepare") or exc
        return all_cases(CaseStatus.FAILED, error=f"prepare: {error_text(exc)}")
    first = min(todo, key=lambda c: c.width * c.height)
    try:
        cam = make_camera(group.scenario, volume, first.direction, first.magnification)
        _, compile_s = warm_up(renderer, prepared, cam, first.width, first.height)
    except CASE_ERRORS as exc:
        exc = volume_write_error(exc, group.renderer, "render") or exc
        return all_cases(CaseStatus.FAILED, error=f"warm-up render: {error_text(exc)}",
                         prepare_s=prepare_s)

    from vrbench.metrics import compare_images

    for index, case in enumerate(todo):
        if on_start:
            on_start(index)
        row = base_row(group, case, plan)
        row.update(prepare_s=prepare_s, compile_s=compile_s)
        try:
            camera = make_camera(group.scenario, volume, case.direction, case.magnification)
            output, frames = time_frames(renderer, prepared, camera, case.width, case.height,
                                         group.repeats)
            image = check_output(output, case.width, case.height, group.renderer,
                                 colour_gain(group.scenario))
            counters = counters_of(output)
            row.update(frames.columns())
            row.update({COUNTER_PREFIX + slug(k): v for k, v in counters.items()})
            try:
                ref_image, key = refs.get(group, volume, vol_id, case, camera)
                row["reference_key"] = key
                row.update(compare_images(image, ref_image,
                                          background=group.scenario.background, data_range=1.0))
            except CASE_ERRORS as exc:
                row["reference_error"] = error_text(exc)
            meta = {"scenario": group.scenario.name, "scenario_file": str(group.scenario_file),
                    "renderer": group.renderer, "params": group.params, "view": case.view,
                    "view_direction": list(case.direction),
                    "magnification": case.magnification, "width": case.width,
                    "height": case.height, "camera": camera.describe(),
                    "view_matrix": camera.view_matrix().ravel().tolist(),
                    "time_median_s": row["time_median_s"], "time_min_s": row["time_min_s"],
                    "prepare_s": prepare_s, "compile_s": compile_s,
                    "repeats": row["repeats"], "counters": counters,
                    "reference_key": row["reference_key"], "sweep_hash": plan.sweep_hash}
            stem = group_image_stem(group, case)
            row["image"] = write_case_image(out, stem, image, meta,
                                            group.scenario.background).as_posix()
            row["status"] = CaseStatus.OK.value
        except CASE_ERRORS as exc:
            exc = volume_write_error(exc, group.renderer, "render") or exc
            row["status"] = CaseStatus.FAILED.value
            row["error"] = error_text(exc)
            row["traceback"] = "".join(traceback.format_exception(exc, limit=-3))
        finish(row)
    return rows
