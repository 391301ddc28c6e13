"""vrbench.kernels.precision: rounding to a fixed-point framebuffer's levels, against numpy."""

from __future__ import annotations

import numpy as np
import pytest

from vrbench.kernels.precision import round_to_levels


@pytest.mark.parametrize("precision", [np.float32, np.float64])
@pytest.mark.parametrize("bits", [8, 10, 12, 16])
def test_round_to_levels_is_clamped_nearest_multiple(precision, bits):
    levels = 2 ** bits - 1
    x = np.concatenate([np.linspace(-0.2, 1.2, 997), (np.arange(40) + 0.25) / levels])
    xp = np.clip(x, 0, 1).astype(precision)  # the oracle in the kernel's precision (ties)
    want = np.floor(xp * precision(levels) + precision(0.5)) / precision(levels)
    got = np.array([round_to_levels(precision(v), levels) for v in x])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-7)
    # stored values are exact levels
    np.testing.assert_allclose(np.rint(got * levels), got * levels, atol=1e-3)


def test_round_to_levels_zero_levels_is_a_float_channel():
    for v in (-0.5, 0.0, 1e-9, 0.3, 1.7):
        assert round_to_levels(np.float32(v), 0) == np.float32(v)
