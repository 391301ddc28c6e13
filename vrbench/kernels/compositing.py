"""Compositing: the *over* operator, front to back and back to front, and early termination.

Accumulators are premultiplied RGBA ``(cr, cg, cb, ca)``; a sample is a colour ``(r, g, b)``
that is *not* opacity-weighted and its opacity ``a`` (already corrected for the step, see
:func:`vrbench.kernels.transfer.correct_opacity`). The kernels compute in the precision of the
accumulators.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def over_front_to_back(cr, cg, cb, ca, r, g, b, a):
    """Composite a sample *behind* the accumulated colour: ``C += (1 - A) a c``,
    ``A += (1 - A) a``. Returns the new ``(cr, cg, cb, ca)``."""
    w = (np.float32(1.0) - ca) * a
    return cr + w * r, cg + w * g, cb + w * b, ca + w


@njit(cache=True)
def over_back_to_front(cr, cg, cb, ca, r, g, b, a):
    """Composite a sample *in front of* the accumulated colour: ``C = a c + (1 - a) C``,
    ``A = a + (1 - a) A``. Returns the new ``(cr, cg, cb, ca)``."""
    t = np.float32(1.0) - a
    return a * r + t * cr, a * g + t * cg, a * b + t * cb, a + t * ca


@njit(cache=True)
def terminated(ca, threshold):
    """Early ray termination: whether the accumulated opacity ``ca`` has reached
    ``threshold`` (front to back, nothing behind can then change the pixel by more than
    ``1 - threshold``)."""
    return ca >= threshold


@njit(cache=True)
def over_back_to_front_premultiplied(cr, cg, cb, ca, r, g, b, a):
    """Composite an opacity-weighted sample ``(r, g, b) = a c`` *in front of* the accumulated
    colour: ``C = a c + (1 - a) C``, ``A = a + (1 - a) A``. Returns the new
    ``(cr, cg, cb, ca)``."""
    t = np.float32(1.0) - a
    return r + t * cr, g + t * cg, b + t * cb, a + t * ca
