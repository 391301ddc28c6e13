"""Bounds that keep one case's work finite: the smallest sample distance a renderer accepts and
the most samples one ray may take.

A renderer's ``step`` (sample distance in voxels) is bounded below by :data:`MIN_STEP_VOXELS`
in its parameter model, so a sweep with ``step = 1e-9`` fails validation; and
:func:`check_samples_per_ray`, called in ``prepare`` once the volume is known, refuses a step
that would take more than :data:`MAX_SAMPLES_PER_RAY` samples along the volume's diagonal,
naming the estimate.
"""

from __future__ import annotations

import math

#: Smallest sample distance (in voxels, i.e. multiples of the smallest spacing) a renderer's
#: ``step`` parameter accepts.
MIN_STEP_VOXELS = 1e-3
#: Largest sample distance (voxels) a renderer's ``step`` parameter accepts.
MAX_STEP_VOXELS = 64.0
#: Most samples one ray may take through a volume's bounding box (its diagonal / step).
MAX_SAMPLES_PER_RAY = 1_000_000


def samples_per_ray(shape_zyx, spacing, step_voxels: float) -> float:
    """Samples a ray along the diagonal of a volume's voxel-centre box takes at ``step_voxels``."""
    extent = [(n - 1) * s for n, s in zip(reversed(tuple(shape_zyx)), spacing, strict=True)]
    diagonal = math.sqrt(sum(e * e for e in extent))
    return diagonal / (float(step_voxels) * min(spacing))


def check_samples_per_ray(volume, step_voxels: float, renderer: str, field: str = "step") -> None:
    """Raise ``ValueError`` naming ``field`` and the estimate when ``step_voxels`` would take
    more than :data:`MAX_SAMPLES_PER_RAY` samples along ``volume``'s diagonal."""
    n = samples_per_ray(volume.shape, volume.spacing, step_voxels)
    if not math.isfinite(n) or n > MAX_SAMPLES_PER_RAY:
        least = samples_per_ray(volume.shape, volume.spacing, 1.0) / MAX_SAMPLES_PER_RAY
        raise ValueError(
            f"renderer {renderer!r}: {field} = {step_voxels:g} voxels takes about {n:.3g} "
            f"samples per ray through this {'x'.join(map(str, volume.shape))} volume, more than "
            f"{MAX_SAMPLES_PER_RAY:,}; use {field} >= {least:.3g}")
