"""Per-view depth bounds: the range of ray parameters in which a pixel's ray can meet
occupied space, from boxes that bound it (:func:`vrbench.kernels.occupancy.border_brick_boxes`).

Each box is projected exactly onto the image (:func:`vrbench.kernels.geometry.project_box`)
and padded; a pixel's bounds are the union of the ray-parameter ranges of the boxes whose
rectangle covers it, ``(inf, -inf)`` where none does. Boxes are bucketed by *bands* of image
rows so that each band (a natural parallel work item) scatters only the boxes meeting it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from vrbench.kernels.geometry import pixel_rect, project_box


@njit(cache=True, parallel=True)
def project_boxes(boxes, spacing, offset, cam, half, persp, width, height, margin, band,
                  pad, pad2):
    """Project the index-space ``boxes`` ``(M, 6)`` (``x0, y0, z0, x1, y1, z1``) for one view
    and bucket them by band of ``band`` image rows.

    Rectangles are padded by ``pad`` pixels (1e-3 for pixel-centre rays; 0.5 + 1e-3 covers
    every ray through a pixel's footprint), ray-parameter ranges by ``margin``. ``cam``,
    ``half``, ``persp`` as in :mod:`vrbench.kernels.geometry`; ``spacing`` and ``offset`` map
    index to world coordinates ``p = (i - offset) * spacing``.

    Returns ``rect`` int64 ``(M, 4)`` (``c0, c1, r0, r1`` inclusive), ``rect2`` the same
    with padding ``max(pad, pad2)``, ``trange`` float64 ``(M, 2)`` and the boxes meeting each
    band in ``rect2`` (a superset of those in ``rect``) as ``members[start[q]: start[q + 1]]``.
    """
    m = boxes.shape[0]
    rect = np.empty((m, 4), dtype=np.int64)
    rect2 = np.empty((m, 4), dtype=np.int64)
    trange = np.empty((m, 2), dtype=np.float64)
    for b in prange(m):  # the parallel loop only calls: cheap to compile
        _project_one(boxes, np.int64(b), spacing, offset, cam, half, persp, width, height,
                     margin, pad, pad2, rect, rect2, trange)
    start, members = _bucket_by_band(rect2, band, height)
    return rect, rect2, trange, start, members


@njit(cache=True, error_model="numpy")
def _project_one(boxes, b, spacing, offset, cam, half, persp, width, height, margin, pad, pad2,
                 rect, rect2, trange):
    """Row ``b`` of :func:`project_boxes`' ``rect``, ``rect2`` and ``trange``."""
    cf0, cf1, rf0, rf1, t0, t1 = project_box(boxes[b, 0:3], boxes[b, 3:6], spacing, offset,
                                             cam, half, persp, width, height, margin)
    rect[b, 0], rect[b, 1], rect[b, 2], rect[b, 3] = pixel_rect(cf0, cf1, rf0, rf1, pad,
                                                                width, height)
    if pad2 > pad:
        rect2[b, 0], rect2[b, 1], rect2[b, 2], rect2[b, 3] = pixel_rect(
            cf0, cf1, rf0, rf1, pad2, width, height)
    else:
        rect2[b, 0], rect2[b, 1], rect2[b, 2], rect2[b, 3] = (rect[b, 0], rect[b, 1],
                                                              rect[b, 2], rect[b, 3])
    trange[b, 0] = t0
    trange[b, 1] = t1


@njit(cache=True)
def _bucket_by_band(rect, band, height):
    """``(start, members)``: the rows of ``rect`` meeting each band of ``band`` image rows
    are ``members[start[q]: start[q + 1]]``."""
    m = rect.shape[0]
    nband = (height + band - 1) // band
    start = np.zeros(nband + 1, dtype=np.int64)
    for b in range(m):
        if rect[b, 0] <= rect[b, 1] and rect[b, 2] <= rect[b, 3]:
            for q in range(rect[b, 2] // band, rect[b, 3] // band + 1):
                start[q + 1] += 1
    for q in range(nband):
        start[q + 1] += start[q]
    fill = start[:-1].copy()
    members = np.empty(start[nband], dtype=np.int64)
    for b in range(m):
        if rect[b, 0] <= rect[b, 1] and rect[b, 2] <= rect[b, 3]:
            for q in range(rect[b, 2] // band, rect[b, 3] // band + 1):
                members[fill[q]] = b
                fill[q] += 1
    return start, members


@njit(cache=True)
def band_depth_bounds(q, band, width, rect, trange, start, members, tmin, tmax):
    """Per-pixel ray-parameter bounds of the rows ``q * band ..`` (band ``q``) into ``tmin``,
    ``tmax`` ``(band, width)``: the union of the ranges of the boxes whose ``rect`` covers the
    pixel (:func:`project_boxes`); ``tmin = inf, tmax = -inf`` where none does."""
    for r in range(band):
        for c in range(width):
            tmin[r, c] = math.inf
            tmax[r, c] = -math.inf
    ra = q * band
    rb = ra + band - 1
    for i in range(start[q], start[q + 1]):
        b = members[i]
        t0 = trange[b, 0]
        t1 = trange[b, 1]
        for r in range(max(rect[b, 2], ra), min(rect[b, 3], rb) + 1):
            lo = tmin[r - ra]
            hi = tmax[r - ra]
            for c in range(rect[b, 0], rect[b, 1] + 1):  # branch-free: vectorises
                lo[c] = min(lo[c], t0)
                hi[c] = max(hi[c], t1)


@njit(cache=True)
def pixel_depth_bounds(q, band, flags, rect, trange, start, members, tmin, tmax):
    """:func:`band_depth_bounds` for the pixels of band ``q`` flagged in ``flags`` (H, W)
    only, each tested against the band's boxes: the same minima and maxima, cheaper when few
    pixels are flagged. Unflagged pixels are not written."""
    width = flags.shape[1]
    r_a = q * band
    for row in range(r_a, min(r_a + band, flags.shape[0])):
        for col in range(width):
            if flags[row, col]:
                lo = math.inf
                hi = -math.inf
                for i in range(start[q], start[q + 1]):
                    bb = members[i]
                    if rect[bb, 0] <= col <= rect[bb, 1] and rect[bb, 2] <= row <= rect[bb, 3]:
                        lo = min(lo, trange[bb, 0])
                        hi = max(hi, trange[bb, 1])
                tmin[row - r_a, col] = lo
                tmax[row - r_a, col] = hi


@njit(cache=True)
def view_depth_bounds(boxes, spacing, offset, cam, half, persp, width, height, margin, pad):
    """The whole image's bounds ``(tmin, tmax)``, float64 ``(height, width)`` each, with the
    rectangles padded by ``pad`` pixels (:func:`project_boxes`, :func:`band_depth_bounds`)."""
    rect, _, trange, start, members = project_boxes(boxes, spacing, offset, cam, half, persp,
                                                    width, height, margin, 1, pad, 0.0)
    tmin = np.empty((height, width))
    tmax = np.empty((height, width))
    for q in range(height):
        band_depth_bounds(q, 1, width, rect, trange, start, members, tmin[q:q + 1],
                          tmax[q:q + 1])
    return tmin, tmax
