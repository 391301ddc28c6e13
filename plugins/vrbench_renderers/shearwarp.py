"""``shearwarp``: vrbench's own shear-warp renderer (Lacroute and Levoy 1994), numba, float32.

The algorithm of ALGORITHMS.md section 3, as VolPack implements it, on :mod:`vrbench.kernels`:

Preparation (once per scenario and parameters; a transfer-function change is a new prepare)
    *Pre-classified, opacity-weighted.* Every voxel is classified through the scenario's lookup
    table (:func:`vrbench.classification.build_lookup_table`, interpolated linearly): opacity per
    unit distance and colour. Voxels with opacity ``<= min_voxel_opacity`` are transparent. For
    a shaded scene each non-transparent voxel gets its normal: the central-difference gradient
    at the grid point (world units, one-sided at the volume's faces, as every vrbench renderer),
    normalised and quantised to a cell of a ``normal_resolution`` x ``normal_resolution``
    octahedral map (index 0: a zero gradient, ambient only). The volume is then run-length
    encoded three times, once per principal axis: each scanline of each slice stores its runs
    of non-transparent voxels, and the runs' voxels (opacity, colour, normal index) are stored
    compactly in slice, scanline, voxel order. Transparent voxels are not stored at all.
Rendering (per view; nothing is re-classified)
    *Factorisation.* The view direction in index space ``r = forward / spacing`` picks the
    principal axis ``c`` (largest ``|r_c|``; ties go to x, then y), the other two being ``a``
    (along scanlines) and ``b`` (across). Slice ``w`` (the voxels with index ``c = w``) is
    translated by ``(si, sj) * w`` with ``si = r_a / r_c``, ``sj = r_b / r_c``, onto the
    base plane ``c = 0``: the shear. The *intermediate image* samples the base plane on a
    grid of ``1 / upsample`` voxels covering every sheared slice.
    *Per-view shading.* A shade table gives, for each normal index, the factor of the colour
    (ambient + diffuse) and the specular term of the paper's Phong model (eq. 9,
    :func:`vrbench.kernels.shading.phong`, two-sided) for this view and its lights.
    *Compositing.* Slices front to back; within a slice, each intermediate pixel receives the
    bilinear interpolation of the four opacity-weighted, shaded voxels around its point
    (pre-classified: colours are interpolated, not data). A sample outside the slice's
    voxel-centre rectangle contributes nothing (nothing is extrapolated beyond the volume's
    box). Each voxel's opacity is corrected for the distance between slices along the ray,
    ``spacing_c / |forward_c|`` (1 voxel axis-on, up to sqrt(3) corner-on), relative to the
    transfer function's unit distance (``1 - (1 - a)^exponent`` from a 4096-entry table,
    linearly interpolated) *before* it is interpolated, as VolPack does (correcting the
    interpolated opacity instead gives more opacity wherever the four voxels differ: the
    correction is concave); the sample is composited with *over*.
    *Skipping* (neither changes the image; the tests check it bit for bit). Transparent voxel
    runs are not visited: only the intermediate pixels whose bilinear footprint touches a
    non-transparent run of the two contributing scanlines are (``skip_transparent``). Pixels
    whose opacity has reached ``max_ray_opacity`` receive nothing more (early termination);
    with ``skip_opaque`` they are jumped over through per-scanline skip links with path
    compression (the opaque-pixel runs of the original), and a voxel run whose pixels in the
    band are all opaque is not even decoded (shaded); with ``upsample`` 1 only the voxels that
    open pixels read are shaded.
    *Warp.* The intermediate image is mapped affinely onto the requested image and resampled
    bilinearly (:func:`vrbench.kernels.sampling.bilinear_rgba`), which is where magnification
    blurs (``upsample`` > 1 samples the slices finer, the known remedy).
    *Parallelism.* The intermediate image is cut into bands of ``BAND`` scanlines; a band
    walks all slices. With ``T`` numba threads, thread ``k`` takes bands ``k, k + T, ...``
    (interleaved, so that an object filling few bands is shared); the warp is parallel
    over image rows. With ``upsample`` 1 each row of the band is composited
    straight from the run-length voxel records of its two scanlines (each sample's four voxels
    shaded on the fly, as VolPack does); otherwise the band decodes (shades, premultiplies) the
    voxel scanlines it needs for each slice into a private buffer first.
Post-classification (``classification="post"``, ``upsample`` 1 only)
    Instead of the classified voxels, each slice sample interpolates the data values of its
    four voxels bilinearly and classifies the result through the lookup table (opacity
    corrected for the slice distance per sample, from the whole correction table); its colour
    is multiplied by the bilinearly interpolated shading terms (colour factor, specular) of the
    four voxels' shade-table rows (Gouraud shading of the quantised voxel normals). Pre-
    classification interpolates classified opacities, which over-estimates the opacity where
    the table is convex across a cell (the faint rim above a table's knee) and under-estimates
    it where it is concave; post-classification has no such bias. The encoding then stores
    every corner of each in-slice cell whose value range the table maps above
    ``min_voxel_opacity`` somewhere (:func:`post_classified_mask`, per principal axis), with
    normals for all of them, and the compositing runs in kernels of its own
    (:func:`~vrbench_renderers._shearwarp_kernels.composite_post`).
Precision
    ``float32`` (default). ``uint8`` emulates VolPack's 8-bit arithmetic: voxel opacities and the
    intermediate image are rounded to multiples of 1/255 (the image after every composite).
Projection
    Orthographic only (perspective is declared unsupported).

Counters (:mod:`vrbench.counters`): ``voxels_composited`` (resampled slice samples with opacity
> 0 blended into the intermediate image), ``voxels_projected`` (non-transparent voxels decoded
into a band's slice buffer; with ``upsample`` 1, which has no slice buffer and shades each
sample's four voxels on the fly from their records, the samples so shaded),
``voxels_skipped`` (transparent voxels of the principal axis' encoding, never visited),
``pixels_skipped`` (opaque intermediate pixels jumped over by the skip links);
its own: ``shearwarp_principal_axis`` (0 x, 1 y, 2 z), ``shearwarp_intermediate_pixels``,
``shearwarp_pixels_opaque`` (intermediate pixels that reached ``max_ray_opacity``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import Field, model_validator

from vrbench.capabilities import Capabilities, GradientKind, Projection
from vrbench.renderer import Renderer, RendererParams, RendererTraits, RenderOutput

BAND = 8  # intermediate-image scanlines per parallel work item
CORRECTION_ENTRIES = 4096  # opacity-correction table over alpha in [0, 1]
#: (a, b) index axes (0 x, 1 y, 2 z) of each principal axis c, and the transpose of the
#: (z, y, x) data that orders it (c, b, a)
AXES = {0: (1, 2), 1: (0, 2), 2: (0, 1)}
TRANSPOSE = {0: (2, 0, 1), 1: (1, 0, 2), 2: (0, 1, 2)}


class ShearWarpParams(RendererParams):
    """Parameters of the ``shearwarp`` renderer."""

    min_voxel_opacity: float = Field(
        0.002, ge=0, lt=1, description="Voxels whose classified opacity (per unit distance) is "
        "at or below this are transparent: left out of the run-length encoding.")
    max_ray_opacity: float = Field(
        0.99, gt=0, le=1, description="Early termination: an intermediate pixel whose opacity "
        "reaches this receives nothing more.")
    precision: Literal["float32", "uint8"] = Field(
        "float32", description="'float32' compositing, or 'uint8': VolPack's 8-bit voxel "
        "opacities and intermediate image (rounded after every composite).")
    upsample: int = Field(
        1, ge=1, le=8, description="Intermediate-image pixels per voxel along each slice axis: "
        "2 or more resamples the slices finer (less blur under magnification, more work).")
    normal_resolution: int = Field(
        64, ge=8, le=255, description="Shaded scenes: normals are quantised to the cells of a "
        "normal_resolution x normal_resolution octahedral map; the per-view shade table has "
        "that many entries (plus one for a zero gradient).")
    classification: Literal["pre", "post"] = Field(
        "pre", description="'pre': every voxel is classified and shaded, the slices "
        "interpolate the opacity-weighted voxels (VolPack's model). 'post': the slices "
        "interpolate the data value and classify it (opacity corrected per sample), shaded "
        "with the interpolated shading terms of the four voxels; upsample 1 only.")
    skip_transparent: bool = Field(
        True, description="Visit only the intermediate pixels touched by non-transparent voxel "
        "runs (does not change the image).")
    skip_opaque: bool = Field(
        True, description="Jump over opaque intermediate pixels through skip links (does not "
        "change the image).")


    @model_validator(mode="after")
    def _post_needs_unit_upsample(self):
        if self.classification == "post" and self.upsample != 1:
            raise ValueError(f"classification='post' renders with upsample 1 only, got "
                             f"upsample={self.upsample}: set upsample = 1 or classification = "
                             f"'pre'")
        return self


@dataclass
class AxisEncoding:
    """The run-length encoding of the volume for one principal axis ``c``.

    Slices are ``w = 0 .. nc - 1`` (index ``c = w``), scanlines ``j = 0 .. nb - 1`` along ``b``,
    voxels ``i = 0 .. na - 1`` along ``a``. ``run_ptr[w * nb + j] .. run_ptr[w * nb + j + 1]``
    are the scanline's runs; ``runs[r]`` is ``[start, end)`` in ``i`` of a run of
    non-transparent voxels, whose records start at ``run_vox[r]`` in ``voxels``: one integer
    per voxel, ``class << 16 | normal`` (uint32; int64 where there are more than 65536
    classes), ``normal`` the quantised normal index and ``class`` a row of ``class_alpha``
    (opacity per unit distance) and ``class_rgb`` (colour, not opacity-weighted): the distinct
    classified data values, so the compositing reads one 4-byte stream per scanline.
    ``slice_rows[w]`` is the first and last scanline of slice ``w`` with a run (``-1, -2``
    for an empty slice).
    """

    axis: int
    na: int
    nb: int
    nc: int
    run_ptr: np.ndarray
    runs: np.ndarray
    run_vox: np.ndarray
    voxels: np.ndarray
    class_alpha: np.ndarray
    class_rgb: np.ndarray
    slice_rows: np.ndarray
    #: float32: each class' data value (what a post-classified slice interpolates)
    class_value: np.ndarray

    @property
    def nbytes(self) -> int:
        """Bytes of the encoding's arrays."""
        return sum(a.nbytes for a in (self.run_ptr, self.runs, self.run_vox, self.voxels,
                                      self.class_alpha, self.class_rgb, self.slice_rows))


@dataclass
class ShearWarpPrepared:
    """The classified, run-length encoded volume (three :class:`AxisEncoding`)."""

    volume: Any
    scenario: Any
    params: ShearWarpParams
    encodings: list
    lut: Any
    non_transparent: int
    #: the normal indices the voxels use (int64, sorted): the rows of the per-view shade
    #: table that are computed (``[0]`` for an unshaded scene)
    shade_rows: Any = None
    #: float32 ``(len(shade_rows), 3)``: the normals of those rows
    #: (:func:`~vrbench_renderers._shearwarp_kernels.shade_normals`)
    shade_normals: Any = None

    scratch: Any = None

    @property
    def nbytes(self) -> int:
        """Bytes of the three encodings together."""
        return sum(e.nbytes for e in self.encodings)

    def take_scratch(self, hi: int, wi: int, nbands: int, band: int, buf_rows: int, na: int):
        """The per-frame work arrays: intermediate image ``(hi, wi, 4)``, band slice buffers
        ``(nbands, buf_rows, na + 1, 4)`` (all zero; the kernels leave them so), skip links
        with each row's count of opaque pixels ``(nbands, band, wi + 2)`` and the bands'
        lists of decoded voxel intervals, and last the flat arrays they view, for
        :meth:`give_back_scratch`. The flat arrays are kept from the last
        frame and grown when a view needs more, so a new view's different sizes cost no
        fresh memory (page faults). A render takes them and gives them back, so concurrent
        renders never share them; a render that fails does not give them back."""
        shapes = ((hi, wi, 4), (nbands, buf_rows, na + 1, 4), (nbands, band, wi + 2),
                  (nbands, buf_rows * (na // 2 + 2) + (4 * (na + 1) + 2) // 3, 3))
        sizes = [int(np.prod(s)) for s in shapes]
        held, self.scratch = self.scratch, None
        if held is None or any(a.size < n for a, n in zip(held, sizes, strict=True)):
            old = [0] * 4 if held is None else [a.size for a in held]
            n = [max(a, b) for a, b in zip(old, sizes, strict=True)]
            held = (np.empty(n[0], dtype=np.float32), np.zeros(n[1], dtype=np.float32),
                    np.empty(n[2], dtype=np.int32), np.empty(n[3], dtype=np.int32))
        views = tuple(a[:k].reshape(s) for a, k, s in zip(held, sizes, shapes, strict=True))
        return (*views, held)

    def give_back_scratch(self, held) -> None:
        """Keep the flat work arrays ``held`` (the last item of :meth:`take_scratch`) for the
        next frame."""
        self.scratch = held


def post_classified_mask(values, lut, min_alpha: float) -> np.ndarray:
    """The voxels a post-classified slice needs, of ``values`` ordered ``(c, b, a)``: every
    corner of each in-slice cell (2 x 2 voxels) whose value range the lookup table maps above
    ``min_alpha`` anywhere (conservatively: the table entries from one below the range's
    lower end to two above its upper end). A sample whose four voxels are not all needed is
    at or below ``min_alpha``."""
    v = np.asarray(values, dtype=np.float32)
    corners = (v[:, :-1, :-1], v[:, :-1, 1:], v[:, 1:, :-1], v[:, 1:, 1:])
    vmin = np.minimum(np.minimum(corners[0], corners[1]), np.minimum(corners[2], corners[3]))
    vmax = np.maximum(np.maximum(corners[0], corners[1]), np.maximum(corners[2], corners[3]))
    m = lut.rgba.shape[0]
    lo = np.clip(np.floor((vmin - lut.lo) * lut.scale) - 1, 0, m - 1).astype(np.int32)
    hi = np.clip(np.floor((vmax - lut.lo) * lut.scale) + 2, 0, m - 1).astype(np.int32)
    count = np.concatenate([[0], np.cumsum(lut.rgba[:, 3] > min_alpha)])
    active = count[hi + 1] - count[lo] > 0
    mask = np.zeros(v.shape, dtype=bool)
    mask[:, :-1, :-1] |= active
    mask[:, :-1, 1:] |= active
    mask[:, 1:, :-1] |= active
    mask[:, 1:, 1:] |= active
    return mask


def encode_axis(axis: int, data, alpha, normals, lut, min_alpha: float,
                post: bool = False) -> AxisEncoding:
    """Run-length encode the classified volume for principal axis ``axis`` (0 x, 1 y, 2 z):
    the voxels above ``min_alpha``, or with ``post`` those of :func:`post_classified_mask`."""
    from vrbench_renderers import _shearwarp_kernels as sk

    order = TRANSPOSE[axis]
    at = np.transpose(alpha, order)
    nc, nb, na = at.shape
    mask = (post_classified_mask(np.transpose(data, order), lut, min_alpha) if post
            else at > min_alpha)
    lines = nc * nb
    padded = np.zeros((lines, na + 2), dtype=np.int8)
    padded[:, 1:-1] = mask.reshape(lines, na)
    edges = np.diff(padded, axis=1)
    start_line, start = np.nonzero(edges == 1)
    _, end = np.nonzero(edges == -1)
    runs = np.stack([start, end], axis=1).astype(np.int32)
    run_ptr = np.zeros(lines + 1, dtype=np.int64)
    np.cumsum(np.bincount(start_line, minlength=lines), out=run_ptr[1:])
    run_vox = np.zeros(len(runs), dtype=np.int64)
    if len(runs) > 1:
        np.cumsum((end - start)[:-1], out=run_vox[1:])
    a = at[mask]
    values = np.transpose(data, order)[mask]
    # a voxel's opacity and colour are functions of its data value: one class per value
    uniq, first, cls = np.unique(values, return_index=True, return_inverse=True)
    class_alpha = np.ascontiguousarray(a[first], dtype=np.float32)
    class_rgb = np.empty((len(uniq), 3), dtype=np.float32)
    sk.classify_colours(np.ascontiguousarray(uniq, dtype=np.float32), lut.rgba,
                        np.float32(lut.lo), np.float32(lut.scale), class_rgb)
    rec_type = np.uint32 if len(uniq) <= 1 << 16 else np.int64
    nrm = np.transpose(normals, order)[mask]
    voxels = (cls.astype(rec_type) << rec_type(16)) | nrm.astype(rec_type)
    occupied = (np.diff(run_ptr) > 0).reshape(nc, nb)
    any_row = occupied.any(axis=1)
    slice_rows = np.full((nc, 2), (-1, -2), dtype=np.int32)
    slice_rows[any_row, 0] = np.argmax(occupied[any_row], axis=1)
    slice_rows[any_row, 1] = nb - 1 - np.argmax(occupied[any_row, ::-1], axis=1)
    return AxisEncoding(axis, na, nb, nc, run_ptr, runs, run_vox, voxels, class_alpha,
                        class_rgb, slice_rows, np.ascontiguousarray(uniq, dtype=np.float32))


def principal_axis(forward_index) -> int:
    """The principal axis (0 x, 1 y, 2 z) of an index-space view direction: the largest
    absolute component, ties to the lower axis."""
    return int(np.argmax(np.abs(np.asarray(forward_index, dtype=np.float64))))


class ShearWarpRenderer(Renderer):
    """Shear-warp factorisation (Lacroute and Levoy 1994): pre-classified, run-length encoded
    per principal axis, float32 compositing, parallel over intermediate-image bands (numba)."""

    name = "shearwarp"
    summary = ("Shear-warp (Lacroute & Levoy 1994), pre-classified RLE volume, bilinear "
               "slices, opaque-pixel skipping, float32 (numba)")
    traits = RendererTraits(algorithm="shear-warp", classification="pre", opacity_weighted=True,
                            kernel="bilinear within slices",
                            acceleration="RLE of voxels (per principal axis) and skip links "
                            "over opaque intermediate pixels",
                            precision="float32")
    capabilities = Capabilities(projections={Projection.ORTHOGRAPHIC},
                                gradients={GradientKind.CENTRAL_DIFFERENCE},
                                sampling={"name": "upsample", "unit": "per-voxel", "integer": True})
    Params = ShearWarpParams

    def prepare(self, volume, scenario, params) -> ShearWarpPrepared:
        """Classify the volume, quantise its normals and run-length encode it per axis."""
        from vrbench.classification import build_lookup_table
        from vrbench_renderers import _shearwarp_kernels as sk

        if min(volume.shape) < 2:
            raise ValueError(f"shearwarp needs at least 2 voxels along every axis, got "
                             f"{volume.shape} (z, y, x)")
        data = np.ascontiguousarray(volume.data, dtype=np.float32)
        lut = build_lookup_table(scenario.classification, volume)
        alpha = np.empty(data.shape, dtype=np.float32)
        sk.classify_opacity(data, lut.rgba, np.float32(lut.lo), np.float32(lut.scale), alpha)
        if params.precision == "uint8":
            alpha = (np.floor(alpha * 255.0 + 0.5) / 255.0).astype(np.float32)
        min_alpha = np.float32(params.min_voxel_opacity)
        post = params.classification == "post"
        normals = np.zeros(data.shape, dtype=np.uint16)
        if scenario.shaded:
            span = max(abs(volume.value_range[1] - volume.value_range[0]),
                       float(np.abs(data).max()), 1e-30)
            g2_min = np.float32((1e-12 * span / volume.voxel) ** 2)
            hx, hy, hz = (np.float32(h) for h in volume.spacing)
            # post-classified: the transparent voxels next to visible samples are shaded too
            sk.quantised_normals(data, alpha, np.float32(-1.0) if post else min_alpha, hx, hy,
                                 hz, g2_min, int(params.normal_resolution), normals)
        encodings = [encode_axis(c, data, alpha, normals, lut, float(min_alpha), post)
                     for c in range(3)]
        # post-classified, the three encodings store different voxels: every one's normals
        rows = (np.unique(np.concatenate([e.voxels & 0xFFFF for e in encodings]
                                         if post else [encodings[2].voxels & 0xFFFF]))
                .astype(np.int64) if scenario.shaded else np.zeros(1, dtype=np.int64))
        row_normals = np.empty((rows.shape[0], 3), dtype=np.float32)
        sk.shade_normals(rows, int(params.normal_resolution), row_normals)
        return ShearWarpPrepared(volume, scenario, params, encodings, lut,
                                 int(encodings[2].voxels.shape[0]), rows, row_normals)

    def render(self, prepared: ShearWarpPrepared, camera, width, height) -> RenderOutput:
        """Shear, composite the slices into the intermediate image, warp it to the image."""
        from numba import get_num_threads, parallel_chunksize

        from vrbench.camera import Camera, world_to_index_transform
        from vrbench.classification import shading_arrays
        from vrbench.kernels.shading import half_vectors, integer_exponent
        from vrbench_renderers import _shearwarp_kernels as sk

        if camera.projection != "orthographic":
            raise ValueError("shearwarp renders orthographic views only (perspective is "
                             "declared unsupported)")
        vol, sc, prm = prepared.volume, prepared.scenario, prepared.params
        spacing = np.asarray(vol.spacing, dtype=np.float64)
        fwd = np.asarray(camera.forward, dtype=np.float64)
        rdir = fwd / spacing
        c = principal_axis(rdir)
        a_ax, b_ax = AXES[c]
        enc = prepared.encodings[c]
        na, nb, nc = enc.na, enc.nb, enc.nc
        si = rdir[a_ax] / rdir[c]
        sj = rdir[b_ax] / rdir[c]
        up = int(prm.upsample)
        ua = min(0.0, -si * (nc - 1))
        vb = min(0.0, -sj * (nc - 1))
        wi = int(math.floor(((na - 1) + abs(si) * (nc - 1)) * up + 1e-9)) + 2
        hi = int(math.floor(((nb - 1) + abs(sj) * (nc - 1)) * up + 1e-9)) + 2
        exponent = spacing[c] / abs(fwd[c]) / prepared.lut.unit_distance

        # per-view shading and opacity correction tables
        res = int(prm.normal_resolution)
        ntab = 1 + res * res if sc.shaded else 1
        shade = np.zeros((ntab, 8), dtype=np.float32)
        sh = shading_arrays(sc, camera)
        if sh.shaded:
            ldirs64 = np.ascontiguousarray(sh.light_dirs, dtype=np.float64)
            ldirs = ldirs64.astype(np.float32)
            lcols = np.ascontiguousarray(sh.light_colors, dtype=np.float32)
        else:
            ldirs64 = np.zeros((0, 3), dtype=np.float64)
            ldirs = lcols = np.zeros((0, 3), dtype=np.float32)
        halves = np.zeros(ldirs.shape, dtype=np.float32)
        half_vectors(ldirs64, fwd[0], fwd[1], fwd[2], halves)
        v = np.asarray(camera.view_direction, dtype=np.float32)
        f32 = np.float32
        corr = np.empty(CORRECTION_ENTRIES, dtype=np.float32)
        classes = np.empty((enc.class_alpha.shape[0], 4), dtype=np.float32)
        sk.view_tables(prepared.shade_rows, prepared.shade_normals, int(sh.shaded),
                       v[0], v[1], v[2],
                       f32(sh.ka * sh.ambient), f32(sh.kd), f32(sh.ks), f32(sh.ns),
                       integer_exponent(float(sh.ns)), ldirs, halves, lcols, shade,
                       float(exponent), corr, enc.class_alpha, enc.class_rgb, classes)
        post = prm.classification == "post"
        if post:  # every sample's opacity is corrected: the whole table; classes: values
            sk.correction_table(CORRECTION_ENTRIES, float(exponent), corr)
            classes[:, 0] = enc.class_value
        lut = prepared.lut

        band = BAND
        view = sk.View(float(si), float(sj), float(ua), float(vb), 1.0 / up, float(up),
                       int(rdir[c] > 0), band, shade, classes,
                       f32(prm.max_ray_opacity), int(prm.skip_transparent),
                       int(prm.skip_opaque), int(prm.precision == "uint8"))
        kenc = sk.Encoded(na, nb, nc, enc.run_ptr, enc.runs, enc.run_vox, enc.voxels,
                          enc.slice_rows)
        nbands = -(-hi // band)
        buf_rows = int(math.floor((band - 1) / up)) + 4
        img, bufs, links, dirties, held = prepared.take_scratch(hi, wi, nbands, band, buf_rows,
                                                                na)
        counters = np.zeros((nbands, sk.COUNTER_STRIDE), dtype=np.int64)
        workers = max(min(get_num_threads(), nbands), 1)
        with parallel_chunksize(1):
            if post:
                sk.composite_post(kenc, view, sk.PostView(lut.rgba, f32(lut.lo), f32(lut.scale),
                                                          corr, f32(prm.min_voxel_opacity)),
                                  img, links, counters, workers)
            else:
                sk.composite(kenc, view, img, bufs, links, dirties, counters, workers)

        coef = self._warp_coefficients(camera, vol, spacing, rdir, c, a_ax, b_ax, ua, vb, up,
                                       width, height, Camera, world_to_index_transform)
        image = np.empty((height, width, 4), dtype=np.float32)
        sk.warp(img, coef, image, prm.precision != "uint8")
        prepared.give_back_scratch(held)
        total = counters.sum(axis=0)
        return RenderOutput(image=image, counters={
            "voxels_composited": float(total[sk.C_COMPOSITED]),
            "voxels_projected": float(total[sk.C_PROJECTED]),
            "voxels_skipped": float(na * nb * nc - enc.voxels.shape[0]),
            "pixels_skipped": float(total[sk.C_PIXELS_SKIPPED]),
            "shearwarp_pixels_opaque": float(total[sk.C_OPAQUE]),
            "shearwarp_principal_axis": float(c),
            "shearwarp_intermediate_pixels": float(wi * hi),
        })

    @staticmethod
    def _warp_coefficients(camera, vol, spacing, rdir, c, a_ax, b_ax, ua, vb, up, width, height,
                           Camera, world_to_index_transform) -> np.ndarray:
        """Affine map from image (column, row) to intermediate-image (column, row): the ray
        through the pixel centre meets the base plane ``c = 0``."""
        scale, offset = world_to_index_transform(vol.shape, vol.spacing)
        short = float(min(width, height))
        h = float(camera.half_extent)

        def base(col, row):
            uu = (2.0 * (col + 0.5) - width) / short
            vv = (height - 2.0 * (row + 0.5)) / short
            p = h * (uu * camera.right + vv * camera.up)
            x = p * scale + offset
            t = -x[c] / rdir[c]
            return ((x[a_ax] + t * rdir[a_ax] - ua) * up, (x[b_ax] + t * rdir[b_ax] - vb) * up)

        x0, y0 = base(0.0, 0.0)
        x1, y1 = base(1.0, 0.0)
        x2, y2 = base(0.0, 1.0)
        return np.array([x1 - x0, x2 - x0, x0, y1 - y0, y2 - y0, y0], dtype=np.float64)
