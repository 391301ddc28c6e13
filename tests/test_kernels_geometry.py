"""vrbench.kernels.geometry against numpy oracles and the camera."""

from __future__ import annotations

import numpy as np
import pytest

from vrbench.camera import Camera, world_to_index_transform
from vrbench.kernels import geometry


def _packed(cam):
    return np.concatenate([cam.eye, cam.right, cam.up, cam.forward]).astype(np.float64)


def test_ray_box_matches_dense_sampling():
    rng = np.random.default_rng(1)
    n = np.array([7, 5, 9])
    for _ in range(200):
        o = rng.uniform(-4, 12, 3)
        d = rng.normal(size=3)
        if rng.random() < 0.2:
            d[rng.integers(3)] = 0.0  # parallel to a slab
        t0, t1 = geometry.ray_box(*o, *d, *n)
        t = np.linspace(0.0, 40.0, 40001)
        p = o + t[:, None] * d
        inside = np.all((p >= 0) & (p <= n - 1), axis=1)
        if inside.any():
            assert t0 <= t1
            assert abs(t[inside].min() - t0) <= 2e-3 and abs(t[inside].max() - t1) <= 2e-3
        else:
            assert t0 > t1 or t1 - t0 < 2e-3  # a miss (or a graze thinner than the sampling)


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_pixel_rays_are_the_camera_rays_bit_for_bit(projection):
    shape, spacing = (9, 12, 7), (0.9, 1.0, 1.4)
    for view in [(0.3, -0.8, 0.5), (0.0, 0.0, 1.0), (-1.0, 2.0, 0.1)]:
        cam = Camera.looking_at_volume(view, shape, spacing, magnification=1.3,
                                       projection=projection,
                                       fov_deg=40.0 if projection == "perspective" else None)
        w, h = 11, 7
        u, v = Camera.ndc_axes(w, h)
        scale, offset = world_to_index_transform(shape, spacing)
        o, d = geometry.view_rays(u, v, _packed(cam), cam.half_extent,
                                  int(projection == "perspective"), scale, offset)
        origins, dirs = cam.pixel_rays(w, h)
        assert (o == origins * scale + offset).all()
        assert (d == dirs).all()


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_project_point_inverts_the_pixel_ray(projection):
    """The ray of the pixel coordinates a point projects to passes through the point."""
    cam = Camera.looking_at_volume((0.4, 0.7, -0.2), (20, 20, 20), (1, 1, 1),
                                   projection=projection,
                                   fov_deg=30.0 if projection == "perspective" else None)
    w, h = 40, 30
    short = min(w, h)
    rng = np.random.default_rng(2)
    for p in rng.uniform(-8, 8, (50, 3)):
        col, row, depth = geometry.project_point(*p, _packed(cam), cam.half_extent,
                                                 int(projection == "perspective"), w, h)
        u = (2 * col + 1 - w) / short
        v = (h - 2 * row - 1) / short
        o, d = cam.rays_for_ndc(np.array([u]), np.array([v]))
        q = p - o[0]
        along = q @ d[0]
        assert np.linalg.norm(q - along * d[0]) < 1e-9
        assert depth == pytest.approx((p - cam.eye) @ cam.forward)


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_project_box_is_the_hull_of_its_projected_points(projection):
    cam = Camera.looking_at_volume((0.4, 0.7, -0.2), (20, 20, 20), (1, 1, 1),
                                   projection=projection,
                                   fov_deg=30.0 if projection == "perspective" else None)
    w, h = 40, 30
    persp = int(projection == "perspective")
    spacing = np.array([1.0, 1.0, 1.0])
    _, offset = world_to_index_transform((20, 20, 20), (1, 1, 1))
    lo, hi = np.array([3.0, 5.0, 2.0]), np.array([9.0, 8.0, 12.0])
    c0, c1, r0, r1, t0, t1 = geometry.project_box(lo, hi, spacing, offset, _packed(cam),
                                                  cam.half_extent, persp, w, h, 0.0)
    pts = lo + np.random.default_rng(3).random((2000, 3)) * (hi - lo)
    corners = np.array([[hi[0] if c & 1 else lo[0], hi[1] if c & 2 else lo[1],
                         hi[2] if c & 4 else lo[2]] for c in range(8)])
    proj = np.array([geometry.project_point(*((q - offset) * spacing), _packed(cam),
                                            cam.half_extent, persp, w, h)
                     for q in np.vstack([pts, corners])])
    eps = 1e-9
    assert (proj[:, 0] >= c0 - eps).all() and (proj[:, 0] <= c1 + eps).all()
    assert (proj[:, 1] >= r0 - eps).all() and (proj[:, 1] <= r1 + eps).all()
    # exact: the corners reach the rectangle's edges
    assert proj[-8:, 0].min() == pytest.approx(c0) and proj[-8:, 0].max() == pytest.approx(c1)
    assert proj[-8:, 1].min() == pytest.approx(r0) and proj[-8:, 1].max() == pytest.approx(r1)
    world = (np.vstack([pts, corners]) - offset) * spacing
    ts = (world - cam.eye) @ cam.forward if not persp else np.linalg.norm(world - cam.eye,
                                                                          axis=1)
    assert (ts >= t0 - eps).all() and (ts <= t1 + eps).all()


def test_pixel_rect_pads_and_clips():
    assert geometry.pixel_rect(2.3, 5.7, -3.0, 1.2, 0.0, 10, 8) == (3, 5, 0, 1)
    assert geometry.pixel_rect(2.3, 5.7, -3.0, 1.2, 0.5, 10, 8) == (2, 6, 0, 1)
    c0, c1, r0, r1 = geometry.pixel_rect(12.0, 13.0, 0.0, 1.0, 0.5, 10, 8)
    assert c0 > c1
