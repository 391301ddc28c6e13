"""Stability checks exactly where the paper says methods fail, with the real renderers.

Meissner et al. (2000) report that shear-warp blurs under magnification (it resamples at volume
resolution and magnifies in the 2D warp; pre-classification blurs further) and that its view-
dependent slice axis makes images jump when the principal axis switches (45° ± 0.5°), while
raycasting stays stable. These tests reproduce both findings with VolPack against vrbench's
raycaster and reference, so a peer mapping or a renderer that loses the property is caught.
Margins are wide (asserted factors of 1.4 to 10 against measured ones of 1.9 to 300); see each test.
"""

from __future__ import annotations

import numpy as np
import pytest

from vrbench.metrics import compare_images
from vrbench.plugins import default_renderer_registry
from vrbench.runner import make_camera
from vrbench.scenario import scenario_from_dict
from vrbench.views import NAMED_VIEWS

SIZE = 64


def _renderer(name):
    cls = default_renderer_registry().get(name)
    reason = cls.unavailable_reason()
    if reason:
        pytest.skip(f"{name}: {reason}")
    return cls(), cls.make_params({})


def _render(renderer, prepared, scenario, volume, view, magnification):
    cam = make_camera(scenario, volume, NAMED_VIEWS[view], magnification)
    return renderer.render(prepared, cam, SIZE, SIZE).image


@pytest.fixture(scope="module")
def blobs_scene():
    """Shaded blobs (48^3): an object with fine shape detail, from the quick-start scenario."""
    from vrbench.datasets.procedural import blobs

    volume = blobs(resolution=48, seed=3)
    scenario = scenario_from_dict({
        "name": "test/blobs", "data": {"dataset": "blobs"},
        "classification": {"domain": [0.0, 1.0], "opacity": [[0.2, 0.0], [0.35, 0.9]],
                           "color": [[0.0, 0.9, 0.6, 0.5], [1.0, 0.9, 0.6, 0.5]]},
        "shading": {"model": "phong"}})
    return volume, scenario


@pytest.fixture(scope="module")
def shell_scene():
    """A semi-transparent sphere shell: every view of it should give the same image."""
    from vrbench.datasets.procedural import sphere_shell

    volume = sphere_shell(resolution=40)
    scenario = scenario_from_dict({
        "name": "test/shell", "data": {"dataset": "sphere_shell"},
        "classification": {"domain": [0.0, 1.0], "opacity": [[0.2, 0.0], [1.0, 0.25]],
                           "color": [[0.0, 0.2, 0.4, 1.0], [1.0, 1.0, 0.9, 0.3]]}})
    return volume, scenario


def test_shear_warp_blurs_under_magnification_raycasting_does_not(blobs_scene):
    volume, scenario = blobs_scene
    errors = {}
    ref, ref_p = _renderer("reference")
    ref_prep = ref.prepare(volume, scenario, ref_p)
    for name in ("raycast", "volpack"):
        r, p = _renderer(name)
        prep = r.prepare(volume, scenario, p)
        for m in (1.0, 4.0):
            want = _render(ref, ref_prep, scenario, volume, "axis-x", m)
            got = _render(r, prep, scenario, volume, "axis-x", m)
            errors[name, m] = compare_images(got, want, background=scenario.background)["rmse"]
    # Measured (VolPack compositing from the camera's side since issue 10; before, it showed
    # the far side, 0.056 -> 0.156): volpack 0.0137 -> 0.0486 (x3.5), raycast 0.0077 -> 0.0142
    # (x1.85); at magnification 4 VolPack's error is 3.4x raycast's.
    growth = {n: errors[n, 4.0] / errors[n, 1.0] for n in ("raycast", "volpack")}
    assert growth["volpack"] > 1.4 * growth["raycast"], (errors, growth)
    assert errors["volpack", 4.0] > 2.5 * errors["raycast", 4.0], errors


def test_shear_warp_jumps_at_the_principal_axis_switch(shell_scene):
    volume, scenario = shell_scene
    jumps = {}
    for name in ("reference", "raycast", "volpack"):
        r, p = _renderer(name)
        prep = r.prepare(volume, scenario, p)
        a = _render(r, prep, scenario, volume, "edge-44.5", 1.0)
        b = _render(r, prep, scenario, volume, "edge-45.5", 1.0)
        jumps[name] = float(np.sqrt(np.mean((a - b) ** 2)))
    # A rotation-invariant object: the ideal frame difference is ~0 (reference 4.8e-6).
    # Measured: raycast 4.9e-5, volpack 1.4e-3 (its slices switch from x to y between the frames).
    assert jumps["reference"] < 1e-4, jumps
    assert jumps["volpack"] > 5 * jumps["raycast"], jumps
    assert jumps["volpack"] > 10 * jumps["reference"], jumps
