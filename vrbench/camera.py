"""Viewing conventions and the camera every renderer shares.

Every convention of vrbench's geometry lives in this module; ``tests/test_camera.py`` pins them.

Axes and storage
    A volume is stored as ``data[z, y, x]`` (C order, x fastest), exactly as the raw files are.
    Index coordinates ``(i, j, k)`` address ``data[k, j, i]``.
Voxel centres, not cell corners
    Samples sit at grid points. Voxel ``(i, j, k)`` lies at world position
    ``p = (i * sx, j * sy, k * sz) - c`` with
    ``c = ((nx - 1) * sx, (ny - 1) * sy, (nz - 1) * sz) / 2``.
    The reconstructed field is defined on the box spanned by the first and last voxel centres
    (``|p_a| <= (n_a - 1) * s_a / 2``); nothing is extrapolated half a voxel outside.
World frame
    Right-handed, in the units of the voxel spacing (millimetres for CT), centred on the volume.
Distances
    "One voxel" of step length means the smallest voxel spacing, ``min(sx, sy, sz)``.
View direction
    A view is a unit vector ``d`` from the volume centre towards the eye. The camera looks along
    ``forward = -d`` at the centre.
Up vector
    Given in world coordinates (default ``+z``, so CT heads stand upright). The camera's frame is
    ``right = normalize(forward x up)``, ``true_up = right x forward``. When the view is (nearly)
    parallel to ``up`` (``|d . up| > 1 - 1e-6``) the fallback up vector ``+y`` is used (and ``+x``
    if that is parallel too), so every view has a defined, documented frame.
Eye frame
    ``x = right``, ``y = true_up``, ``z = d`` (towards the viewer). Eye-frame lights use this frame:
    a light at ``[0, 0, 1]`` is a headlight.
Image
    Row 0 is the top of the image, column 0 the left. Pixel ``(row, col)`` has its centre at
    normalised device coordinates ``u = (2 * (col + 0.5) / W - 1) * aspect_x`` and
    ``v = (1 - 2 * (row + 0.5) / H) * aspect_y``, where the shorter image side spans ``[-1, 1]``.
Magnification
    Magnification 1 means the object just fills the image: the volume's bounding sphere (radius
    ``R``, half the diagonal of the box) touches the border of the shorter image side.
    Magnification ``m`` zooms in ``m`` times about the centre.
Orthographic projection (default)
    The image plane passes through the centre; NDC ``(u, v)`` maps to the world point
    ``(u * right + v * true_up) * R / m``; all rays travel along ``forward``. Ray origins are moved
    back to ``R`` in front of the centre so they start outside the volume.
Perspective projection
    Field of view ``fov`` (degrees) across the shorter image side. The eye sits at distance
    ``D = R / sin(fov / 2)`` from the centre, so that at magnification 1 the bounding sphere just
    touches the view cone; magnification ``m`` narrows the cone: ``tan(half) = tan(fov / 2) / m``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

PARALLEL_TOLERANCE = 1e-6
DEFAULT_UP = (0.0, 0.0, 1.0)


def _unit(v) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64).reshape(3)
    n = float(np.linalg.norm(a))
    if not np.isfinite(n) or n == 0.0:
        raise ValueError(f"expected a non-zero, finite 3-vector, got {list(map(float, a))}")
    return a / n


def camera_frame(view_direction, up=DEFAULT_UP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(right, true_up, forward)`` for a view direction (centre towards eye).

    Handles a view parallel to ``up`` with the documented fallbacks (``+y``, then ``+x``).
    """
    d = _unit(view_direction)
    forward = -d
    for candidate in (up, (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)):
        u = _unit(candidate)
        if abs(float(np.dot(d, u))) <= 1.0 - PARALLEL_TOLERANCE:
            break
    right = _unit(np.cross(forward, u))
    true_up = np.cross(right, forward)
    return right, true_up, forward


def bounding_radius(shape_zyx, spacing_xyz) -> float:
    """Radius of the sphere around the voxel-centre box of a volume (world units)."""
    nz, ny, nx = shape_zyx
    extent = np.array([(nx - 1) * spacing_xyz[0], (ny - 1) * spacing_xyz[1],
                       (nz - 1) * spacing_xyz[2]], dtype=np.float64)
    return 0.5 * float(np.linalg.norm(extent))


@dataclass(frozen=True)
class Camera:
    """A view of a volume, independent of the image resolution.

    Build one with :meth:`Camera.looking_at_volume`. Renderers ask it for rays with
    :meth:`pixel_rays` or take its vectors directly (all float64, world frame).

    Attributes
    ----------
    view_direction : ndarray
        Unit vector from the volume centre towards the eye.
    right, up, forward : ndarray
        The camera frame (see the module docstring).
    radius : float
        Bounding-sphere radius ``R`` of the volume in world units.
    magnification : float
        Zoom factor; 1 means the bounding sphere just fills the shorter image side.
    projection : {"orthographic", "perspective"}
        Projection type.
    fov_deg : float or None
        Full field of view across the shorter image side (perspective only).
    """

    view_direction: np.ndarray
    right: np.ndarray
    up: np.ndarray
    forward: np.ndarray
    radius: float
    magnification: float = 1.0
    projection: Literal["orthographic", "perspective"] = "orthographic"
    fov_deg: float | None = None
    world_up: tuple[float, float, float] = field(default=DEFAULT_UP)

    @classmethod
    def looking_at_volume(cls, view_direction, shape_zyx, spacing_xyz, *, magnification=1.0,
                          projection="orthographic", fov_deg=None, up=DEFAULT_UP) -> Camera:
        """Camera on the enclosing sphere of a volume looking at its centre."""
        if not magnification > 0:
            raise ValueError(f"magnification must be > 0, got {magnification}")
        if projection == "perspective" and not (fov_deg and 0 < fov_deg < 180):
            raise ValueError(f"perspective needs 0 < fov_deg < 180, got {fov_deg}")
        right, true_up, forward = camera_frame(view_direction, up)
        return cls(view_direction=-forward, right=right, up=true_up, forward=forward,
                   radius=bounding_radius(shape_zyx, spacing_xyz),
                   magnification=float(magnification), projection=projection,
                   fov_deg=None if projection == "orthographic" else float(fov_deg),
                   world_up=tuple(float(x) for x in up))

    # -- derived geometry ---------------------------------------------------------------------
    @property
    def eye_distance(self) -> float:
        """Distance from the centre to the eye (perspective) or the ray origins (orthographic)."""
        if self.projection == "perspective":
            return self.radius / math.sin(math.radians(self.fov_deg) / 2.0)
        return self.radius * 1.0001 + 1e-9

    @property
    def eye(self) -> np.ndarray:
        """Eye position (perspective) or the centre of the ray-origin plane (orthographic)."""
        return self.view_direction * self.eye_distance

    @property
    def half_extent(self) -> float:
        """Orthographic: world half-size of the shorter image side. Perspective: tan(half fov)."""
        if self.projection == "perspective":
            return math.tan(math.radians(self.fov_deg) / 2.0) / self.magnification
        return self.radius / self.magnification

    @staticmethod
    def ndc(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """Normalised device coordinates of pixel centres, arrays of shape (H, W).

        The shorter side spans [-1, 1]; ``v`` grows upwards while rows grow downwards.
        """
        cols, rows = Camera.ndc_axes(width, height)
        u, v = np.meshgrid(cols, rows)
        return u, v

    @staticmethod
    def ndc_axes(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """The NDC ``u`` of each pixel column (W,) and ``v`` of each pixel row (H,); the same
        values as :meth:`ndc`, without building the (H, W) grids."""
        if width < 1 or height < 1:
            raise ValueError(f"image size must be positive, got {width}x{height}")
        short = min(width, height)
        cols = (2.0 * (np.arange(width) + 0.5) - width) / short
        rows = (height - 2.0 * (np.arange(height) + 0.5)) / short
        return cols, rows

    def rays_for_ndc(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ray origins and unit directions (world frame) for NDC coordinates of any shape."""
        u = np.asarray(u, dtype=np.float64)[..., None]
        v = np.asarray(v, dtype=np.float64)[..., None]
        h = self.half_extent
        if self.projection == "perspective":
            d = self.forward + h * (u * self.right + v * self.up)
            d = d / np.linalg.norm(d, axis=-1, keepdims=True)
            o = np.broadcast_to(self.eye, d.shape).copy()
        else:
            o = self.eye + h * (u * self.right + v * self.up)
            d = np.broadcast_to(self.forward, o.shape).copy()
        return o, d

    def pixel_rays(self, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """Ray origins and unit directions through pixel centres, each of shape (H, W, 3)."""
        return self.rays_for_ndc(*self.ndc(width, height))

    def view_matrix(self) -> np.ndarray:
        """4x4 world-to-eye matrix (rows: right, up, view_direction; eye at the origin)."""
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = self.right, self.up, self.view_direction
        m[:3, 3] = -m[:3, :3] @ self.eye
        return m

    def world_to_eye(self, vector) -> np.ndarray:
        """Express a world direction in the eye frame."""
        return np.array([np.dot(vector, self.right), np.dot(vector, self.up),
                         np.dot(vector, self.view_direction)])

    def eye_to_world(self, vector) -> np.ndarray:
        """Express an eye-frame direction in the world frame."""
        x, y, z = np.asarray(vector, dtype=np.float64)
        return x * self.right + y * self.up + z * self.view_direction

    def describe(self) -> dict:
        """JSON-friendly description (written into image metadata and results)."""
        return {
            "view_direction": [float(x) for x in self.view_direction],
            "up": [float(x) for x in self.up],
            "magnification": self.magnification,
            "projection": self.projection,
            "fov_deg": self.fov_deg,
            "radius": self.radius,
            "view_matrix": [float(x) for x in self.view_matrix().ravel()],
        }


def world_to_index_transform(shape_zyx, spacing_xyz) -> tuple[np.ndarray, np.ndarray]:
    """``(scale, offset)`` such that index coordinates ``(i, j, k) = p * scale + offset``.

    ``p`` is a world position; the result is ordered x, y, z (i.e. i indexes the last array axis).
    """
    nz, ny, nx = shape_zyx
    s = np.asarray(spacing_xyz, dtype=np.float64)
    offset = np.array([(nx - 1) / 2.0, (ny - 1) / 2.0, (nz - 1) / 2.0])
    return 1.0 / s, offset
