"""VolPack 1.0b3 shear-warp (Lacroute & Levoy 1994) as a vrbench peer, through ctypes.

How a vrbench scene is mapped onto VolPack, and where the mapping is approximate:

Data
    The float data are quantised to 8 bits over the transfer-function domain
    (``q = round(255 * (f - lo) / (hi - lo))``, clipped): VolPack classifies 8-bit scalars.
    Each voxel is a 4-byte struct ``{uint16 normal index; uint8 scalar; uint8 pad}``.
Normals
    Gradients follow vrbench's convention (central differences of the *float* data in world
    units, one-sided at the borders), are normalised and encoded with VolPack's own 13-bit
    octahedral normal code (a numpy port of ``vpNormalIndex``, tested against the C function).
    A zero gradient gets index 0, VolPack's "zero normal": ambient light only, as vrbench
    specifies. Unshaded scenes compute no gradients (all indices 0).
Classification
    Pre-classified: opacity per 8-bit scalar, the transfer function evaluated exactly at the 256
    quantised values (instead of ``vpRamp``'s integer breakpoints), pre-corrected from the
    scenario's unit distance Δs₀ to one voxel (``1 - (1 - a)^(voxel / Δs₀)``).
    ``vpClassifyVolume`` then stores opacities as 8-bit numbers in three run-length encoded
    copies of the volume (one per principal axis); voxels with opacity ``<= min_opacity`` are
    transparent and skipped.
Opacity correction
    VolPack does correct for its view-dependent sample spacing: ``ComputeAffineOpacityCorrection``
    (``vp_view.c``) builds a 256-entry table ``1 - (1 - a)^sqrt(1 + si^2 + sj^2)`` from the shear
    coefficients every view, i.e. the distance between slice samples in voxel units (1.0
    axis-on up to 1.73 corner-on). So the mapping is exact for isotropic voxels. For anisotropic
    ones it is not, and cannot be without classifying per view: VolPack measures the distance in
    index units (``sqrt(1 + si^2 + sj^2)`` with the shears in voxels per slice), the world
    distance is ``|(si * s_i, sj * s_j, s_k)|``, and the classifier's pre-correction is fixed
    per volume (to one voxel, the smallest spacing). The optical depth VolPack integrates is
    therefore ``min(s) * sqrt(1 + si^2 + sj^2) / |(si * s_i, sj * s_j, s_k)|`` times the true
    one: 1 for isotropic voxels, between ``min(s) / max(s)`` and 1 otherwise. For spacing
    (1, 1, 2) (paper2000/skull) that is 0.5 looking along z, 1.0 along x or y, and between 0.506
    and 1.0 (median 0.864) over the 24 stored random views: translucent material along the
    coarse axis looks up to half as opaque; opaque iso-surfaces are hardly affected. The
    8-bit opacity lookup limits very translucent transfer functions.
Colour and shading
    VolPack's lookup shader gives ``sum_m w_m(scalar) * shade_m(normal)`` over up to 5
    materials. The colour transfer function is written as a sum of hat functions on at most 5
    knots (its control points when there are <= 5 of them, exact; else 5 knots spread over the
    domain, an approximation), one material per knot with ambient ``ka*Ia*c_m``, diffuse
    ``kd*c_m`` and specular ``ks`` (white), so the sum reproduces eq. 9 exactly. One material
    is used when the colour is constant. Two-sided lighting is VolPack's default
    (``VP_LIGHT_BOTH_SIDES`` off, the same material on both surface sides): the normal is turned
    towards the viewer, as in vrbench. Light colours above 1 (intensity) are folded into the
    coefficients. The shade table is recomputed per view with ``vpShadeTable`` (it depends on
    the view direction), the model matrix then being the pure rotation world -> eye.
    Shading is per voxel (pre-classified) and interpolated, opacity-weighted, bilinearly within
    slices.
View
    Orthographic only (VolPack 1.0 has no perspective). The whole camera goes into the MODEL
    matrix (index -> vrbench's eye frame, ``+z`` towards the viewer, compensating VolPack's
    centring at ``n/2`` rather than ``(n-1)/2``). VIEW mirrors z: VolPack's compositing puts the
    viewer at ``-z`` of its eye space while its shade table puts the viewpoint at ``+z`` (read
    from the C library; see ``_volpack_ctypes``). Without the mirror the slices are composited
    from the far side: the image shows the back of the volume with the front's silhouette.
    PROJECT is a ``vpWindow`` parallel box of half-width ``camera.half_extent``. The 8-bit RGBA
    image (bottom scanline first) is flipped and scaled to float32 premultiplied RGBA.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import Field

from vrbench.capabilities import Capabilities, GradientKind, Projection
from vrbench.renderer import Renderer, RendererParams, RendererTraits, RenderOutput

NORM_N = 44  # VolPack's 13-bit normal code (vp_shade.c: NORM_13)
_BYTE_TO_FLOAT = np.arange(256, dtype=np.float32) / np.float32(255.0)
#: VIEW matrix: eye z (towards the viewer, vrbench's frame) -> VolPack's eye z (away from it)
_MIRROR_Z = np.ascontiguousarray(np.diag([1.0, 1.0, -1.0, 1.0]), dtype=np.float64)


class VolPackParams(RendererParams):
    """Parameters of the VolPack peer."""

    min_opacity: float = Field(
        0.002, ge=0, lt=1, description="VP_MIN_VOXEL_OPACITY: voxels at or below this opacity "
        "are transparent and dropped from the run-length encoding (default about half an "
        "8-bit step).")
    max_ray_opacity: float = Field(
        0.99, gt=0, le=1, description="VP_MAX_RAY_OPACITY: early ray termination threshold "
        "(opaque image runs are skipped).")


def _normal_tables():
    py = np.empty(2 * NORM_N + 1, dtype=np.int64)
    xlimit = np.empty(2 * NORM_N + 1, dtype=np.int64)
    xcount, codepoint = 1, 2
    for idx, y in enumerate(range(-NORM_N, NORM_N + 1)):
        py[idx] = codepoint + (((xcount - 1) // 2) << 1)
        codepoint += xcount << 1
        xlimit[idx] = (xcount - 1) // 2
        xcount += 2 if y < 0 else -2
    return py, xlimit


def normal_index(nx, ny, nz) -> np.ndarray:
    """VolPack's ``vpNormalIndex`` for arrays of (not necessarily unit) non-zero vectors.

    A numpy port of ``vp_shade.c``: octahedral projection, rounding to the nearest code point
    (the Debian 1.0b3 build rounds; the 1994 source truncates -- the test pins the installed
    library's behaviour), the x clamp per row and the z sign in the lowest bit. Returns uint16
    indices in 2..7923.
    """
    nx = np.asarray(nx, dtype=np.float64)
    ny = np.asarray(ny, dtype=np.float64)
    nz = np.asarray(nz, dtype=np.float64)
    py, xlimit = _normal_tables()
    denominv = NORM_N / (np.abs(nx) + np.abs(ny) + np.abs(nz))
    x = np.rint(nx * denominv).astype(np.int64)
    y = np.rint(ny * denominv).astype(np.int64)
    lim = xlimit[y + NORM_N]
    x = np.clip(x, -lim, lim)
    n = py[y + NORM_N] + 2 * x
    n = np.where(nz < 0, n | 1, n)
    return n.astype(np.uint16)


def _colour_knots(tf, lo: float, hi: float, max_knots: int):
    """Knot values and colours whose hat functions reproduce (or approximate) the colour TF."""
    from vrbench.classification import evaluate_transfer_function

    pts = np.asarray(tf.color, dtype=np.float64)
    if np.all(pts[:, 1:] == pts[0, 1:]):
        return np.array([lo]), pts[:1, 1:], True
    values = pts[:, 0]
    exact = len(values) <= max_knots
    if not exact:
        values = np.linspace(max(lo, values[0]), min(hi, values[-1]), max_knots)
    colours = evaluate_transfer_function(tf, values)[:, :3]
    return values, colours, exact


def _hat_weights(knots: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Piecewise-linear interpolation weights (partition of unity), shape ``(len(values), K)``."""
    k = len(knots)
    w = np.zeros((len(values), k))
    for m in range(k):
        e = np.zeros(k)
        e[m] = 1.0
        w[:, m] = np.interp(values, knots, e)
    return w


@dataclass
class _Prepared:
    ctx: Any
    scenario: Any
    volume: Any
    shape: tuple
    spacing: np.ndarray
    channels: int
    materials: int
    mat_colours: np.ndarray
    shade_table: np.ndarray
    exact_colour: bool
    params: VolPackParams
    image_buffer: Any = None


class VolPackRenderer(Renderer):
    """VolPack 1.0b3 shear-warp through ctypes: pre-classified, RLE, 8-bit image."""

    name = "volpack"
    summary = "VolPack 1.0b3 shear-warp (Lacroute & Levoy 1994), classified RLE volume, ctypes"
    traits = RendererTraits(
        algorithm="shear-warp", classification="pre", opacity_weighted=True,
        kernel="bilinear within slices",
        acceleration="RLE of voxels and opaque image runs",
        precision="8-bit")
    # VolPack 1.0 has no perspective warp, and six light slots (VP_MAX_LIGHTS)
    capabilities = Capabilities(projections={Projection.ORTHOGRAPHIC}, max_lights=6,
                                gradients={GradientKind.CENTRAL_DIFFERENCE})
    Params = VolPackParams

    @classmethod
    def unavailable_reason(cls) -> str | None:
        """``None`` when libvolpack can be loaded, else the install hint."""
        from vrbench_renderers._volpack_ctypes import find_library

        if find_library() is None:
            return "VolPack shared library (libvolpack.so.1) not found: apt-get install libvolpack1"
        return None

    # -- preparation -------------------------------------------------------------------------
    def prepare(self, volume, scenario, params):
        """Quantise, compute normals, set up classifier and shader, classify (RLE) the volume."""
        from vrbench.classification import evaluate_transfer_function, transfer_domain
        from vrbench_renderers import _volpack_ctypes as vp

        if scenario.camera.projection != "orthographic":
            raise ValueError("VolPack 1.0 renders parallel projections only (its perspective "
                             "warp is not implemented); use an orthographic scenario")
        nz, ny, nx = volume.shape
        if min(nx, ny, nz) < 2:  # else vpWindow's "argument out of range" or np.gradient fails
            raise ValueError(f"volpack needs at least 2 voxels along every axis, got "
                             f"{volume.shape} (z, y, x)")
        if max(nx, ny, nz) > 1024:
            raise ValueError(f"VolPack handles at most 1024 voxels per scanline, got {volume.dims}")
        tf = scenario.classification
        lo, hi = transfer_domain(tf, volume)
        q = np.clip(np.rint((volume.data - lo) * (255.0 / (hi - lo))), 0, 255).astype(np.uint8)

        voxels = np.zeros((nz, ny, nx), dtype=[("normal", "<u2"), ("scalar", "u1"),
                                                ("pad", "u1")])
        voxels["scalar"] = q
        if scenario.shaded:
            sx, sy, sz = volume.spacing
            gz, gy, gx = np.gradient(volume.data, sz, sy, sx)
            mag = np.sqrt(gx * gx + gy * gy + gz * gz)
            nonzero = mag > 1e-12 * max(float(mag.max()), 1e-30)
            idx = np.zeros(mag.shape, dtype=np.uint16)
            idx[nonzero] = normal_index(gx[nonzero], gy[nonzero], gz[nonzero])
            voxels["normal"] = idx
            del gx, gy, gz, mag, nonzero

        ctx = vp.Context()
        ctx.keep(voxels)
        ctx.call("vpSetVolumeSize", nx, ny, nz)
        ctx.call("vpSetVoxelSize", 4, 2, 2, 1)
        ctx.call("vpSetVoxelField", 0, 2, 0, vp.VP_NORM_MAX)
        ctx.call("vpSetVoxelField", 1, 1, 2, 255)
        ctx.call("vpSetRawVoxels", voxels.ctypes.data, voxels.nbytes, 4, 4 * nx, 4 * nx * ny)

        # classifier: opacity per 8-bit scalar, corrected from Δs₀ to one voxel
        values = lo + np.arange(256) * ((hi - lo) / 255.0)
        alpha = evaluate_transfer_function(tf, values)[:, 3]
        alpha = 1.0 - np.power(1.0 - alpha, volume.voxel / tf.unit_distance)
        opacity = np.ascontiguousarray(alpha, dtype=np.float32)
        ctx.keep(opacity)
        ctx.call("vpSetClassifierTable", 0, 1, opacity.ctypes.data, opacity.nbytes)
        ctx.call("vpSetd", vp.VP_MIN_VOXEL_OPACITY, float(params.min_opacity))

        # shader: one material per colour knot, weights per scalar
        knots, colours, exact = _colour_knots(tf, lo, hi, vp.MAX_MATERIALS)
        materials = len(knots)
        lights_grey = all(ln.color[0] == ln.color[1] == ln.color[2]
                          for ln in (scenario.lights or []))
        grey = bool(np.all(colours[:, 0:1] == colours)) and lights_grey
        channels = 1 if grey else 3
        shade_table = np.zeros((vp.VP_NORM_MAX + 1) * materials * channels, dtype=np.float32)
        ctx.keep(shade_table)
        if materials > 1:
            weights = np.ascontiguousarray(_hat_weights(knots, values), dtype=np.float32)
            ctx.keep(weights)
            ctx.call("vpSetLookupShader", channels, materials, 0, shade_table.ctypes.data,
                     shade_table.nbytes, 1, weights.ctypes.data, weights.nbytes)
        else:
            ctx.call("vpSetLookupShader", channels, 1, 0, shade_table.ctypes.data,
                     shade_table.nbytes, 0, None, 0)
        ctx.call("vpEnable", vp.VP_LIGHT_BOTH_SIDES, 0)
        ctx.call("vpEnable", vp.VP_CLAMP_SHADE_TABLE, 0)  # vrbench does not clamp; the image does
        ctx.call("vpSetd", vp.VP_MAX_RAY_OPACITY, float(params.max_ray_opacity))

        ctx.call("vpClassifyVolume")
        prep = _Prepared(ctx=ctx, scenario=scenario, volume=volume, shape=(nz, ny, nx),
                         spacing=np.asarray(volume.spacing, dtype=np.float64),
                         channels=channels, materials=materials, mat_colours=colours,
                         shade_table=shade_table, exact_colour=exact, params=params)
        self._set_materials(prep, 1.0)
        return prep

    @staticmethod
    def _set_materials(prep: _Prepared, light_scale: float) -> None:
        from vrbench_renderers import _volpack_ctypes as vp

        sh = prep.scenario.shading
        ctx = prep.ctx
        for m, c in enumerate(prep.mat_colours):
            mat = vp.VP_MATERIAL0 + m
            if prep.scenario.shaded:
                amb = sh.ka * sh.ambient * c
                dif = sh.kd * light_scale * c
                spec = np.full(3, sh.ks * light_scale)
                ns = sh.ns
            else:
                amb, dif, spec, ns = c, np.zeros(3), np.zeros(3), 1.0
            ctx.call("vpSetMaterial", mat, vp.VP_AMBIENT, vp.VP_BOTH_SIDES, *map(float, amb))
            ctx.call("vpSetMaterial", mat, vp.VP_DIFFUSE, vp.VP_BOTH_SIDES, *map(float, dif))
            ctx.call("vpSetMaterial", mat, vp.VP_SPECULAR, vp.VP_BOTH_SIDES, *map(float, spec))
            ctx.call("vpSetMaterial", mat, vp.VP_SHINYNESS, vp.VP_BOTH_SIDES, float(ns), 0.0, 0.0)

    # -- per view ----------------------------------------------------------------------------
    def render(self, prepared, camera, width, height):
        """Set lights, shade table and view for one camera, render, convert to float RGBA."""
        from vrbench_renderers import _volpack_ctypes as vp

        if camera.projection != "orthographic":
            raise ValueError("VolPack renders parallel projections only")
        p = prepared
        ctx, scen = p.ctx, p.scenario
        nz, ny, nx = p.shape
        s = p.spacing

        rot = np.eye(4)
        rot[0, :3], rot[1, :3], rot[2, :3] = camera.right, camera.up, camera.view_direction
        # object coords u = (i - n/2) / maxdim  ->  world p = i*s - (n-1)*s/2 = maxdim*s*u + s/2
        maxdim = max(nx, ny, nz)
        obj_to_world = np.eye(4)
        obj_to_world[:3, :3] = np.diag(maxdim * s)
        obj_to_world[:3, 3] = 0.5 * s
        model = np.ascontiguousarray(rot @ obj_to_world, dtype=np.float64)
        rot = np.ascontiguousarray(rot, dtype=np.float64)

        # lights in the eye frame, set while MODEL is the identity (vpSetLight applies MODEL)
        ctx.call("vpCurrentMatrix", vp.VP_MODEL)
        ctx.call("vpIdentityMatrix")
        lights = scen.lights if scen.shaded else []
        il = [np.asarray(ln.color, dtype=np.float64) * ln.intensity for ln in lights]
        scale = max([1.0] + [float(c.max()) for c in il])
        if scale != getattr(p, "_light_scale", 1.0):
            self._set_materials(p, scale)
            p._light_scale = scale
        for n in range(vp.VP_MAX_LIGHTS):
            ctx.call("vpEnable", vp.VP_LIGHT0 + n, 1 if n < len(lights) else 0)
        for n, (light, col) in enumerate(zip(lights, il, strict=True)):
            d = np.asarray(light.direction, dtype=np.float64)
            if light.frame == "world":
                d = camera.world_to_eye(d)
            ctx.call("vpSetLight", vp.VP_LIGHT0 + n, vp.VP_DIRECTION, *map(float, d))
            ctx.call("vpSetLight", vp.VP_LIGHT0 + n, vp.VP_COLOR, *map(float, col / scale))
        # the shade table needs MODEL = pure rotation (it inverts MODEL for L and V)
        ctx.call("vpSetMatrix", rot.ctypes.data)
        ctx.call("vpShadeTable")
        ctx.call("vpSetMatrix", model.ctypes.data)

        short = min(width, height)
        h = camera.half_extent
        hx, hy = h * width / short, h * height / short
        depth = camera.radius * 1.01 + float(s.max())
        # VolPack composites with the viewer at -z of its eye space (see _volpack_ctypes), while
        # the MODEL matrix maps into vrbench's eye frame, +z towards the viewer (the frame its
        # shade table assumes): VIEW mirrors z, so the slices are composited from the camera's
        # side. x and y, hence the image, are unchanged.
        ctx.call("vpCurrentMatrix", vp.VP_VIEW)
        ctx.call("vpSetMatrix", _MIRROR_Z.ctypes.data)
        ctx.call("vpCurrentMatrix", vp.VP_PROJECT)
        ctx.call("vpIdentityMatrix")
        # VolPack puts pixel i's centre at image coordinate i, vrbench at i + 0.5: shift the
        # window by half a pixel in x and y (measured; see tests/test_peers.py)
        dx, dy = hx / width, hy / height
        ctx.call("vpWindow", vp.VP_PARALLEL, -hx + dx, hx + dx, -hy + dy, hy + dy, -depth, depth)
        ctx.call("vpCurrentMatrix", vp.VP_MODEL)

        # the image buffer lives in the prepared state: VolPack keeps the pointer after the call
        nchan = 2 if p.channels == 1 else 4
        if p.image_buffer is None or p.image_buffer.shape != (height, width, nchan):
            p.image_buffer = np.zeros((height, width, nchan), dtype=np.uint8)
            p.ctx.keep(p.image_buffer)
        buf = p.image_buffer
        ctx.call("vpSetImage", buf.ctypes.data, width, height, nchan * width,
                 vp.VP_LUMINANCEA if p.channels == 1 else vp.VP_RGBA)
        ctx.call("vpRenderClassifiedVolume")

        src = _BYTE_TO_FLOAT[buf[::-1]]
        if p.channels == 1:
            img = np.empty((height, width, 4), dtype=np.float32)
            img[..., 0:3] = src[..., 0:1]
            img[..., 3] = src[..., 1]
        else:
            img = src
        counters = {
            "volpack_view_axis": float(ctx.geti(vp.VP_VIEW_AXIS)),
            "volpack_intermediate_pixels": float(ctx.geti(vp.VP_INTERMEDIATE_WIDTH)
                                         * ctx.geti(vp.VP_INTERMEDIATE_HEIGHT)),
            "volpack_sample_spacing_voxels": _sample_spacing(camera, s),
        }
        return RenderOutput(image=img, counters=counters)


def _sample_spacing(camera, spacing) -> float:
    """Distance between VolPack's slice samples along a ray, in voxels (1 axis-on .. 1.73)."""
    d = np.abs(np.asarray(camera.view_direction) / spacing)  # direction in index units
    k = int(np.argmax(d))
    step_index = d / d[k]  # one slice along the principal axis
    return float(np.linalg.norm(step_index * spacing) / min(spacing)) if math.isfinite(
        d[k]) else 1.0
