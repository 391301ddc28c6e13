"""The conformance kit (vrbench.testing): it passes a correct renderer, catches deliberately broken
ones with a message naming the problem, and every installed built-in renderer passes it."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ConfigDict, Field

from vrbench.camera import Camera, world_to_index_transform
from vrbench.capabilities import Capabilities, ShadingModel
from vrbench.classification import correct_opacity, evaluate_transfer_function
from vrbench.plugins import default_renderer_registry
from vrbench.renderer import Renderer, RendererParams, RendererTraits, RenderOutput
from vrbench.testing import (
    CHECK_SIZE,
    FRONT_BACK_FACES,
    FRONT_BACK_MAGNIFICATION,
    FRONT_BACK_SIZE,
    FRONT_BACK_VIEWS,
    check_renderer,
    front_back_expectation,
    front_back_volume,
)

FRONT_BACK = "each view shows the face towards the camera, in its place"


# -- a small, obviously correct numpy renderer (the kit must pass it) ---------------------------
def trilinear(data: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Trilinear values at index coordinates ``p[..., (x, y, z)]`` (clamped to the grid)."""
    nz, ny, nx = data.shape
    x = np.clip(p[..., 0], 0, nx - 1)
    y = np.clip(p[..., 1], 0, ny - 1)
    z = np.clip(p[..., 2], 0, nz - 1)
    i = np.minimum(x.astype(int), nx - 2)
    j = np.minimum(y.astype(int), ny - 2)
    k = np.minimum(z.astype(int), nz - 2)
    fx, fy, fz = x - i, y - j, z - k
    d = data.astype(np.float64)
    c0 = (d[k, j, i] * (1 - fx) + d[k, j, i + 1] * fx) * (1 - fy) + (
        d[k, j + 1, i] * (1 - fx) + d[k, j + 1, i + 1] * fx) * fy
    c1 = (d[k + 1, j, i] * (1 - fx) + d[k + 1, j, i + 1] * fx) * (1 - fy) + (
        d[k + 1, j + 1, i] * (1 - fx) + d[k + 1, j + 1, i + 1] * fx) * fy
    return c0 * (1 - fz) + c1 * fz


class NumpyParams(RendererParams):
    step: float = Field(1.0, gt=0, description="Sample distance in voxels.")


class NumpyRaymarcher(Renderer):
    """Unshaded, post-classified emission-absorption raymarcher in plain numpy."""

    name = "numpy-raymarcher"
    summary = "test renderer"
    traits = RendererTraits(algorithm="raycasting", classification="post", kernel="trilinear",
                            acceleration="none", precision="float64")
    capabilities = Capabilities(shading_models={ShadingModel.NONE})
    Params = NumpyParams

    def prepare(self, volume, scenario, params):
        return {"data": volume.data, "shape": volume.shape, "spacing": volume.spacing,
                "tf": scenario.classification, "ds": params.step * volume.voxel}

    def composite(self, prepared, camera, width, height) -> np.ndarray:
        o, d = camera.pixel_rays(width, height)
        scale, offset = world_to_index_transform(prepared["shape"], prepared["spacing"])
        oi, di = o * scale + offset, d * scale
        hi = np.array(prepared["shape"][::-1], dtype=np.float64) - 1
        with np.errstate(divide="ignore", invalid="ignore"):
            ta, tb = (0 - oi) / di, (hi - oi) / di
        t0 = np.nanmax(np.where(np.isfinite(ta), np.minimum(ta, tb), -np.inf), axis=-1)
        t1 = np.nanmin(np.where(np.isfinite(tb), np.maximum(ta, tb), np.inf), axis=-1)
        # a ray parallel to a face misses the box unless it lies between the two faces
        outside = (di == 0) & ((oi < 0) | (oi > hi))
        t1 = np.where(outside.any(axis=-1), -np.inf, t1)
        t0 = np.maximum(t0, 0)
        ds = prepared["ds"]
        n = int(np.ceil(2 * camera.radius / ds)) + 2
        t = t0[..., None] + ds * np.arange(n)
        inside = t <= t1[..., None]
        values = trilinear(prepared["data"], oi[..., None, :] + t[..., None] * di[..., None, :])
        rgba = evaluate_transfer_function(prepared["tf"], values)
        a = correct_opacity(rgba[..., 3], ds, prepared["tf"].unit_distance) * inside
        image = np.zeros((height, width, 4))
        for s in range(n):
            w = (1 - image[..., 3]) * a[..., s]
            image[..., :3] += w[..., None] * rgba[..., s, :3]
            image[..., 3] += w
        return image

    def render(self, prepared, camera, width, height):
        image = self.composite(prepared, camera, width, height)
        return RenderOutput(image.astype(np.float32),
                            {"samples_reconstructed": float(width * height)})


# -- deliberately broken renderers --------------------------------------------------------------
class ReturnsFloat64(NumpyRaymarcher):
    def render(self, prepared, camera, width, height):
        return RenderOutput(self.composite(prepared, camera, width, height), {})


class ReturnsNaN(NumpyRaymarcher):
    def render(self, prepared, camera, width, height):
        out = super().render(prepared, camera, width, height)
        out.image[height // 2, width // 2, 0] = np.nan
        return out


class StraightColour(NumpyRaymarcher):
    """Divides the colour by alpha: straight, not premultiplied."""

    def render(self, prepared, camera, width, height):
        img = self.composite(prepared, camera, width, height)
        a = img[..., 3:]
        img[..., :3] = np.where(a > 0, img[..., :3] / np.maximum(a, 1e-12), 0)
        return RenderOutput(img.astype(np.float32), {})


class SwapsWidthAndHeight(NumpyRaymarcher):
    def render(self, prepared, camera, width, height):
        return super().render(prepared, camera, height, width)


class AddsHaze(NumpyRaymarcher):
    """A constant fog over the whole image: corners and the empty TF are no longer empty."""

    def render(self, prepared, camera, width, height):
        out = super().render(prepared, camera, width, height)
        out.image[..., 3] = 0.1 + 0.9 * out.image[..., 3]
        return out


class Noisy(NumpyRaymarcher):
    def render(self, prepared, camera, width, height):
        out = super().render(prepared, camera, width, height)
        out.image[..., 3] *= np.float32(1 - 1e-3 * np.random.default_rng().random())
        return out


class MutatesPrepared(NumpyRaymarcher):
    """Changes its step on every frame (renders differ depending on what came before)."""

    def render(self, prepared, camera, width, height):
        prepared["ds"] *= 1.5
        return super().render(prepared, camera, width, height)


class WritesVolume(NumpyRaymarcher):
    def prepare(self, volume, scenario, params):
        volume.data[0, 0, 0] += 1.0
        return super().prepare(volume, scenario, params)


class BadCounters(NumpyRaymarcher):
    def render(self, prepared, camera, width, height):
        return RenderOutput(super().render(prepared, camera, width, height).image,
                            {"samples": "many"})


class UnprefixedCounter(NumpyRaymarcher):
    """Reports a renderer-specific counter under a bare name another renderer could mean
    differently."""

    def render(self, prepared, camera, width, height):
        out = super().render(prepared, camera, width, height)
        return RenderOutput(out.image, dict(out.counters, samples=1.0, numpy_slabs=2.0))


class ComposesBackToFront(NumpyRaymarcher):
    """Runs the front-to-back "over" from the far end of each ray: it shows the far side."""

    def composite(self, prepared, camera, width, height):
        o, d = camera.pixel_rays(width, height)
        flipped = Camera(view_direction=-camera.view_direction, right=camera.right,
                         up=camera.up, forward=-camera.forward, radius=camera.radius,
                         magnification=camera.magnification)
        # the same rays travelled the other way: the first sample is the far one
        return super().composite(prepared, flipped, width, height)


class MirrorsLeftRight(NumpyRaymarcher):
    def render(self, prepared, camera, width, height):
        out = super().render(prepared, camera, width, height)
        return RenderOutput(np.ascontiguousarray(out.image[:, ::-1]), out.counters)


class FlipsRows(NumpyRaymarcher):
    """Returns the image bottom row first (as OpenGL read-backs come)."""

    def render(self, prepared, camera, width, height):
        out = super().render(prepared, camera, width, height)
        return RenderOutput(np.ascontiguousarray(out.image[::-1]), out.counters)


class RaisesInRender(NumpyRaymarcher):
    def render(self, prepared, camera, width, height):
        raise RuntimeError("kernel exploded")


class LooseParams(RendererParams):
    model_config = ConfigDict(extra="allow", frozen=True)
    step: float = Field(1.0, description="Sample distance in voxels.")


class AcceptsUnknownParams(NumpyRaymarcher):
    Params = LooseParams


class RequiredParams(RendererParams):
    step: float = Field(description="Sample distance in voxels (no default).")


class NeedsParams(NumpyRaymarcher):
    Params = RequiredParams


class BadTraits(NumpyRaymarcher):
    traits = {"algorithm": "raycasting"}


class BadCapabilities(NumpyRaymarcher):
    capabilities = {"projections": ["orthographic"]}


class ClaimsPhongButIgnoresIt(NumpyRaymarcher):
    """Renders the shaded scene exactly like the unshaded one, yet declares Phong."""

    capabilities = Capabilities()


class ReferenceWithoutTolerance(NumpyRaymarcher):
    traits = NumpyRaymarcher.traits.model_copy(update={"reference": True})


class Unavailable(NumpyRaymarcher):
    @classmethod
    def unavailable_reason(cls):
        return "needs libfoo (apt-get install libfoo1)"


def test_kit_passes_a_correct_renderer():
    report = check_renderer(NumpyRaymarcher)
    assert report.ok and report.failures == []
    assert report.frames >= 12
    for check in ("premultiplied (rgb <= alpha)", "same inputs give identical bits",
                  "an opaque TF covers the centre pixel",
                  "corners of an orthographic magnification-1 view are empty", FRONT_BACK):
        assert check in report.passed


@pytest.mark.parametrize(("renderer", "needles"), [
    (ReturnsFloat64, ["image is float32", "float64"]),
    (ReturnsNaN, ["image is finite", "NaN"]),
    (StraightColour, ["premultiplied (rgb <= alpha)", "rgb exceeds alpha"]),
    (SwapsWidthAndHeight, ["image shape is (height, width, 4)",
                          f"image shape ({CHECK_SIZE[0]}, {CHECK_SIZE[1]}, 4)"]),
    (AddsHaze, ["corners of an orthographic magnification-1 view are empty",
                "an all-transparent TF gives an empty image"]),
    (Noisy, ["same inputs give identical bits"]),
    (MutatesPrepared, ["render leaves the prepared state unchanged"]),
    (WritesVolume, ["the volume is not modified"]),
    (BadCounters, ["counters are a dict of str -> number", "'many'"]),
    (UnprefixedCounter, ["counters are standard or carry the renderer's prefix",
                         "['numpy_slabs', 'samples']", "numpy_raymarcher_<name>"]),
    (ComposesBackToFront, [FRONT_BACK, "depth order reversed", "view +z", "view oblique"]),
    (MirrorsLeftRight, [FRONT_BACK, "mirrored left-right"]),
    (FlipsRows, [FRONT_BACK, "mirrored top-bottom"]),
    (RaisesInRender, ["render runs", "RuntimeError: kernel exploded"]),
    (AcceptsUnknownParams, ["Params forbid unknown fields", "unknown params rejected"]),
    (NeedsParams, ["every parameter has a default", "step"]),
    (BadTraits, ["traits are a RendererTraits"]),
    (BadCapabilities, ["capabilities are a Capabilities model"]),
    (ClaimsPhongButIgnoresIt, ["declared Phong shading changes the image"]),
    (ReferenceWithoutTolerance, ["a reference renderer declares its tolerance"]),
    (Unavailable, ["available here", "libfoo1"]),
])
def test_kit_catches_a_broken_renderer(renderer, needles):
    with pytest.raises(AssertionError) as info:
        check_renderer(renderer)
    msg = str(info.value)
    assert msg.startswith("renderer 'numpy-raymarcher'"), msg
    for needle in needles:
        assert needle in msg, f"{renderer.__name__}: {needle!r} not in\n{msg}"


def test_front_back_box_tells_front_back_and_mirror_images_apart():
    """Every view of the box differs from its far side and from its mirror images on many
    judged pixels, so each of those mistakes fails the check."""
    volume = front_back_volume()
    assert len(set(volume.shape)) == 3 and len(set(volume.spacing)) == 2
    width, height = FRONT_BACK_SIZE
    for view, direction in FRONT_BACK_VIEWS.items():
        cam = Camera.looking_at_volume(direction, volume.shape, volume.spacing,
                                       magnification=FRONT_BACK_MAGNIFICATION)
        front, back, judged, judged_back = front_back_expectation(cam, width, height)
        assert judged.mean() > 0.5, view
        on_box = judged & (front > 0)
        assert on_box.sum() > 0.15 * width * height, view
        for name, want, mask in [("far side", back, judged & judged_back),
                                 ("left-right", front[:, ::-1], judged & judged[:, ::-1]),
                                 ("top-bottom", front[::-1], judged & judged[::-1])]:
            differ = float((want != front)[mask & (front > 0)].mean())
            assert differ > 0.15, f"view {view}: {name} differs on {differ:.0%} of the box"
    # +z: the +z face (red) in the middle, -x's strip on the left, -y's at the bottom
    cam = Camera.looking_at_volume((0, 0, 1), volume.shape, volume.spacing,
                                   magnification=FRONT_BACK_MAGNIFICATION)
    front = front_back_expectation(cam, width, height).front
    faces = list(FRONT_BACK_FACES)
    r, c = height // 2, width // 2
    assert faces[front[r, c] - 1] == "+z"
    row, col = front[r], front[:, c]
    assert faces[row[row > 0][0] - 1] == "-x" and faces[row[row > 0][-1] - 1] == "+z"
    assert faces[col[col > 0][-1] - 1] == "-y" and faces[col[col > 0][0] - 1] == "+z"


def test_front_back_check_skips_intensity_projections():
    """A MIP's image does not depend on depth order: the check does not apply to it."""

    class OrderFreeProjection(ComposesBackToFront):
        traits = RendererTraits(algorithm="maximum intensity projection",
                                classification="post", kernel="trilinear",
                                acceleration="none", precision="float64")

    report = check_renderer(OrderFreeProjection)
    assert FRONT_BACK not in report.passed


def test_kit_lists_every_failure_at_once():
    class TwoFaults(ReturnsFloat64, StraightColour):
        def render(self, prepared, camera, width, height):
            img = StraightColour.render(self, prepared, camera, width, height).image
            return RenderOutput(img.astype(np.float64), {})

    with pytest.raises(AssertionError) as info:
        check_renderer(TwoFaults)
    msg = str(info.value)
    assert "image is float32" in msg and "premultiplied (rgb <= alpha)" in msg
    assert "frame(s)]" in msg  # a failure seen in many frames is listed once, with a count


def test_kit_accepts_params_and_rejects_bad_ones():
    assert check_renderer(NumpyRaymarcher, params={"step": 0.5}).ok
    with pytest.raises(AssertionError, match="given params build"):
        check_renderer(NumpyRaymarcher, params={"step": -1})


def test_unavailable_renderer_can_be_skipped(vrbench_check_renderer):
    report = check_renderer(Unavailable, allow_unavailable=True)
    assert report.skipped and "libfoo1" in report.skipped and report.frames == 0


@pytest.mark.parametrize("kit", ["frames", "properties"])
def test_a_renderer_that_cannot_be_constructed_fails_both_kits_with_the_reason(kit):
    from vrbench.conformance_properties import check_renderer_properties

    class NeedsArguments(NumpyRaymarcher):
        def __init__(self):
            raise RuntimeError("no licence server at port 27000")

    run = check_renderer if kit == "frames" else check_renderer_properties
    with pytest.raises(AssertionError, match="constructs with no arguments") as info:
        run(NeedsArguments)
    assert "no licence server at port 27000" in str(info.value)


def test_unknown_name_fails_with_the_registry_hint():
    with pytest.raises(AssertionError, match="Did you mean 'raycast'"):
        check_renderer("raycats")


def test_pytest_fixtures(vrbench_sphere_volume, vrbench_unshaded_scenario,
                         vrbench_shaded_scenario, vrbench_camera, vrbench_check_renderer):
    assert vrbench_sphere_volume.shape == (24, 24, 24)
    assert not vrbench_unshaded_scenario.shaded and vrbench_shaded_scenario.shaded
    cam = vrbench_camera((0, 0, 1), magnification=2.0)
    assert cam.magnification == 2.0 and np.allclose(cam.view_direction, [0, 0, 1])
    out = NumpyRaymarcher().render(
        NumpyRaymarcher().prepare(vrbench_sphere_volume, vrbench_unshaded_scenario,
                                  NumpyParams()), cam, 8, 6)
    assert out.image.shape == (6, 8, 4) and out.image[3, 4, 3] > 0
    assert vrbench_check_renderer(NumpyRaymarcher).ok


# -- every built-in renderer ---------------------------------------------------------------------
@pytest.mark.parametrize("name", default_renderer_registry().names())
def test_builtin_renderer_conforms(name):
    # An import error of a built-in is a failure, never a skip.
    cls = default_renderer_registry().get(name)
    reason = cls.unavailable_reason()
    if reason is not None:
        pytest.skip(f"{name} unavailable here: {reason}")
    report = check_renderer(name)
    assert report.ok and report.frames >= 12
