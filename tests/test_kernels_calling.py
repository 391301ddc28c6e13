"""The calling pattern of vrbench.kernels: the reported inline="always" miscompile, attempted.

The raycaster's kernels used to say that shared helpers called from its ``inline="always"``
functions rendered wrong images under numba 0.68. This is the smallest form of that pattern:
one shared helper (the trilinear weights), called from two ``inline="always"`` functions
(classify, shade) that a ``prange`` kernel calls at several sites, with branches and an
early exit. It is compared bit for bit with the same code with plain calls, with the serial
kernel and with Python. It does not reproduce under the installed numba, so vrbench.kernels
uses plain calls (see the package docstring); the test stays so that a regression shows.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit, prange


def _build(inline_helpers: str, inline_weights: str, parallel: bool):
    @njit(inline=inline_weights)
    def weights(x, y, z, i0, j0, k0):
        f1 = np.float32(1.0)
        fx = np.float32(x - i0)
        fy = np.float32(y - j0)
        fz = np.float32(z - k0)
        return fx, fy, fz, f1 - fx, f1 - fy, f1 - fz

    @njit(inline=inline_helpers)
    def classify(x, y, z, i0, j0, k0, d):
        fx, fy, fz, gx, gy, gz = weights(x, y, z, i0, j0, k0)
        return (gx * gy * gz * d[k0, j0, i0] + fx * gy * gz * d[k0, j0, i0 + 1]
                + gx * fy * gz * d[k0, j0 + 1, i0] + fx * fy * gz * d[k0, j0 + 1, i0 + 1]
                + gx * gy * fz * d[k0 + 1, j0, i0] + fx * gy * fz * d[k0 + 1, j0, i0 + 1]
                + gx * fy * fz * d[k0 + 1, j0 + 1, i0] + fx * fy * fz * d[k0 + 1, j0 + 1, i0 + 1])

    @njit(inline=inline_helpers)
    def shade(x, y, z, i0, j0, k0, d, s):
        fx, fy, fz, gx, gy, gz = weights(x, y, z, i0, j0, k0)
        g = (gy * gz * (d[k0, j0, i0 + 1] - d[k0, j0, i0])
             + fy * gz * (d[k0, j0 + 1, i0 + 1] - d[k0, j0 + 1, i0])
             + gy * fz * (d[k0 + 1, j0, i0 + 1] - d[k0 + 1, j0, i0])
             + fy * fz * (d[k0 + 1, j0 + 1, i0 + 1] - d[k0 + 1, j0 + 1, i0]))
        return s * g + np.float32(0.25) * (fx + fy + fz)

    def kernel(pts, d, out):
        for r in prange(pts.shape[0]):
            acc = np.float32(0.0)
            for m in range(pts.shape[1]):
                x = pts[r, m, 0]
                y = pts[r, m, 1]
                z = pts[r, m, 2]
                i0 = min(int(x), d.shape[2] - 2)
                j0 = min(int(y), d.shape[1] - 2)
                k0 = min(int(z), d.shape[0] - 2)
                a = classify(x, y, z, i0, j0, k0, d)
                if a > np.float32(0.5):
                    a = shade(x, y, z, i0, j0, k0, d, a)
                    xs = x + 0.25
                    i1 = min(int(xs), d.shape[2] - 2)
                    b = classify(xs, y, z, i1, j0, k0, d)
                    acc += shade(xs, y, z, i1, j0, k0, d, b)
                acc += a
                if acc > np.float32(6.0):
                    break
            out[r] = acc

    return njit(parallel=parallel)(kernel), kernel


@pytest.mark.parametrize("inline_weights", ["never", "always"])
def test_helpers_called_from_inline_always_functions_give_the_plain_call_bits(inline_weights):
    rng = np.random.default_rng(0)
    d = rng.random((8, 9, 10)).astype(np.float32)
    pts = rng.random((300, 24, 3)) * np.array([9.0, 8.0, 7.0])
    results = {}
    for name, (helpers, parallel) in {"inline-parallel": ("always", True),
                                      "plain-parallel": ("never", True),
                                      "inline-serial": ("always", False)}.items():
        jitted, _ = _build(helpers, inline_weights, parallel)
        out = np.zeros(pts.shape[0], np.float32)
        jitted(pts, d, out)
        results[name] = out
    np.testing.assert_array_equal(results["inline-parallel"], results["plain-parallel"])
    np.testing.assert_array_equal(results["inline-parallel"], results["inline-serial"])
    # and against the kernel run by the interpreter (its helpers compiled, called one by one;
    # numpy float32 scalars round the sums a little differently)
    _, py_kernel = _build("never", "never", False)
    ref = np.zeros(40, np.float32)
    py_kernel(pts[:40], d, ref)
    np.testing.assert_allclose(results["plain-parallel"][:40], ref, rtol=1e-6)
