"""vrbench.kernels.bounds: per-pixel depth bounds against numpy brute force."""

from __future__ import annotations

import numpy as np
import pytest

from vrbench.camera import Camera, world_to_index_transform
from vrbench.kernels import bounds


def _numpy_bounds(boxes, spacing, offset, cam, w, h, pad, margin):
    """Per pixel: min/max over the boxes whose corners' projected rectangle, padded, holds the
    pixel centre, of the boxes' ray-parameter ranges (numpy, orthographic)."""
    tmin = np.full((h, w), np.inf)
    tmax = np.full((h, w), -np.inf)
    short = min(w, h)
    rows, cols = np.mgrid[0:h, 0:w]
    for b in boxes:
        corners = np.array([[b[3] if c & 1 else b[0], b[4] if c & 2 else b[1],
                             b[5] if c & 4 else b[2]] for c in range(8)])
        q = (corners - offset) * spacing - cam.eye
        xx, yy, zz = q @ cam.right, q @ cam.up, q @ cam.forward
        col = (xx / cam.half_extent * short + w) * 0.5 - 0.5
        row = (h - yy / cam.half_extent * short) * 0.5 - 0.5
        inside = ((cols >= col.min() - pad) & (cols <= col.max() + pad)
                  & (rows >= row.min() - pad) & (rows <= row.max() + pad))
        tmin[inside] = np.minimum(tmin[inside], zz.min() - margin)
        tmax[inside] = np.maximum(tmax[inside], zz.max() + margin)
    return tmin, tmax


@pytest.mark.parametrize("pad", [1e-3, 0.5])
def test_view_depth_bounds_are_the_union_over_covering_boxes(pad):
    shape, spacing = (20, 24, 28), (1.0, 0.8, 1.2)
    rng = np.random.default_rng(0)
    lo = rng.uniform(0, 14, (30, 3))
    boxes = np.hstack([lo, lo + rng.uniform(1, 8, (30, 3))])
    cam = Camera.looking_at_volume((0.3, -0.6, 0.7), shape, spacing)
    _, offset = world_to_index_transform(shape, spacing)
    w, h = 33, 27
    packed = np.concatenate([cam.eye, cam.right, cam.up, cam.forward])
    tmin, tmax = bounds.view_depth_bounds(boxes, np.array(spacing), offset, packed,
                                          cam.half_extent, 0, w, h, 0.01, pad)
    want = _numpy_bounds(boxes, np.array(spacing), offset, cam, w, h, pad, 0.01)
    np.testing.assert_allclose(tmin, want[0], atol=1e-9)
    np.testing.assert_allclose(tmax, want[1], atol=1e-9)
    assert np.isinf(tmin).any() and np.isfinite(tmin).any()


def test_bands_and_flagged_pixels_give_the_same_bounds():
    shape, spacing = (16, 16, 16), (1.0, 1.0, 1.0)
    rng = np.random.default_rng(1)
    lo = rng.uniform(0, 10, (12, 3))
    boxes = np.hstack([lo, lo + rng.uniform(1, 5, (12, 3))])
    cam = Camera.looking_at_volume((0.5, 0.5, 0.7), shape, spacing, projection="perspective",
                                   fov_deg=35.0)
    _, offset = world_to_index_transform(shape, spacing)
    w, h, band = 21, 19, 4
    packed = np.concatenate([cam.eye, cam.right, cam.up, cam.forward])
    rect, rect2, trange, start, members = bounds.project_boxes(
        boxes, np.array(spacing), offset, packed, cam.half_extent, 1, w, h, 0.0, band, 1e-3,
        0.5)
    assert ((rect2[:, 0] <= rect[:, 0]) & (rect2[:, 1] >= rect[:, 1])).all()
    tmin, tmax = bounds.view_depth_bounds(boxes, np.array(spacing), offset, packed,
                                          cam.half_extent, 1, w, h, 0.0, 1e-3)
    flags = (rng.random((h, w)) < 0.3).astype(np.uint8)
    for q in range((h + band - 1) // band):
        a = np.empty((band, w))
        b = np.empty((band, w))
        bounds.band_depth_bounds(q, band, w, rect, trange, start, members, a, b)
        rows = slice(q * band, min(q * band + band, h))
        n = rows.stop - rows.start
        np.testing.assert_array_equal(a[:n], tmin[rows])
        np.testing.assert_array_equal(b[:n], tmax[rows])
        pa = np.full((band, w), 7.0)
        pb = np.full((band, w), 7.0)
        bounds.pixel_depth_bounds(q, band, flags, rect, trange, start, members, pa, pb)
        f = flags[rows].astype(bool)
        np.testing.assert_array_equal(pa[:n][f], tmin[rows][f])
        np.testing.assert_array_equal(pb[:n][f], tmax[rows][f])
        assert (pa[:n][~f] == 7.0).all()
