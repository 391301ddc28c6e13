"""The reference renderer proves its own accuracy and beats the raycaster by 10x."""

from __future__ import annotations

import numpy as np
import pytest
from vrbench_renderers.raycast import RaycastRenderer
from vrbench_renderers.reference import (
    REFERENCE_TOLERANCE,
    ReferenceRenderer,
    convergence_error,
)

from vrbench.camera import Camera
from vrbench.datasets.procedural import marschner_lobb, sphere_shell
from vrbench.scenario import scenario_from_dict


def _ml_case():
    vol = marschner_lobb(41)
    sc = scenario_from_dict({
        "name": "ml", "data": {"dataset": "marschner_lobb"},
        "classification": {"opacity": [[0.45, 0.0], [0.5, 1.0]], "color": [[0.0, 1, 0.8, 0.6]]},
        "shading": {"model": "phong"}})
    return vol, sc, 48


def _shell_case():
    vol = sphere_shell(16)
    sc = scenario_from_dict({
        "name": "shell", "data": {"dataset": "sphere_shell"},
        "classification": {"opacity": [[0.2, 0.0], [1.0, 0.3]],
                           "color": [[0.0, 1, 0.5, 0.2], [1.0, 0.2, 0.6, 1.0]]}})
    return vol, sc, 24


@pytest.mark.slow
@pytest.mark.parametrize("case", [_ml_case, _shell_case], ids=["marschner_lobb", "shell"])
def test_converged_and_ten_times_better_than_raycast(case):
    vol, sc, size = case()
    cam = Camera.looking_at_volume((0.3, -0.8, 0.5), vol.shape, vol.spacing)
    err, image, _ = convergence_error(vol, sc, cam, size, size, return_images=True)
    r = RaycastRenderer()
    ray = r.render(r.prepare(vol, sc, r.make_params({"step": 1.0})), cam, size, size).image
    ray_err = float(np.sqrt(np.mean((ray - image) ** 2)))
    print(f"{vol.name}: reference self-error {err:.2e}, raycast step 1 error {ray_err:.2e}")
    assert image[..., 3].max() > 0.25
    assert err <= REFERENCE_TOLERANCE
    assert 10 * err <= ray_err


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_exact_skipping_depth_bounds_and_determinism(projection):
    rr = ReferenceRenderer()
    for vol, sc, _ in (_shell_case(), _ml_case()):
        cam = Camera.looking_at_volume((0.6, 0.2, -0.7), vol.shape, vol.spacing,
                                       projection=projection, fov_deg=40.0,
                                       magnification=1.5)
        prm = {"supersampling": 1, "step": 0.5}
        on_p = rr.prepare(vol, sc, rr.make_params(prm))
        on = rr.render(on_p, cam, 16, 16)
        assert on.image.dtype == np.float32 and np.isfinite(on.image).all()
        assert on.image[..., 3].max() > 0.2
        for off in ({"skip_empty": False}, {"depth_bounds": False},
                    {"skip_empty": False, "depth_bounds": False}):
            other = rr.render(rr.prepare(vol, sc, rr.make_params({**prm, **off})), cam, 16, 16)
            assert np.abs(on.image - other.image).max() <= 1e-9, off
            # skipping and bounds only ever save work
            assert other.counters["reference_midpoints"] >= on.counters["reference_midpoints"]
        assert on.image.tobytes() == rr.render(on_p, cam, 16, 16).image.tobytes()


def test_depth_bounds_cover_every_occupied_brick():
    """Bounds are conservative: a ray's occupied bricks all lie inside its pixel's [tlo, thi]."""
    from vrbench_renderers import _reference_kernels as rk

    from vrbench.kernels.geometry import ray_box

    rr = ReferenceRenderer()
    vol, sc, _ = _shell_case()
    prep = rr.prepare(vol, sc, rr.make_params({"supersampling": 1}))
    cam = Camera.looking_at_volume((0.2, 0.9, 0.4), vol.shape, vol.spacing)
    tlo, thi = rr.depth_bounds(prep, cam, 12, 12)
    assert np.isinf(tlo).any() and np.isfinite(tlo).any()  # some pixels cost nothing
    from vrbench.camera import world_to_index_transform

    o, d = cam.pixel_rays(12, 12)
    scale, offset = world_to_index_transform(vol.shape, vol.spacing)
    occ = (1 - prep.empty).astype(np.uint8)
    for r in range(12):
        for c in range(12):
            po = o[r, c] * scale + offset
            pd = d[r, c] * scale
            t0, t1 = ray_box(*po, *pd, *vol.shape[::-1])
            s, e = rk.occupied_run(*po, *pd, t0, t1, occ, 8)
            if np.isfinite(s):
                assert tlo[r, c] <= s + 1e-6 and e - 1e-6 <= thi[r, c]


def test_analytic_gradient_matches_finite_differences():
    from vrbench_renderers import _reference_kernels as rk

    for vol, mode, fp in ((marschner_lobb(41), rk.MODE_MARSCHNER_LOBB, np.array([6.0, 0.25])),
                          (sphere_shell(33), rk.MODE_SPHERE_SHELL, np.array([0.6, 0.2]))):
        h = vol.analytic.half_extent
        rng = np.random.default_rng(0)
        for x, y, z in rng.uniform(2, 30, size=(20, 3)):
            _, gx, gy, gz = rk.sample_field(mode, vol.data, 1, x, y, z,
                                            fp, *h, 1.0, 1.0, 1.0, 1.0)
            e = 1e-5
            num = [(rk.sample_field(mode, vol.data, 0, *(p + d), fp,
                                    *h, 1.0, 1.0, 1.0, 1.0)[0]
                    - rk.sample_field(mode, vol.data, 0, *(p - d), fp,
                                      *h, 1.0, 1.0, 1.0, 1.0)[0]) / (2 * e)
                   for p in [np.array([x, y, z])] for d in np.eye(3) * e]
            np.testing.assert_allclose([gx, gy, gz], num, atol=1e-6)
        # the analytic value agrees with the grid at a grid point
        v = rk.sample_field(mode, vol.data, 0, 7.0, 9.0, 11.0, fp,
                            *h, 1.0, 1.0, 1.0, 1.0)[0]
        assert abs(v - vol.data[11, 9, 7]) < 1e-6


def test_params_and_traits():
    assert ReferenceRenderer.traits.reference and ReferenceRenderer.traits.precision == "float64"
    p = ReferenceRenderer.make_params()
    assert p.step <= 0.25 and p.supersampling >= 2 and p.termination == 0.999
    assert p.skip_empty and p.depth_bounds
    with pytest.raises(ValueError):
        ReferenceRenderer.make_params({"steps": 1})
