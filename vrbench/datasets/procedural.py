"""Procedural test volumes, generated exactly (float64 math, stored as float32).

All generators sample on ``linspace(-1, 1, n)`` per axis, i.e. the unit coordinates of
:class:`vrbench.volume.AnalyticField`, so the continuous field is known for reference images
(``marschner_lobb`` and ``sphere_shell``; the others are defined by their grid and carry no
analytic field). Each generator has a pydantic parameter model (``*Params``) that the dataset
registry uses to validate scenario ``params``. Every generator is deterministic; ``blobs`` is
seeded.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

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


# -- parameter models ---------------------------------------------------------------------------
class _Params(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class MarschnerLobbParams(_Params):
    """Parameters of :func:`marschner_lobb`."""

    resolution: int = Field(41, ge=2, le=1024, description="Grid points per axis; the paper "
                            "uses 41.")
    f_m: float = Field(6.0, gt=0, description="Frequency f_M of the radial ripples.")
    alpha: float = Field(0.25, ge=0, description="Weight alpha of the ripples against the "
                         "z ramp.")


class SphereShellParams(_Params):
    """Parameters of :func:`sphere_shell`."""

    resolution: int = Field(32, ge=2, le=1024, description="Grid points per axis.")
    radius: float = Field(0.6, gt=0, description="Shell radius in unit coordinates "
                          "([-1, 1] across the volume).")
    thickness: float = Field(0.2, gt=0, description="Gaussian fall-off width of the shell, unit "
                             "coordinates.")


class CheckerboardParams(_Params):
    """Parameters of :func:`checkerboard`."""

    resolution: int = Field(32, ge=2, le=1024, description="Grid points per axis.")
    period: int = Field(4, ge=1, description="Edge length of one checker cell, in voxels (grid "
                        "points); cells alternate every `period` points along each axis.")
    low: float = Field(0.0, description="Value of the 'black' cells.")
    high: float = Field(1.0, description="Value of the 'white' cells (the corner cell at "
                        "index 0, 0, 0).")


class RampParams(_Params):
    """Parameters of :func:`ramp`."""

    resolution: int = Field(32, ge=2, le=1024, description="Grid points per axis.")
    axis: Literal["x", "y", "z"] = Field("x", description="Axis the value increases along.")
    low: float = Field(0.0, description="Value on the first grid plane (unit coordinate -1).")
    high: float = Field(1.0, description="Value on the last grid plane (unit coordinate +1).")


class BlobsParams(_Params):
    """Parameters of :func:`blobs`: a scene with controlled compactness and pixel content."""

    resolution: int = Field(64, ge=8, le=1024, description="Grid points per axis.")
    seed: int = Field(0, ge=0, description="Random seed; the same seed gives the same volume.")
    n_blobs: int = Field(24, ge=1, le=10000, description="Number of Gaussian blobs summed into "
                         "the scalar field the object is cut from.")
    blob_radius: float = Field(0.15, gt=0, le=2, description="Typical Gaussian sigma of a blob in "
                               "unit coordinates; each blob draws sigma uniformly in [0.5, 1.5] "
                               "times this. Small values give thin, scattered (vessel-like) "
                               "structure, large values smooth compact masses.")
    hull: Literal["sphere", "cube"] = Field("sphere", description="The hull that blob centres "
                                            "are drawn in and the object is clipped to.")
    hull_radius: float = Field(0.9, gt=0, le=1, description="Radius (sphere) or half edge (cube) "
                               "of the hull, unit coordinates.")
    fill_fraction: float = Field(0.3, gt=0, le=1, description="Compactness: the fraction of the "
                                 "hull's grid points that lie inside the object (value >= "
                                 "level/2). Achieved to within a few grid points.")
    voxels_per_ray: float = Field(8.0, ge=1, description="Pixel content: how many object voxels "
                                  "a ray crosses before it is 95% opaque when the opacity "
                                  "transfer function is the identity (alpha = value per voxel "
                                  "of distance). Sets the object's value `level` = 1 - "
                                  "0.05^(1/voxels_per_ray): 1 = opaque surface, 64 = thin fog.")


# -- generators ---------------------------------------------------------------------------------
def checkerboard(resolution: int = 32, period: int = 4, low: float = 0.0,
                 high: float = 1.0) -> Volume:
    """A 3-D checkerboard (Kim, Wittenbrink and Pang 2001).

    Grid point ``(i, j, k)`` has value ``high`` when ``i//period + j//period + k//period`` is
    even, else ``low``: cubes of ``period`` grid points per edge. Between grid points the
    renderer's reconstruction decides; it separates classification order (pre- vs
    post-classification) and interpolation kernels, which disagree most across cell borders.
    """
    if period < 1:
        raise ValueError(f"period must be >= 1 voxel, got {period}")
    _unit_grid(resolution)  # validates resolution
    idx = np.arange(resolution) // period
    parity = (idx[:, None, None] + idx[None, :, None] + idx[None, None, :]) % 2
    data = np.where(parity == 0, high, low)
    lo, hi = min(low, high), max(low, high)
    return Volume(
        name="checkerboard",
        data=data,
        value_range=(lo, hi) if hi > lo else (lo, lo + 1.0),
        metadata={"generator": "checkerboard", "resolution": resolution, "period": period,
                  "low": low, "high": high},
    )


def ramp(resolution: int = 32, axis: str = "x", low: float = 0.0, high: float = 1.0) -> Volume:
    """A linear ramp (Kim, Wittenbrink and Pang 2001): ``low`` at unit coord. -1, ``high`` at +1.

    Trilinear interpolation reproduces a linear function exactly, so any difference between
    renderers on this volume comes from classification, opacity correction or compositing, not
    from the value reconstruction. Constant along the other two axes.
    """
    if axis not in ("x", "y", "z"):
        raise ValueError(f"axis must be 'x', 'y' or 'z', got {axis!r}")
    x, y, z = _unit_grid(resolution)
    t = {"x": x, "y": y, "z": z}[axis]
    data = low + (high - low) * (t + 1.0) / 2.0
    lo, hi = min(low, high), max(low, high)
    return Volume(
        name="ramp",
        data=data,
        value_range=(lo, hi) if hi > lo else (lo, lo + 1.0),
        metadata={"generator": "ramp", "resolution": resolution, "axis": axis, "low": low,
                  "high": high},
    )


def blobs_level(voxels_per_ray: float) -> float:
    """Object value such that ``voxels_per_ray`` voxels at opacity = value reach 95% opacity.

    Rounded to float32, so that ``level / 2`` (the surface value) is exact in the volume's data.
    """
    return float(np.float32(1.0 - 0.05 ** (1.0 / voxels_per_ray)))


def _hull_distance(x, y, z, hull: str, hull_radius: float):
    """Signed distance to the hull surface in unit coordinates (positive inside)."""
    if hull == "sphere":
        return hull_radius - np.sqrt(x * x + y * y + z * z)
    if hull == "cube":
        return hull_radius - np.maximum(np.maximum(np.abs(x), np.abs(y)), np.abs(z))
    raise ValueError(f"hull must be 'sphere' or 'cube', got {hull!r}")


def _blob_centres(rng, n: int, hull: str, hull_radius: float) -> np.ndarray:
    out = np.empty((0, 3))
    while len(out) < n:  # rejection sampling: uniform in the hull
        c = rng.uniform(-hull_radius, hull_radius, size=(2 * n, 3))
        if hull == "sphere":
            c = c[np.einsum("ij,ij->i", c, c) <= hull_radius * hull_radius]
        out = np.concatenate([out, c])
    return out[:n]


def blobs(resolution: int = 64, seed: int = 0, n_blobs: int = 24, blob_radius: float = 0.15,
          hull: str = "sphere", hull_radius: float = 0.9, fill_fraction: float = 0.3,
          voxels_per_ray: float = 8.0) -> Volume:
    """Seeded Gaussian blobs cut to a target compactness and pixel content.

    Construction (all in unit coordinates q in [-1, 1]^3, float64):

    1. ``n_blobs`` centres are drawn uniformly inside the hull (a sphere of radius
       ``hull_radius`` or a cube of half edge ``hull_radius``), each with a sigma uniform in
       ``[0.5, 1.5] * blob_radius`` and an amplitude uniform in ``[0.5, 1]``; their Gaussians
       are summed into a field ``F``.
    2. **Compactness.** The threshold ``t`` is the ``1 - fill_fraction`` quantile of ``F`` over
       the hull's grid points, so the object ``{F >= t} ∩ hull`` holds ``fill_fraction`` of
       them (ties aside). ``fill_fraction = 1`` fills the hull completely.
    3. **Pixel content.** Object voxels get the constant value
       ``level = 1 - 0.05 ** (1 / voxels_per_ray)``. With the identity opacity transfer
       function over ``[0, 1]`` (opacity per unit = one voxel of distance), a ray is 95% opaque
       after crossing ``voxels_per_ray`` object voxels, so that many voxels contribute to a
       pixel where the object is thick enough: 1 gives an opaque surface (low pixel content),
       tens a semi-transparent cloud (high). Early ray termination at 95% stops there.
    4. The border is anti-aliased: the value ramps linearly over one voxel across the surface
       (signed distance estimated as ``(F - t) / |grad F|``, and the hull's exact distance), and
       exactly ``level / 2`` on it, so the grid points with ``value >= level / 2`` are the
       object of step 2.

    The achieved fill fraction, the level and the threshold are in ``metadata``. Values lie in
    ``[0, level]``; ``value_range`` is ``(0, 1)`` so that one transfer function fits all levels.
    """
    if not 0.0 < fill_fraction <= 1.0:
        raise ValueError(f"fill_fraction must be in (0, 1], got {fill_fraction}")
    if voxels_per_ray < 1:
        raise ValueError(f"voxels_per_ray must be >= 1, got {voxels_per_ray}")
    x, y, z = _unit_grid(resolution)
    t1 = np.linspace(-1.0, 1.0, resolution)
    h = 2.0 / (resolution - 1)  # one voxel in unit coordinates
    rng = np.random.default_rng(seed)
    centres = _blob_centres(rng, n_blobs, hull, hull_radius)
    sigmas = blob_radius * rng.uniform(0.5, 1.5, size=n_blobs)
    amps = rng.uniform(0.5, 1.0, size=n_blobs)

    field = np.zeros((resolution,) * 3)
    for (cx, cy, cz), s, a in zip(centres, sigmas, amps, strict=True):
        gx = np.exp(-((t1 - cx) ** 2) / (2 * s * s))
        gy = np.exp(-((t1 - cy) ** 2) / (2 * s * s))
        gz = np.exp(-((t1 - cz) ** 2) / (2 * s * s))
        field += a * gz[:, None, None] * gy[None, :, None] * gx[None, None, :]  # separable

    d_hull = _hull_distance(x, y, z, hull, hull_radius)
    inside_hull = d_hull >= 0
    n_hull = int(inside_hull.sum())
    if n_hull == 0:
        raise ValueError(f"the hull (radius {hull_radius}) holds no grid point at resolution "
                         f"{resolution}; raise hull_radius or resolution")
    hull_values = np.sort(field[inside_hull])
    k = int(round(fill_fraction * n_hull))  # grid points to keep
    k = min(max(k, 1), n_hull)
    threshold = float(hull_values[n_hull - k])

    gz_, gy_, gx_ = np.gradient(field, h)
    grad = np.sqrt(gx_ * gx_ + gy_ * gy_ + gz_ * gz_)
    with np.errstate(divide="ignore", invalid="ignore"):
        d_field = np.where(grad > 1e-300, (field - threshold) / grad, np.sign(field - threshold))
    d_field = np.where(field >= threshold, np.maximum(d_field, 0.0), np.minimum(d_field, -1e-9))
    d_hull = np.where(inside_hull, d_hull, np.minimum(d_hull, -1e-9))
    d = np.minimum(d_field, d_hull) / h  # signed distance in voxels, >= 0 exactly on the object
    level = blobs_level(voxels_per_ray)
    data = level * np.clip(0.5 + d, 0.0, 1.0)

    vol = Volume(
        name="blobs",
        data=data,
        value_range=(0.0, 1.0),
        metadata={"generator": "blobs", "resolution": resolution, "seed": seed,
                  "n_blobs": n_blobs, "blob_radius": blob_radius, "hull": hull,
                  "hull_radius": hull_radius, "fill_fraction": fill_fraction,
                  "voxels_per_ray": voxels_per_ray, "level": level, "threshold": threshold,
                  "hull_voxels": n_hull},
    )
    vol.metadata["achieved_fill_fraction"] = float(
        ((vol.data >= level / 2) & inside_hull).sum() / n_hull)
    return vol
