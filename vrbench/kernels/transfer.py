"""Transfer functions: lookup tables, exact piecewise-linear evaluation, opacity correction.

A lookup table ``lut`` is ``(M, 4)`` RGBA (colour not opacity-weighted), sampled uniformly over
the value domain: the table coordinate of a value ``v`` is ``u = (v - lo) * scale``
(:func:`vrbench.classification.build_lookup_table` gives ``lo`` and ``scale``), interpolated
linearly and clamped to the table. A piecewise-linear function is given by its control points
``xs`` (K,) and values ``ys`` (K, C), constant beyond the ends.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vrbench.kernels.precision import as_float_like


@njit(cache=True, inline="always")
def lookup(lut, v, lo, scale):
    """Classify the value ``v`` with the table ``lut``: linear interpolation at
    ``u = (v - lo) * scale``, clamped to ``[0, M - 1]``.

    Returns ``(a, r, g, b)``: the opacity (before any step correction) and the colour, which is
    left 0 where ``a`` is 0 (never needed there). Computes in ``v``'s precision (pass ``lo`` and
    ``scale`` in it too).
    """
    n = lut.shape[0]
    f0 = as_float_like(0.0, v)
    umax = as_float_like(n - 1, v)
    u = (v - lo) * scale
    if u < f0:
        u = f0
    if u > umax:
        u = umax
    li = min(int(u), n - 2)
    lf = u - as_float_like(li, v)
    a0 = lut[li, 3]
    a = a0 + lf * (lut[li + 1, 3] - a0)
    r = f0
    g = f0
    b = f0
    if a > f0:
        r0 = lut[li, 0]
        g0 = lut[li, 1]
        b0 = lut[li, 2]
        r = r0 + lf * (lut[li + 1, 0] - r0)
        g = g0 + lf * (lut[li + 1, 1] - g0)
        b = b0 + lf * (lut[li + 1, 2] - b0)
    return a, r, g, b


@njit(cache=True)
def piecewise_linear(xs, ys, col, v):
    """Column ``col`` of the piecewise-linear function ``(xs, ys)`` at ``v`` (exact, float64;
    constant beyond the first and last control point)."""
    n = xs.shape[0]
    if v <= xs[0]:
        return ys[0, col]
    if v >= xs[n - 1]:
        return ys[n - 1, col]
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xs[mid] <= v:
            lo = mid
        else:
            hi = mid
    f = (v - xs[lo]) / (xs[hi] - xs[lo])
    return ys[lo, col] + f * (ys[hi, col] - ys[lo, col])


@njit(cache=True)
def piecewise_linear_range(xs, ys, col, lo, hi):
    """``(min, max)`` of column ``col`` of the piecewise-linear function over ``[lo, hi]``
    (the ends and the control points strictly inside)."""
    a0 = piecewise_linear(xs, ys, col, lo)
    a1 = piecewise_linear(xs, ys, col, hi)
    vmin = min(a0, a1)
    vmax = max(a0, a1)
    for i in range(xs.shape[0]):
        if lo < xs[i] < hi:
            vmin = min(vmin, ys[i, col])
            vmax = max(vmax, ys[i, col])
    return vmin, vmax


@njit(cache=True)
def correct_opacity(a, exponent):
    """Opacity of a step of ``exponent`` unit distances, ``1 - (1 - a) ** exponent``, given
    the opacity ``a`` per unit distance (``a`` itself when ``exponent`` is 1). Computes in
    ``a``'s precision (pass ``exponent`` in it too)."""
    if exponent == 1:
        return a
    f1 = np.float32(1.0)
    return f1 - (f1 - a) ** exponent


@njit(cache=True)
def nonzero_prefix(alpha):
    """``prefix[i]`` = how many of ``alpha[:i]`` are non-zero (int64, ``M + 1`` entries): the
    table :func:`lut_range_is_transparent` answers from."""
    n = alpha.shape[0]
    prefix = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        prefix[i + 1] = prefix[i] + (1 if alpha[i] != 0.0 else 0)
    return prefix


@njit(cache=True)
def lut_range_is_transparent(prefix, vlo, vhi, lut_lo, lut_scale):
    """Whether the interpolated table's opacity is 0 for every value in ``[vlo, vhi]``.

    ``prefix`` is :func:`nonzero_prefix` of the table's opacity column. One extra table entry
    on each side of the range covers float rounding of the interpolated coordinate, so a
    transparent range provably classifies to exactly zero opacity.
    """
    n = prefix.shape[0] - 1
    ulo = (vlo - lut_lo) * lut_scale
    uhi = (vhi - lut_lo) * lut_scale
    ilo = min(max(int(math.floor(ulo)) - 1, 0), n - 1)
    ihi = min(max(int(math.ceil(uhi)) + 1, 0), n - 1)
    return prefix[ihi + 1] - prefix[ilo] == 0
