"""Issue 11, item 5: the conformance kit fails renderers built to break each new check.

A render that returns ``None`` used to pass ("0 check(s) failed"); a hanging renderer used to
hang the kit; ``SystemExit`` escaped it; a volume write is now reported under its own check.
"""

from __future__ import annotations

import re
import time

import numpy as np
import pytest
from test_conformance import NumpyRaymarcher

from vrbench.renderer import RenderOutput
from vrbench.testing import check_renderer


class ReturnsNone(NumpyRaymarcher):
    def render(self, prepared, camera, width, height):
        return None


class ReturnsBareArray(NumpyRaymarcher):
    def render(self, prepared, camera, width, height):
        return super().render(prepared, camera, width, height).image


class HangsInRender(NumpyRaymarcher):
    def render(self, prepared, camera, width, height):
        time.sleep(3600)


class HangsInPrepare(NumpyRaymarcher):
    def prepare(self, volume, scenario, params):
        time.sleep(3600)


class ExitsInRender(NumpyRaymarcher):
    def render(self, prepared, camera, width, height):
        raise SystemExit(3)


class Uint8Image(NumpyRaymarcher):
    def render(self, prepared, camera, width, height):
        img = super().render(prepared, camera, width, height).image
        return RenderOutput((img * 255).astype(np.uint8), {})


class Alpha7(NumpyRaymarcher):
    def render(self, prepared, camera, width, height):
        img = super().render(prepared, camera, width, height).image
        img[..., 3] = 7.0
        return RenderOutput(img, {})


class NegativeColour(NumpyRaymarcher):
    def render(self, prepared, camera, width, height):
        img = super().render(prepared, camera, width, height).image
        img[..., 1] -= 0.5
        return RenderOutput(img, {})


class WritesVolumeInRender(NumpyRaymarcher):
    def prepare(self, volume, scenario, params):
        state = super().prepare(volume, scenario, params)
        state["volume"] = volume
        return state

    def render(self, prepared, camera, width, height):
        prepared["volume"].data[1, 1, 1] = 0.0
        return super().render(prepared, camera, width, height)


@pytest.mark.parametrize(("renderer", "needles"), [
    (ReturnsNone, ["render returns a RenderOutput", "render() returned NoneType"]),
    (ReturnsBareArray, ["render returns a RenderOutput", "returned ndarray"]),
    (ExitsInRender, ["render runs", "SystemExit: 3"]),
    (Uint8Image, ["image is float32", "uint8"]),
    (Alpha7, ["alpha in [0, 1]", "alpha spans"]),
    (NegativeColour, ["rgb non-negative", "smallest colour value"]),
    (WritesVolumeInRender, ["the volume is not modified",
                            "tried to write into volume.data during render"]),
])
def test_kit_fails_a_renderer_built_to_break_a_check(renderer, needles):
    with pytest.raises(AssertionError) as info:
        check_renderer(renderer)
    msg = str(info.value)
    assert not re.search(r"\b0 check\(s\) failed", msg), msg  # "10 check(s) failed" is fine
    for needle in needles:
        assert needle in msg, f"{renderer.__name__}: {needle!r} not in\n{msg}"


@pytest.mark.parametrize("renderer", [HangsInRender, HangsInPrepare])
def test_kit_does_not_hang_on_a_hanging_renderer(renderer):
    t0 = time.perf_counter()
    with pytest.raises(AssertionError) as info:
        check_renderer(renderer, timeout_s=1.0)
    assert time.perf_counter() - t0 < 30
    msg = str(info.value)
    assert "finishes within the time limit" in msg and "did not return within 1 s" in msg


def test_the_good_renderer_still_passes_under_a_time_limit():
    assert check_renderer(NumpyRaymarcher, timeout_s=120).ok
