"""The film's reconstruction filter (pbrt-v4's Gaussian) and how raycast applies it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from vrbench_renderers.raycast import RaycastRenderer

from vrbench.camera import Camera
from vrbench.datasets.procedural import sphere_shell
from vrbench.kernels.film import filter_image, gaussian_taps
from vrbench.scenario import scenario_from_dict


def _convolve_direct(img, taps):
    """The definition, summed pixel by pixel: weighted mean over the samples inside."""
    h, w, _ = img.shape
    reach = len(taps) // 2
    out = np.zeros(img.shape, dtype=np.float64)
    for r in range(h):
        for c in range(w):
            acc = np.zeros(img.shape[2])
            wsum = 0.0
            for dr in range(-reach, reach + 1):
                for dc in range(-reach, reach + 1):
                    if 0 <= r + dr < h and 0 <= c + dc < w:
                        wk = taps[dr + reach] * taps[dc + reach]
                        acc += wk * img[r + dr, c + dc]
                        wsum += wk
            out[r, c] = acc / wsum
    return out


def test_gaussian_taps_are_pbrt_v4_defaults():
    taps = gaussian_taps(0.5, 1.5)
    g = [math.exp(-x * x / 0.5) - math.exp(-1.5 ** 2 / 0.5) for x in (-1, 0, 1)]
    np.testing.assert_allclose(taps, g, rtol=1e-12)
    np.testing.assert_allclose(taps / taps.sum(), [0.1004, 0.7992, 0.1004], atol=1e-4)
    assert len(gaussian_taps(1.0, 3.0)) == 5  # the weight at the radius itself is 0
    assert len(gaussian_taps(1.0, 3.2)) == 7
    with pytest.raises(ValueError, match="sigma > 0"):
        gaussian_taps(0.0, 1.5)


@pytest.mark.parametrize("sigma, radius", [(0.5, 1.5), (1.0, 3.2)])
@pytest.mark.parametrize("shape", [(9, 13, 4), (1, 6, 4), (2, 2, 3)])
def test_filter_matches_the_definition_border_included(sigma, radius, shape):
    img = np.random.default_rng(1).random(shape).astype(np.float32)
    taps = gaussian_taps(sigma, radius)
    np.testing.assert_allclose(filter_image(img, taps), _convolve_direct(img, taps), atol=2e-6)


def test_filter_keeps_constants_and_spreads_an_impulse_separably():
    taps = gaussian_taps(0.5, 1.5)
    np.testing.assert_array_equal(filter_image(np.full((7, 8, 4), 0.25, np.float32), taps), 0.25)
    img = np.zeros((7, 7, 4), dtype=np.float32)
    img[3, 3] = 1.0
    out = filter_image(img, taps)[..., 0]
    k = taps / taps.sum()
    np.testing.assert_allclose(out[2:5, 2:5], np.outer(k, k), atol=1e-7)
    assert out.sum() == pytest.approx(1.0, abs=1e-6)  # interior: the filter conserves energy


def test_raycast_applies_the_filter_to_its_point_samples():
    vol = sphere_shell(14)
    sc = scenario_from_dict({
        "name": "film", "data": {"dataset": "sphere_shell"}, "shading": {"model": "phong"},
        "classification": {"opacity": [[0.3, 0.0], [0.8, 1.0]],
                           "color": [[0.0, 1.0, 0.5, 0.2], [1.0, 0.2, 0.6, 1.0]]}})
    cam = Camera.looking_at_volume((0.3, -0.8, 0.5), vol.shape, vol.spacing)
    r = RaycastRenderer()
    assert r.make_params({}).pixel_filter == "gaussian"  # the default

    def render(**p):
        return r.render(r.prepare(vol, sc, r.make_params(p)), cam, 20, 16).image

    points = render(pixel_filter="none")
    filtered = render()
    np.testing.assert_allclose(filtered, filter_image(points, gaussian_taps(0.5, 1.5)),
                               atol=1e-7)
    assert np.abs(filtered - points).max() > 0.05  # it does change the silhouette pixels
    wide = render(filter_sigma=1.0, filter_radius=3.0)
    np.testing.assert_allclose(wide, filter_image(points, gaussian_taps(1.0, 3.0)), atol=1e-7)


def test_box_taps_are_the_offsets_strictly_inside_the_radius():
    from vrbench.kernels.film import box_taps

    assert box_taps(0.5).tolist() == [1.0]
    assert box_taps(1.5).tolist() == [1.0, 1.0, 1.0]
    with pytest.raises(ValueError, match="radius > 0"):
        box_taps(0.0)
