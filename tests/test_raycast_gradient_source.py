"""raycast's ``gradient_source``: the precomputed gradient volume against on-the-fly gradients."""

from __future__ import annotations

import numpy as np
import pytest
from naive import render_naive
from test_raycast import SEMI, STEEP, _camera, _render, _scenario
from vrbench_renderers import raycast
from vrbench_renderers._raycast_kernels import gradient_volume
from vrbench_renderers.raycast import RaycastRenderer

from vrbench.datasets.procedural import sphere_shell
from vrbench.volume import Volume


def _prepared(vol, sc, **params):
    r = RaycastRenderer()
    return r.prepare(vol, sc, r.make_params(params))


def test_gradient_volume_is_numpys_central_difference():
    data = np.random.default_rng(3).random((6, 7, 9)).astype(np.float32)
    h = (0.9, 1.2, 1.5)  # x, y, z
    g = gradient_volume(data, *h)
    assert g.dtype == np.float32 and g.shape == (6, 7, 9, 4)
    gz, gy, gx = np.gradient(data.astype(np.float64), h[2], h[1], h[0])
    for c, ref in enumerate((gx, gy, gz)):
        np.testing.assert_allclose(g[..., c], ref, rtol=1e-5, atol=1e-5)
    assert np.all(g[..., 3] == 0)


@pytest.mark.parametrize("spacing", [(1.0, 1.0, 1.0), (0.9, 1.2, 1.5)])
def test_volume_and_on_the_fly_agree(spacing):
    """The same differences interpolated with the same weights: equal up to where the division
    by the spacing is rounded (bit for bit when the spacings are powers of two)."""
    data = np.random.default_rng(11).random((9, 10, 8)).astype(np.float32)
    vol = Volume("random", data, spacing=spacing)
    sc = _scenario(STEEP, shaded=True)
    for view in ((1.0, 0.3, 0.2), (-0.2, -1.0, 0.4), (0.3, 0.2, -1.0)):
        cam = _camera(vol, view=view)
        a = _render(vol, sc, cam, 17, 15, step=0.5, gradient_source="volume")
        b = _render(vol, sc, cam, 17, 15, step=0.5, gradient_source="on-the-fly")
        assert a.counters == b.counters and a.counters["samples_shaded"] > 100
        diff = float(np.abs(a.image - b.image).max())
        if spacing == (1.0, 1.0, 1.0):
            assert diff == 0.0
        else:
            assert diff <= 1e-6


@pytest.mark.parametrize("source", ["volume", "on-the-fly"])
def test_either_source_matches_the_oracle_up_to_every_border(source):
    data = np.random.default_rng(7).random((7, 9, 8)).astype(np.float32)
    vol = Volume("random", data, spacing=(0.9, 1.2, 1.5))
    sc = _scenario(SEMI, shaded=True)
    for view in ((1.0, 0.3, 0.2), (-0.2, -1.0, 0.4), (0.3, 0.2, -1.0)):
        cam = _camera(vol, view=view)
        out = _render(vol, sc, cam, 15, 13, step=0.5, refine=4, gradient_source=source)
        assert out.counters["samples_shaded"] > 100
        np.testing.assert_allclose(out.image, render_naive(vol, sc, cam, 15, 13, step=0.5,
                                                           refine=4), atol=1e-5, rtol=0)


def test_auto_stores_gradients_only_for_small_shaded_volumes(monkeypatch):
    vol = sphere_shell(12)
    shaded = _prepared(vol, _scenario(SEMI, shaded=True))
    assert shaded.gradients.shape == vol.shape + (4,)
    # unshaded scenes never compute gradients, whatever the source asked for
    for source in ("auto", "volume"):
        unshaded = _prepared(vol, _scenario(SEMI), gradient_source=source)
        assert unshaded.gradients.shape == (1, 1, 1, 4)
    assert _prepared(vol, _scenario(SEMI, shaded=True),
                     gradient_source="on-the-fly").gradients.shape == (1, 1, 1, 4)
    # above the size limit "auto" evaluates gradients on the fly; "volume" still stores them
    monkeypatch.setattr(raycast, "GRADIENT_VOLUME_MAX_BYTES", 16 * vol.data.size - 1)
    assert _prepared(vol, _scenario(SEMI, shaded=True)).gradients.shape == (1, 1, 1, 4)
    assert _prepared(vol, _scenario(SEMI, shaded=True),
                     gradient_source="volume").gradients.shape == vol.shape + (4,)


def test_unknown_gradient_source_is_refused():
    with pytest.raises(ValueError, match="gradient_source"):
        RaycastRenderer.make_params({"gradient_source": "stored"})
