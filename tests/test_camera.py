"""The geometry conventions of :mod:`vrbench.camera`, pinned."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vrbench.camera import Camera, bounding_radius, camera_frame, world_to_index_transform
from vrbench.views import random_views

SHAPE = (9, 17, 21)  # z, y, x: nx = 21, ny = 17, nz = 9
SPACING = (0.5, 1.0, 2.0)


def line_distance(origin, direction, point=(0.0, 0.0, 0.0)) -> float:
    """Distance of ``point`` from the line through ``origin`` along unit ``direction``."""
    w = np.asarray(point) - np.asarray(origin)
    return float(np.linalg.norm(w - np.dot(w, direction) * np.asarray(direction)))


def camera(view=(0.3, -0.5, 0.8), **kw) -> Camera:
    return Camera.looking_at_volume(view, SHAPE, SPACING, **kw)


def test_bounding_radius_is_half_the_voxel_centre_diagonal():
    extent = np.array([(21 - 1) * 0.5, (17 - 1) * 1.0, (9 - 1) * 2.0])  # x, y, z
    assert math.isclose(bounding_radius(SHAPE, SPACING), 0.5 * np.linalg.norm(extent))


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
@pytest.mark.parametrize("width, height", [(48, 32), (32, 48)])
def test_magnification_one_touches_the_shorter_border(projection, width, height):
    cam = camera(projection=projection, fov_deg=40 if projection == "perspective" else None)
    R = cam.radius
    aspect_u, aspect_v = width / min(width, height), height / min(width, height)
    # rays through the middle of the shorter borders are tangent to the bounding sphere ...
    border = [(0.0, aspect_v), (0.0, -aspect_v)] if height <= width else [(aspect_u, 0.0),
                                                                          (-aspect_u, 0.0)]
    for u, v in border:
        o, d = cam.rays_for_ndc(np.array(u), np.array(v))
        assert math.isclose(line_distance(o, d), R, rel_tol=1e-9)
    # ... and the border pixels' rays just miss it while the centre ray hits it
    o, d = cam.pixel_rays(width, height)
    short_axis = 0 if height <= width else 1
    mid = (height // 2, width // 2)
    edge = (0, width // 2) if short_axis == 0 else (height // 2, 0)
    assert line_distance(o[mid], d[mid]) < 0.1 * R
    assert 0.9 * R < line_distance(o[edge], d[edge]) < R


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_magnification_two_halves_the_extent(projection):
    fov = 30.0 if projection == "perspective" else None
    c1 = camera(projection=projection, fov_deg=fov)
    c2 = camera(projection=projection, fov_deg=fov, magnification=2)
    o1, d1 = c1.rays_for_ndc(np.array(0.0), np.array(1.0))
    o2, d2 = c2.rays_for_ndc(np.array(0.0), np.array(1.0))
    if projection == "orthographic":
        assert math.isclose(line_distance(o2, d2), c1.radius / 2, rel_tol=1e-9)
        assert math.isclose(c2.half_extent, c1.half_extent / 2)
    else:  # the tangent of the half-angle halves; the eye stays put
        np.testing.assert_allclose(o1, o2)
        t1 = math.tan(math.acos(np.dot(d1, c1.forward)))
        t2 = math.tan(math.acos(np.dot(d2, c2.forward)))
        assert math.isclose(t2, t1 / 2, rel_tol=1e-9)


@pytest.mark.parametrize("view", list(random_views(8, seed=3)))
def test_frame_is_right_handed_and_orthonormal(view):
    cam = camera(view)
    frame = np.array([cam.right, cam.up, cam.view_direction])
    np.testing.assert_allclose(frame @ frame.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(np.cross(cam.right, cam.up), cam.view_direction, atol=1e-12)
    np.testing.assert_allclose(cam.forward, -np.asarray(view), atol=1e-12)
    assert np.dot(cam.up, (0, 0, 1)) > 0  # the world up points up in the image


def test_row_zero_is_the_top_and_column_zero_the_left():
    cam = camera((1.0, 0.0, 0.0))
    H = W = 16
    o, d = cam.pixel_rays(W, H)

    def pixel_of(point):
        dist = np.linalg.norm(np.cross(point - o, d), axis=-1)
        return np.unravel_index(np.argmin(dist), dist.shape)

    R = cam.radius
    row, col = pixel_of(0.5 * R * cam.up)
    assert row < H // 2 - 1 and col in (W // 2 - 1, W // 2)
    row, col = pixel_of(-0.5 * R * cam.up)
    assert row > H // 2
    row, col = pixel_of(0.5 * R * cam.right)
    assert col > W // 2 and row in (H // 2 - 1, H // 2)
    # seen from +x with up +z: right = forward x up = (-x) x (+z) = +y
    np.testing.assert_allclose(cam.right, (0.0, 1.0, 0.0), atol=1e-12)


@pytest.mark.parametrize("view, up", [
    ((0.0, 0.0, 1.0), (0.0, 0.0, 1.0)),
    ((0.0, 0.0, -1.0), (0.0, 0.0, 1.0)),
    ((1e-8, 0.0, 1.0), (0.0, 0.0, 1.0)),
    ((0.0, 1.0, 0.0), (0.0, 1.0, 0.0)),
])
def test_view_parallel_to_up_uses_the_fallback(view, up):
    right, true_up, forward = camera_frame(view, up)
    frame = np.array([right, true_up, -forward])
    np.testing.assert_allclose(frame @ frame.T, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(np.cross(right, true_up), -forward, atol=1e-9)
    d = np.asarray(view) / np.linalg.norm(view)
    fallback = (0.0, 1.0, 0.0) if abs(d[1]) <= 1 - 1e-6 else (1.0, 0.0, 0.0)
    expected_right = np.cross(forward, fallback)
    np.testing.assert_allclose(right, expected_right / np.linalg.norm(expected_right),
                               atol=1e-9)
    assert np.dot(true_up, fallback) > 0


@pytest.mark.parametrize("fov", [20.0, 30.0, 60.0])
def test_perspective_eye_distance(fov):
    cam = camera(projection="perspective", fov_deg=fov)
    D = cam.radius / math.sin(math.radians(fov) / 2)
    assert math.isclose(cam.eye_distance, D, rel_tol=1e-12)
    o, d = cam.pixel_rays(4, 4)
    np.testing.assert_allclose(np.linalg.norm(o, axis=-1), D, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0, atol=1e-12)


def test_orthographic_rays_start_outside_the_volume():
    cam = camera()
    o, d = cam.pixel_rays(8, 8)
    np.testing.assert_allclose(d, np.broadcast_to(cam.forward, d.shape))
    assert (np.einsum("hwc,c->hw", o, cam.view_direction) >= cam.radius).all()


def test_world_to_index_maps_voxel_centres_with_anisotropic_spacing():
    nz, ny, nx = SHAPE
    scale, offset = world_to_index_transform(SHAPE, SPACING)
    k, j, i = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    idx = np.stack([i, j, k], axis=-1).astype(np.float64)
    centre = np.array([(nx - 1) * SPACING[0], (ny - 1) * SPACING[1], (nz - 1) * SPACING[2]]) / 2
    world = idx * np.asarray(SPACING) - centre
    np.testing.assert_allclose(world * scale + offset, idx, atol=1e-12)
    # the world origin is the volume centre; the corners lie on the bounding sphere
    np.testing.assert_allclose(offset, [(nx - 1) / 2, (ny - 1) / 2, (nz - 1) / 2])
    corner = world[-1, -1, -1]
    assert math.isclose(np.linalg.norm(corner), bounding_radius(SHAPE, SPACING))
