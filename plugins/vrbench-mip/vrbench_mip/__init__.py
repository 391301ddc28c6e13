"""vrbench-mip: a maximum intensity projection renderer, an example third-party vrbench plugin.

Registered in ``pyproject.toml`` as ``mip = "vrbench_mip:MIPRenderer"`` in the entry-point
group ``vrbench.renderers``. Importing this module imports no numba: the kernel lives in
:mod:`vrbench_mip._kernels` and is imported on first use.

The model
    Each pixel ray (``camera.pixel_rays``) is clipped to the box spanned by the first and last
    voxel centres and sampled trilinearly every ``step`` voxels, at ``t = t_entry + k * ds``
    (``ds = step * volume.voxel``, world units). The largest sample value ``f_max`` is looked up
    in the scenario's transfer function (the 4096-entry table of
    :func:`vrbench.classification.build_lookup_table`, linearly interpolated) and written as
    premultiplied RGBA: ``alpha = opacity(f_max)``, ``rgb = colour(f_max) * alpha``. Rays that
    miss the box are empty.
No opacity correction
    MIP is not a compositing model: there is one "sample" per ray, so the transfer function's
    ``unit_distance`` is not used and the image does not scale with ``step`` (only the maximum
    found does, converging as ``step`` shrinks).
No shading
    The renderer declares shading model 'none' only (``capabilities``), so the runner marks
    shaded scenarios ``unsupported`` for it instead of rendering them unshaded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import Field

from vrbench.capabilities import Capabilities, ShadingModel
from vrbench.renderer import Renderer, RendererParams, RendererTraits, RenderOutput
from vrbench.workload import MAX_STEP_VOXELS, MIN_STEP_VOXELS, check_samples_per_ray

__version__ = "0.1.0"
__all__ = ["MIPParams", "MIPPrepared", "MIPRenderer"]


class MIPParams(RendererParams):
    """Parameters of the ``mip`` renderer."""

    step: float = Field(0.5, ge=MIN_STEP_VOXELS, le=MAX_STEP_VOXELS,
                        description="Sample distance along the ray in voxels (multiples of the "
                        "smallest spacing), in [0.001, 64]; smaller finds the maximum more "
                        "exactly.")


@dataclass(frozen=True)
class MIPPrepared:
    """View-independent state: the data, the lookup table and the sample distance.

    Attributes
    ----------
    data : ndarray
        float32 ``(nz, ny, nx)`` values (the volume's own array, never written).
    spacing : tuple of float
        Voxel spacing ``(sx, sy, sz)``.
    lut_rgba : ndarray
        float32 ``(4096, 4)`` transfer function table (colour not opacity-weighted).
    lut_lo, lut_scale : float
        Table index of a value ``f`` is ``(f - lut_lo) * lut_scale``.
    ds : float
        Sample distance in world units.
    """

    data: np.ndarray
    spacing: tuple[float, float, float]
    lut_rgba: np.ndarray
    lut_lo: float
    lut_scale: float
    ds: float


class MIPRenderer(Renderer):
    """Maximum intensity projection: the TF-classified maximum of trilinear samples per ray."""

    name = "mip"
    summary = "Maximum intensity projection (numba, trilinear samples, TF-classified maximum)"
    traits = RendererTraits(algorithm="maximum intensity projection", classification="post",
                            opacity_weighted=True, kernel="trilinear",
                            acceleration="none (every sample inside the box)",
                            precision="float32")
    # MIP takes the maximum, it does not shade: a shaded scene would be drawn unshaded
    capabilities = Capabilities(shading_models={ShadingModel.NONE})
    Params = MIPParams

    def prepare(self, volume, scenario, params: MIPParams) -> MIPPrepared:
        """Build the transfer-function table; nothing else is view-independent."""
        from vrbench.classification import build_lookup_table

        check_samples_per_ray(volume, params.step, "mip", "step")
        if min(volume.shape) < 2:
            raise ValueError(f"mip needs at least 2 voxels along every axis, got {volume.shape} "
                             "(z, y, x)")
        lut = build_lookup_table(scenario.classification, volume)
        return MIPPrepared(data=volume.data, spacing=volume.spacing,
                           lut_rgba=np.ascontiguousarray(lut.rgba, dtype=np.float32),
                           lut_lo=float(lut.lo), lut_scale=float(lut.scale),
                           ds=float(params.step * volume.voxel))

    def render(self, prepared: MIPPrepared, camera, width: int, height: int) -> RenderOutput:
        """Render one view into float32 premultiplied RGBA; counters ``rays``, ``rays_hit``,
        ``samples``."""
        from vrbench.camera import world_to_index_transform
        from vrbench_mip import _kernels

        origins, dirs = camera.pixel_rays(width, height)
        n = width * height
        scale, offset = world_to_index_transform(prepared.data.shape, prepared.spacing)
        # index-space ray: p_idx(t) = o_idx + t * d_idx with t in world units
        o_idx = np.ascontiguousarray(origins.reshape(n, 3) * scale + offset)
        d_idx = np.ascontiguousarray(dirs.reshape(n, 3) * scale)
        image = np.zeros((n, 4), dtype=np.float32)
        samples = np.zeros(n, dtype=np.int64)
        _kernels.mip_rays(o_idx, d_idx, prepared.data, prepared.ds, prepared.lut_rgba,
                          prepared.lut_lo, prepared.lut_scale, image, samples)
        return RenderOutput(image=image.reshape(height, width, 4),
                            counters={"rays": n, "rays_hit": int((samples > 0).sum()),
                                      "samples_reconstructed": int(samples.sum())})
