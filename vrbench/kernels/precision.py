"""Precision of the kernels: every kernel computes in the precision of its float arguments.

A kernel written with ``np.float32`` constants (``np.float32(1.0) - a``) keeps float32
arithmetic when its arguments are float32 and float64 arithmetic when they are float64
(float32 and float64 promote to float64 and the float32 constants are exact), so one kernel
serves a float32 renderer and a float64 reference. Where a value must be *made* in the
caller's precision (a clamp bound, an integer count), :func:`as_float_like` converts it.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.extending import overload


def as_float_like(value, like):
    """``value`` as a float of ``like``'s precision (float32 when ``like`` is float32, else
    float64). Usable in jitted code and in Python."""
    if isinstance(like, np.float32):
        return np.float32(value)
    return np.float64(value)


@overload(as_float_like, jit_options={"cache": True})
def _as_float_like(value, like):
    if isinstance(like, types.Float) and like.bitwidth == 32:
        return lambda value, like: np.float32(value)
    return lambda value, like: np.float64(value)



@njit(cache=True)
def round_to_levels(x, levels):
    """``x`` stored in a fixed-point channel of ``levels + 1`` steps on ``[0, 1]`` (an n-bit
    framebuffer has ``levels = 2 ** n - 1``): clamped to ``[0, 1]`` and rounded to the nearest
    multiple of ``1 / levels`` (halves up). ``levels <= 0`` means a float channel: ``x``
    unchanged. Computes in ``x``'s precision (pass ``levels`` as an int)."""
    if levels <= 0:
        return x
    f0 = as_float_like(0.0, x)
    f1 = as_float_like(1.0, x)
    if x <= f0:
        return f0
    if x >= f1:
        return f1
    q = as_float_like(levels, x)
    return np.floor(x * q + as_float_like(0.5, x)) / q
