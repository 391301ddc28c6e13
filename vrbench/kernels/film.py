"""The film: how one sample per pixel centre becomes pixel values (reconstruction filters).

A ray through a pixel centre is a *point sample* of the image. The film's reconstruction
filter (Pharr, Jakob and Humphreys, *Physically Based Rendering*, 4th ed., section 8.8) makes
each pixel the weighted mean of the samples within the filter's radius,
``I(p) = sum_i w(x_i - p) L(x_i) / sum_i w(x_i - p)``. With one sample per pixel centre that is a
discrete convolution, renormalised at the image border where samples are missing (as pbrt's
film divides by the weights of the samples it actually received).

Filters are separable and given by their 1D weights at the integer offsets ``-R .. R``
(*taps*): :func:`gaussian_taps` is pbrt-v4's default Gaussian, :func:`box_taps` the box.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


def gaussian_taps(sigma: float, radius: float) -> np.ndarray:
    """The 1D weights of pbrt's Gaussian filter at the integer offsets ``-R .. R``.

    ``R = ceil(radius) - 1`` when ``radius`` is an integer, else ``floor(radius)``: the
    offsets strictly inside the radius (the weight at the radius itself is zero). Not
    normalised (the film divides by the sum of the weights it used).
    """
    if sigma <= 0 or radius <= 0:
        raise ValueError(f"Gaussian filter needs sigma > 0 and radius > 0, got sigma={sigma}, "
                         f"radius={radius}")
    reach = math.ceil(radius) - 1
    offsets = np.arange(-reach, reach + 1, dtype=np.float64)
    g = np.exp(-offsets ** 2 / (2.0 * sigma ** 2)) - math.exp(-radius ** 2 / (2.0 * sigma ** 2))
    return np.maximum(g, 0.0)


def box_taps(radius: float) -> np.ndarray:
    """The 1D weights of a box filter of ``radius`` pixels at the integer offsets strictly
    inside it (all 1; radius 0.5 or less: the point sample itself)."""
    if radius <= 0:
        raise ValueError(f"box filter needs radius > 0, got radius={radius}")
    reach = math.ceil(radius) - 1
    return np.ones(2 * reach + 1, dtype=np.float64)


@njit(cache=True)
def filter_line(src, dst, taps, n, stride):
    """Filter one line of ``n`` pixels of ``stride`` interleaved channels (flat arrays ``src``
    into ``dst``) with the odd-length 1D ``taps``, renormalised at the line's ends."""
    reach = taps.shape[0] // 2
    total = 0.0
    for k in range(taps.shape[0]):
        total += taps[k]
    inv = 1.0 / total
    lo = min(reach, n) * stride
    hi = max(n - reach, 0) * stride
    if reach == 1:  # the common 3-tap case, written out so that it vectorises
        w0 = np.float32(taps[0] * inv)
        w1 = np.float32(taps[1] * inv)
        w2 = np.float32(taps[2] * inv)
        for j in range(lo, hi):
            dst[j] = w0 * src[j - stride] + w1 * src[j] + w2 * src[j + stride]
    else:
        for j in range(lo, hi):
            acc = 0.0
            for k in range(taps.shape[0]):
                acc += taps[k] * src[j + (k - reach) * stride]
            dst[j] = acc * inv
    for c in range(n):  # the border pixels: renormalise over the samples inside the image
        if reach <= c < n - reach:
            continue
        wsum = 0.0
        for k in range(-reach, reach + 1):
            if 0 <= c + k < n:
                wsum += taps[k + reach]
        for ch in range(stride):
            acc = 0.0
            for k in range(-reach, reach + 1):
                if 0 <= c + k < n:
                    acc += taps[k + reach] * src[(c + k) * stride + ch]
            dst[c * stride + ch] = acc / wsum


@njit(cache=True, parallel=True)
def filter_image(image, taps):
    """Separable filter of a C-contiguous float32 ``(H, W, C)`` image with the 1D ``taps``.

    ``taps`` has odd length (offsets ``-R .. R``). Each output pixel is the weighted mean of
    the samples inside the image: the weights of missing (off-image) samples are left out of
    the normalisation, so a constant image stays constant up to the border. Returns a new
    float32 array.
    """
    h, w, nc = image.shape
    m = w * nc
    flat = image.reshape(h, m)
    rows = np.empty((h, m), dtype=np.float32)
    for r in prange(h):  # horizontal pass, along each row
        filter_line(flat[r], rows[r], taps, w, nc)
    out = np.empty((h, m), dtype=np.float32)
    for r in prange(h):  # vertical pass: whole rows at a time, contiguous
        _filter_column_row(rows, out, taps, np.int64(r))
    return out.reshape(h, w, nc)


@njit(cache=True, error_model="numpy")
def _filter_column_row(rows, out, taps, r):
    """Row ``r`` of :func:`filter_image`'s vertical pass over the horizontally filtered
    ``rows`` (H, M) into ``out``."""
    h, m = rows.shape
    reach = taps.shape[0] // 2
    wsum = 0.0
    for k in range(-reach, reach + 1):
        if 0 <= r + k < h:
            wsum += taps[k + reach]
    dst = out[r]
    for j in range(m):
        dst[j] = 0.0
    for k in range(-reach, reach + 1):
        if 0 <= r + k < h:
            wk = np.float32(taps[k + reach] / wsum)
            src = rows[r + k]
            for j in range(m):
                dst[j] += wk * src[j]
