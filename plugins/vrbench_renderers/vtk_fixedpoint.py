"""VTK's CPU raycaster (``vtkFixedPointVolumeRayCastMapper``) as a vrbench peer, offscreen via EGL.

vtk is imported only in :meth:`VTKFixedPointRenderer.prepare` (after setting
``VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow``), so listing plugins stays fast.

Mapping of a vrbench scene (see ``vrbench/camera.py`` for the conventions):

Data
    ``vtkImageData`` of dimensions ``(nx, ny, nz)`` over the voxels in their stored integer
    type (uint8, uint16, int16) when they have one, else float32 (``data[z, y, x]``
    raveled in C order is VTK's x-fastest order), the volume's spacing and origin
    ``-((n - 1) * s) / 2`` so that the voxel-centre box is centred at the world origin.
Classification
    ``vtkPiecewiseFunction`` from the opacity points and ``vtkColorTransferFunction`` (RGB) from
    the colour points, both clamped (constant beyond the end points, as vrbench's TFs are);
    ``SetScalarOpacityUnitDistance(Δs₀)``. Post-classified, trilinear. VTK maps the scalar range
    into 15-bit fixed point and its colour/opacity tables; gradients are VTK's own central
    differences, encoded (direction table + 8-bit magnitude), not vrbench's float gradients.
Shading
    ``ShadeOn`` with ``ka, kd, ks, ns`` when the scene is Phong-shaded (off otherwise). VTK's
    ambient term is ``ka * light ambient colour * intensity`` summed over lights, and a light's
    ambient colour defaults to black, so each light gets ambient colour ``Ia / n_lights`` and
    diffuse/specular colour ``color * intensity`` (intensity 1). Lights are directional
    (``Positional=False``) scene lights set per view from the world-frame directions vrbench
    resolves for the camera, so eye-frame lights (headlights) follow the view.
View
    ``vtkCamera`` at the vrbench eye looking at the origin with vrbench's up vector;
    orthographic: ``ParallelProjection`` with ``ParallelScale`` = half the image height in world
    units (``camera.half_extent`` scaled when the height is not the shorter side);
    perspective: ``ViewAngle`` across the height. Clipping range covers the bounding sphere.
Sampling
    ``SampleDistance = sample_distance * voxel`` with automatic and interactive adjustment off,
    image sample distance 1 (one ray per pixel).
Image
    Read back as float RGBA from the offscreen window (black background, background alpha 0);
    VTK's buffer is bottom-up and is flipped. The framebuffer's alpha carries the volume's
    accumulated opacity on this EGL context (VTK composites its ray-cast image with
    premultiplied blending), which ``tests/test_peers.py`` checks against the reference.
Limits
    The image is slightly magnified against vrbench's camera, by about 1.7 pixels over the
    image height whatever its size: two blobs 0.7 of the half-width left and right of the
    centre come out 1.030x as far apart as in the reference at 64x64, 1.017x at 96x96, 1.013x
    at 128x128 and 1.0066x at 256x256 (the raycaster: 1.0000x), with ``ParallelScale`` set
    exactly to the half height. The mapper renders into its own ray-cast image over the
    volume's projected bounds and draws it as a texture; the cause was not pinned down, so it
    is stated here rather than compensated. This, not the opacity, is the "about 5 % more
    opacity than the oracle" seen on the translucent 48^3 sphere shell at 64x64: per ray the
    optical depth inside the shell is within 1 % of the reference's (median ratio 0.99) and the
    excess alpha (4.3 % of the total) sits in a ring just outside the silhouette. Through a
    box of constant opacity VTK's rays integrate one sample fewer than the box is long
    (31 of 32 voxels' optical depth on a 33^3 box).
"""

from __future__ import annotations

import importlib.util
import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import Field

from vrbench.capabilities import Capabilities, GradientKind
from vrbench.renderer import Renderer, RendererParams, RendererTraits, RenderOutput
from vrbench.workload import MAX_STEP_VOXELS, MIN_STEP_VOXELS, check_samples_per_ray


class VTKFixedPointParams(RendererParams):
    """Parameters of the VTK fixed-point raycaster peer."""

    sample_distance: float = Field(
        1.0, ge=MIN_STEP_VOXELS, le=MAX_STEP_VOXELS, description="Ray sample distance in "
        "voxels (multiples of the smallest spacing), in [0.001, 64]; VTK's SampleDistance, with "
        "auto-adjustment off.")
    threads: int = Field(2, ge=1, le=256, description="Number of VTK worker threads.")


def _import_vtk():
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import vtkmodules.vtkRenderingVolumeOpenGL2  # noqa: F401 - registers volume overrides
    from vtkmodules import (
        vtkCommonCore,
        vtkCommonDataModel,
        vtkRenderingCore,
        vtkRenderingOpenGL2,  # noqa: F401 - registers the OpenGL backend
        vtkRenderingVolume,
    )
    from vtkmodules.util import numpy_support

    return vtkCommonCore, vtkCommonDataModel, vtkRenderingCore, vtkRenderingVolume, numpy_support


@dataclass
class _Prepared:
    vtk: Any
    window: Any
    renderer: Any
    mapper: Any
    volume_actor: Any
    image: Any
    scenario: Any
    lights: list = field(default_factory=list)
    size: tuple = (0, 0)
    buffer: Any = None


class VTKFixedPointRenderer(Renderer):
    """VTK 9 ``vtkFixedPointVolumeRayCastMapper``: CPU raycasting, offscreen through EGL."""

    name = "vtk-fixedpoint"
    summary = "VTK vtkFixedPointVolumeRayCastMapper (CPU raycaster, 15-bit fixed point), EGL"
    traits = RendererTraits(
        algorithm="raycasting", classification="post", opacity_weighted=True,
        kernel="trilinear", acceleration="early ray termination + space leaping",
        precision="fixed-point")
    capabilities = Capabilities(gradients={GradientKind.CENTRAL_DIFFERENCE},
                                sampling={"name": "sample_distance"})
    Params = VTKFixedPointParams

    @classmethod
    def unavailable_reason(cls) -> str | None:
        """``None`` when the vtk package is importable, else the install hint."""
        try:
            found = importlib.util.find_spec("vtk") is not None
        except (ImportError, ValueError):
            found = False
        return None if found else "the vtk package is not installed: pip install vrbench[peers]"

    def prepare(self, volume, scenario, params):
        """Build image data, transfer functions, property, mapper and the offscreen window."""
        check_samples_per_ray(volume, params.sample_distance, self.name, "sample_distance")
        if min(volume.shape) < 2:  # VTK's mapper crashes (SIGSEGV) on a one-voxel axis
            raise ValueError(f"vtk-fixedpoint needs at least 2 voxels along every axis, got "
                             f"{volume.shape} (z, y, x)")
        core, datamodel, rendering, volmod, nps = _import_vtk()
        nz, ny, nx = volume.shape
        sx, sy, sz = volume.spacing

        image = datamodel.vtkImageData()
        image.SetDimensions(nx, ny, nz)
        image.SetSpacing(sx, sy, sz)
        image.SetOrigin(-(nx - 1) * sx / 2.0, -(ny - 1) * sy / 2.0, -(nz - 1) * sz / 2.0)
        # Hand VTK the voxels in their stored integer type when they have one: that is how
        # VTK is used in practice, and its fixed-point mapper then indexes its tables directly
        # instead of rescaling float scalars (faster, and no extra quantisation).
        native = {"uint8": (np.uint8, core.VTK_UNSIGNED_CHAR),
                  "uint16": (np.uint16, core.VTK_UNSIGNED_SHORT),
                  "int16": (np.int16, core.VTK_SHORT)}.get(volume.source_dtype)
        if native is not None and np.array_equal(volume.data, np.round(volume.data)):
            flat = np.ascontiguousarray(volume.data, dtype=native[0]).ravel()
            scalars = nps.numpy_to_vtk(flat, deep=True, array_type=native[1])
        else:
            flat = np.ascontiguousarray(volume.data, dtype=np.float32).ravel()
            scalars = nps.numpy_to_vtk(flat, deep=True, array_type=core.VTK_FLOAT)
        scalars.SetName("density")
        image.GetPointData().SetScalars(scalars)

        tf = scenario.classification
        opacity = datamodel.vtkPiecewiseFunction()
        for value, alpha in tf.opacity:
            opacity.AddPoint(float(value), float(alpha))
        opacity.ClampingOn()
        colour = rendering.vtkColorTransferFunction()
        for value, r, g, b in tf.color:
            colour.AddRGBPoint(float(value), float(r), float(g), float(b))
        colour.ClampingOn()

        prop = rendering.vtkVolumeProperty()
        prop.SetScalarOpacity(opacity)
        prop.SetColor(colour)
        prop.SetScalarOpacityUnitDistance(float(tf.unit_distance))
        prop.SetInterpolationTypeToLinear()
        prop.IndependentComponentsOn()
        if scenario.shaded:
            sh = scenario.shading
            prop.ShadeOn()
            prop.SetAmbient(sh.ka)
            prop.SetDiffuse(sh.kd)
            prop.SetSpecular(sh.ks)
            prop.SetSpecularPower(sh.ns)
        else:
            prop.ShadeOff()

        mapper = volmod.vtkFixedPointVolumeRayCastMapper()
        mapper.SetInputData(image)
        mapper.AutoAdjustSampleDistancesOff()
        mapper.LockSampleDistanceToInputSpacingOff()
        step = params.sample_distance * volume.voxel
        mapper.SetSampleDistance(step)
        mapper.SetInteractiveSampleDistance(step)
        mapper.SetImageSampleDistance(1.0)
        mapper.SetMinimumImageSampleDistance(1.0)
        mapper.SetMaximumImageSampleDistance(1.0)
        mapper.SetNumberOfThreads(params.threads)

        actor = rendering.vtkVolume()
        actor.SetMapper(mapper)
        actor.SetProperty(prop)

        ren = rendering.vtkRenderer()
        ren.SetBackground(0.0, 0.0, 0.0)
        ren.SetBackgroundAlpha(0.0)
        ren.AutomaticLightCreationOff()
        ren.RemoveAllLights()
        ren.AddVolume(actor)
        lights = []
        if scenario.shaded:
            n = len(scenario.lights)
            ia = scenario.shading.ambient / n
            for light in scenario.lights:
                vl = rendering.vtkLight()
                vl.SetLightTypeToSceneLight()
                vl.SetPositional(False)
                vl.SetIntensity(1.0)
                il = [c * light.intensity for c in light.color]
                vl.SetDiffuseColor(*il)
                vl.SetSpecularColor(*il)
                vl.SetAmbientColor(ia, ia, ia)
                vl.SetFocalPoint(0.0, 0.0, 0.0)
                ren.AddLight(vl)
                lights.append(vl)

        window = rendering.vtkRenderWindow()
        window.SetOffScreenRendering(1)
        window.SetAlphaBitPlanes(1)
        window.SetMultiSamples(0)
        window.AddRenderer(ren)
        window.SetSize(64, 64)
        return _Prepared(vtk=(core, rendering), window=window, renderer=ren, mapper=mapper,
                         volume_actor=actor, image=image, scenario=scenario, lights=lights)

    def render(self, prepared, camera, width, height):
        """Update camera and lights, ``Render()``, read back the RGBA buffer."""
        p = prepared
        core, _rendering = p.vtk
        if p.size != (width, height):
            p.window.SetSize(width, height)
            p.size = (width, height)
            p.buffer = core.vtkFloatArray()
        cam = p.renderer.GetActiveCamera()
        short = min(width, height)
        dist = camera.eye_distance if camera.projection == "perspective" else \
            2.0 * camera.radius + 1.0
        eye = camera.view_direction * dist
        cam.SetFocalPoint(0.0, 0.0, 0.0)
        cam.SetPosition(*map(float, eye))
        cam.SetViewUp(*map(float, camera.up))
        if camera.projection == "perspective":
            cam.ParallelProjectionOff()
            cam.SetViewAngle(math.degrees(2.0 * math.atan(camera.half_extent * height / short)))
        else:
            cam.ParallelProjectionOn()
            cam.SetParallelScale(camera.half_extent * height / short)
        cam.SetClippingRange(max(dist - 1.01 * camera.radius, 1e-3 * dist),
                             dist + 1.01 * camera.radius)
        if p.lights:
            from vrbench.classification import shading_arrays

            dirs = shading_arrays(p.scenario, camera).light_dirs
            for vl, d in zip(p.lights, dirs, strict=True):
                vl.SetPosition(*map(float, d))
        p.window.Render()
        p.window.GetRGBAPixelData(0, 0, width - 1, height - 1, 0, p.buffer, 0)
        from vtkmodules.util import numpy_support

        img = numpy_support.vtk_to_numpy(p.buffer).reshape(height, width, 4)[::-1]
        return RenderOutput(image=np.ascontiguousarray(img, dtype=np.float32))
