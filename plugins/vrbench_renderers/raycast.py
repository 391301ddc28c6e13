"""``raycast``: a post-classified CPU raycaster (numba), the paper's raycasting column.

One ray per pixel centre (the rays of ``camera.pixel_rays``), in float32 per-sample state:

- **Sample lattice.** Samples lie at ``t = (k + j) * ds`` along the ray, ``t`` measured in world
  units from the ray's origin (the eye for perspective; for orthographic the origin plane ``R``
  in front of the volume centre, so samples form view-aligned planes). ``ds = step * voxel``
  and ``j`` is the per-ray jitter in ``[0, 1)`` (0 unless ``jitter`` is on). The first sample is
  the first lattice point at or after the ray's entry into the voxel-centre box, the last one
  the last lattice point before its exit: samples outside the box contribute nothing.
- **Reconstruction.** Trilinear value; when the scene is shaded, the central-difference
  gradient at grid points (world units, one-sided at the borders), interpolated trilinearly.
  Where the gradient comes from is ``gradient_source``: by default (``"auto"``) a volume
  whose per-voxel differences fit in ``GRADIENT_VOLUME_MAX_BYTES`` (16 bytes per voxel, about
  a core's L2 cache) stores them at prepare and a shaded sample interpolates the eight of its
  cell; a larger one evaluates them from the values at each shaded sample (the 4x4x4
  neighbourhood of its cell), because a stored gradient volume is then four times the data
  and its loads miss the cache where the neighbourhood mostly lies in the cache lines the
  classification has just read (``reports/raycast_design/``, ``reports/raycast_speed/``).
  Both interpolate the same differences with the same weights (bit for bit the same image
  when the spacings are powers of two). Unshaded scenes compute no gradients (the
  ``samples_shaded`` counter is 0).
- **Classification.** The 4096-entry table of :func:`vrbench.classification.build_lookup_table`,
  linearly interpolated; opacity correction ``a' = 1 - (1 - a)^(ds / unit_distance)``.
- **Shading.** Phong, eq. 9 of the paper, two-sided, summed over the lights; a zero gradient
  (``|g| <= 1e-12 * value span / voxel``) gives ambient only.
- **Ramp refinement** (``refine``, ``refine_threshold``). Where the table's opacity (before
  correction) changes by ``jump > refine_threshold`` between two consecutive lattice points,
  a transfer-function ramp thinner than the step, such as an iso-surface's, lies between them
  and one sample per step misplaces it (the wood-grain and stair-step artefacts of a fixed
  step). The interval is then cut into ``m = min(refine, ceil(jump / refine_threshold))``
  equal parts, sampled at their centres, each for ``ds / m`` (its own opacity correction).
  The sum stays a midpoint rule: each lattice point stands for the half-steps on either side
  of it that are not refined, a whole step between unrefined intervals (so without any
  refinement the image is exactly the fixed-step one). A lattice point is therefore
  composited once the next one has decided about the interval between them; a fully opaque
  one (opacity 1) ends the ray at once when its half-step before it counts. A skipped lattice
  point counts as opacity 0, so the decisions are the same with skipping on or off; the point
  after the last one marched counts as 0 too, and sub-samples stay inside the volume's box,
  so the depth bounds stay exact (the tests check both bit for bit, and the numpy oracle
  implements the same rule). Measured costs and errors: ``reports/raycast_design/``.
- **Compositing.** Front to back, premultiplied; the ray stops once its opacity reaches
  ``termination`` (early ray termination).
- **Empty-space skipping** (``skip_empty``; none of it changes the image, the tests check it
  bit for bit). A value range is *empty* when the interpolated table's opacity is 0 over all
  of it (one table entry of margin on each side), so samples there contribute exactly nothing:

  1. *Blocks*: min-max blocks of 4 cells (with the one-voxel overlap trilinear reads) store the
     L-infinity distance, in blocks, to the nearest non-empty block. From a sample in an empty
     block the ray leaps to the block's exit or, further, past every point within that
     distance, landing on the first lattice point after it.
  2. *Cells*: a bit per cell (min-max of its eight corners); a sample in an empty cell is not
     reconstructed.
  3. *Per-view depth bounds* (``view_bounds``): the bricks (1, 2 or 4 blocks across) on the
     border of the non-empty blocks are projected exactly onto the image (convex hull of the
     corners); each pixel gets the union of the depth ranges of the bricks covering it. A ray
     meets such a brick before its first and after its last non-empty sample, so it marches
     only over that range, and not at all where no brick covers its pixel.

  Skips always land on the same lattice ``t = (k + j) * ds``, so the samples that matter, and
  their arithmetic, are the same as without skipping.
- **Rays** are generated inside the kernel with the camera's own floating-point operations
  (bit for bit :meth:`vrbench.camera.Camera.pixel_rays`); the image is processed in bands of
  rows, dynamically scheduled over the threads.

- **Film** (``pixel_filter``). The ray through a pixel centre is a point sample; the pixel is
  the weighted mean of the samples under the film's reconstruction filter, by default pbrt-v4's
  Gaussian (sigma 0.5 px, radius 1.5 px; :mod:`vrbench.kernels.film`), ``"none"`` keeps the
  point samples. The reference renderer area-averages each pixel, and point samples alias
  against that at silhouettes and in sub-pixel shading; what the filter gains and costs,
  and where it costs accuracy (smooth small images): ``reports/raycast_design/``.
- **Adaptive anti-aliasing** (``antialias``). ``"none"`` (the default): one ray per pixel
  centre. ``"adaptive"``: after that pass, a pixel whose premultiplied R, G, B or A differs
  from that of one of its ``aa_neighbours`` (4 or 8) neighbours by more than
  ``aa_threshold`` (silhouettes, sharp shading) is traced again with ``aa_samples`` x
  ``aa_samples`` rays through the centres of its sub-pixels (each with the pixel's jitter)
  and gets their mean, the area average the ``reference`` renderer computes with its
  stratified sub-rays. Same kernel, marching code and lattice rules as the first pass; the
  sub-rays' depth bounds come from the bricks projected with half a pixel of padding, so they
  stay exact (the tests check skipping on/off bit for bit). Deterministic. The default stays
  ``"none"`` because of the cost (``reports/raycast_design/``).

Counters (:mod:`vrbench.counters`): ``rays`` (pixels, plus the sub-rays of adaptive
anti-aliasing), ``rays_hit`` (rays entering the box), ``samples_reconstructed`` (lattice
points and refinement sub-samples reconstructed and classified), ``samples_composited``
(those with opacity > 0), ``samples_shaded`` (gradients reconstructed and lit: the composited
samples of a shaded scene, 0 for an unshaded one), ``samples_skipped`` (lattice points in empty
cells, not reconstructed), ``rays_terminated_early``; its own: ``raycast_rays_marched`` (rays
whose depth bounds are not empty), ``raycast_block_leaps`` (leaps over empty blocks),
``raycast_samples_refined`` (the sub-samples of ramp refinement, also counted in
``samples_reconstructed``), ``raycast_rays_antialiased`` (pixels re-traced) and
``raycast_subrays`` (their rays; both 0 with ``"none"``). With adaptive anti-aliasing the
sample counters include the sub-rays.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import Field

from vrbench.capabilities import Capabilities, GradientKind
from vrbench.renderer import Renderer, RendererParams, RendererTraits, RenderOutput
from vrbench.workload import MAX_STEP_VOXELS, MIN_STEP_VOXELS, check_samples_per_ray

BLOCK = 4  # cells per min-max block (empty-space leaping) along each axis
MAX_BOUND_BOXES = 16384  # depth bounds: the finest bricks (1, 2, 4 blocks) with at most this
#                          many border bricks (projecting and scattering them costs per view)
DISTANCE_CAP = 32  # largest block distance stored (leaps of up to 124 cells)
GRADIENT_VOLUME_BYTES_PER_VOXEL = 16  # float32 gx, gy, gz and a pad (gradient_volume)
GRADIENT_VOLUME_MAX_BYTES = 8 << 20  # gradient_source "auto": largest precomputed gradient
#                                      array (about a core's L2 cache; larger ones miss it)
BAND = 8  # image rows per parallel work item (each computes its own depth bounds)


class RaycastParams(RendererParams):
    """Parameters of the ``raycast`` renderer."""

    step: float = Field(1.0, ge=MIN_STEP_VOXELS, le=MAX_STEP_VOXELS,
                        description="Sample distance along the ray in voxels (multiples of the "
                        "smallest spacing), in [0.001, 64].")
    termination: float = Field(0.98, gt=0, le=1, description="Early ray termination: stop a ray "
                               "once its accumulated opacity reaches this value (1 = never "
                               "before full opacity).")
    refine: int = Field(4, ge=1, le=64, description="Most sub-steps of ramp refinement: "
                        "where the transfer function's opacity changes by jump > "
                        "refine_threshold between two consecutive samples, the interval is cut "
                        "into min(refine, ceil(jump / refine_threshold)) sub-steps, each "
                        "sampled and standing for its part of the step (1 = never refine).")
    refine_threshold: float = Field(0.2, gt=0, le=1, description="Ramp refinement: the change "
                                    "of opacity (before the step's correction) between "
                                    "consecutive samples that triggers refinement, and that "
                                    "each sub-step may span.")
    jitter: bool = Field(False, description="Offset each ray's sample lattice by a random "
                         "fraction of a step (trades wood-grain artefacts for noise).")
    seed: int = Field(0, description="Seed of the jitter offsets (the image is deterministic).")
    skip_empty: bool = Field(True, description="Skip min-max blocks and cells whose values the "
                             "transfer function maps to zero opacity (does not change the "
                             "image).")
    view_bounds: bool = Field(True, description="With skip_empty: per view, project the "
                              "non-empty bricks onto the image and march each ray only over "
                              "the depth range they cover (does not change the image).")
    antialias: Literal["none", "adaptive"] = Field(
        "none", description="'none': one ray per pixel centre. 'adaptive': then re-trace every "
        "pixel whose RGBA differs from one of its 8 neighbours by more than aa_threshold with "
        "aa_samples x aa_samples stratified sub-pixel rays and keep their mean (the pixel's "
        "area average, as the reference renderer computes it).")
    aa_threshold: float = Field(0.3, ge=0, description="adaptive anti-aliasing: largest "
                                "difference of premultiplied R, G, B or A to a neighbour that "
                                "leaves a pixel as it is.")
    aa_neighbours: Literal[4, 8] = Field(8, description="adaptive anti-aliasing: compare a "
                                         "pixel with its 4 or its 8 neighbours.")
    aa_samples: int = Field(2, ge=2, le=8, description="adaptive anti-aliasing: sub-pixel rays "
                            "per axis of a re-traced pixel (2 = 2x2).")
    pixel_filter: Literal["gaussian", "none"] = Field(
        "gaussian", description="Reconstruction filter of the film, applied to the ray samples "
        "(see vrbench.kernels.film): 'gaussian' is pbrt-v4's default (sigma filter_sigma, radius "
        "filter_radius pixels, renormalised at the border); 'none' returns the point samples "
        "at the pixel centres.")
    filter_sigma: float = Field(0.5, gt=0, le=4, description="pixel_filter 'gaussian': standard "
                                "deviation in pixels.")
    gradient_source: Literal["auto", "on-the-fly", "volume"] = Field(
        "auto", description="Shaded scenes: where a shaded sample's gradient comes from. "
        "'on-the-fly': the central differences of its cell's 4x4x4 value neighbourhood, "
        "interpolated; 'volume': the same differences precomputed per voxel at prepare "
        "(float32, 16 bytes per voxel) and interpolated; 'auto': 'volume' when that array has "
        "at most GRADIENT_VOLUME_MAX_BYTES bytes, else 'on-the-fly'. The two agree up to "
        "float rounding. Unshaded scenes compute no gradients either way.")
    filter_radius: float = Field(1.5, gt=0, le=8, description="pixel_filter 'gaussian': radius in "
                                 "pixels beyond which the weight is zero.")


@dataclass
class RaycastPrepared:
    """View-independent state of the raycaster.

    Attributes
    ----------
    data : ndarray
        float32 ``(nz, ny, nx)`` values (the volume's own array).
    distance : ndarray
        uint8 ``(nbz, nby, nbx)``: per block of ``BLOCK`` cells, 0 when its value range has
        non-zero opacity, else the L-infinity distance in blocks to the nearest such block
        (capped; ``vrbench.kernels.occupancy.block_distance``). A dummy when skipping is off.
    cells : ndarray
        uint8 bit mask of the occupied cells
        (``vrbench.kernels.occupancy.occupied_cell_bits``; a dummy when skipping is off).
    boxes : ndarray
        float64 ``(M, 6)`` index-space boxes of the bricks (1, 2 or 4 blocks across, see
        ``MAX_BOUND_BOXES``) on the border of the non-empty blocks (projected per view to bound
        each ray's depth range).
    gradients : ndarray
        float32 ``(nz, ny, nx, 4)`` per-voxel central differences
        (``_raycast_kernels.gradient_volume``) where ``gradient_source`` stores them for a
        shaded scene, else a ``(1, 1, 1, 4)`` dummy (gradients evaluated on the fly, or none).
    """

    volume: Any
    scenario: Any
    params: RaycastParams
    data: np.ndarray
    lut: Any
    distance: np.ndarray
    cells: np.ndarray
    boxes: np.ndarray
    gradient_tolerance: float
    gradients: np.ndarray


class RaycastRenderer(Renderer):
    """Post-classified raycaster with trilinear interpolation, Phong shading, early ray
    termination and exact empty-space skipping (numba, float32)."""

    name = "raycast"
    summary = ("Post-classified CPU raycaster (numba, float32, early termination, exact "
               "empty-space skipping)")
    traits = RendererTraits(algorithm="raycasting", classification="post", opacity_weighted=True,
                            kernel="trilinear",
                            acceleration="early ray termination + min-max blocks with "
                            "distance leaping + empty cells + per-view depth bounds",
                            precision="float32")
    capabilities = Capabilities(gradients={GradientKind.CENTRAL_DIFFERENCE},
                                sampling={"name": "step"})
    Params = RaycastParams

    def prepare(self, volume, scenario, params) -> RaycastPrepared:
        """Build the lookup table and the empty-space structures (blocks, cells, bricks)."""
        from vrbench.classification import build_lookup_table
        from vrbench.kernels import occupancy

        check_samples_per_ray(volume, params.step, "raycast", "step")
        if min(volume.shape) < 2:
            raise ValueError(f"raycast needs at least 2 voxels along every axis, got "
                             f"{volume.shape} (z, y, x)")
        data = volume.data
        lut = build_lookup_table(scenario.classification, volume)
        if params.skip_empty:
            alpha = np.ascontiguousarray(lut.rgba[:, 3])
            minmax = occupancy.brick_min_max(data, BLOCK)
            empty = occupancy.empty_bricks_from_lut(minmax, alpha, lut.lo, lut.scale)
            distance = occupancy.block_distance(empty, DISTANCE_CAP)
            cells = occupancy.occupied_cell_bits(data, alpha, lut.lo, lut.scale)
            nx, ny, nz = volume.dims
            for group in (1, 2, 4):
                boxes = occupancy.border_brick_boxes(empty, group, BLOCK, nx, ny, nz)
                if boxes.shape[0] <= MAX_BOUND_BOXES:
                    break
        else:
            distance = np.zeros((1, 1, 1), dtype=np.uint8)
            cells = np.zeros((1, 1, 1), dtype=np.uint8)
            boxes = np.zeros((0, 6), dtype=np.float64)
        span = max(abs(volume.value_range[1] - volume.value_range[0]),
                   float(np.abs(data).max()), 1e-30)
        gtol = 1e-12 * span / volume.voxel
        gradients = np.zeros((1, 1, 1, 4), dtype=np.float32)
        if scenario.shaded and self._gradient_volume_wanted(params, volume):
            from vrbench_renderers import _raycast_kernels as rk

            hx, hy, hz = (float(h) for h in volume.spacing)
            gradients = rk.gradient_volume(np.ascontiguousarray(data, dtype=np.float32), hx, hy,
                                           hz)
        return RaycastPrepared(volume, scenario, params, data, lut, distance, cells, boxes, gtol,
                               gradients)

    @staticmethod
    def _gradient_volume_wanted(params, volume) -> bool:
        """Whether ``gradient_source`` asks for the precomputed gradient volume."""
        if params.gradient_source == "auto":
            nbytes = GRADIENT_VOLUME_BYTES_PER_VOXEL * int(np.prod(volume.shape))
            return nbytes <= GRADIENT_VOLUME_MAX_BYTES
        return params.gradient_source == "volume"

    def render(self, prepared: RaycastPrepared, camera, width, height) -> RenderOutput:
        """Render one view; returns the image and the work counters."""
        from numba import get_num_threads, parallel_chunksize

        from vrbench.camera import Camera, world_to_index_transform
        from vrbench.classification import shading_arrays
        from vrbench.kernels import bounds
        from vrbench.kernels.shading import integer_exponent
        from vrbench_renderers import _raycast_kernels as rk

        vol, sc, prm = prepared.volume, prepared.scenario, prepared.params
        ucols, vrows = Camera.ndc_axes(width, height)
        n = width * height
        scale, offset = world_to_index_transform(vol.shape, vol.spacing)
        cam = np.concatenate([camera.eye, camera.right, camera.up,
                              camera.forward]).astype(np.float64)
        persp = int(camera.projection == "perspective")
        half = float(camera.half_extent)
        ds = prm.step * vol.voxel
        sh = shading_arrays(sc, camera)
        if sh.shaded:
            ldirs64 = np.ascontiguousarray(sh.light_dirs, dtype=np.float64)
            ldirs = ldirs64.astype(np.float32)
            lcols = sh.light_colors.astype(np.float32)
        else:
            ldirs64 = np.zeros((0, 3), dtype=np.float64)
            ldirs = lcols = np.zeros((0, 3), dtype=np.float32)
        if prm.jitter:
            jitter = np.random.default_rng(prm.seed).random(n)
        else:
            jitter = np.zeros(n)
        bounded = bool(prm.skip_empty and prm.view_bounds)
        boxes = prepared.boxes if bounded else np.zeros((0, 6), dtype=np.float64)
        adaptive = prm.antialias == "adaptive"
        # sub-rays lie within the pixel's footprint: their bounds pad the boxes by half a pixel
        rect, sub_rect, trange, start, members = bounds.project_boxes(
            boxes, np.asarray(vol.spacing, dtype=np.float64), offset, cam, half, persp, width,
            height, 1e-3 * ds, BAND, 1e-3, 0.5 + 1e-3 if adaptive else 0.0)
        image = np.empty((height, width, 4), dtype=np.float32)
        counters = np.zeros((height, rk.N_COUNTERS), dtype=np.int64)
        short = float(min(width, height))
        hx, hy, hz = (float(h) for h in vol.spacing)
        grid = rk.Grid(prepared.data, hx, hy, hz)
        rays = rk.Rays(ucols, vrows, cam, half, persp,
                       np.ascontiguousarray(scale, dtype=np.float64),
                       np.ascontiguousarray(offset, dtype=np.float64), jitter, short)
        march = rk.Marching(float(ds), float(ds / prepared.lut.unit_distance),
                            float(prm.termination), int(prm.refine), float(prm.refine_threshold))
        tf = rk.Classification(prepared.lut.rgba, float(prepared.lut.lo),
                               float(prepared.lut.scale))
        lighting = rk.Lighting(int(sh.shaded), float(sh.ka), float(sh.kd), float(sh.ks),
                               float(sh.ns), float(sh.ambient), integer_exponent(float(sh.ns)),
                               ldirs, ldirs64, lcols, float(prepared.gradient_tolerance ** 2),
                               prepared.gradients)

        def trace(aa, rect, out, counters):
            skipping = rk.Skipping(int(prm.skip_empty), prepared.distance, BLOCK, prepared.cells,
                                   int(bounded), BAND, rect, trange, start, members)
            with parallel_chunksize(1):  # one prange iteration per thread; they claim the bands
                rk.render_view(grid, rays, march, tf, lighting, skipping, aa, out, counters,
                               np.zeros(1, dtype=np.int64), get_num_threads())

        no_flags = np.zeros((1, 1), dtype=np.uint8)
        trace(rk.Antialiasing(0, float(prm.aa_threshold), int(prm.aa_neighbours), image,
                              no_flags), rect, image, counters)
        total = counters.sum(axis=0)
        aa = {"raycast_rays_antialiased": 0.0, "raycast_subrays": 0.0}
        if adaptive:
            flags = np.zeros((height, width), dtype=np.uint8)
            sub_counters = np.zeros((height, rk.N_COUNTERS), dtype=np.int64)
            src, image = image, image.copy()
            trace(rk.Antialiasing(int(prm.aa_samples), float(prm.aa_threshold),
                                  int(prm.aa_neighbours), src, flags), sub_rect, image,
                  sub_counters)
            sub = sub_counters.sum(axis=0)
            total = total + sub
            n_aa = int(flags.sum())
            aa = {"raycast_rays_antialiased": float(n_aa),
                  "raycast_subrays": float(n_aa * prm.aa_samples ** 2)}
        if prm.pixel_filter == "gaussian":
            from vrbench.kernels.film import filter_image, gaussian_taps

            image = filter_image(image, gaussian_taps(prm.filter_sigma, prm.filter_radius))
        return RenderOutput(image=image, counters={
            "rays": float(n) + aa["raycast_subrays"],
            "rays_hit": float(total[rk.C_RAYS_HIT]),
            "raycast_rays_marched": float(total[rk.C_RAYS_MARCHED]),
            "samples_reconstructed": float(total[rk.C_SAMPLES]),
            "samples_composited": float(total[rk.C_VISIBLE]),
            "rays_terminated_early": float(total[rk.C_TERMINATED]),
            "raycast_block_leaps": float(total[rk.C_BRICKS_SKIPPED]),
            "samples_skipped": float(total[rk.C_CELLS_SKIPPED]),
            "raycast_samples_refined": float(total[rk.C_REFINED]),
            "samples_shaded": float(total[rk.C_SHADED]),
            **aa,
        })

