"""``splat``: image-aligned sheet-buffer splatting (Mueller, Möller and Crawfis 1999), the
paper's splatting column, with early splat elimination; and the traditional object-aligned
sheet buffers (Westover 1990, Mueller and Yagel 1996) whose brightness pops.

The method, as implemented (numba, float32, orthographic):

- **Kernel.** Each relevant voxel is a spherical Gaussian ``exp(-d^2 / (2 sigma^2))`` cut off
  at ``kernel_radius``, ``d`` measured in kernel units: the largest voxel spacing, so the
  kernels cover an anisotropic grid without gaps (on anisotropic data the kernel is wider
  than the fine spacings need). Where the image's pixels are larger than a kernel unit
  (minification) and ``antialias`` is on, the kernel is stretched across the image plane by
  their ratio so every footprint covers at least its pixel spacing (the anti-aliasing of
  Swan et al. 1997, "An anti-aliasing technique for splatting").
- **Footprint table** (prepare). Image-aligned: the kernel integrated exactly (``erf``) over a
  slab of ``slab_width`` voxels, as a function of the slab's front relative to the kernel
  centre (``footprint_resolution`` rows per kernel radius) and of the squared distance ``r^2``
  across the image plane (``footprint_resolution`` columns); object-aligned: one row, the
  kernel integrated along the whole ray. Looked up bilinearly.
- **Relevant voxels** (prepare; ``relevance = "exact"``). A voxel is dropped only when every
  value within its reach (``2 kernel_radius + slab_width`` kernel units image-aligned,
  ``2 sqrt(3) kernel_radius`` object-aligned; a box of voxels around it) lies in a range the
  transfer function maps to
  zero opacity (one table entry of margin). Because the sheets are normalised (below), every
  sheet value a dropped voxel could take part in is then a weighted mean of values in that
  range, transparent with or without it: dropping it never changes the image.
  ``relevance = "kernel"`` uses the kernel radius as the reach (closer to the paper's list of
  voxels that can themselves produce opacity): fewer voxels, but a dropped transparent voxel
  near a surface no longer pulls the sheet values next to it, so the surface moves slightly.
- **Per view.** The relevant voxels' centres are transformed to the screen; each is bucketed
  (a counting sort) by the bands of ``BAND`` image rows its footprint reaches and by its first
  slab; the bands render in parallel, each independently. Image-aligned: the slabs of
  ``slab_width`` voxels perpendicular to the view, from the first kernel's front to the last
  kernel's back; every kernel overlapping a slab adds its footprint slice, scaled by the
  voxel's value (and its central-difference gradient for shaded scenes), to the slab's sheet
  buffers together with the footprint weight itself. Object-aligned: one sheet per voxel slice
  perpendicular to the principal axis (the axis most parallel to the view), front to back; each
  voxel adds its whole footprint to its slice's sheet.
- **Sheets** (post-classified). Each sheet pixel's value is the weighted mean
  ``sum(w f) / sum(w)`` (normalised splatting: no ripple from the truncated kernel, no dark
  seams), likewise its gradient. It is classified with the 4096-entry table, its opacity
  corrected for the length of the slab inside the voxel-centre box along the pixel's ray
  (image-aligned; nothing outside the box counts, as for the raycaster) or for the distance
  between slices along the ray (object-aligned: the sheet counts where its plane meets the
  ray inside the box), shaded with eq. 9 (:func:`vrbench.kernels.shading.phong`, two-sided; a
  zero gradient gives ambient only) and composited front to back. Only the rectangle of the
  sheet that footprints touched is visited.
- **Early splat elimination** (``early_splat_elimination``). A pixel whose opacity reaches
  ``occlusion_threshold`` is marked in the band's occlusion map and composited no more; a
  footprint every pixel of which is marked is not rasterised (the voxel was still
  transformed). With it off, every footprint is rasterised and every sheet pixel composited,
  and the images differ by at most ``1 - occlusion_threshold`` times the largest shaded colour.

Counters (:mod:`vrbench.counters`): ``voxels_projected`` (relevant voxels transformed),
``voxels_skipped`` (voxels dropped as irrelevant), ``footprints`` (footprint slices
rasterised), ``footprints_culled`` (by the occlusion map), ``slices`` (sheets composited),
``fragments`` (sheet pixels composited with opacity > 0), ``pixels_skipped`` (sheet pixels
passed over as already opaque), ``samples_shaded``; its own: ``splat_relevant_voxels``,
``splat_footprint_pixels`` (pixels written by footprints), ``splat_sheet_pixels_classified``,
``splat_sheet_pieces`` (sheets composited, counted once per band of rows that composited it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import Field

from vrbench.capabilities import Capabilities, GradientKind, Projection
from vrbench.renderer import Renderer, RendererParams, RendererTraits, RenderOutput

BAND = 16  # image rows per parallel work item


class SplatParams(RendererParams):
    """Parameters of the ``splat`` renderer."""

    kernel_radius: float = Field(2.0, gt=0.5, le=4.0, description="Radius of the Gaussian "
                                 "kernel in kernel units (the largest voxel spacing); 1.58 is "
                                 "the paper's faster option.")
    gaussian_sigma: float = Field(0.7, gt=0.2, le=2.0, description="Standard deviation of "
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
    antialias: bool = Field(True, description="Stretch the kernel across the image plane when "
                            "pixels are larger than a kernel unit.")


@dataclass
class SplatPrepared:
    """View-independent state of the splatter.

    Attributes
    ----------
    ijk : ndarray
        int32 ``(N, 3)`` x, y, z indices of the relevant voxels (in storage order).
    value : ndarray
        float32 ``(N,)`` their values.
    grad : ndarray
        float32 ``(N, 3)`` their central-difference gradients (world units; ``(1, 3)`` zeros
        for an unshaded scene).
    table : ndarray
        float32 footprint table ``(rows, columns)``: rows over the slab front's offset from
        the kernel centre, columns over the squared radius (see the module).
    """

    volume: Any
    scenario: Any
    params: SplatParams
    lut: Any
    ijk: np.ndarray
    value: np.ndarray
    grad: np.ndarray
    table: np.ndarray
    table_u0: float  # slab-front offset (kernel units) of row 0
    table_du: float  # rows per kernel unit
    kunit: float  # world length of one kernel unit
    n_voxels: int
    gradient_tolerance: float


def footprint_table(radius: float, sigma: float, slab: float | None, resolution: int):
    """The pre-integrated kernel (float32 ``(rows, columns)``, row 0 offset, rows per unit).

    Entry ``[i, j]`` is the integral of ``exp(-(q + z^2) / (2 sigma^2))`` over ``z`` in
    ``[u, u + slab]`` clipped to the kernel's sphere ``q + z^2 <= radius^2``, with
    ``u = u0 + i / du`` and ``q = j * radius^2 / (columns - 1)``; ``slab=None``: one row, the
    whole chord. The last column (``q = radius^2``) is 0.
    """
    from scipy.special import erf

    ncol = resolution + 1
    q = np.linspace(0.0, radius * radius, ncol)
    zr = np.sqrt(np.maximum(radius * radius - q, 0.0))
    if slab is None:
        u0, du = -radius, 1.0
        lo = np.repeat(-zr[None, :], 2, axis=0)  # two equal rows: looked up like the others
        hi = -lo
    else:
        span = 2.0 * radius + slab
        nrow = int(math.ceil(span / radius * resolution)) + 1
        du = (nrow - 1) / span
        u0 = -radius - slab
        u = u0 + np.arange(nrow) / du
        lo = np.maximum(u[:, None], -zr[None, :])
        hi = np.minimum(u[:, None] + slab, zr[None, :])
    s2 = sigma * math.sqrt(2.0)
    seg = np.where(hi > lo, erf(hi / s2) - erf(np.minimum(lo, hi) / s2), 0.0)
    table = np.exp(-q / (2 * sigma * sigma))[None, :] * sigma * math.sqrt(math.pi / 2.0) * seg
    table[:, -1] = 0.0
    return np.ascontiguousarray(table, dtype=np.float32), float(u0), float(du)


def slab_layout(volume, camera, radius_w: float, dz: float) -> tuple[float, int]:
    """Image-aligned slabs of one view: the front depth of the first and how many, covering
    the voxel-centre box widened by the kernel radius ``radius_w`` (world units)."""
    from vrbench.camera import world_to_index_transform

    nx, ny, nz = volume.dims
    _, offset = world_to_index_transform(volume.shape, volume.spacing)
    corners = np.array([[i, j, k] for i in (0, nx - 1) for j in (0, ny - 1)
                        for k in (0, nz - 1)], dtype=np.float64)
    depth = ((corners - offset) * np.asarray(volume.spacing, np.float64) - camera.eye) \
        @ camera.forward
    z_start = float(depth.min()) - radius_w
    return z_start, int((float(depth.max()) + radius_w - z_start) / dz) + 1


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
        data = volume.data
        lut = build_lookup_table(scenario.classification, volume)
        kunit = float(max(volume.spacing))
        slab_k = params.slab_width * volume.voxel / kunit
        if params.relevance == "kernel":
            reach = params.kernel_radius
        elif params.sheets == "image-aligned":
            reach = 2.0 * params.kernel_radius + slab_k
        else:
            reach = 2.0 * math.sqrt(3.0) * params.kernel_radius
        # a box of voxels around each voxel covering the ball of radius `reach`, z y x order
        half = [int(math.ceil(reach * kunit / s - 1e-9)) for s in volume.spacing[::-1]]
        size = [2 * h + 1 for h in half]
        vmin = ndimage.minimum_filter(data, size=size, mode="nearest")
        vmax = ndimage.maximum_filter(data, size=size, mode="nearest")
        alpha = np.ascontiguousarray(lut.rgba[:, 3])
        prefix = transfer.nonzero_prefix(alpha)
        empty = np.empty(data.size, dtype=np.uint8)
        sk.transparent_neighbourhoods(vmin.ravel(), vmax.ravel(), prefix, float(lut.lo),
                                      float(lut.scale), empty)
        del vmin, vmax
        if not params.relevant_only:
            empty[:] = 0
        kz, jy, ix = np.nonzero(empty.reshape(data.shape) == 0)
        ijk = np.ascontiguousarray(np.stack([ix, jy, kz], axis=1), dtype=np.int32)
        value = np.ascontiguousarray(data[kz, jy, ix], dtype=np.float32)
        if scenario.shaded:
            grad = np.empty((ijk.shape[0], 3), dtype=np.float32)
            hx, hy, hz = (np.float32(h) for h in volume.spacing)
            sk.grid_gradients(np.ascontiguousarray(data, dtype=np.float32), ijk, hx, hy, hz,
                              grad)
        else:
            grad = np.zeros((1, 3), dtype=np.float32)
        table, u0, du = footprint_table(params.kernel_radius, params.gaussian_sigma,
                                        slab_k if params.sheets == "image-aligned" else None,
                                        params.footprint_resolution)
        span = max(abs(volume.value_range[1] - volume.value_range[0]),
                   float(np.abs(data).max()), 1e-30)
        gtol = 1e-12 * span / volume.voxel
        return SplatPrepared(volume, scenario, params, lut, ijk, value, grad, table, u0, du,
                             kunit, int(data.size), gtol)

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
        radius_px = radius_w * stretch / pixel
        # table column of a squared pixel distance: (r_px * pixel / (kunit * stretch))^2 ...
        ncol = prepared.table.shape[1]
        qscale = np.float32((pixel / (kunit * stretch)) ** 2 / prm.kernel_radius ** 2
                            * (ncol - 1))

        n = prepared.ijk.shape[0]
        col = np.empty(n, dtype=np.float32)
        row = np.empty(n, dtype=np.float32)
        depth = np.empty(n, dtype=np.float64)
        sk.transform_voxels(prepared.ijk, spacing, offset, cam, half, width, height, col, row,
                            depth)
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
            if n:
                key = (prepared.ijk[:, axis] if ascending
                       else na - 1 - prepared.ijk[:, axis]).astype(np.int64)
            else:
                key = np.zeros(0, dtype=np.int64)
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
            z_start, nkeys = slab_layout(vol, camera, radius_w, dz)
            key = ((depth - radius_w - z_start) / dz).astype(np.int64)
            span = int(math.floor(2.0 * radius_w / dz)) + 2
            plane_o = np.zeros((1, 1), dtype=np.float64)
            plane_inv_d = plane_s0 = plane_ds = 0.0
        start, members = sk.bin_voxels(col, row, key, nkeys, float(radius_px), BAND, width,
                                       height)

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
        nbands = (height + BAND - 1) // BAND
        counters = np.zeros((nbands, sk.N_COUNTERS), dtype=np.int64)
        sheet_used = np.zeros(nkeys, dtype=np.uint8)
        with parallel_chunksize(1):
            sk.render_bands(BAND, width, height, nkeys, span, start, members, col, row, depth,
                            prepared.value, prepared.grad, prepared.table, qscale,
                            float(radius_px), float(radius_w), float(z_start), float(dz),
                            prepared.table_u0 * kunit, prepared.table_du / kunit, object_aligned,
                            plane_o, float(plane_inv_d), float(plane_s0), float(plane_ds), tin,
                            tout, prepared.lut.rgba, np.float32(prepared.lut.lo),
                            np.float32(prepared.lut.scale),
                            float(1.0 / prepared.lut.unit_distance), lighting, ldirs, hvecs,
                            lcols, view, float(prm.occlusion_threshold),
                            bool(prm.early_splat_elimination), image, counters, sheet_used)
        total = counters.sum(axis=0)
        return RenderOutput(image=image, counters={
            "voxels_projected": float(n),
            "voxels_skipped": float(prepared.n_voxels - n),
            "splat_relevant_voxels": float(n),
            "footprints": float(total[sk.C_FOOTPRINTS]),
            "footprints_culled": float(total[sk.C_CULLED]),
            "splat_footprint_pixels": float(total[sk.C_FOOTPRINT_PIXELS]),
            "slices": float(sheet_used.sum()),
            "splat_sheet_pieces": float(total[sk.C_SHEETS]),
            "splat_sheet_pixels_classified": float(total[sk.C_CLASSIFIED]),
            "fragments": float(total[sk.C_COMPOSITED]),
            "pixels_skipped": float(total[sk.C_SKIPPED]),
            "samples_shaded": float(total[sk.C_SHADED]),
        })
