"""Precision of the kernels: every kernel computes in the precision of its float arguments.

A kernel written with ``np.float32`` constants (``np.float32(1.0) - a``) keeps float32
arithmetic when its arguments are float32 and float64 arithmetic when they are float64
(float32 and float64 promote to float64 and the float32 constants are exact), so one kernel
serves a float32 renderer and a float64 reference. Where a value must be *made* in the
caller's precision (a clamp bound, an integer count), :func:`as_float_like` converts it.
"""

from __future__ import annotations

import numpy as np
from numba import types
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
