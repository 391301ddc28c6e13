"""Shading: the paper's Phong model (Meissner et al. 2000, eq. 9) for any number of lights.

``c = s * (ka * Ia + kd * sum_l max(N.L_l, 0) I_l) + ks * sum_l max(N.H_l, 0)^ns I_l``, with
``s`` the classified colour, ``N`` the unit gradient turned towards the viewer (two-sided),
``L_l`` the unit direction towards light ``l``, ``H_l`` the half vector of ``L_l`` and the view
vector ``V`` (towards the eye), ``I_l`` the light's colour times intensity. Where the gradient
is (almost) zero there is no normal: ambient only. Lights are rows of ``(L, 3)`` arrays.
The kernels compute in the precision of the colour and gradient passed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vrbench.kernels.precision import as_float_like


@njit(cache=True)
def half_vectors(light_dirs, d0, d1, d2, out):
    """Write the unit half vectors ``normalize(L_l - d)`` of the lights ``light_dirs`` (L, 3)
    and the ray direction ``d`` (the view vector is ``-d``) into ``out`` (L, 3), in ``out``'s
    precision (computed in float64 from float64 ``light_dirs``)."""
    for li in range(light_dirs.shape[0]):
        h0 = light_dirs[li, 0] - d0
        h1 = light_dirs[li, 1] - d1
        h2 = light_dirs[li, 2] - d2
        hn = max(math.sqrt(h0 * h0 + h1 * h1 + h2 * h2), 1e-300)
        out[li, 0] = h0 / hn
        out[li, 1] = h1 / hn
        out[li, 2] = h2 / hn


def integer_exponent(ns: float) -> int:
    """``ns`` as an int when it is a whole number in ``[1, 4096]`` (then :func:`phong` takes the
    power by repeated squaring, cheaper than ``pow``), else 0."""
    return int(ns) if ns == math.floor(ns) and 1.0 <= ns <= 4096.0 else 0


@njit(cache=True, inline="always")
def power(base, exponent, int_exponent):
    """``base ** exponent``; by repeated squaring when ``int_exponent`` > 0 (it must then equal
    ``exponent``), else ``pow``."""
    if int_exponent > 0:
        pw = as_float_like(1.0, base)
        bs = base
        e = int_exponent
        while e:
            if e & 1:
                pw *= bs
            bs *= bs
            e >>= 1
        return pw
    return base ** exponent


@njit(cache=True, inline="always")
def phong(sr, sg, sb, gx, gy, gz, g2_min, vx, vy, vz, ambient, kd, ks, ns, int_ns,
          light_dirs, half_vecs, light_cols):
    """Eq. 9 of the colour ``(sr, sg, sb)`` with the gradient ``(gx, gy, gz)`` (any length).

    ``ambient`` is ``ka * Ia``; ``g2_min`` the squared gradient length at or below which only
    the ambient term applies; ``(vx, vy, vz)`` the view vector (towards the eye: it decides
    which side is lit); ``light_dirs``, ``half_vecs`` (:func:`half_vectors`) and
    ``light_cols`` (colour times intensity) are ``(L, 3)``; ``int_ns`` is
    :func:`integer_exponent` of ``ns``. Returns the shaded ``(r, g, b)``.
    """
    f0 = np.float32(0.0)
    f1 = np.float32(1.0)
    g2 = gx * gx + gy * gy + gz * gz
    if g2 <= g2_min:
        return sr * ambient, sg * ambient, sb * ambient
    inv = f1 / as_float_like(math.sqrt(g2), g2)
    nxn = gx * inv
    nyn = gy * inv
    nzn = gz * inv
    if nxn * vx + nyn * vy + nzn * vz < f0:
        nxn = -nxn
        nyn = -nyn
        nzn = -nzn
    dr = ambient
    dg = ambient
    db = ambient
    pr = as_float_like(0.0, sr)
    pg = pr
    pb = pr
    for li in range(light_dirs.shape[0]):
        ndl = nxn * light_dirs[li, 0] + nyn * light_dirs[li, 1] + nzn * light_dirs[li, 2]
        if ndl > f0:
            dr += kd * ndl * light_cols[li, 0]
            dg += kd * ndl * light_cols[li, 1]
            db += kd * ndl * light_cols[li, 2]
        ndh = nxn * half_vecs[li, 0] + nyn * half_vecs[li, 1] + nzn * half_vecs[li, 2]
        if ndh > f0 and ks > f0:
            s = ks * power(ndh, ns, int_ns)
            pr += s * light_cols[li, 0]
            pg += s * light_cols[li, 1]
            pb += s * light_cols[li, 2]
    return sr * dr + pr, sg * dg + pg, sb * db + pb
