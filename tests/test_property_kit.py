"""The property checks of the conformance kit (vrbench.conformance_properties) pass a correct
renderer and catch renderers built to break each property, with a message naming the check and
the scene it failed in."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from test_conformance import NumpyRaymarcher

from vrbench.capabilities import Capabilities, Projection, ShadingModel
from vrbench.conformance_properties import (
    LARGE_IMAGE_SIZE,
    PropertyCase,
    case_strategy,
    check_renderer_properties,
    edge_cases,
)
from vrbench.renderer import RenderOutput
from vrbench.testing import check_renderer_properties as via_testing

FAST = {"max_examples": 12, "large_images": False}


# -- deliberately broken renderers, each failing in one corner of the input space only -----------
class NaNAtHighMagnification(NumpyRaymarcher):
    """One NaN pixel when zoomed in more than 10 times."""

    def render(self, prepared, camera, width, height):
        out = super().render(prepared, camera, width, height)
        if camera.magnification > 10:
            out.image[0, 0, 1] = np.nan
        return out


class AlphaAbove1(NumpyRaymarcher):
    """Alpha 1.2 wherever the pixel is mostly opaque."""

    def render(self, prepared, camera, width, height):
        out = super().render(prepared, camera, width, height)
        a = out.image[..., 3]
        out.image[..., 3] = np.where(a > 0.5, np.float32(1.2), a)
        return out


class Nondeterministic(NumpyRaymarcher):
    def render(self, prepared, camera, width, height):
        out = super().render(prepared, camera, width, height)
        out.image[..., 3] *= np.float32(1 - 1e-4 * np.random.default_rng().random())
        return out


class DropsASingletonAxis(NumpyRaymarcher):
    """A one-row image comes back as (width, 4)."""

    def render(self, prepared, camera, width, height):
        out = super().render(prepared, camera, width, height)
        return RenderOutput(out.image[0] if height == 1 else out.image, out.counters)


class IndexErrorOnDegenerate(NumpyRaymarcher):
    def prepare(self, volume, scenario, params):
        if min(volume.shape) < 2:
            raise IndexError("index 1 is out of bounds for axis 0 with size 1")
        return super().prepare(volume, scenario, params)


class RefusesTinyVolumes(NumpyRaymarcher):
    def prepare(self, volume, scenario, params):
        if max(volume.shape) <= 2:
            raise ValueError("needs at least 3 voxels")
        return super().prepare(volume, scenario, params)


class UsesWorldUp(NumpyRaymarcher):
    """Mirrors the image when the view is parallel to the up vector it was given (as if it built
    its own frame from camera.world_up with another fallback)."""

    def render(self, prepared, camera, width, height):
        out = super().render(prepared, camera, width, height)
        up = np.asarray(camera.world_up) / np.linalg.norm(camera.world_up)
        if abs(float(up @ camera.view_direction)) > 1 - 1e-6:
            return RenderOutput(np.ascontiguousarray(out.image[:, ::-1]), out.counters)
        return out


class HazeInEmptyScenes(NumpyRaymarcher):
    def render(self, prepared, camera, width, height):
        out = super().render(prepared, camera, width, height)
        out.image[..., 3] += np.float32(0.01) * (out.image[..., 3] == 0)
        return out


class HalfOpaque(NumpyRaymarcher):
    """Never lets alpha exceed 0.4 (a wrong opacity correction)."""

    def render(self, prepared, camera, width, height):
        out = super().render(prepared, camera, width, height)
        out.image[...] *= np.float32(0.4)
        return out


class HangsOnLargeImages(NumpyRaymarcher):
    def render(self, prepared, camera, width, height):
        if width >= LARGE_IMAGE_SIZE:
            time.sleep(3600)
        return super().render(prepared, camera, width, height)


class OrthographicOnly(NumpyRaymarcher):
    """Declares what it cannot do; renders only what it declares."""

    capabilities = Capabilities(projections={Projection.ORTHOGRAPHIC},
                                shading_models={ShadingModel.NONE}, anisotropic_spacing=False)

    def render(self, prepared, camera, width, height):
        assert camera.projection == "orthographic", "asked for a declared-unsupported scene"
        return super().render(prepared, camera, width, height)


# -- the kit passes a correct renderer ------------------------------------------------------------
def test_properties_pass_a_correct_renderer():
    report = check_renderer_properties(NumpyRaymarcher, **FAST)
    assert report.ok and report.examples >= 12
    assert report.edge_cases == len(edge_cases(large_images=False))
    for name in ("image is finite", "alpha in [0, 1]", "same inputs give identical bits",
                 "image shape is (height, width, 4)", "an all-transparent TF gives an empty image",
                 "an all-opaque TF covers the centre pixel", "premultiplied (rgb <= alpha)",
                 "up parallel to the view renders as the documented fallback up"):
        assert name in report.passed, name
    # the same function through vrbench.testing, and the seed makes it repeatable
    again = via_testing(NumpyRaymarcher, **FAST)
    assert again.examples == report.examples and again.frames == report.frames


# -- and catches each broken one ------------------------------------------------------------------
@pytest.mark.parametrize(("renderer", "needles"), [
    (NaNAtHighMagnification, ["image is finite", "1 NaN or infinite value(s)",
                              "magnification 64"]),
    (AlphaAbove1, ["alpha in [0, 1]", "alpha spans [0, 1.2]"]),
    (Nondeterministic, ["same inputs give identical bits", "rendering the same prepared scene"]),
    (DropsASingletonAxis, ["image shape is (height, width, 4)", "expected (1, 16, 4)",
                           "16x1 px"]),
    (IndexErrorOnDegenerate, ["a degenerate volume is refused with a clear ValueError",
                              "IndexError", "1x1x1 volume"]),
    (RefusesTinyVolumes, ["prepare runs on a valid scene", "needs at least 3 voxels",
                          "2x2x2 volume"]),
    (UsesWorldUp, ["up parallel to the view renders as the documented fallback up",
                   "falls back to up [0.0, 1.0, 0.0]"]),
    (HazeInEmptyScenes, ["an all-transparent TF gives an empty image", "largest |RGBA| 0.01"]),
    (HalfOpaque, ["an all-opaque TF covers the centre pixel", "alpha 0.4 at the centre pixel"]),
])
def test_properties_catch_a_broken_renderer_in_the_edge_cases(renderer, needles):
    with pytest.raises(AssertionError) as info:
        check_renderer_properties(renderer, max_examples=0, large_images=False)
    msg = str(info.value)
    assert msg.startswith("renderer 'numpy-raymarcher'"), msg
    for needle in needles:
        assert needle in msg, f"{renderer.__name__}: {needle!r} not in\n{msg}"


@pytest.mark.parametrize(("renderer", "check"), [
    (NaNAtHighMagnification, "image is finite"),
    (AlphaAbove1, "alpha in [0, 1]"),
    (Nondeterministic, "same inputs give identical bits"),
    (DropsASingletonAxis, "image shape is (height, width, 4)"),
])
def test_random_examples_alone_find_and_shrink_a_failure(renderer, check):
    """Without the edge cases the random search still finds each fault, and reports a shrunk
    example written out in full."""
    with pytest.raises(AssertionError) as info:
        check_renderer_properties(renderer, max_examples=40, include_edge_cases=False)
    msg = str(info.value)
    assert check in msg and "minimal random example: volume " in msg, msg
    assert "magnification" in msg and " px" in msg and "opacity [[" in msg


def test_shrunk_example_is_small():
    with pytest.raises(AssertionError) as info:
        check_renderer_properties(NaNAtHighMagnification, max_examples=40,
                                  include_edge_cases=False)
    msg = str(info.value)
    # hypothesis shrinks the volume and the image to their smallest sizes
    assert "volume 2x2x2" in msg and "1x1 px" in msg, msg


def test_a_hang_on_the_large_image_ends_the_checks():
    t0 = time.perf_counter()
    with pytest.raises(AssertionError) as info:
        check_renderer_properties(HangsOnLargeImages, max_examples=0, timeout_s=2.0,
                                  cases=[], include_edge_cases=True, large_images=True)
    assert time.perf_counter() - t0 < 60
    msg = str(info.value)
    assert "finishes within the time limit" in msg and f"{LARGE_IMAGE_SIZE}x" in msg, msg


def test_declared_limits_skip_cases_instead_of_failing():
    report = check_renderer_properties(OrthographicOnly, **FAST)
    unsupported = "\n".join(report.unsupported)
    assert "perspective: camera.projection = 'perspective'" in unsupported
    assert "shading.model = 'phong'" in unsupported and "anisotropic voxels" in unsupported
    assert "(unsupported, not rendered) perspective" in report.summary()


@settings(max_examples=60, deadline=None, database=None)
@given(case_strategy(OrthographicOnly))
def test_random_cases_stay_inside_the_declared_capabilities(case):
    assert OrthographicOnly.unsupported_reasons(case.scenario(), spacing=case.spacing) is None
    assert min(case.dims) >= 2 and 1 <= case.width <= 20 and 1 <= case.height <= 20


def test_a_case_rebuilds_from_its_description():
    case = PropertyCase(label="x", dims=(3, 4, 5), spacing=(0.5, 1.0, 2.0), pattern="block",
                        value=0.25, seed=7, opacity=((0.0, 0.0), (0.5, 1.0)), shaded=True,
                        projection="perspective", fov_deg=35.0, view=(0.0, 0.0, 1.0),
                        up=(0.0, 0.0, 1.0), magnification=64.0, width=1, height=3)
    text = case.describe()
    for part in ("volume 3x4x5 (x, y, z)", "spacing (0.5, 1, 2)", "block seed 7 value 0.25",
                 "opacity [[0.0, 0.0], [0.5, 1.0]]", "Phong", "perspective fov 35",
                 "view (0, 0, 1)", "up (0, 0, 1)", "magnification 64", "1x3 px"):
        assert part in text, (part, text)
    vol = case.volume()
    assert vol.shape == (5, 4, 3) and vol.spacing == (0.5, 1.0, 2.0)
    assert np.all(vol.data[..., :1] == np.float32(0.25))  # the constant block (x < nx // 2)
    assert case.up_parallel and case.scenario().shaded
    cam = case.camera(vol)
    assert np.allclose(cam.up, [0, 1, 0])  # the documented fallback


def test_edge_cases_cover_the_issue_list():
    labels = " | ".join(c.label for c in edge_cases())
    for needle in ("1x1x1 volume", "2x2x2 volume", "anisotropic spacing", "on the +x axis",
                   "at 45 degrees", "up parallel to the view", "zero gradient",
                   "all-transparent TF", "all-opaque TF", "magnification 64", "1x1 image",
                   f"{LARGE_IMAGE_SIZE}x{LARGE_IMAGE_SIZE} image"):
        assert needle in labels, needle
    assert f"{LARGE_IMAGE_SIZE}x" not in " ".join(c.label for c in edge_cases(large_images=False))


def test_pytest_fixture(vrbench_check_renderer_properties):
    assert vrbench_check_renderer_properties(NumpyRaymarcher, max_examples=2,
                                             include_edge_cases=False).ok

    class Unavailable(NumpyRaymarcher):
        @classmethod
        def unavailable_reason(cls):
            return "needs libfoo"

    with pytest.raises(pytest.skip.Exception, match="needs libfoo"):
        vrbench_check_renderer_properties(Unavailable, max_examples=2)


def test_a_hang_in_a_random_example_ends_the_search_without_shrinking():
    class HangsOnWideImages(NumpyRaymarcher):
        def render(self, prepared, camera, width, height):
            if width >= 10:
                time.sleep(3600)
            return super().render(prepared, camera, width, height)

    t0 = time.perf_counter()
    with pytest.raises(AssertionError) as info:
        check_renderer_properties(HangsOnWideImages, max_examples=30, include_edge_cases=False,
                                  timeout_s=1.0)
    assert time.perf_counter() - t0 < 30
    msg = str(info.value)
    assert "finishes within the time limit" in msg and "random example: volume" in msg, msg
    assert "the random examples run" not in msg, msg
