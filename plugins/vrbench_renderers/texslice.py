"""``texslice``: 3D texture slicing (Cabral et al. 1994), the texture-mapping hardware pipeline of
the study (Meissner et al. 2000, §3.4) emulated on the CPU.

The pipeline, as the SGI hardware ran it:

Texture
    Pre-classified RGBA at the grid points: the transfer function's colour and opacity of each
    voxel's value (the colour is defined also where the opacity is 0: that is what bleeds).
    Colours are **not** opacity-weighted by default, as the paper chose for its hardware
    ("the opacity-weighting reduces the color values below the resolution of the framebuffer
    when the opacities are low"); ``opacity_weighted = true`` stores ``alpha * colour``. The
    opacity is corrected for the distance between slices along a ray (``opacity_correction``).
Shading
    The paper puts TEX in the Pre-DVRI group ("pre-classified, pre-shaded"): the volume is
    classified *and shaded* at the grid points with the same Phong model (eq. 9) as the other
    renderers, and the texture interpolates the shaded colours (Van Gelder and Kim's 3D-texture
    shading, ref. [43] of the paper). Because the scenes light with a headlight that follows the
    camera, the shading is redone at the grid points for every view (the texture is rebuilt and,
    on the hardware, reloaded) and that step is part of the frame time. An unshaded scene with
    view-aligned slices has a view-independent texture, built once in ``prepare``.
Slicing
    ``view-aligned``: planes perpendicular to the viewing direction every ``slice_spacing``
    voxels (anchored at the volume's centre), each clipped to the box of the voxel centres (the
    proxy polygon), projected and rasterised: every pixel centre inside the polygon is a
    fragment. ``object-aligned``: the planes of the grid axis most parallel to the view (the
    2D-texture-stack method), every ``slice_spacing`` voxels from the first grid plane; the
    stack switches where the principal axis does, and so does the image (popping). The opacity
    correction of object-aligned slices follows the distance between slices along the rays,
    ``spacing / |cos|`` of the angle between the view and the axis.
Fragments and blending
    Each fragment samples the four texture channels trilinearly at its point on the plane
    (clamped to the texture's edge) and is blended back to front, ``C = a c + (1 - a) C``
    (``a c + (1 - a) C`` with ``a c`` from the texture when opacity-weighted), ``A = a + (1 - a)
    A``, into a framebuffer of ``framebuffer_bits`` per channel. With 8, 10, 12 or 16 bits the
    fragment's RGBA and every blended result are clamped to [0, 1] and rounded to the nearest of
    the ``2 ** bits`` levels, after every slice, as the hardware's framebuffer stored them;
    ``"float"`` keeps float32 and does not clamp. The texture itself stays float32 (the study is
    the framebuffer's precision). Brute force: no early termination, no empty-space skipping;
    every fragment of every polygon is blended.

The framebuffer starts transparent black and holds premultiplied colour (back-to-front *over*
accumulates ``sum a_i c_i prod (1 - a_j)``), which is what ``render`` returns. Perspective
views slice with the same planes (as the hardware did): the distance between samples along an
off-centre ray is then ``spacing / cos`` of its angle, with the opacity corrected for
``spacing``.

Counters (:mod:`vrbench.counters`): ``slices`` (proxy polygons that cut the box),
``fragments`` (fragments blended), ``samples_shaded`` (grid points shaded for the view, 0 for
an unshaded scene); its own: ``texslice_texels_built`` (texels of the texture built for this
view, 0 when the texture was built in ``prepare``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import Field

from vrbench.capabilities import Capabilities, GradientKind
from vrbench.renderer import Renderer, RendererParams, RendererTraits, RenderOutput

BAND = 8  # image rows per parallel work item
FRAMEBUFFER_BITS = (8, 10, 12, 16)


class TexsliceParams(RendererParams):
    """Parameters of the ``texslice`` renderer."""

    slice_spacing: float = Field(1.0, gt=0, description="Distance between slices in voxels "
                                 "(multiples of the smallest spacing).")
    framebuffer_bits: Literal[8, 10, 12, 16, "float"] = Field(
        8, description="Precision of each framebuffer channel: 8, 10, 12 or 16 bits (fragments "
        "and blended results rounded after every slice) or 'float' (float32).")
    opacity_weighted: bool = Field(False, description="Store opacity-weighted colours in the "
                                   "texture (false: colour and opacity interpolated apart, as "
                                   "the paper's hardware did).")
    opacity_correction: bool = Field(True, description="Correct the transfer function's "
                                     "opacity for the distance between slices along a ray "
                                     "(false: use it as the opacity of one slice).")
    slicing: Literal["view-aligned", "object-aligned"] = Field(
        "view-aligned", description="'view-aligned': planes perpendicular to the view (3D "
        "texture). 'object-aligned': the grid planes of the principal axis (2D texture "
        "stacks, with popping where the axis switches).")


@dataclass
class TexslicePrepared:
    """View-independent state of ``texslice``.

    Attributes
    ----------
    base : ndarray
        float32 ``(4, nz, ny, nx)``: the transfer function's colour (not opacity-weighted) and
        opacity per unit distance at every grid point.
    gradients : ndarray
        float32 ``(3, nz, ny, nx)`` grid-point gradients (world units) of a shaded scene, else
        a dummy.
    texture : ndarray or None
        float32 ``(4, nz, ny, nx)`` texture when it does not depend on the view (unshaded,
        view-aligned), else ``None`` (built per view).
    """

    volume: Any
    scenario: Any
    params: TexsliceParams
    base: np.ndarray
    gradients: np.ndarray
    texture: np.ndarray | None
    gradient_tolerance: float


def _levels(bits) -> int:
    return 0 if bits == "float" else 2 ** int(bits) - 1


class TexsliceRenderer(Renderer):
    """3D texture slicing: pre-classified RGBA texture, view-aligned proxy polygons, trilinear
    fragments, back-to-front blending into an 8-16-bit or float framebuffer (numba)."""

    name = "texslice"
    summary = ("3D texture slicing emulated on the CPU (pre-classified, not opacity-weighted, "
               "8-16-bit framebuffer rounded per slice, brute force)")
    traits = RendererTraits(algorithm="3D texture slicing", classification="pre",
                            opacity_weighted=False, kernel="trilinear",
                            acceleration="none (brute force, as the graphics hardware)",
                            precision="8-bit")
    capabilities = Capabilities(gradients={GradientKind.CENTRAL_DIFFERENCE},
                                sampling={"name": "slice_spacing"})
    Params = TexsliceParams

    def prepare(self, volume, scenario, params) -> TexslicePrepared:
        """Classify the grid points; their gradients for a shaded scene; the texture when it
        is view-independent."""
        from vrbench.classification import evaluate_transfer_function
        from vrbench_renderers import _texslice_kernels as tk

        if min(volume.shape) < 2:
            raise ValueError(f"texslice needs at least 2 voxels along every axis, got "
                             f"{volume.shape} (z, y, x)")
        data = volume.data
        rgba = evaluate_transfer_function(scenario.classification, data)
        base = np.ascontiguousarray(np.moveaxis(rgba, -1, 0), dtype=np.float32)
        del rgba
        hx, hy, hz = (float(h) for h in volume.spacing)
        if scenario.shaded:
            gradients = np.empty((3,) + tuple(volume.shape), dtype=np.float32)
            tk.grid_gradients(data, np.float32(hx), np.float32(hy), np.float32(hz), gradients)
        else:
            gradients = np.zeros((3, 1, 1, 1), dtype=np.float32)
        span = max(abs(volume.value_range[1] - volume.value_range[0]),
                   float(np.abs(data).max()), 1e-30)
        gtol = 1e-12 * span / volume.voxel
        prepared = TexslicePrepared(volume, scenario, params, base, gradients, None, gtol)
        if not scenario.shaded and params.slicing == "view-aligned":
            prepared.texture = _build_texture(prepared, None, self._exponent(prepared, None))
        return prepared

    @staticmethod
    def _exponent(prepared: TexslicePrepared, cos_axis: float | None) -> float:
        """Opacity-correction exponent: slice distance along a ray in unit distances."""
        prm = prepared.params
        if not prm.opacity_correction:
            return 1.0
        ds = prm.slice_spacing * prepared.volume.voxel
        if cos_axis is not None:
            ds = ds / cos_axis
        return ds / float(prepared.scenario.classification.unit_distance)

    def render(self, prepared: TexslicePrepared, camera, width, height) -> RenderOutput:
        """Render one view; returns the image and the work counters."""
        from numba import parallel_chunksize

        from vrbench.camera import Camera, world_to_index_transform
        from vrbench_renderers import _texslice_kernels as tk

        vol, prm = prepared.volume, prepared.params
        nz, ny, nx = vol.shape
        h = np.array([(nx - 1) * vol.spacing[0], (ny - 1) * vol.spacing[1],
                      (nz - 1) * vol.spacing[2]], dtype=np.float64) / 2.0
        forward = np.asarray(camera.forward, dtype=np.float64)
        ds = prm.slice_spacing * vol.voxel
        if prm.slicing == "view-aligned":
            normal = forward.copy()
            reach = float(np.abs(normal) @ h)
            k_lo = math.ceil(-reach / ds - 1e-9)
            k_hi = math.floor(reach / ds + 1e-9)
            depths = np.arange(k_hi, k_lo - 1, -1, dtype=np.float64) * ds
            cos_axis = None
        else:
            axis = int(np.argmax(np.abs(forward)))
            sign = 1.0 if forward[axis] >= 0 else -1.0
            normal = np.zeros(3)
            normal[axis] = sign
            count = math.floor(2 * h[axis] / ds + 1e-9) + 1
            coords = -h[axis] + np.arange(count, dtype=np.float64) * ds
            depths = np.sort(sign * coords)[::-1].copy()
            cos_axis = abs(float(forward[axis]))
        texture = prepared.texture
        built = 0
        if texture is None:
            texture = _build_texture(prepared, camera, self._exponent(prepared, cos_axis))
            built = int(np.prod(vol.shape))
        ucols, vrows = Camera.ndc_axes(width, height)
        scale, offset = world_to_index_transform(vol.shape, vol.spacing)
        cam = np.concatenate([camera.eye, camera.right, camera.up,
                              camera.forward]).astype(np.float64)
        persp = int(camera.projection == "perspective")
        half = float(camera.half_extent)
        verts, counts = tk.slice_polygons(normal, depths, float(h[0]), float(h[1]), float(h[2]),
                                          cam, half, persp, width, height)
        image = np.empty((height, width, 4), dtype=np.float32)
        bands = (height + BAND - 1) // BAND
        counters = np.zeros((bands, tk.N_COUNTERS), dtype=np.int64)
        tex = (texture[0], texture[1], texture[2], texture[3])
        view = (ucols, vrows, cam, half, persp, np.ascontiguousarray(scale, dtype=np.float64),
                np.ascontiguousarray(offset, dtype=np.float64))
        with parallel_chunksize(1):  # dynamic scheduling: the bands' polygon rows differ
            tk.render_view(BAND, tex, normal, depths, verts, counts, view,
                           _levels(prm.framebuffer_bits), bool(prm.opacity_weighted), image,
                           counters)
        shaded = prepared.scenario.shaded
        return RenderOutput(image=image, counters={
            "slices": float(np.count_nonzero(counts >= 3)),
            "fragments": float(counters[:, tk.C_FRAGMENTS].sum()),
            "samples_shaded": float(built if shaded else 0),
            "texslice_texels_built": float(built),
        })


def _build_texture(prepared: TexslicePrepared, camera, exponent: float) -> np.ndarray:
    """The texture for ``camera`` (``None``: unshaded, the view does not matter)."""
    from vrbench.classification import shading_arrays
    from vrbench.kernels.shading import integer_exponent
    from vrbench_renderers import _texslice_kernels as tk

    vol, sc = prepared.volume, prepared.scenario
    shaded = bool(sc.shaded) and camera is not None
    if shaded:
        sh = shading_arrays(sc, camera)
        ldirs64 = np.ascontiguousarray(sh.light_dirs, dtype=np.float64)
        lighting = (np.float32(sh.ka * sh.ambient), np.float32(sh.kd), np.float32(sh.ks),
                    np.float32(sh.ns), integer_exponent(float(sh.ns)),
                    np.float32(prepared.gradient_tolerance ** 2))
        lights = (ldirs64, ldirs64.astype(np.float32), sh.light_colors.astype(np.float32))
        view = np.asarray(camera.view_direction, dtype=np.float64)
        eye = np.asarray(camera.eye, dtype=np.float64)
        persp = camera.projection == "perspective"
    else:
        z3 = np.zeros((0, 3), dtype=np.float32)
        lighting = (np.float32(1.0), np.float32(0.0), np.float32(0.0), np.float32(1.0), 1,
                    np.float32(0.0))
        lights = (np.zeros((0, 3)), z3, z3)
        view = np.zeros(3)
        eye = np.zeros(3)
        persp = False
    nz, ny, nx = vol.shape
    world = ((nx - 1) * vol.spacing[0] / 2.0, (ny - 1) * vol.spacing[1] / 2.0,
             (nz - 1) * vol.spacing[2] / 2.0, float(vol.spacing[0]), float(vol.spacing[1]),
             float(vol.spacing[2]))
    out = np.empty_like(prepared.base)
    tk.build_texture(prepared.base, prepared.gradients, shaded, np.float32(exponent),
                     bool(prepared.params.opacity_weighted), lighting, lights, view, eye,
                     bool(persp), world, out)
    return out
