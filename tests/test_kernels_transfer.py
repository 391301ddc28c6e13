"""vrbench.kernels.transfer against numpy.interp and the formulas."""

from __future__ import annotations

import numpy as np
import pytest

from vrbench.kernels import transfer


def _lut(n=64, seed=0):
    rng = np.random.default_rng(seed)
    lut = rng.random((n, 4)).astype(np.float32)
    lut[10:20, 3] = 0.0
    return lut


@pytest.mark.parametrize("precision", [np.float32, np.float64])
def test_lookup_interpolates_the_table_linearly_and_clamps(precision):
    lut = _lut()
    lo, scale = -2.0, 63.0 / 5.0  # values -2 .. 3 span the table
    grid = -2.0 + np.arange(64) / scale
    for v in np.concatenate([np.linspace(-3, 4, 301), [-2.0, 3.0]]):
        a, r, g, b = transfer.lookup(lut, precision(v), precision(lo), precision(scale))
        want = [np.interp(v, grid, lut[:, c].astype(np.float64)) for c in range(4)]
        tol = 2e-5 if precision is np.float32 else 1e-6
        assert a == pytest.approx(want[3], abs=tol)
        if a > 0:
            np.testing.assert_allclose([r, g, b], want[:3], atol=tol)
        else:
            assert (r, g, b) == (0.0, 0.0, 0.0)


def test_piecewise_linear_and_its_range():
    xs = np.array([0.0, 0.3, 0.5, 1.0])
    ys = np.array([[0.0, 1.0], [0.0, 0.2], [0.8, 0.5], [0.4, 0.9]])
    rng = np.random.default_rng(1)
    for v in np.linspace(-0.5, 1.5, 201):
        for col in range(2):
            assert transfer.piecewise_linear(xs, ys, col, v) == pytest.approx(
                np.interp(v, xs, ys[:, col]), abs=1e-15)
    for _ in range(100):
        lo, hi = np.sort(rng.uniform(-0.5, 1.5, 2))
        at = np.concatenate([np.linspace(lo, hi, 2001), xs[(xs > lo) & (xs < hi)]])
        dense = np.interp(at, xs, ys[:, 0])
        vmin, vmax = transfer.piecewise_linear_range(xs, ys, 0, lo, hi)
        assert vmin == pytest.approx(dense.min(), abs=1e-12)
        assert vmax == pytest.approx(dense.max(), abs=1e-12)


@pytest.mark.parametrize("precision", [np.float32, np.float64])
def test_correct_opacity_is_the_beer_lambert_step(precision):
    for a in [0.0, 0.1, 0.5, 0.99, 1.0]:
        for e in [0.25, 1.0, 2.0]:
            got = transfer.correct_opacity(precision(a), precision(e))
            assert got == pytest.approx(1 - (1 - a) ** e, abs=1e-6)
        assert transfer.correct_opacity(precision(a), precision(1.0)) == precision(a)


def test_transparent_ranges_are_exactly_transparent():
    lut = _lut(256, 2)
    lut[100:180, 3] = 0.0
    alpha = np.ascontiguousarray(lut[:, 3])
    prefix = transfer.nonzero_prefix(alpha)
    np.testing.assert_array_equal(prefix, np.concatenate([[0], np.cumsum(alpha != 0)]))
    lo, scale = 0.0, 255.0
    rng = np.random.default_rng(3)
    found = 0
    for _ in range(300):
        vlo = rng.uniform(0.0, 1.0)
        vhi = vlo + rng.uniform(0.0, 0.2)
        empty = transfer.lut_range_is_transparent(prefix, vlo, vhi, lo, scale)
        dense = [transfer.lookup(lut, np.float32(v), np.float32(lo), np.float32(scale))[0]
                 for v in np.linspace(vlo, vhi, 200)]
        if empty:
            found += 1
            assert max(dense) == 0.0
        # exactly the rule: no non-zero entry within one entry of margin of the range
        u0, u1 = int(np.floor(vlo * scale)) - 1, int(np.ceil(vhi * scale)) + 1
        assert empty == (alpha[min(max(u0, 0), 255):min(max(u1, 0), 255) + 1].max() == 0)
    assert found > 5
