"""Procedural test volumes, generated exactly (float64 math, stored as float32).

All generators sample on ``linspace(-1, 1, n)`` per axis, i.e. the unit coordinates of
:class:`vrbench.volume.AnalyticField`, so the continuous field is known for reference images.
"""

from __future__ import annotations

import numpy as np

from vrbench.volume import AnalyticField, Volume


def _unit_grid(resolution: int):
    if resolution < 2:
        raise ValueError(f"resolution must be >= 2, got {resolution}")
    t = np.linspace(-1.0, 1.0, resolution)
    z, y, x = np.meshgrid(t, t, t, indexing="ij")  # arrays indexed [z, y, x]
    return x, y, z


def marschner_lobb_field(x, y, z, f_m: float = 6.0, alpha: float = 0.25):
    """The Marschner-Lobb (1994) test signal on [-1, 1]^3, values in [0, 1]."""
    r = np.sqrt(x * x + y * y)
    rho_r = np.cos(2.0 * np.pi * f_m * np.cos(np.pi * r / 2.0))
    return (1.0 - np.sin(np.pi * z / 2.0) + alpha * (1.0 + rho_r)) / (2.0 * (1.0 + alpha))


def marschner_lobb(resolution: int = 41, f_m: float = 6.0, alpha: float = 0.25) -> Volume:
    """Marschner-Lobb sampled at ``resolution``^3 (float values, iso-surface at 0.5)."""
    x, y, z = _unit_grid(resolution)
    half = (resolution - 1) / 2.0
    return Volume(
        name="marschner_lobb",
        data=marschner_lobb_field(x, y, z, f_m, alpha),
        value_range=(0.0, 1.0),
        analytic=AnalyticField("marschner_lobb", {"f_m": f_m, "alpha": alpha},
                               (half, half, half)),
        metadata={"generator": "marschner_lobb", "resolution": resolution, "f_m": f_m,
                  "alpha": alpha},
    )


def sphere_shell(resolution: int = 32, radius: float = 0.6, thickness: float = 0.2) -> Volume:
    """A smooth spherical shell: value 1 on the sphere of ``radius``, falling off as a Gaussian.

    ``value = exp(-((|q| - radius) / thickness)^2)`` in unit coordinates ``q``. Smooth and
    rotation-invariant, so every view of it should look alike: a first check of any renderer.
    """
    x, y, z = _unit_grid(resolution)
    d = np.sqrt(x * x + y * y + z * z) - radius
    half = (resolution - 1) / 2.0
    return Volume(
        name="sphere_shell",
        data=np.exp(-(d / thickness) ** 2),
        value_range=(0.0, 1.0),
        analytic=AnalyticField("sphere_shell", {"radius": radius, "thickness": thickness},
                               (half, half, half)),
        metadata={"generator": "sphere_shell", "resolution": resolution, "radius": radius,
                  "thickness": thickness},
    )
