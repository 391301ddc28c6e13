"""The ``splat`` renderer's per-view and prepare-time building blocks against numpy: the
footprint table's two factors against numerical integration of the truncated Gaussian, and the
brick extents against every voxel of every brick projected one by one."""

from __future__ import annotations

import math

import numpy as np
import pytest
from vrbench_renderers.splat import brick_extents, footprint_table, projection_affine, slab_layout

from vrbench.camera import Camera, world_to_index_transform
from vrbench.volume import Volume


def _slab_integral(q, u, slab, radius, sigma, n=4000):
    """The kernel truncated to the cylinder (``q < radius^2``, ``|z| <= radius``) integrated
    over ``z`` in ``[u, u + slab]`` by the midpoint rule."""
    if q >= radius * radius:
        return 0.0
    z = u + (np.arange(n) + 0.5) / n * slab
    h = np.where(np.abs(z) <= radius, np.exp(-(q + z * z) / (2 * sigma * sigma)), 0.0)
    return float(h.sum() * slab / n)


@pytest.mark.parametrize("radius, sigma, slab", [(1.3, 0.45, 0.7), (2.0, 0.6, 1.0)])
def test_footprint_factors_integrate_the_truncated_gaussian(radius, sigma, slab):
    across, along, u0, du = footprint_table(radius, sigma, slab, 64)
    ncol = across.shape[0]
    rng = np.random.default_rng(3)
    for _ in range(40):
        j = int(rng.integers(0, ncol))
        i = int(rng.integers(0, along.shape[0]))
        q = j * radius * radius / (ncol - 1)
        u = u0 + i / du
        want = _slab_integral(q, u, slab, radius, sigma)
        assert abs(float(across[j]) * float(along[i]) - want) < 2e-4, (q, u)
    # the whole chord (object-aligned): one value, the integral over [-radius, radius]
    _, chord, _, _ = footprint_table(radius, sigma, None, 64)
    assert chord.shape == (2,)
    assert abs(float(chord[0]) - _slab_integral(0.0, -radius, 2 * radius, radius, sigma)) < 2e-4


@pytest.mark.parametrize("object_aligned", [False, True])
def test_brick_extents_hold_every_voxel_footprint_and_key(object_aligned):
    """Every voxel of a brick projects, with its footprint radius, inside the brick's pixel
    rectangle (where that meets the image) and its first key lies in the brick's key range."""
    shape = (9, 12, 14)  # z y x
    vol = Volume("box", np.zeros(shape, np.float32), (1.0, 1.0, 2.0))
    cam = Camera.looking_at_volume((0.4, -0.7, 0.6), vol.shape, vol.spacing, magnification=1.3)
    width, height = 40, 30
    _, offset = world_to_index_transform(vol.shape, vol.spacing)
    affine = projection_affine(np.asarray(vol.spacing, np.float64), offset, cam,
                               float(cam.half_extent), width, height)
    radius_w = 1.3 * 2.0
    radius_px = radius_w / (2.0 * cam.half_extent / min(width, height))
    dz = 0.7
    z_start, nkeys = slab_layout(vol, cam, radius_w, dz)
    nx, ny, nz = vol.dims
    bs = 4
    boxes = np.array([[i, min(i + bs, nx) - 1, j, min(j + bs, ny) - 1, k, min(k + bs, nz) - 1]
                      for k in range(0, nz, bs) for j in range(0, ny, bs)
                      for i in range(0, nx, bs)], dtype=np.int64)
    d_index = np.asarray(cam.forward) / np.asarray(vol.spacing)
    axis = int(np.argmax(np.abs(d_index)))
    ascending = bool(d_index[axis] > 0)
    naxis = (nx, ny, nz)[axis]
    if object_aligned:
        nkeys = naxis
    bkey0, bkey1, brect = brick_extents(boxes, affine, object_aligned, axis, ascending, naxis,
                                        nkeys, radius_px, radius_w, z_start, dz, width, height)
    checked = 0
    for b, (i0, i1, j0, j1, k0, k1) in enumerate(boxes):
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                for k in range(k0, k1 + 1):
                    col, row, depth = affine[:, 0] + affine[:, 1:] @ np.array([i, j, k], float)
                    c0 = max(math.ceil(col - radius_px), 0)
                    c1 = min(math.floor(col + radius_px), width - 1)
                    r0 = max(math.ceil(row - radius_px), 0)
                    r1 = min(math.floor(row + radius_px), height - 1)
                    if c0 > c1 or r0 > r1:
                        continue  # misses the image
                    assert bkey0[b] >= 0
                    assert brect[b, 0] <= c0 and c1 <= brect[b, 1]
                    assert brect[b, 2] <= r0 and r1 <= brect[b, 3]
                    if object_aligned:
                        key = (i, j, k)[axis] if ascending else naxis - 1 - (i, j, k)[axis]
                    else:
                        key = math.floor((depth - radius_w - z_start) / dz)
                    key = min(max(key, 0), nkeys - 1)
                    assert bkey0[b] <= key <= bkey1[b]
                    checked += 1
    assert checked > 500
