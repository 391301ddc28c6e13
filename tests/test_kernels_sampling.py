"""vrbench.kernels.sampling against scipy and numpy.gradient."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from vrbench.kernels import sampling


def _data(shape=(6, 7, 8), seed=0):
    return np.random.default_rng(seed).random(shape).astype(np.float32)


def test_cell_of_clamps_to_the_last_cell():
    assert sampling.cell_of(3.7, 8) == 3
    assert sampling.cell_of(7.0, 8) == 6
    assert sampling.cell_of(-0.5, 8) == 0


@pytest.mark.parametrize("precision", [np.float32, np.float64])
def test_trilinear_matches_map_coordinates(precision):
    data = _data()
    pts = np.random.default_rng(1).random((300, 3)) * (np.array([8, 7, 6]) - 1)
    pts[:5] = [[7, 6, 5], [0, 0, 0], [7, 0, 5], [3.5, 6, 0], [0, 2.25, 5]]  # faces, corners
    want = map_coordinates(data.astype(np.float64), pts[:, ::-1].T, order=1)
    got = []
    for x, y, z in pts:
        i0, j0, k0 = (sampling.cell_of(x, 8), sampling.cell_of(y, 7), sampling.cell_of(z, 6))
        got.append(sampling.trilinear(data, i0, j0, k0, precision(x - i0), precision(y - j0),
                                      precision(z - k0)))
    tol = 1e-6 if precision is np.float32 else 1e-12
    np.testing.assert_allclose(got, want, atol=tol)
    if precision is np.float32:  # computed in float32: every result is a float32 number
        assert all(float(np.float32(g)) == g for g in got)
    np.testing.assert_allclose([sampling.trilinear_at(data, *p) for p in pts], want, atol=1e-12)


@pytest.mark.parametrize("precision", [np.float32, np.float64])
def test_central_gradient_is_the_interpolated_numpy_gradient(precision):
    """numpy.gradient: central differences inside, one-sided at every border."""
    data = _data((5, 6, 7), 3).astype(precision)  # float64 data: exact differences
    hx, hy, hz = 0.7, 1.1, 1.9
    gz, gy, gx = np.gradient(data.astype(np.float64), hz, hy, hx)
    rng = np.random.default_rng(4)
    pts = rng.random((300, 3)) * (np.array([7, 6, 5]) - 1)
    pts[:6] = [[0, 0, 0], [6, 5, 4], [0.2, 5, 2], [6, 0.1, 4], [5.9, 4.9, 3.9], [0.1, 0.1, 0.1]]
    for x, y, z in pts:
        i0, j0, k0 = sampling.cell_of(x, 7), sampling.cell_of(y, 6), sampling.cell_of(z, 5)
        got = sampling.central_gradient(data, i0, j0, k0, precision(x - i0), precision(y - j0),
                                        precision(z - k0), precision(hx), precision(hy),
                                        precision(hz))
        c = np.array([[z], [y], [x]])
        want = [map_coordinates(g, c, order=1)[0] for g in (gx, gy, gz)]
        tol = 1e-5 if precision is np.float32 else 1e-12
        np.testing.assert_allclose(got, want, atol=tol)


def test_bilinear_rgba_matches_map_coordinates_with_zero_outside():
    img = np.random.default_rng(3).random((5, 7, 4)).astype(np.float32)
    pts = np.random.default_rng(4).uniform(-1.5, 8.0, size=(400, 2))
    pts[:4] = [[0, 0], [6, 4], [-0.5, 2], [6.5, 4.75]]  # corners, half a pixel outside
    padded = np.zeros((7, 9, 4))
    padded[1:-1, 1:-1] = img
    for x, y in pts:
        got = sampling.bilinear_rgba(img, x, y)
        if -1 < x < 7 and -1 < y < 5:
            want = [map_coordinates(padded[..., c], [[y + 1], [x + 1]], order=1)[0]
                    for c in range(4)]
        else:
            want = [0.0] * 4
        np.testing.assert_allclose(got, want, atol=1e-12)
