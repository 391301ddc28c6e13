"""The standard work counters: one name, one unit, one meaning for every renderer.

A renderer returns counters with each frame (:class:`vrbench.renderer.RenderOutput`); the runner
stores them as ``counter_<name>`` columns, so the same name must count the same thing whatever
renderer reports it. The names in :data:`STANDARD_COUNTERS` are shared. Anything else is
renderer-specific and carries the renderer's prefix: its registered name with ``-`` turned into
``_``, then ``_`` (``raycast_rays_marched``, ``vtk_fixedpoint_...``). The conformance kit
(:func:`vrbench.testing.check_renderer`) rejects an unprefixed name that is not standard.

Counters count work, not configuration: a parameter (a supersampling factor, a flag) is not a
counter; the runner already records every parameter in the ``params`` column.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Counter:
    """A standard counter: its name, unit and what it counts in one frame."""

    name: str
    unit: str
    meaning: str


STANDARD_COUNTERS: dict[str, Counter] = {c.name: c for c in (
    Counter("rays", "rays", "Rays cast from the camera, sub-pixel and re-traced rays included."),
    Counter("rays_hit", "rays", "Rays whose segment inside the volume's box is non-empty."),
    Counter("rays_terminated_early", "rays",
            "Rays stopped by early ray termination before leaving the volume."),
    Counter("samples_reconstructed", "samples",
            "Points at which a value was reconstructed from the grid (or the analytic field)."),
    Counter("samples_shaded", "samples", "Samples at which the illumination model was evaluated."),
    Counter("samples_composited", "samples",
            "Samples with non-zero opacity blended into a pixel or an intermediate image."),
    Counter("samples_skipped", "samples",
            "Sample positions passed over by empty-space skipping without reconstructing a "
            "value (image-order methods)."),
    Counter("voxels_projected", "voxels",
            "Voxels transformed to the image or an intermediate image (object-order methods)."),
    Counter("voxels_skipped", "voxels",
            "Voxels passed over as transparent (run-length encoding, occupancy) without being "
            "projected or composited (object-order methods)."),
    Counter("voxels_composited", "voxels",
            "Voxels (or their resampled slice values) blended into an intermediate image."),
    Counter("footprints", "footprints", "Kernel footprints (splats) rasterised."),
    Counter("footprints_culled", "footprints",
            "Footprints not rasterised because every pixel they cover is already opaque."),
    Counter("slices", "slices", "Slices (proxy polygons or sheets) composited."),
    Counter("fragments", "fragments", "Fragments (pixels of slices or sheets) blended."),
    Counter("pixels_refined", "pixels",
            "Pixels traced again at a finer setting by adaptive refinement."),
    Counter("pixels_skipped", "pixels",
            "Image or intermediate-image pixels passed over because they are already opaque."),
)}


def renderer_prefix(renderer_name: str) -> str:
    """The prefix a renderer's own counters carry: ``"vtk-fixedpoint"`` -> ``"vtk_fixedpoint_"``."""
    return renderer_name.replace("-", "_") + "_"


def unknown_counters(renderer_name: str, names) -> list[str]:
    """The counter names that are neither standard nor prefixed with the renderer's prefix."""
    prefix = renderer_prefix(renderer_name)
    return sorted(n for n in names if n not in STANDARD_COUNTERS
                  and not (n.startswith(prefix) and len(n) > len(prefix)))
