"""``reference``: the renderer reference images are made with (float64, converged, slow).

It renders the ideal a scenario declares, as closely as a discrete sum can:

- **Field.** For a volume with a known :class:`~vrbench.volume.AnalyticField`
  (``marschner_lobb``, ``sphere_shell``) it samples the continuous function (unit coordinates
  ``q = p / half_extent``), not the grid, unless the ``analytic`` parameter is off; otherwise
  trilinear values of the grid, in float64.
- **Gradients** (shaded scenes) as the scene's ``reconstruction.gradient`` says:
  ``"central_difference"`` (the default) takes central differences of the grid at grid points
  (world units, one-sided at the border), interpolated trilinearly, whatever the value source,
  the gradients every renderer under test computes; ``"analytic"`` the analytic gradient of
  the continuous field (a scene asking for it on a volume without a known field is an error).
- **Classification.** Exact piecewise-linear evaluation of the control points (no table);
  exact opacity correction ``a' = 1 - (1 - a)^(l / unit_distance)`` for every segment length
  ``l``.
- **Quadrature.** Each ray is cut, from its entry into the voxel-centre box, into segments of
  ``step`` voxels (default 1/4; the last one ends at the exit). A segment is halved,
  recursively (at most ``max_depth`` = 10 times), while the transfer-function opacity varies
  by more than ``ramp_tolerance`` (1/32) over the field values at its ends and midpoint (an
  iso ramp crossed between samples) or while it would add more than that to the ray's
  opacity (an opaque region's colour is the one at its front). Each accepted piece is
  represented by its midpoint with exact opacity correction for its length. Phong shading as
  in the paper's eq. 9 (two-sided, zero gradient = ambient), front-to-back compositing until
  the opacity reaches ``termination`` (0.999).
- **Pixels.** ``supersampling`` n (default 5) gives n x n stratified sub-pixel centres per
  pixel (deterministic), averaged; pixels whose sub-rays differ by more than
  ``refine_threshold`` are traced again with 2n x 2n rays and half the step.
- **Empty space (exact).** Bricks whose value bounds the transfer function maps to exactly zero
  opacity are skipped: along each ray by a DDA over bricks of 2 cells, and per view by depth
  bounds from the occupied 8-cell bricks on the border of the occupied set (each projected
  exactly and padded by half a pixel, :mod:`vrbench.kernels.bounds`), so rays whose pixel meets
  no occupied brick cost nothing and the others start at the first one. The bounds are exact
  (grid min-max including the trilinear overlap; the exact range of the sphere shell; a
  conservative one for Marschner-Lobb), so neither changes the image (tested).

**Self-check.** :func:`convergence_error` renders the case again with every resolution
parameter refined by 2 (half ``step``, twice ``supersampling``, half ``ramp_tolerance``) and
returns the RMSE of RGBA. ``benchmarks/reference_convergence.py`` measures it on every paper
scenario beside the raycaster's error; ``reports/reference_convergence/`` holds the runs that
chose the defaults, with their commands. ``tests/test_reference.py`` checks it on small cases
against :data:`REFERENCE_TOLERANCE`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import Field

from vrbench.capabilities import Capabilities, GradientKind
from vrbench.renderer import Renderer, RendererParams, RendererTraits, RenderOutput
from vrbench.workload import MIN_STEP_VOXELS, check_samples_per_ray

#: Bound on :func:`convergence_error` at the default parameters (RMSE, linear [0, 1] units)
#: for images of 48^2 pixels and more (the measured cases: ``reports/reference_convergence/``).
REFERENCE_TOLERANCE = 1e-2

BRICK = 8  # bricks of the per-view depth bounds (cells per side)
FINE_BRICK = 2  # bricks of the empty-space skipping along each ray
ANALYTIC_KINDS = {"marschner_lobb": 1, "sphere_shell": 2}


class ReferenceParams(RendererParams):
    """Parameters of the ``reference`` renderer."""

    step: float = Field(0.25, ge=MIN_STEP_VOXELS, le=4, description="Base segment length along "
                        "the ray in voxels (multiples of the smallest spacing), in [0.001, 4]; "
                        "segments crossing a transfer-"
                        "function ramp are subdivided (see ramp_tolerance).")
    supersampling: int = Field(5, ge=1, le=64, description="n: n x n stratified sub-pixel rays "
                               "per pixel, averaged.")
    ramp_tolerance: float = Field(1.0 / 32.0, gt=0, le=1, description="Halve a segment "
                                  "(recursively, at most max_depth times) while the "
                                  "transfer-function opacity changes by more than this "
                                  "between its ends and midpoint.")
    max_depth: int = Field(10, ge=0, le=30, description="Most halvings of one segment.")
    termination: float = Field(0.999, gt=0, le=1, description="Stop a ray once its opacity "
                               "reaches this value (1 = integrate through the whole volume).")
    analytic: bool = Field(True, description="Sample the volume's continuous field when it has "
                           "a known one (else: the grid). Gradients follow the scene's "
                           "reconstruction.gradient: 'analytic' needs this and a known field.")
    skip_empty: bool = Field(True, description="Skip bricks with exactly zero opacity (exact).")
    depth_bounds: bool = Field(True, description="Start and end each ray at the occupied bricks "
                               "its pixel can meet (per-view bounds; exact).")
    refine_threshold: float = Field(0.05, gt=0, le=2, description="Trace a pixel again with "
                                    "2n x 2n rays and half the step when its sub-pixel "
                                    "rays differ by more than this in any channel (1 or "
                                    "more: never).")


@dataclass
class ReferencePrepared:
    """View-independent state: field mode, gradient kind, the float64 grid values, bricks."""

    volume: Any
    scenario: Any
    params: ReferenceParams
    mode: int
    fparams: np.ndarray
    half_extent: tuple[float, float, float]
    value_scale: float
    data: np.ndarray
    gradient_kind: int
    empty: np.ndarray
    border_boxes: np.ndarray
    occupied: np.ndarray
    gradient_tolerance: float


def _brick_index_boxes(shape_zyx, spacing, brick=BRICK):
    """World-space [lo, hi] of every brick along each axis: lists of arrays (x, y, z)."""
    nz, ny, nx = shape_zyx
    out = []
    for n, s in zip((nx, ny, nz), spacing, strict=True):
        nb = max(1, -(-(n - 1) // brick))
        b = np.arange(nb)
        lo = b * brick
        hi = np.minimum((b + 1) * brick, n - 1)
        c = 0.5 * (n - 1)
        out.append(((lo - c) * s, (hi - c) * s))
    return out


def _brick_bounds(volume, mode, fparams, half, vscale, brick=BRICK) -> np.ndarray:
    """Conservative value bounds per brick of ``brick`` cells, shape (nbz, nby, nbx, 2)."""
    from vrbench.kernels.occupancy import brick_min_max

    if mode == 0:
        return brick_min_max(volume.data, brick)
    (xl, xh), (yl, yh), (zl, zh) = _brick_index_boxes(volume.shape, volume.spacing, brick)
    qx = (xl / half[0], xh / half[0])
    qy = (yl / half[1], yh / half[1])
    qz = (zl / half[2], zh / half[2])
    if mode == 1:  # Marschner-Lobb: z term monotone on [-1, 1], radial term within [0, 2 alpha]
        al = fparams[1]
        norm = 1.0 / (2.0 * (1.0 + al))
        zlo = np.clip(qz[0], -1, 1)
        zhi = np.clip(qz[1], -1, 1)
        vmin = (1.0 - np.sin(np.pi * zhi / 2.0)) * norm
        vmax = (1.0 - np.sin(np.pi * zlo / 2.0) + 2.0 * al) * norm
        lo = np.broadcast_to(vmin[:, None, None], (len(zl), len(yl), len(xl)))
        hi = np.broadcast_to(vmax[:, None, None], lo.shape)
    else:  # sphere shell: exact range of |q| over the box
        def near(lo_, hi_):
            return np.where((lo_ <= 0) & (hi_ >= 0), 0.0, np.minimum(np.abs(lo_), np.abs(hi_)))

        def far(lo_, hi_):
            return np.maximum(np.abs(lo_), np.abs(hi_))

        nx_, ny_, nz_ = near(*qx), near(*qy), near(*qz)
        fx_, fy_, fz_ = far(*qx), far(*qy), far(*qz)
        dmin = np.sqrt(nz_[:, None, None] ** 2 + ny_[None, :, None] ** 2 + nx_[None, None, :] ** 2)
        dmax = np.sqrt(fz_[:, None, None] ** 2 + fy_[None, :, None] ** 2 + fx_[None, None, :] ** 2)
        radius, thick = fparams
        closest = np.where((dmin <= radius) & (dmax >= radius), 0.0,
                           np.minimum(np.abs(dmin - radius), np.abs(dmax - radius)))
        farthest = np.maximum(np.abs(dmin - radius), np.abs(dmax - radius))
        hi = np.exp(-(closest / thick) ** 2)
        lo = np.exp(-(farthest / thick) ** 2)
    bounds = np.stack([lo * vscale, hi * vscale], axis=-1)
    return np.sort(bounds, axis=-1)


class ReferenceRenderer(Renderer):
    """Converged float64 raycaster for reference images (analytic fields where known)."""

    name = "reference"
    summary = ("Reference images: float64, exact TF, depth-adaptive steps (1/4 voxel, halved "
               "across ramps), n x n supersampling (default 5), analytic fields where known")
    traits = RendererTraits(algorithm="raycasting", classification="post", opacity_weighted=True,
                            kernel="trilinear (analytic field where known)",
                            acceleration="exact empty-space skipping and depth bounds, "
                            "termination 0.999",
                            precision="float64", reference=True)
    capabilities = Capabilities(gradients={GradientKind.CENTRAL_DIFFERENCE,
                                           GradientKind.ANALYTIC})
    reference_tolerance = REFERENCE_TOLERANCE
    Params = ReferenceParams

    def prepare(self, volume, scenario, params) -> ReferencePrepared:
        """Choose the field (analytic or grid), the data it samples and the bricks."""
        from vrbench.kernels.occupancy import border_brick_boxes, empty_bricks_from_control_points
        from vrbench_renderers import _reference_kernels as rk

        check_samples_per_ray(volume, params.step, "reference", "step")
        if min(volume.shape) < 2:
            raise ValueError(f"reference needs at least 2 voxels along every axis, got "
                             f"{volume.shape} (z, y, x)")
        an = volume.analytic
        mode = rk.MODE_GRID
        fparams = np.zeros(2)
        half = (1.0, 1.0, 1.0)
        vscale = 1.0
        if params.analytic and an is not None and an.kind in ANALYTIC_KINDS:
            mode = ANALYTIC_KINDS[an.kind]
            if an.kind == "marschner_lobb":
                fparams = np.array([an.params.get("f_m", 6.0), an.params.get("alpha", 0.25)])
            else:
                fparams = np.array([an.params.get("radius", 0.6), an.params.get("thickness", 0.2)])
            half = tuple(float(h) for h in an.half_extent)
            vscale = float(an.value_scale)
        gradient_kind = rk.GRADIENT_NONE
        if scenario.shaded:
            wanted = scenario.reconstruction.gradient
            if wanted == GradientKind.ANALYTIC and mode == rk.MODE_GRID:
                why = ("the analytic parameter is off" if an is not None and an.kind in
                       ANALYTIC_KINDS else f"dataset {volume.name!r} has no analytic field "
                       f"the reference knows ({', '.join(sorted(ANALYTIC_KINDS))})")
                raise ValueError(f"reconstruction.gradient = 'analytic' but {why}: use "
                                 "gradient = 'central_difference'")
            gradient_kind = (rk.GRADIENT_FIELD if wanted == GradientKind.ANALYTIC
                             or mode == rk.MODE_GRID else rk.GRADIENT_GRID)
        # float64 grid values: exact differences for the gradients (the analytic modes read
        # only its shape unless their gradients come from the grid)
        data = np.ascontiguousarray(volume.data, dtype=np.float64)
        tf = scenario.classification
        xs = np.array([p[0] for p in tf.opacity], dtype=np.float64)
        al = np.array([p[1] for p in tf.opacity], dtype=np.float64)
        margin = 1e-9 * max(abs(volume.value_range[1] - volume.value_range[0]), 1.0)

        def empty_bricks(brick):
            minmax = np.ascontiguousarray(_brick_bounds(volume, mode, fparams, half, vscale,
                                                        brick))
            return empty_bricks_from_control_points(minmax, xs, al[:, None], margin)

        empty = empty_bricks(BRICK) if params.depth_bounds else np.zeros((1, 1, 1), np.uint8)
        nx, ny, nz = volume.dims
        border = (border_brick_boxes(empty, 1, BRICK, nx, ny, nz) if params.depth_bounds
                  else np.zeros((0, 6)))
        occupied = (1 - empty_bricks(FINE_BRICK) if params.skip_empty
                    else np.ones((1, 1, 1), np.uint8)).astype(np.uint8)
        span = max(abs(volume.value_range[1] - volume.value_range[0]),
                   float(np.abs(volume.data).max()), 1e-30)
        return ReferencePrepared(volume, scenario, params, mode, fparams, half, vscale, data,
                                 gradient_kind,
                                 empty, border, np.ascontiguousarray(occupied),
                                 1e-12 * span / volume.voxel)

    def depth_bounds(self, prepared: ReferencePrepared, camera, width, height):
        """Per-pixel ray-parameter bounds ``(tlo, thi)`` (H, W) from the occupied bricks.

        The occupied bricks (``BRICK`` cells; those whose value bounds the transfer function
        does not map to exactly zero opacity) on the border of the occupied set
        (:func:`vrbench.kernels.occupancy.border_brick_boxes`) are projected exactly
        (:mod:`vrbench.kernels.bounds`), padded by half a pixel so that every sub-pixel ray is
        covered. A ray meets such a brick before its first and after its last occupied one,
        so it can only meet non-zero opacity inside ``[tlo, thi]`` of its pixel; pixels no
        brick covers get ``(inf, -inf)`` and cost nothing. With ``depth_bounds`` off the
        bounds are ``(-inf, inf)``.
        """
        from vrbench.camera import world_to_index_transform
        from vrbench.kernels.bounds import view_depth_bounds

        tlo = np.full((height, width), np.inf)
        thi = np.full((height, width), -np.inf)
        if not prepared.params.depth_bounds:
            return tlo * -1.0, thi * -1.0
        vol = prepared.volume
        boxes = prepared.border_boxes
        if boxes.shape[0] == 0:
            return tlo, thi
        scale, offset = world_to_index_transform(vol.shape, vol.spacing)
        cam = np.concatenate([camera.eye, camera.right, camera.up, camera.forward])
        # pad half a pixel: the bounds hold for every sub-pixel ray through the pixel
        return view_depth_bounds(boxes, np.asarray(vol.spacing, dtype=np.float64),
                                 np.ascontiguousarray(offset, dtype=np.float64), cam,
                                 float(camera.half_extent),
                                 int(camera.projection == "perspective"), width, height,
                                 1e-6 * camera.radius + 1e-9, 0.5 + 1e-3)

    def _trace(self, prepared: ReferencePrepared, camera, width, height, pixels, n, step,
               bounds):
        """Integrate n x n stratified sub-pixel rays for the flat pixel indices ``pixels``.

        Returns ``(len(pixels), n * n, 4)`` float64 RGBA and the number of samples taken.
        """
        from vrbench.camera import world_to_index_transform
        from vrbench.classification import shading_arrays
        from vrbench_renderers import _reference_kernels as rk

        vol, sc, prm = prepared.volume, prepared.scenario, prepared.params
        short = min(width, height)
        sub = (np.arange(n) + 0.5) / n
        live = bounds[0].ravel()[pixels] <= bounds[1].ravel()[pixels]
        out = np.zeros((pixels.size, n * n, 4), dtype=np.float64)
        if not live.all():  # rays that meet no occupied brick cost nothing
            if live.any():
                sub_, cnt = self._trace(prepared, camera, width, height, pixels[live], n, step,
                                        bounds)
                out[live] = sub_
                return out, cnt
            return out, 0
        rows, cols = np.divmod(pixels, width)
        u = (2.0 * (cols[:, None, None] + sub[None, None, :]) - width) / short
        v = (height - 2.0 * (rows[:, None, None] + sub[None, :, None])) / short
        u, v = np.broadcast_arrays(u, v)
        origins, dirs = camera.rays_for_ndc(u, v)
        nrays = pixels.size * n * n
        scale, offset = world_to_index_transform(vol.shape, vol.spacing)
        po = np.ascontiguousarray(origins.reshape(nrays, 3) * scale + offset)
        pd = np.ascontiguousarray(dirs.reshape(nrays, 3) * scale)
        del origins, dirs
        # interleave blocks of rays so that both threads' prange chunks span the image
        order = np.arange(nrays).reshape(-1, n * n)
        order = np.concatenate([order[s::16] for s in range(min(16, len(order)))]).ravel()
        tf = sc.classification
        op_x = np.array([p[0] for p in tf.opacity], dtype=np.float64)
        op_a = np.array([[p[1]] for p in tf.opacity], dtype=np.float64)
        col_x = np.array([p[0] for p in tf.color], dtype=np.float64)
        col_rgb = np.array([p[1:] for p in tf.color], dtype=np.float64)
        sh = shading_arrays(sc, camera)
        out = np.empty((nrays, 4), dtype=np.float64)
        counters = np.zeros(nrays, dtype=np.int64)
        tlo = np.repeat(bounds[0].ravel()[pixels], n * n)
        thi = np.repeat(bounds[1].ravel()[pixels], n * n)
        sx, sy, sz = vol.spacing
        hx, hy, hz = prepared.half_extent
        rk.render_rays(prepared.mode, prepared.data, prepared.gradient_kind, prepared.fparams,
                       hx, hy, hz, prepared.value_scale, sx, sy, sz, po, pd, tlo, thi,
                       float(step * vol.voxel), int(prm.max_depth),
                       float(prm.ramp_tolerance * step / prm.step),
                       op_x, op_a, col_x, col_rgb,
                       float(tf.unit_distance), float(prm.termination),
                       prepared.occupied, FINE_BRICK, int(prm.skip_empty),
                       float(sh.ka), float(sh.kd), float(sh.ks), float(sh.ns), float(sh.ambient),
                       np.ascontiguousarray(sh.light_dirs, dtype=np.float64),
                       np.ascontiguousarray(sh.light_colors, dtype=np.float64),
                       float(prepared.gradient_tolerance), order, out, counters)
        return out.reshape(pixels.size, n * n, 4), int(counters.sum())

    def render_float64(self, prepared: ReferencePrepared, camera, width, height):
        """Render one view in float64; returns ``(image (H, W, 4) float64, counters)``.

        Pixels whose sub-pixel rays disagree by more than ``refine_threshold`` (in any channel)
        are traced again with twice the rays per side and half the step (adaptive refinement:
        silhouettes and grazing hits, where nearly all of the discretisation error sits).
        """
        prm = prepared.params
        n = prm.supersampling
        pixels = np.arange(width * height)
        bounds = self.depth_bounds(prepared, camera, width, height)
        sub, samples = self._trace(prepared, camera, width, height, pixels, n, prm.step, bounds)
        image = sub.mean(axis=1)
        refine = np.flatnonzero((sub.max(axis=1) - sub.min(axis=1)).max(axis=1)
                                > prm.refine_threshold)
        if refine.size:
            fine, more = self._trace(prepared, camera, width, height, refine, 2 * n,
                                     prm.step / 2, bounds)
            image[refine] = fine.mean(axis=1)
            samples += more
        return image.reshape(height, width, 4), {
            "rays": float(width * height * n * n + refine.size * 4 * n * n),
            "reference_midpoints": float(samples), "pixels_refined": float(refine.size)}

    def render(self, prepared: ReferencePrepared, camera, width, height) -> RenderOutput:
        """Render one view (float64 internally, returned as float32)."""
        image, counters = self.render_float64(prepared, camera, width, height)
        return RenderOutput(image=image.astype(np.float32), counters=counters)


def convergence_error(volume, scenario, camera, width, height, params=None, *,
                      return_images=False):
    """RMSE of the RGBA image between ``(step, n)`` and ``(step / 2, 2 n)`` renderings.

    Parameters
    ----------
    volume, scenario, camera, width, height
        The case to check.
    params : ReferenceParams, dict or None
        The parameters whose accuracy is measured (defaults when None).
    return_images : bool
        Also return both float64 images (the ``params`` one first).

    Returns
    -------
    float
        Root-mean-square difference over all pixels and the four channels (linear [0, 1]);
        an estimate of the error of the ``params`` rendering. With ``return_images``, a tuple
        ``(error, image, finer_image)``.
    """
    r = ReferenceRenderer()
    if not isinstance(params, ReferenceParams):
        params = r.make_params(params or {})
    finer = params.model_copy(update={"step": params.step / 2,
                                      "supersampling": params.supersampling * 2,
                                      "ramp_tolerance": params.ramp_tolerance / 2})
    a, _ = r.render_float64(r.prepare(volume, scenario, params), camera, width, height)
    b, _ = r.render_float64(r.prepare(volume, scenario, finer), camera, width, height)
    err = float(np.sqrt(np.mean((a - b) ** 2)))
    return (err, a, b) if return_images else err
