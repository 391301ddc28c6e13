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
from numba import njit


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
        # slices indexed by the loop counter alone: no negative-index wrap-around to test,
        # so the loop vectorises
        left = src[lo - stride:hi - stride]
        mid = src[lo:hi]
        right = src[lo + stride:hi + stride]
        out = dst[lo:hi]
        for j in range(hi - lo):
            out[j] = w0 * left[j] + w1 * mid[j] + w2 * right[j]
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


@njit(cache=True, error_model="numpy")
def filter_image(image, taps):
    """Separable filter of a C-contiguous float32 ``(H, W, C)`` image with the 1D ``taps``.

    ``taps`` has odd length (offsets ``-R .. R``). Each output pixel is the weighted mean of
    the samples inside the image: the weights of missing (off-image) samples are left out of
    the normalisation, so a constant image stays constant up to the border. Returns a new
    float32 array.

    One thread, row by row: each row is filtered horizontally once (:func:`filter_line`) into
    a ring of ``2 R + 1`` rows that stays in the cache, and each output row combines the
    ring's rows (:func:`_filter_column_row`). A film is a few hundred kilobytes, less work
    than waking a thread pool costs on a busy machine.
    """
    h, w, nc = image.shape
    m = w * nc
    reach = taps.shape[0] // 2
    nring = 2 * reach + 1
    flat = image.reshape(h, m)
    ring = np.empty((nring, m), dtype=np.float32)
    out = np.empty((h, m), dtype=np.float32)
    for r in range(min(reach, h)):  # the first rows the first output row needs
        filter_line(flat[r], ring[r % nring], taps, w, nc)
    for r in range(h):
        if r + reach < h:  # the one new row output row r needs
            filter_line(flat[r + reach], ring[(r + reach) % nring], taps, w, nc)
        _filter_column_row(ring, out[r], taps, r, h)
    return out.reshape(h, w, nc)


@njit(cache=True, error_model="numpy")
def _filter_column_row(ring, dst, taps, r, h):
    """Output row ``r`` (of ``h``) of :func:`filter_image`'s vertical pass into ``dst``:
    ``sum_k w_k row[r + k]`` over the horizontally filtered rows inside the image (row ``i``
    is ``ring[i % len(ring)]``), the weights renormalised over them, summed in the order of
    ``k``."""
    m = dst.shape[0]
    nring = ring.shape[0]
    reach = taps.shape[0] // 2
    wsum = 0.0
    for k in range(-reach, reach + 1):
        if 0 <= r + k < h:
            wsum += taps[k + reach]
    if reach == 1 and 0 < r < h - 1:  # the common 3-tap interior row, written out to vectorise
        w0 = np.float32(taps[0] / wsum)
        w1 = np.float32(taps[1] / wsum)
        w2 = np.float32(taps[2] / wsum)
        a = ring[(r - 1) % nring]
        b = ring[r % nring]
        c = ring[(r + 1) % nring]
        for j in range(m):
            dst[j] = (w0 * a[j] + w1 * b[j]) + w2 * c[j]
        return
    for j in range(m):
        dst[j] = 0.0
    for k in range(-reach, reach + 1):
        if 0 <= r + k < h:
            wk = np.float32(taps[k + reach] / wsum)
            src = ring[(r + k) % nring]
            for j in range(m):
                dst[j] += wk * src[j]
