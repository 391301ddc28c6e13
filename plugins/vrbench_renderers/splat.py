"""``splat``: image-aligned sheet-buffer splatting (Mueller, Möller and Crawfis 1999), the
paper's splatting column, with early splat elimination; and the traditional object-aligned
sheet buffers (Westover 1990, Mueller and Yagel 1996) whose brightness pops.

The method, as implemented (numba, float32, orthographic):

- **Grid.** With ``resample = "isotropic"`` an anisotropic grid whose spacings are integer
  multiples of the smallest is first resampled by linear interpolation to that spacing (the
  same voxel-centre box; the raycaster's trilinear field at those points), so the kernel need
  not be as wide as the coarsest spacing. The voxels' gradients are then by default the
  source grid's central differences interpolated linearly at the resampled voxels
  (``gradient_grid = "source"``, the raycaster's estimator): the resampled grid's own
  differences are constant between two source slices and shade iso-surfaces in bands.
- **Kernel.** Each relevant voxel is a Gaussian ``exp(-d^2 / (2 sigma^2))`` truncated to the
  cylinder around the pixel's ray of radius ``kernel_radius`` and half-length ``kernel_depth`` (by
  default ``kernel_radius``) along the view (so it factors into a function across the image plane
  and one along the view), ``d`` measured in kernel units: the largest voxel spacing (of the grid
  splatted), so the kernels cover an anisotropic grid without gaps. Where the image's pixels are
  larger than a kernel unit (minification) and ``antialias`` is on, the kernel is stretched across
  the image plane by their ratio so every footprint covers at least its pixel spacing (the
  anti-aliasing of Swan et al. 1997, "An anti-aliasing technique for splatting"; ``relevance =
  "exact"`` holds only without the stretch).
- **Footprint table** (prepare, :func:`footprint_table`), its two factors: across the image
  plane, the Gaussian over the squared distance ``r^2`` (``footprint_resolution`` entries);
  image-aligned, along the view, the kernel integrated exactly (``erf``) over a slab of
  ``slab_width`` voxels as a function of the slab's front relative to the kernel centre
  (``footprint_resolution`` entries per kernel radius); object-aligned, the whole chord. A
  footprint slice's weight at a pixel is their product, both looked up linearly.
- **Relevant voxels** (prepare). ``relevance = "kernel"`` (the issue's definition): a voxel is
  dropped when every value within its kernel radius (the ellipsoid of voxels within that
  world distance) lies in a range the transfer function maps to zero opacity (one table entry
  of margin). Such a voxel can produce no opacity itself, but it would still have pulled the
  normalised sheet values (below) next to a surface, which therefore moves slightly.
  ``relevance = "exact"`` uses the box of ``hypot(2 kernel_radius, 2 kernel_radius +
  slab_width)`` kernel units image-aligned (``2 sqrt(3) kernel_radius`` object-aligned)
  instead: every sheet value a dropped voxel could take part in is then a weighted mean of
  values in a transparent range, transparent with or without it, so dropping it never changes
  the image (up to the float rounding of another summation order). The relevant voxels are
  grouped by bricks of ``brick_size``^3 voxels.
- **Per view.** Each brick's box is projected (an affine map: orthographic) to the pixel
  rectangle its footprints can reach and the range of sheets they can start in; the bricks are
  binned into tiles of ``tile_size`` x ``tile_size`` pixels, in the order of their first
  sheet, and the tiles render in parallel, each independently: sheets front to back, a brick
  opened at its first sheet (culled whole when every pixel of its rectangle in the tile is
  opaque), its voxels projected and held in lists by their own first sheet; there each voxel
  is culled against the occlusion map or adds all its footprint slices at once into a ring of
  the sheets ahead. Image-aligned: the slabs of ``slab_width`` voxels perpendicular to the
  view, from the first kernel's front to the last kernel's back; every kernel overlapping a
  slab adds its footprint slice, scaled by the voxel's value (and its central-difference
  gradient for shaded scenes), to the slab's sheet buffers together with the footprint weight
  itself. Object-aligned: one sheet per voxel slice perpendicular to the principal axis (the
  axis most parallel to the view), front to back; each voxel adds its whole footprint to its
  slice's sheet.
- **Sheets** (post-classified). Each sheet pixel's value is the weighted mean
  ``sum(w f) / sum(w)`` (normalised splatting: no ripple from the truncated kernel, no dark
  seams), likewise its gradient. It is classified with the 4096-entry table, its opacity
  corrected for the length of the slab inside the voxel-centre box along the pixel's ray
  (image-aligned; nothing outside the box counts, as for the raycaster) or for the distance
  between slices along the ray (object-aligned: the sheet counts where its plane meets the
  ray inside the box), shaded with eq. 9 (:func:`vrbench.kernels.shading.phong`, two-sided; a
  zero gradient gives ambient only) and composited front to back. Per row of the tile's sheet,
  only the span of columns that footprint rectangles touched is visited; a value outside the
  range of the table's non-zero opacities (with half an entry of margin) is transparent
  without a table lookup (still counted as classified).
- **Early splat elimination** (``early_splat_elimination``). A pixel whose opacity reaches
  ``occlusion_threshold`` is marked in the tile's occlusion map and composited no more; a
  brick, or a voxel, every pixel of whose rectangle is marked when its first sheet comes is
  not splatted. With it off, every footprint is rasterised and every sheet pixel composited,
  and the images differ by at most ``1 - occlusion_threshold`` times the largest shaded colour.

Counters (:mod:`vrbench.counters`): ``voxels_projected`` (relevant voxels transformed),
``voxels_skipped`` (voxels dropped as irrelevant), ``footprints`` (footprint slices
rasterised), ``footprints_culled`` (by the occlusion map), ``slices`` (sheets composited),
``fragments`` (sheet pixels composited with opacity > 0), ``pixels_skipped`` (sheet pixels
passed over as already opaque), ``samples_shaded``; its own: ``splat_relevant_voxels``,
``splat_footprint_pixels`` (pixels written by footprints), ``splat_sheet_pixels_classified``,
``splat_sheet_pieces`` (sheets composited, counted once per tile that composited it),
``splat_voxels_culled_by_blocks`` (voxels of bricks culled whole), ``splat_tile_voxels``
(voxels projected inside the tiles: once per tile their brick's rectangle meets),
``splat_sheet_pixels_visited`` (sheet pixels the compositing passes over: the touched
column spans), ``splat_cull_test_pixels`` (pixels of the footprint rectangles tested against
the occlusion map).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import Field

from vrbench.capabilities import Capabilities, GradientKind, Projection
from vrbench.renderer import Renderer, RendererParams, RendererTraits, RenderOutput


class SplatParams(RendererParams):
    """Parameters of the ``splat`` renderer."""

    kernel_radius: float = Field(2.0, gt=0.5, le=4.0, description="Radius of the Gaussian "
                                 "kernel in kernel units (the largest voxel spacing); 1.58 is "
                                 "the paper's faster option.")
    kernel_depth: float | None = Field(None, gt=0.2, le=4.0, description="Half-length of the "
                                       "kernel's cylinder along the view in kernel units (None: "
                                       "kernel_radius); shorter means fewer slabs per voxel.")
    gaussian_sigma: float = Field(0.45, gt=0.2, le=2.0, description="Standard deviation of "
                                  "the Gaussian kernel in kernel units.")
    footprint_resolution: int = Field(64, ge=4, le=1024, description="Footprint table entries "
                                      "per kernel radius, along the slab offset and along the "
                                      "squared radius.")
    slab_width: float = Field(1.0, gt=0, le=8.0, description="Image-aligned: slab (sheet) "
                              "thickness in voxels (multiples of the smallest spacing).")
    occlusion_threshold: float = Field(0.98, gt=0, le=1, description="Opacity at which a pixel "
                                       "counts as opaque for early splat elimination.")
    early_splat_elimination: bool = Field(True, description="Cull footprints whose pixels are "
                                          "all opaque and skip opaque sheet pixels.")
    sheets: Literal["image-aligned", "object-aligned"] = Field(
        "image-aligned", description="'image-aligned': slabs parallel to the image plane "
        "(Mueller et al. 1999); 'object-aligned': one sheet per voxel slice along the "
        "principal axis (the traditional method, which pops when that axis changes).")
    relevance: Literal["exact", "kernel"] = Field(
        "exact", description="Which voxels are relevant: 'exact' drops a voxel only when every "
        "voxel it can share a sheet pixel with classifies to zero opacity (the image is the "
        "same as with every voxel); 'kernel' already when every voxel within its kernel radius "
        "does (fewer voxels, faster; the dropped voxels no longer dilute the normalised sheets "
        "next to a surface, which moves it slightly).")
    relevant_only: bool = Field(True, description="Keep only the relevant voxels (does not "
                                "change the image); False splats every voxel.")
    gradient: Literal["splatted", "volume"] = Field(
        "splatted", description="Shading normal of a shaded scene: 'splatted', the voxels' "
        "central-difference gradients splatted with their values (three more sheet channels); "
        "'volume', the grid's central-difference gradient, trilinearly interpolated, at the "
        "pixel's ray in the middle of the slab (the raycaster's estimator), computed only for "
        "the sheet pixels that are composited.")
    tile_size: int = Field(32, ge=4, le=1024, description="Pixels per side of the image "
                           "tiles rendered in parallel, each with its own sheets and occlusion "
                           "map.")
    brick_size: int = Field(8, ge=1, le=64, description="Voxels per side of the bricks the "
                            "relevant voxels are grouped in: a brick is projected and tested "
                            "against the occlusion map as a whole before its voxels are.")
    resample: Literal["isotropic", "none"] = Field(
        "isotropic", description="'isotropic': splat a copy of an anisotropic grid resampled "
        "(linear interpolation) to its smallest spacing along every axis whose spacing is an "
        "integer multiple of it, so the kernel need not be as wide as the coarsest spacing; "
        "'none': splat the grid as it is.")
    gradient_grid: Literal["source", "resampled"] = Field(
        "source", description="Gradients of a resampled grid (resample='isotropic' on an "
        "anisotropic grid): 'source', the source grid's central differences trilinearly "
        "interpolated (the raycaster's estimator, smooth across the source slices) at the "
        "resampled voxels (gradient='splatted') or at the sheet pixel's ray "
        "(gradient='volume'); 'resampled', central differences of the resampled grid "
        "(constant between two source slices, so iso-surfaces shade in bands one source "
        "slice apart).")
    antialias: bool = Field(False, description="Stretch the kernel across the image plane when "
                            "pixels are larger than a kernel unit.")

    @property
    def kernel_half_length(self) -> float:
        """The kernel cylinder's half-length along the view in kernel units: ``kernel_depth``,
        or ``kernel_radius`` when that is None."""
        return self.kernel_radius if self.kernel_depth is None else self.kernel_depth


@dataclass
class SplatPrepared:
    """View-independent state of the splatter.

    Attributes
    ----------
    ijk : ndarray
        int32 ``(N, 3)`` x, y, z indices of the relevant voxels (in storage order).
    value : ndarray
        float32 ``(N,)`` their values (a view of ``rec``).
    grad : ndarray
        float32 ``(N, 3)`` their central-difference gradients (world units; a view of ``rec``;
        ``(1, 3)`` zeros where none are splatted).
    across, along : ndarray
        float32 factors of the footprint table (:func:`footprint_table`): over the squared
        radius across the image plane, and over the slab front's offset from the kernel
        centre.
    """

    volume: Any
    scenario: Any
    params: SplatParams
    lut: Any
    ijk: np.ndarray
    value: np.ndarray
    grad: np.ndarray
    across: np.ndarray
    along: np.ndarray
    table_u0: float  # slab-front offset (kernel units) of row 0
    table_du: float  # rows per kernel unit
    kunit: float  # world length of one kernel unit
    n_voxels: int
    gradient_tolerance: float
    brick_start: np.ndarray  # int64: the voxels of brick b are [brick_start[b], brick_start[b+1])
    brick_box: np.ndarray  # int64 (B, 6): i0 i1 j0 j1 k0 k1 of the voxels of brick b
    rec: np.ndarray  # float32 (N, 8): value, gradient x y z (0 unshaded), i j k, 0 per voxel
    source: Any = None  # the grid before resampling (``volume`` itself when not resampled)


def footprint_table(radius: float, sigma: float, slab: float | None, resolution: int,
                    depth: float | None = None):
    """The pre-integrated kernel as its two factors: ``(across, along, u0, du)``.

    The kernel is the Gaussian ``exp(-(q + z^2) / (2 sigma^2))`` truncated to the cylinder ``q <
    radius^2``, ``|z| <= depth`` (``depth`` None: ``radius``) around the pixel's ray (``q``: squared
    distance across the image plane, ``z``: along the view, both in kernel units), so a footprint
    slice is the product of a function of ``q`` and one of the slab. ``across`` (float32,
    ``resolution + 1`` entries) is ``exp(-q / (2 sigma^2))`` at ``q = j * radius^2 / resolution``,
    its last entry (``q = radius^2``) 0; ``along`` (float32) entry ``i`` is the integral of
    ``exp(-z^2 / (2 sigma^2))`` over ``z`` in ``[u, u + slab]`` clipped to ``[-depth, depth]``, ``u
    = u0 + i / du`` (at least ``footprint_resolution`` entries per kernel radius and a whole number
    ``slab * du`` of them per slab; the entries run one slab past the kernel's back, where they are
    0); ``slab=None`` (object-aligned): two equal entries, the whole chord. Both are looked up with
    linear interpolation.
    """
    from scipy.special import erf

    depth = radius if depth is None else depth
    ncol = resolution + 1
    q = np.linspace(0.0, radius * radius, ncol)
    across = np.exp(-q / (2 * sigma * sigma))
    across[-1] = 0.0
    if slab is None:
        u0, du = -depth, 1.0
        lo = np.full(2, -depth)
        hi = -lo
    else:
        # a whole number of rows per slab, so that a kernel's consecutive slices sit the same
        # fraction of a row apart (one interpolation weight for all of a voxel's slices), and
        # one slab of zero rows past the kernel's back
        per_slab = max(int(math.ceil(resolution * slab / radius)), 1)
        du = per_slab / slab
        span = 2.0 * depth + slab
        nrow = int(math.ceil(span * du)) + 2 + per_slab
        u0 = -depth - slab
        u = u0 + np.arange(nrow) / du
        lo = np.maximum(u, -depth)
        hi = np.minimum(u + slab, depth)
    s2 = sigma * math.sqrt(2.0)
    along = np.where(hi > lo, erf(hi / s2) - erf(np.minimum(lo, hi) / s2), 0.0) \
        * sigma * math.sqrt(math.pi / 2.0)
    return (np.ascontiguousarray(across, dtype=np.float32),
            np.ascontiguousarray(along, dtype=np.float32), float(u0), float(du))


def projection_affine(spacing, offset, camera, half, width, height) -> np.ndarray:
    """float64 ``(3, 4)``: the column, row and depth of the voxel ``(i, j, k)`` are
    ``A[:, 0] + i A[:, 1] + j A[:, 2] + k A[:, 3]`` (orthographic: an affine map; the same
    numbers as :func:`vrbench.kernels.geometry.project_point`)."""
    short = float(min(width, height))
    rows = []
    for axis in (camera.right, camera.up, camera.forward):
        base = float(((-np.asarray(offset) * spacing) - camera.eye) @ axis)
        steps = [float(spacing[a] * axis[a]) for a in range(3)]
        rows.append([base] + steps)
    a = np.array(rows, dtype=np.float64)
    col = a[0] / half * short * 0.5
    col[0] += width * 0.5 - 0.5
    row = -a[1] / half * short * 0.5
    row[0] += height * 0.5 - 0.5
    return np.ascontiguousarray(np.stack([col, row, a[2]]), dtype=np.float64)


def brick_extents(brick_box, affine, object_aligned, axis, ascending, naxis, nkeys, radius_px,
                  depth_w, z_start, dz, width, height):
    """Per brick (``brick_box``: int ``(B, 6)`` index bounds ``i0 i1 j0 j1 k0 k1`` of its
    voxels), a key range that holds every key of its voxels (one key of margin) and the pixel
    rectangle ``[c0, c1, r0, r1]`` (clipped to the image) its footprints can reach, from its
    box's extremes under the projection ``affine``; ``bkey0 = -1`` where the rectangle misses
    the image (:func:`vrbench_renderers._splat_kernels.brick_extents`); ``radius_px`` is the
    kernel's radius across the image in pixels, ``depth_w`` its half-length along the view in
    world units."""
    from vrbench_renderers import _splat_kernels as sk

    nb = brick_box.shape[0]
    bkey0 = np.empty(nb, dtype=np.int64)
    bkey1 = np.empty(nb, dtype=np.int64)
    brect = np.empty((nb, 4), dtype=np.int64)
    sk.brick_extents(np.ascontiguousarray(brick_box, dtype=np.int64), affine,
                     bool(object_aligned), int(axis), bool(ascending), int(naxis), int(nkeys),
                     float(radius_px), float(depth_w), float(z_start), float(dz), int(width),
                     int(height), bkey0, bkey1, brect)
    return bkey0, bkey1, brect


def isotropic_volume(volume):
    """``volume`` resampled by linear interpolation along each axis whose spacing is an integer
    multiple ``f > 1`` of the smallest (``(n - 1) f + 1`` grid points, spacing / ``f``: the same
    voxel-centre box); ``volume`` itself when no axis is."""
    import dataclasses

    data = np.asarray(volume.data, dtype=np.float32)
    smallest = min(volume.spacing)
    spacing = list(volume.spacing)
    changed = False
    for a, s in enumerate(volume.spacing):  # x y z; array axis 2 - a
        f = int(round(s / smallest))
        if f < 2 or abs(f * smallest - s) > 1e-6 * s:
            continue
        ax = 2 - a
        n = data.shape[ax]
        lo = np.take(data, np.arange(n - 1), axis=ax)
        hi = np.take(data, np.arange(1, n), axis=ax)
        parts = []
        for m in range(f):
            t = np.float32(m / f)
            parts.append(lo + t * (hi - lo))
        inter = np.stack(parts, axis=ax + 1)  # (.., n-1, f, ..)
        shape = list(data.shape)
        shape[ax] = (n - 1) * f
        inter = inter.reshape(shape)
        last = np.take(data, [n - 1], axis=ax)
        data = np.ascontiguousarray(np.concatenate([inter, last], axis=ax))
        spacing[a] = s / f
        changed = True
    if not changed:
        return volume
    return dataclasses.replace(volume, data=data, spacing=tuple(spacing))


def neighbourhood(reach: float, spacing, *, ball: bool) -> np.ndarray:
    """The voxel offsets (bool, z y x) within the world distance ``reach`` of a voxel: the
    ellipsoid of them (``ball``) or the box around it."""
    half = [int(math.floor(reach / s + 1e-9)) for s in spacing[::-1]]
    if not ball:
        return np.ones([2 * h + 1 for h in half], dtype=bool)
    dz, dy, dx = np.meshgrid(*[np.arange(-h, h + 1) * s for h, s in zip(half, spacing[::-1],
                                                                           strict=True)],
                             indexing="ij")
    return dx * dx + dy * dy + dz * dz <= reach * reach * (1 + 1e-9)


def slab_layout(volume, camera, depth_w: float, dz: float) -> tuple[float, int]:
    """Image-aligned slabs of one view: the front depth of the first and how many, covering
    the voxel-centre box widened by the kernel's half-length along the view ``depth_w`` (world
    units)."""
    from vrbench.camera import world_to_index_transform

    nx, ny, nz = volume.dims
    _, offset = world_to_index_transform(volume.shape, volume.spacing)
    corners = np.array([[i, j, k] for i in (0, nx - 1) for j in (0, ny - 1)
                        for k in (0, nz - 1)], dtype=np.float64)
    depth = ((corners - offset) * np.asarray(volume.spacing, np.float64) - camera.eye) \
        @ camera.forward
    z_start = float(depth.min()) - depth_w
    return z_start, int((float(depth.max()) + depth_w - z_start) / dz) + 1


class SplatRenderer(Renderer):
    """Image-aligned sheet-buffer splatting with early splat elimination (numba, float32)."""

    name = "splat"
    summary = ("Image-aligned sheet-buffer splatting, post-classified, Gaussian kernel, early "
               "splat elimination (numba, float32); object-aligned sheets as an option")
    traits = RendererTraits(algorithm="splatting", classification="post", opacity_weighted=True,
                            kernel="gaussian r=2", acceleration="relevant voxel list + early "
                            "splat elimination (occlusion map)", precision="float32")
    capabilities = Capabilities(projections={Projection.ORTHOGRAPHIC},
                                gradients={GradientKind.CENTRAL_DIFFERENCE},
                                sampling={"name": "slab_width"})
    Params = SplatParams

    def prepare(self, volume, scenario, params) -> SplatPrepared:
        """Build the lookup table, the relevant-voxel list (with gradients for a shaded scene)
        and the footprint table."""
        from scipy import ndimage

        from vrbench.classification import build_lookup_table
        from vrbench.kernels import transfer
        from vrbench_renderers import _splat_kernels as sk

        if min(volume.shape) < 2:
            raise ValueError(f"splat needs at least 2 voxels along every axis, got "
                             f"{volume.shape} (z, y, x)")
        lut = build_lookup_table(scenario.classification, volume)
        source = volume
        if params.resample == "isotropic":
            volume = isotropic_volume(volume)
        data = volume.data
        kunit = float(max(volume.spacing))
        slab_k = params.slab_width * volume.voxel / kunit
        depth_k = params.kernel_half_length
        if params.relevance == "kernel":
            reach = params.kernel_radius
        elif params.sheets == "image-aligned":
            # two kernels (cylinders of radius r and half-length d along the view) that meet
            # on one sheet pixel are at most 2r apart across the view and 2d + slab along it
            reach = math.hypot(2.0 * params.kernel_radius, 2.0 * depth_k + slab_k)
        else:
            reach = 2.0 * math.sqrt(3.0) * max(params.kernel_radius, depth_k)
        # a box of voxels around each voxel covering the ball of radius `reach`, z y x order
        footprint = neighbourhood(reach * kunit, volume.spacing,
                                  ball=params.relevance == "kernel")
        vmin = ndimage.minimum_filter(data, footprint=footprint, mode="nearest")
        vmax = ndimage.maximum_filter(data, footprint=footprint, mode="nearest")
        alpha = np.ascontiguousarray(lut.rgba[:, 3])
        prefix = transfer.nonzero_prefix(alpha)
        empty = np.empty(data.size, dtype=np.uint8)
        sk.transparent_neighbourhoods(vmin.ravel(), vmax.ravel(), prefix, float(lut.lo),
                                      float(lut.scale), empty)
        del vmin, vmax
        if not params.relevant_only:
            empty[:] = 0
        kz, jy, ix = np.nonzero(empty.reshape(data.shape) == 0)
        # voxels grouped by brick of brick_size^3 (storage order inside a brick)
        bs = params.brick_size
        nbx = (data.shape[2] + bs - 1) // bs
        nby = (data.shape[1] + bs - 1) // bs
        bid = ((kz // bs).astype(np.int64) * nby + jy // bs) * nbx + ix // bs
        order = np.argsort(bid, kind="stable")
        kz, jy, ix, bid = kz[order], jy[order], ix[order], bid[order]
        firsts = np.flatnonzero(np.diff(bid)) + 1 if bid.size else np.zeros(0, np.int64)
        brick_start = np.concatenate([[0], firsts, [bid.size]]) if bid.size \
            else np.zeros(1, np.int64)
        brick_start = np.ascontiguousarray(brick_start, dtype=np.int64)
        brick_box = np.zeros((brick_start.shape[0] - 1, 6), dtype=np.int64)
        for a, idx in enumerate((ix, jy, kz)):
            if idx.size:
                brick_box[:, 2 * a] = np.minimum.reduceat(idx, brick_start[:-1])
                brick_box[:, 2 * a + 1] = np.maximum.reduceat(idx, brick_start[:-1])
        ijk = np.ascontiguousarray(np.stack([ix, jy, kz], axis=1), dtype=np.int32)
        value = np.ascontiguousarray(data[kz, jy, ix], dtype=np.float32)
        if scenario.shaded and params.gradient == "splatted":
            grad = np.empty((ijk.shape[0], 3), dtype=np.float32)
            if params.gradient_grid == "source" and source is not volume:
                # the raycaster's estimator on the grid as given: central differences of the
                # source grid, trilinearly interpolated at the resampled voxels
                step = np.array([v / s for v, s in zip(volume.spacing, source.spacing,
                                                       strict=True)], dtype=np.float64)
                sk.field_gradients(np.ascontiguousarray(source.data, dtype=np.float32), ijk,
                                   step, *(float(h) for h in source.spacing), grad)
            else:
                hx, hy, hz = (np.float32(h) for h in volume.spacing)
                sk.grid_gradients(np.ascontiguousarray(data, dtype=np.float32), ijk, hx, hy,
                                  hz, grad)
        else:
            grad = None
        # one 32-byte record per voxel (value, gradient, position): the position read when its
        # brick is projected brings the value and gradient into the cache for its splat
        rec = np.zeros((ijk.shape[0], 8), dtype=np.float32)
        rec[:, 0] = value
        rec[:, 4:7] = ijk
        if grad is not None:
            rec[:, 1:4] = grad
            grad = rec[:, 1:4]
        else:
            grad = np.zeros((1, 3), dtype=np.float32)
        value = rec[:, 0]
        across, along, u0, du = footprint_table(
            params.kernel_radius, params.gaussian_sigma,
            slab_k if params.sheets == "image-aligned" else None, params.footprint_resolution,
            depth_k)
        span = max(abs(volume.value_range[1] - volume.value_range[0]),
                   float(np.abs(data).max()), 1e-30)
        gtol = 1e-12 * span / volume.voxel
        return SplatPrepared(volume, scenario, params, lut, ijk, value, grad, across, along,
                             u0, du, kunit, int(data.size), gtol, brick_start, brick_box,
                             rec, source)

    def render(self, prepared: SplatPrepared, camera, width, height) -> RenderOutput:
        """Render one view; returns the image and the work counters."""
        from numba import parallel_chunksize

        from vrbench.camera import Camera, world_to_index_transform
        from vrbench.classification import shading_arrays
        from vrbench.kernels import shading
        from vrbench_renderers import _splat_kernels as sk

        if camera.projection != "orthographic":
            raise ValueError("splat renders orthographic views only (capabilities say so)")
        vol, sc, prm = prepared.volume, prepared.scenario, prepared.params
        nx, ny, nz = vol.dims
        spacing = np.asarray(vol.spacing, dtype=np.float64)
        scale, offset = world_to_index_transform(vol.shape, vol.spacing)
        scale = np.ascontiguousarray(scale, dtype=np.float64)
        offset = np.ascontiguousarray(offset, dtype=np.float64)
        cam = np.concatenate([camera.eye, camera.right, camera.up,
                              camera.forward]).astype(np.float64)
        half = float(camera.half_extent)
        short = min(width, height)
        pixel = 2.0 * half / short  # world size of a pixel
        kunit = prepared.kunit
        stretch = max(1.0, pixel / kunit) if prm.antialias else 1.0
        radius_w = prm.kernel_radius * kunit
        # the kernel's half-length along the view (world units)
        depth_w = prm.kernel_half_length * kunit
        radius_px = radius_w * stretch / pixel
        # table column of a squared pixel distance: (r_px * pixel / (kunit * stretch))^2 ...
        ncol = prepared.across.shape[0]
        qscale = np.float32((pixel / (kunit * stretch)) ** 2 / prm.kernel_radius ** 2
                            * (ncol - 1))

        n = prepared.ijk.shape[0]
        # rows of the along table per slab (a whole number, see footprint_table)
        per_slab = 0 if prm.sheets == "object-aligned" else \
            int(round(prm.slab_width * vol.voxel / kunit * prepared.table_du))
        affine = projection_affine(spacing, offset, camera, half, width, height)
        ucols, vrows = Camera.ndc_axes(width, height)
        tin = np.empty((height, width), dtype=np.float64)
        tout = np.empty((height, width), dtype=np.float64)
        sk.box_depths(ucols, vrows, cam, half, scale, offset, nx, ny, nz, tin, tout)

        object_aligned = prm.sheets == "object-aligned"
        fwd = np.asarray(camera.forward, dtype=np.float64)
        if object_aligned:
            # principal axis: the largest |forward| in index space; sheets front to back
            d_index = fwd * scale
            axis = int(np.argmax(np.abs(d_index)))
            na = (nx, ny, nz)[axis]
            ascending = d_index[axis] > 0
            nkeys = na
            dz = 1.0 / abs(d_index[axis])  # world distance between slices along the ray
            z_start = 0.0
            span = 1
            o = ((camera.eye[None, None, :] + half * (ucols[None, :, None] * camera.right
                                                     + vrows[:, None, None] * camera.up))
                 * scale + offset)
            plane_o = np.ascontiguousarray(o[:, :, axis], dtype=np.float64)
            plane_inv_d = 1.0 / d_index[axis]
            plane_s0 = 0.0 if ascending else float(na - 1)
            plane_ds = 1.0 if ascending else -1.0
        else:
            dz = prm.slab_width * vol.voxel
            # slabs from the voxel-centre box's front minus a kernel radius (the layout does
            # not depend on which voxels are relevant)
            z_start, nkeys = slab_layout(vol, camera, depth_w, dz)
            span = int(math.floor(2.0 * depth_w / dz)) + 2
            plane_o = np.zeros((1, 1), dtype=np.float64)
            plane_inv_d = plane_s0 = plane_ds = 0.0
        if not object_aligned:
            axis, ascending, na = 0, True, 0
        bkey0, bkey1, brect = brick_extents(prepared.brick_box, affine, object_aligned, axis,
                                            ascending, na, nkeys, float(radius_px),
                                            float(depth_w), float(z_start), float(dz), width,
                                            height)
        live = bkey0 >= 0
        ext = int((bkey1[live] - bkey0[live]).max()) if live.any() else 0
        pending_ring = 1 << int(ext).bit_length()  # > the largest key extent of a brick
        sheet_ring = 1 << int(max(span - 1, 0)).bit_length()  # >= span
        order = np.argsort(bkey0, kind="stable")
        tile = prm.tile_size
        tiles_x = (width + tile - 1) // tile
        tiles_y = (height + tile - 1) // tile
        tile_start, tile_bricks = sk.bin_bricks(order, bkey0, brect, tile, tiles_x, tiles_y)

        sh = shading_arrays(sc, camera)
        if sh.shaded:
            ldirs64 = np.ascontiguousarray(sh.light_dirs, dtype=np.float64)
            ldirs = ldirs64.astype(np.float32)
            lcols = sh.light_colors.astype(np.float32)
            hv64 = np.empty_like(ldirs64)
            shading.half_vectors(ldirs64, float(fwd[0]), float(fwd[1]), float(fwd[2]), hv64)
            hvecs = hv64.astype(np.float32)
        else:
            ldirs = lcols = hvecs = np.zeros((0, 3), dtype=np.float32)
        lighting = np.array([1.0 if sh.shaded else 0.0, sh.ka * sh.ambient, sh.kd, sh.ks, sh.ns,
                             prepared.gradient_tolerance ** 2,
                             shading.integer_exponent(float(sh.ns))], dtype=np.float64)
        view = -fwd
        image = np.zeros((height, width, 4), dtype=np.float32)
        volume_gradient = bool(sh.shaded and prm.gradient == "volume")
        if volume_gradient:
            gvol = vol
            gscale, goffset = scale, offset
            if prm.gradient_grid == "source" and prepared.source is not None:
                gvol = prepared.source
                gscale, goffset = world_to_index_transform(gvol.shape, gvol.spacing)
            field = gvol.data
            porig = np.ascontiguousarray(
                (camera.eye[None, None, :] + half * (ucols[None, :, None] * camera.right
                                                     + vrows[:, None, None] * camera.up))
                * gscale + goffset, dtype=np.float64)
            pdir = np.concatenate([fwd * gscale, np.asarray(gvol.spacing, np.float64)]
                                  ).astype(np.float64)
        else:
            field = np.zeros((2, 2, 2), dtype=np.float32)
            porig = np.zeros((1, 1, 3), dtype=np.float64)
            pdir = np.zeros(6, dtype=np.float64)
        # the values of non-zero opacity lie strictly inside (vlo, vhi): the table is linear
        # between entries, so half an entry of margin beyond the first and last non-zero ones
        # (lookups clamp to the first and last entries: no bound on that side where they are
        # non-zero)
        lut = prepared.lut
        nz = np.flatnonzero(lut.rgba[:, 3] > 0)
        vlo, vhi = np.float32(-np.inf), np.float32(np.inf)
        if nz.size == 0:
            vlo = vhi = np.float32(0.0)
        elif lut.scale > 0:
            if nz[0] > 0:
                vlo = np.float32(lut.lo + (nz[0] - 1.5) / lut.scale)
            if nz[-1] < lut.rgba.shape[0] - 1:
                vhi = np.float32(lut.lo + (nz[-1] + 1.5) / lut.scale)
        counters = np.zeros((tiles_x * tiles_y, sk.N_COUNTERS), dtype=np.int64)
        sheet_used = np.zeros((tiles_x * tiles_y, nkeys), dtype=np.uint8)
        with parallel_chunksize(1):
            sk.render_tiles(tile, tiles_x, tiles_y, width, height, nkeys, span, sheet_ring,
                            pending_ring, tile_start, tile_bricks, prepared.brick_start, bkey0,
                            brect, prepared.ijk, affine, int(axis), bool(ascending), int(na),
                            prepared.rec, prepared.across, prepared.along,
                            qscale, float(radius_px), float(depth_w),
                            float(z_start), float(dz), prepared.table_u0 * kunit,
                            prepared.table_du / kunit, per_slab, object_aligned, plane_o,
                            float(plane_inv_d), float(plane_s0), float(plane_ds), tin, tout,
                            prepared.lut.rgba, np.float32(prepared.lut.lo),
                            np.float32(prepared.lut.scale),
                            float(1.0 / prepared.lut.unit_distance), lighting, ldirs, hvecs,
                            lcols, view, float(prm.occlusion_threshold),
                            bool(prm.early_splat_elimination), image, counters, sheet_used,
                            volume_gradient, field, porig, pdir, vlo, vhi)
        total = counters.sum(axis=0)
        return RenderOutput(image=image, counters={
            "voxels_projected": float(n),
            "voxels_skipped": float(prepared.n_voxels - n),
            "splat_relevant_voxels": float(n),
            "footprints": float(total[sk.C_FOOTPRINTS]),
            "footprints_culled": float(total[sk.C_CULLED]),
            "splat_voxels_culled_by_blocks": float(total[sk.C_BLOCK_CULLED]),
            "splat_footprint_pixels": float(total[sk.C_FOOTPRINT_PIXELS]),
            "slices": float(sheet_used.any(axis=0).sum()),
            "splat_sheet_pieces": float(total[sk.C_SHEETS]),
            "splat_sheet_pixels_classified": float(total[sk.C_CLASSIFIED]),
            "fragments": float(total[sk.C_COMPOSITED]),
            "pixels_skipped": float(total[sk.C_SKIPPED]),
            "samples_shaded": float(total[sk.C_SHADED]),
            "splat_tile_voxels": float(total[sk.C_TILE_VOXELS]),
            "splat_sheet_pixels_visited": float(total[sk.C_SHEET_VISITS]),
            "splat_cull_test_pixels": float(total[sk.C_CULL_PIXELS]),
        })
