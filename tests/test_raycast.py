"""The numba raycaster against the numpy oracle, the reference, and its own invariants."""

from __future__ import annotations

import numpy as np
import pytest
from naive import box_interval, render_naive
from vrbench_renderers.raycast import RaycastRenderer

from vrbench.camera import Camera, world_to_index_transform
from vrbench.datasets.procedural import sphere_shell
from vrbench.scenario import scenario_from_dict
from vrbench.volume import Volume

VIEW = (0.3, -0.8, 0.5)


def _scenario(opacity, shaded=False, projection="orthographic", lights=None):
    d = {"name": "test", "data": {"dataset": "sphere_shell"},
         "classification": {"opacity": opacity,
                            "color": [[0.0, 1.0, 0.5, 0.2], [1.0, 0.2, 0.6, 1.0]]}}
    if shaded:
        d["shading"] = {"model": "phong"}
        d["lights"] = lights or [{"direction": [0, 0, 1]},
                                 {"direction": [1, 1, 0.5], "frame": "world",
                                  "color": [1, 0.5, 0.5]}]
    if projection == "perspective":
        d["camera"] = {"projection": "perspective"}
    return scenario_from_dict(d)


def _camera(vol, view=VIEW, projection="orthographic", magnification=1.0):
    return Camera.looking_at_volume(view, vol.shape, vol.spacing, magnification=magnification,
                                    projection=projection,
                                    fov_deg=30.0 if projection == "perspective" else None)


def _render(vol, sc, cam, w, h, **params):
    """Render with raycast; the film filter is off unless asked for, because these tests check
    the ray integrator's point samples (the filter has its own tests in test_kernels_film.py)."""
    params.setdefault("pixel_filter", "none")
    r = RaycastRenderer()
    return r.render(r.prepare(vol, sc, r.make_params(params)), cam, w, h)


SEMI = [[0.3, 0.0], [1.0, 0.6]]
STEEP = [[0.5, 0.0], [0.6, 0.9], [1.0, 0.3]]  # a ramp raycast refines, in and out


@pytest.mark.parametrize("shaded", [False, True])
@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
@pytest.mark.parametrize("step", [0.5, 1.0])
@pytest.mark.parametrize("refine", [1, 4])
def test_matches_numpy_oracle(shaded, projection, step, refine):
    vol = sphere_shell(14)
    sc = _scenario(STEEP if refine > 1 else SEMI, shaded, projection)
    cam = _camera(vol, projection=projection)
    out = _render(vol, sc, cam, 18, 14, step=step, refine=refine)
    ref = render_naive(vol, sc, cam, 18, 14, step=step, refine=refine)
    assert out.image.dtype == np.float32 and out.image.shape == (14, 18, 4)
    assert ref[..., 3].max() > 0.5  # the case is not trivially empty
    # refinement happens (or not) where it should: many rays cross the steep ramp
    assert (out.counters["raycast_samples_refined"] > 100) == (refine > 1), out.counters
    np.testing.assert_allclose(out.image, ref, atol=1e-5, rtol=0)


def test_anisotropic_spacing_matches_oracle():
    base = sphere_shell(12)
    vol = Volume("aniso", base.data[:, :, 2:11], spacing=(1.0, 0.7, 1.6))
    sc = _scenario(STEEP, shaded=True)
    cam = _camera(vol)
    out = _render(vol, sc, cam, 16, 16, step=1.0)
    assert out.counters["raycast_samples_refined"] > 0
    np.testing.assert_allclose(out.image, render_naive(vol, sc, cam, 16, 16, refine=4),
                               atol=1e-5, rtol=0)


def test_gradients_at_every_border_match_the_oracle():
    """Random data is visible and shaded up to all six faces, where the gradient is one-sided
    (raycast evaluates it per sample from the values; the oracle uses np.gradient)."""
    data = np.random.default_rng(7).random((7, 9, 8)).astype(np.float32)
    vol = Volume("random", data, spacing=(0.9, 1.2, 1.5))
    sc = _scenario(SEMI, shaded=True)
    for view in ((1.0, 0.3, 0.2), (-0.2, -1.0, 0.4), (0.3, 0.2, -1.0)):
        cam = _camera(vol, view=view)
        out = _render(vol, sc, cam, 15, 13, step=0.5, refine=4)
        assert out.counters["samples_shaded"] > 100 and out.counters["raycast_samples_refined"] > 0
        ref = render_naive(vol, sc, cam, 15, 13, step=0.5, refine=4)
        np.testing.assert_allclose(out.image, ref, atol=1e-5, rtol=0)


def test_error_against_reference_falls_with_step():
    from vrbench_renderers.reference import ReferenceRenderer

    vol = sphere_shell(16)
    sc = _scenario([[0.2, 0.0], [1.0, 0.5]], shaded=True)
    cam = _camera(vol)
    rr = ReferenceRenderer()
    # same pixel centres and the same grid field: what is left is the step's error
    prm = rr.make_params({"supersampling": 1, "analytic": False, "termination": 1.0})
    ref = rr.render(rr.prepare(vol, sc, prm), cam, 24, 24).image
    errors = [float(np.sqrt(np.mean((_render(vol, sc, cam, 24, 24, step=s,
                                             termination=1.0).image - ref) ** 2)))
              for s in (2.0, 1.0, 0.5, 0.25)]
    assert all(a > b for a, b in zip(errors, errors[1:], strict=False)), errors
    assert errors[-1] < 0.5 * errors[0], errors


def test_empty_transfer_function_gives_background_only():
    vol = sphere_shell(12)
    out = _render(vol, _scenario([[0.0, 0.0]], shaded=True), _camera(vol), 16, 16)
    assert np.all(out.image == 0)
    assert out.counters["samples_composited"] == 0


def test_opaque_transfer_function_is_opaque_where_the_volume_covers_the_pixel():
    vol = sphere_shell(12)
    cam = _camera(vol, view=(0.2, 0.5, -0.7))
    w = h = 20
    out = _render(vol, _scenario([[0.0, 1.0]]), cam, w, h)
    origins, dirs = cam.pixel_rays(w, h)
    scale, offset = world_to_index_transform(vol.shape, vol.spacing)
    n = np.array(vol.dims, dtype=float)
    covered = np.zeros((h, w), dtype=bool)
    for r in range(h):
        for c in range(w):
            t0, t1 = box_interval(origins[r, c] * scale + offset, dirs[r, c] * scale, n)
            covered[r, c] = t1 - t0 > vol.voxel  # at least one lattice point inside
    alpha = out.image[..., 3]
    assert covered.sum() > 50 and (~covered).sum() > 20
    assert np.all(alpha[covered] >= 0.98)
    outside = np.array([[box_interval(origins[r, c] * scale + offset, dirs[r, c] * scale, n)
                         for c in range(w)] for r in range(h)])
    missed = outside[..., 0] > outside[..., 1]
    assert np.all(alpha[missed] == 0)
    # one sample of an opaque TF ends the ray: every lit pixel terminated early
    assert out.counters["rays_terminated_early"] == (alpha > 0).sum() >= covered.sum()


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_never_nan_constant_volume_and_axis_views(projection):
    const = Volume("const", np.full((9, 10, 11), 0.7, dtype=np.float32))
    shell = sphere_shell(10)
    sc = _scenario([[0.0, 0.0], [0.5, 0.4], [1.0, 0.9]], shaded=True, projection=projection)
    views = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1), (1, 1, 1)]
    for vol in (const, shell):
        for view in views:
            out = _render(vol, sc, _camera(vol, view=view, projection=projection), 12, 12)
            assert np.isfinite(out.image).all(), (vol.name, view)
            assert out.image[..., 3].max() > 0
    # zero gradient: ambient only, colour = CLUT * ka * Ia
    out = _render(const, sc, _camera(const, projection=projection), 12, 12, termination=1.0)
    lit = out.image[..., 3] > 0
    rgb = out.image[..., :3][lit] / out.image[..., 3][lit][:, None]
    clut = np.array([1.0 - 0.7 * 0.8, 0.5 + 0.7 * 0.1, 0.2 + 0.7 * 0.8])  # colour at 0.7
    np.testing.assert_allclose(rgb, np.broadcast_to(0.1 * clut, rgb.shape), atol=1e-5)


@pytest.mark.parametrize("antialias", ["none", "adaptive"])
@pytest.mark.parametrize("shaded", [False, True])
def test_rotated_data_with_rotated_view_gives_the_same_image(shaded, antialias):
    base = sphere_shell(14).data
    rng = np.random.default_rng(3)
    data = base[:, 1:13, :] + 0.1 * rng.random(base[:, 1:13, :].shape).astype(np.float32)
    vol = Volume("a", data)
    rot = Volume("b", np.ascontiguousarray(np.rot90(data, k=1, axes=(1, 2))))
    # rot[z, y', x'] = data[z, x', nx-1-y']: world (X', Y') of rot is (X, Y) = (-Y', X') of data
    view = np.array([0.3, -0.8, 0.5])
    view_rot = np.array([view[1], -view[0], view[2]])
    # eye-frame lights turn with the camera (a world-frame light would not be rotated)
    sc = _scenario(SEMI, shaded, lights=[{"direction": [0, 0, 1]},
                                         {"direction": [0.5, 0.3, 1], "color": [1, 0.5, 0.5]}])
    a = _render(vol, sc, _camera(vol, view=view), 20, 16, antialias=antialias,
                aa_threshold=0.05)
    b = _render(rot, sc, _camera(rot, view=view_rot), 20, 16, antialias=antialias,
                aa_threshold=0.05)
    assert a.image[..., 3].max() > 0.5
    assert (a.counters["raycast_rays_antialiased"] > 10) == (antialias == "adaptive")
    np.testing.assert_allclose(a.image, b.image, atol=1e-5, rtol=0)


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_skip_empty_does_not_change_the_image(projection):
    vol = sphere_shell(40)
    sc = _scenario([[0.5, 0.0], [1.0, 0.7]], shaded=True, projection=projection)
    cam = _camera(vol, projection=projection, magnification=1.3)
    on = _render(vol, sc, cam, 32, 32, skip_empty=True)
    off = _render(vol, sc, cam, 32, 32, skip_empty=False)
    assert on.counters["raycast_block_leaps"] > 0 and off.counters["raycast_block_leaps"] == 0
    assert on.counters["samples_reconstructed"] < off.counters["samples_reconstructed"]
    assert np.abs(on.image - off.image).max() <= 1e-6
    assert on.counters["raycast_samples_refined"] == off.counters["raycast_samples_refined"] > 0
    jon = _render(vol, sc, cam, 32, 32, skip_empty=True, jitter=True, seed=5)
    joff = _render(vol, sc, cam, 32, 32, skip_empty=False, jitter=True, seed=5)
    assert np.abs(jon.image - joff.image).max() <= 1e-6


def test_same_case_twice_gives_identical_bits():
    vol = sphere_shell(16)
    sc = _scenario(SEMI, shaded=True)
    cam = _camera(vol)
    for params in ({}, {"jitter": True, "seed": 11}):
        a = _render(vol, sc, cam, 24, 20, **params).image
        b = _render(vol, sc, cam, 24, 20, **params).image
        assert a.tobytes() == b.tobytes()
    c = _render(vol, sc, cam, 24, 20, jitter=True, seed=12).image
    assert c.tobytes() != a.tobytes()


def test_unshaded_scenes_compute_no_gradients():
    vol = sphere_shell(10)
    cam = _camera(vol)
    unshaded = _render(vol, _scenario(SEMI), cam, 16, 16).counters
    assert unshaded["samples_composited"] > 0 and unshaded["samples_shaded"] == 0
    shaded = _render(vol, _scenario(SEMI, shaded=True), cam, 16, 16).counters
    assert shaded["samples_shaded"] == shaded["samples_composited"] > 0


def test_params_and_traits():
    assert RaycastRenderer.traits.classification == "post"
    assert RaycastRenderer.traits.precision == "float32"
    with pytest.raises(ValueError):
        RaycastRenderer.make_params({"stpe": 1.0})
    with pytest.raises(ValueError):
        RaycastRenderer.make_params({"step": 0})


def _shell_cases():
    shell = sphere_shell(40)
    aniso = Volume("aniso_shell", shell.data[3:37, :, 5:31], spacing=(1.3, 0.8, 1.1))
    return [shell, aniso]


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_view_bounds_do_not_change_the_image(projection):
    # opacity only in the shell's upper values: most bricks are empty, so the bounds bite
    sc = _scenario([[0.6, 0.0], [0.8, 0.0], [1.0, 0.9]], shaded=True, projection=projection)
    views = [(0.3, -0.8, 0.5), (1.0, 0.0, 0.0), (-0.2, 0.1, -0.9), (0.6, 0.6, 0.6)]
    marched_less = 0
    for vol in _shell_cases():
        for view, mag in zip(views, (1.0, 1.7, 0.7, 2.5), strict=True):
            cam = _camera(vol, view=view, projection=projection, magnification=mag)
            on = _render(vol, sc, cam, 30, 26, jitter=True, seed=3)
            off = _render(vol, sc, cam, 30, 26, jitter=True, seed=3, view_bounds=False)
            assert on.image[..., 3].max() > 0.5, (vol.name, view)
            assert on.image.tobytes() == off.image.tobytes(), (vol.name, view, mag)
            assert on.counters["samples_reconstructed"] == off.counters["samples_reconstructed"]
            refined = "raycast_samples_refined"
            assert on.counters[refined] == off.counters[refined] > 0
            assert on.counters["rays_hit"] == off.counters["rays_hit"]
            marched = "raycast_rays_marched"
            assert on.counters[marched] <= off.counters[marched]
            marched_less += on.counters[marched] < off.counters[marched]
            plain = _render(vol, sc, cam, 30, 26, jitter=True, seed=3, skip_empty=False)
            assert on.image.tobytes() == plain.image.tobytes(), (vol.name, view, mag)
    assert marched_less >= 4  # the bounds do spare rays


# The kernel's rays and the block distances are tested with vrbench.kernels
# (tests/test_kernels_geometry.py, tests/test_kernels_occupancy.py).


def test_depth_bounds_contain_every_occupied_sample():
    """Brute force: every lattice point inside an occupied block lies within its pixel's
    bounds, and pixels whose rays meet no occupied block are unbounded-empty."""
    from vrbench_renderers.raycast import BLOCK

    from vrbench.kernels.bounds import view_depth_bounds

    vol = sphere_shell(24)
    sc = _scenario([[0.6, 0.0], [0.8, 0.0], [1.0, 0.9]], projection="perspective")
    r = RaycastRenderer()
    prep = r.prepare(vol, sc, r.make_params())
    occupied = prep.distance == 0
    for projection in ("orthographic", "perspective"):
        cam = _camera(vol, view=(0.4, 0.2, -0.7), projection=projection, magnification=1.2)
        w = h = 20
        scale, offset = world_to_index_transform(vol.shape, vol.spacing)
        tmin, tmax = view_depth_bounds(
            prep.boxes, np.asarray(vol.spacing, dtype=float), offset,
            np.concatenate([cam.eye, cam.right, cam.up, cam.forward]), cam.half_extent,
            int(projection == "perspective"), w, h, 1e-3 * vol.voxel, 1e-3)
        origins, dirs = cam.pixel_rays(w, h)
        t = np.arange(0.0, 4 * cam.eye_distance, 0.05)
        n = np.array(vol.dims)
        inside_any = 0
        for row in range(h):
            for col in range(w):
                p = (origins[row, col] + t[:, None] * dirs[row, col]) * scale + offset
                ok = np.all((p >= 0) & (p <= n - 1), axis=1)
                b = np.minimum(p[ok].astype(int) // BLOCK, np.array(occupied.shape[::-1]) - 1)
                hit = occupied[b[:, 2], b[:, 1], b[:, 0]]
                ts = t[ok][hit]
                if ts.size:
                    inside_any += 1
                    assert tmin[row, col] <= ts.min() and ts.max() <= tmax[row, col]
        assert inside_any > 50
        assert np.isinf(tmin).sum() > 20  # some pixels are skipped entirely


# --- adaptive anti-aliasing -------------------------------------------------------------------

AA = {"antialias": "adaptive", "aa_threshold": 0.05}


def test_adaptive_antialiasing_lowers_the_error_against_the_area_averaged_reference():
    from vrbench_renderers.reference import ReferenceRenderer

    vol = sphere_shell(24)
    sc = _scenario([[0.55, 0.0], [0.65, 1.0]], shaded=True)  # an opaque, shaded surface
    cam = _camera(vol, magnification=1.2)
    rr = ReferenceRenderer()
    ref = rr.render(rr.prepare(vol, sc, rr.make_params({})), cam, 28, 28).image
    plain = _render(vol, sc, cam, 28, 28)
    errors = {}
    for n in (2, 3):
        aa = _render(vol, sc, cam, 28, 28, aa_samples=n, **AA)
        flagged = aa.counters["raycast_rays_antialiased"]
        assert 0 < flagged < 28 * 28 / 2
        assert aa.counters["raycast_subrays"] == flagged * n * n
        changed = np.any(aa.image != plain.image, axis=-1)
        assert 0 < changed.sum() <= flagged  # only re-traced pixels change
        errors[n] = float(np.sqrt(np.mean((aa.image - ref) ** 2)))
    e0 = float(np.sqrt(np.mean((plain.image - ref) ** 2)))
    assert errors[2] < 0.9 * e0 and errors[3] < 0.9 * e0, (e0, errors)


def test_flagged_pixels_lie_next_to_a_contrast_edge():
    vol = sphere_shell(20)
    sc = _scenario([[0.55, 0.0], [0.65, 1.0]])  # unshaded, opaque: edges are silhouettes
    cam = _camera(vol)
    w = h = 24
    plain = _render(vol, sc, cam, w, h).image
    aa = _render(vol, sc, cam, w, h, antialias="adaptive", aa_threshold=0.5)
    flagged = np.any(aa.image != plain, axis=-1)
    # silhouette pixels: alpha jumps by more than the threshold to an 8-neighbour
    a = np.pad(plain[..., 3], 1, mode="edge")
    jump = np.zeros((h, w), dtype=bool)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            jump |= np.abs(plain[..., 3] - a[1 + dr:1 + dr + h, 1 + dc:1 + dc + w]) > 0.5
    assert flagged.sum() > 10
    assert np.all(jump[flagged])  # unshaded, constant colour: only alpha has edges
    # and every silhouette pixel is flagged
    assert aa.counters["raycast_rays_antialiased"] == jump.sum()
    four = _render(vol, sc, cam, w, h, antialias="adaptive", aa_threshold=0.5, aa_neighbours=4)
    assert 0 < four.counters["raycast_rays_antialiased"] < aa.counters["raycast_rays_antialiased"]


def test_an_image_without_edges_retraces_nothing():
    # a uniform slab seen face-on fills the whole image with the same colour
    vol = Volume("slab", np.full((6, 12, 12), 0.7, dtype=np.float32))
    sc = _scenario([[0.0, 0.3], [1.0, 0.3]], shaded=True)
    cam = _camera(vol, view=(0.0, 0.0, 1.0), magnification=2.0)
    plain = _render(vol, sc, cam, 10, 10)
    aa = _render(vol, sc, cam, 10, 10, **AA)
    assert plain.image[..., 3].min() > 0.3
    assert aa.counters["raycast_rays_antialiased"] == 0 and aa.counters["raycast_subrays"] == 0
    assert aa.image.tobytes() == plain.image.tobytes()


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_adaptive_antialiasing_is_deterministic_and_exact_with_skipping(projection):
    # sub-rays get depth bounds from boxes padded by half a pixel: the same image as without
    vol = sphere_shell(40)
    sc = _scenario([[0.6, 0.0], [0.8, 0.0], [1.0, 0.9]], shaded=True, projection=projection)
    cam = _camera(vol, view=(-0.2, 0.1, -0.9), projection=projection, magnification=1.7)
    on = _render(vol, sc, cam, 30, 26, jitter=True, seed=3, **AA)
    again = _render(vol, sc, cam, 30, 26, jitter=True, seed=3, **AA)
    off = _render(vol, sc, cam, 30, 26, jitter=True, seed=3, view_bounds=False, **AA)
    plain = _render(vol, sc, cam, 30, 26, jitter=True, seed=3, skip_empty=False, **AA)
    assert on.counters["raycast_rays_antialiased"] > 20
    assert on.image.tobytes() == again.image.tobytes() == off.image.tobytes()
    assert on.image.tobytes() == plain.image.tobytes()
    samples = "samples_reconstructed"
    assert on.counters[samples] == off.counters[samples] < plain.counters[samples]
    assert on.counters["raycast_rays_marched"] < off.counters["raycast_rays_marched"]


def test_antialias_none_is_the_default_and_counts_nothing():
    assert RaycastRenderer.make_params({}).antialias == "none"
    vol = sphere_shell(12)
    out = _render(vol, _scenario(SEMI, shaded=True), _camera(vol), 12, 12)
    assert out.counters["raycast_rays_antialiased"] == 0 == out.counters["raycast_subrays"]
    with pytest.raises(ValueError):
        RaycastRenderer.make_params({"antialias": "msaa"})
    with pytest.raises(ValueError):
        RaycastRenderer.make_params({"aa_samples": 1})
