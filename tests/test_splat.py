"""The ``splat`` renderer: a numpy oracle of the same algorithm, agreement with the raycaster and
the reference where the methods should agree, exact relevant-voxel culling, early splat
elimination within its bound, popping of the object-aligned sheets, and the conformance kit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from vrbench_renderers.splat import SplatRenderer, slab_layout

from vrbench.camera import Camera, world_to_index_transform
from vrbench.classification import build_lookup_table, shading_arrays
from vrbench.datasets.procedural import sphere_shell
from vrbench.scenario import scenario_from_dict
from vrbench.testing import check_renderer
from vrbench.volume import Volume

VIEW = (0.3, -0.8, 0.5)
SEMI = [[0.3, 0.0], [1.0, 0.6]]
OPAQUE = [[0.3, 0.0], [0.6, 1.0]]


def _scenario(opacity, shaded=False):
    d = {"name": "test", "data": {"dataset": "sphere_shell"},
         "classification": {"opacity": opacity,
                            "color": [[0.0, 1.0, 0.5, 0.2], [1.0, 0.2, 0.6, 1.0]]}}
    if shaded:
        d["shading"] = {"model": "phong"}
        d["lights"] = [{"direction": [0, 0, 1]},
                       {"direction": [1, 1, 0.5], "frame": "world", "color": [1, 0.5, 0.5]}]
    return scenario_from_dict(d)


def _camera(vol, view=VIEW, magnification=1.0):
    return Camera.looking_at_volume(view, vol.shape, vol.spacing, magnification=magnification)


def _render(vol, sc, cam, w, h, **params):
    r = SplatRenderer()
    return r.render(r.prepare(vol, sc, r.make_params(params)), cam, w, h)


def _rmse(a, b):
    return float(np.sqrt(np.mean((np.asarray(a, np.float64) - b) ** 2)))


# -- the oracle -----------------------------------------------------------------------------------
def _phong(s, g, view, sh, gtol2):
    """Eq. 9, two-sided, numpy, one sample."""
    g2 = float(g @ g)
    amb = sh.ka * sh.ambient
    if g2 <= gtol2:
        return s * amb
    n = g / math.sqrt(g2)
    if n @ view < 0:
        n = -n
    diff = np.full(3, amb)
    spec = np.zeros(3)
    for ld, lc in zip(sh.light_dirs, sh.light_colors, strict=True):
        diff += sh.kd * max(n @ ld, 0.0) * lc
        h = ld + view
        h = h / np.linalg.norm(h)
        if sh.ks > 0:
            spec += sh.ks * max(n @ h, 0.0) ** sh.ns * lc
    return s * diff + spec


def splat_oracle(vol: Volume, sc, cam: Camera, width, height, *, radius=2.0, sigma=0.45,
                 slab_width=1.0, quadrature=24, depth=None):
    """Slow float64 splatting of EVERY voxel (the kernel's half-length along the view
    ``depth``, by default ``radius``): per pixel and slab, the sums of Gaussians
    ``sum f h`` and ``sum h`` integrated numerically (midpoint rule) along the pixel's ray over
    the slab, their ratio classified, opacity-corrected for the slab's length inside the
    voxel-centre box, shaded (central-difference gradients splatted the same way) and
    composited front to back, nothing culled. Same slab layout as the renderer."""
    data = vol.data.astype(np.float64)
    nz, ny, nx = data.shape
    sp = np.asarray(vol.spacing, np.float64)
    kunit = float(sp.max())
    scale, offset = world_to_index_transform(vol.shape, vol.spacing)
    kz, jy, ix = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    ijk = np.stack([ix.ravel(), jy.ravel(), kz.ravel()], axis=1).astype(np.float64)
    pos = (ijk - offset) * sp
    f = data.ravel()
    gz, gy, gx = np.gradient(data, sp[2], sp[1], sp[0])
    grads = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
    lut = build_lookup_table(sc.classification, vol)
    rgba = lut.rgba.astype(np.float64)
    sh = shading_arrays(sc, cam)
    span = max(abs(vol.value_range[1] - vol.value_range[0]), float(np.abs(data).max()))
    gtol2 = (1e-12 * span / vol.voxel) ** 2
    half = cam.half_extent
    pixel = 2 * half / min(width, height)
    stretch = max(1.0, pixel / kunit)
    depth_k = radius if depth is None else depth
    rw = depth_k * kunit
    rel = pos - cam.eye
    depth = rel @ cam.forward
    xs = rel @ cam.right
    ys = rel @ cam.up
    dz = slab_width * vol.voxel
    z_start, nslabs = slab_layout(vol, cam, rw, dz)  # the renderer's slabs
    ucols, vrows = Camera.ndc_axes(width, height)
    image = np.zeros((height, width, 4))
    u_grid = (np.arange(quadrature) + 0.5) / quadrature
    view = -cam.forward
    for r in range(height):
        for c in range(width):
            px, py = ucols[c] * half, vrows[r] * half
            d2 = ((xs - px) ** 2 + (ys - py) ** 2) / (kunit * stretch) ** 2
            near = d2 < radius ** 2
            if not near.any():
                continue
            o = (cam.eye + px * cam.right + py * cam.up) * scale + offset
            dd = cam.forward * scale
            t0, t1 = -np.inf, np.inf
            for a, n_a in enumerate((nx, ny, nz)):
                lo, hi = sorted(((0 - o[a]) / dd[a], (n_a - 1 - o[a]) / dd[a])) if dd[a] \
                    else ((-np.inf, np.inf) if 0 <= o[a] <= n_a - 1 else (1, 0))
                t0, t1 = max(t0, lo), min(t1, hi)
            acc = np.zeros(4)
            for k in range(nslabs):
                zf = z_start + k * dz
                zs = zf + u_grid * dz
                dzk = (zs[:, None] - depth[None, near]) / kunit
                q = d2[None, near] + dzk ** 2
                # the kernel: the Gaussian truncated to the cylinder of the radius around the
                # ray (`near`: across it) and half-length depth_k along it
                h = np.where(np.abs(dzk) <= depth_k, np.exp(-q / (2 * sigma ** 2)), 0.0)
                w = h.sum()
                if w <= 0:
                    continue
                length = min(zf + dz, t1) - max(zf, t0)
                if length <= 0:
                    continue
                v = (h.sum(axis=0) @ f[near]) / w
                uu = np.clip((v - lut.lo) * lut.scale, 0, rgba.shape[0] - 1)
                li = min(int(uu), rgba.shape[0] - 2)
                s4 = rgba[li] + (uu - li) * (rgba[li + 1] - rgba[li])
                a = s4[3]
                if a <= 0:
                    continue
                a = 1 - (1 - a) ** (length / lut.unit_distance)
                col = s4[:3]
                if sh.shaded:
                    g = (h.sum(axis=0) @ grads[near]) / w
                    col = _phong(col, g, view, sh, gtol2)
                wgt = (1 - acc[3]) * a
                acc[:3] += wgt * col
                acc[3] += wgt
            image[r, c] = acc
    return image


@pytest.mark.parametrize("shaded", [False, True])
def test_matches_numpy_oracle(shaded):
    vol = sphere_shell(8)
    sc = _scenario(SEMI, shaded=shaded)
    cam = _camera(vol, magnification=1.5)
    got = _render(vol, sc, cam, 12, 10, early_splat_elimination=False).image
    want = splat_oracle(vol, sc, cam, 12, 10)
    assert want[..., 3].max() > 0.3
    assert np.abs(got - want).max() < 2e-3, np.abs(got - want).max()


@pytest.mark.parametrize("oracle_depth", [0.8, None])
def test_shorter_kernel_depth_matches_the_oracle(oracle_depth):
    """``kernel_depth`` truncates the kernel along the view: the image is the oracle's with the
    same truncation (and, the check's own check, far from the untruncated kernel's)."""
    vol = sphere_shell(8)
    sc = _scenario(SEMI, shaded=True)
    cam = _camera(vol, magnification=1.5)
    got = _render(vol, sc, cam, 12, 10, early_splat_elimination=False, kernel_depth=0.8,
                  slab_width=0.7).image
    # the truncation is a step in the integrand: a finer quadrature than the smooth default
    want = splat_oracle(vol, sc, cam, 12, 10, depth=oracle_depth, slab_width=0.7,
                        quadrature=96)
    err = np.abs(got - want).max()
    if oracle_depth is None:
        assert err > 1e-2, err
    else:
        assert want[..., 3].max() > 0.3
        assert err < 2e-3, err


def test_oracle_check_fails_on_a_different_kernel():
    """The oracle comparison can fail: a kernel 11% wider is far outside its tolerance."""
    vol = sphere_shell(8)
    sc = _scenario(SEMI)
    cam = _camera(vol, magnification=1.5)
    got = _render(vol, sc, cam, 12, 10, early_splat_elimination=False).image
    want = splat_oracle(vol, sc, cam, 12, 10, sigma=0.5)
    assert np.abs(got - want).max() > 1e-2


def test_agrees_with_the_raycaster_on_a_smooth_semi_transparent_scene():
    """Both integrate the same smooth field: they differ by the kernels' reconstruction (a
    Gaussian blurs where trilinear does not) and stay within an RMSE of 0.02."""
    from vrbench_renderers.raycast import RaycastRenderer

    vol = sphere_shell(24)
    sc = _scenario(SEMI, shaded=True)
    cam = _camera(vol)
    rc = RaycastRenderer()
    ray = rc.render(rc.prepare(vol, sc, rc.make_params({"pixel_filter": "none",
                                                       "termination": 1.0})), cam, 32, 32)
    spl = _render(vol, sc, cam, 32, 32)
    assert ray.image[..., 3].max() > 0.5
    assert _rmse(spl.image, ray.image) < 0.02, _rmse(spl.image, ray.image)


def test_error_against_reference_falls_with_slab_width():
    from vrbench_renderers.reference import ReferenceRenderer

    vol = sphere_shell(16)
    sc = _scenario([[0.2, 0.0], [1.0, 0.5]], shaded=True)
    cam = _camera(vol)
    rr = ReferenceRenderer()
    prm = rr.make_params({"supersampling": 1, "analytic": False, "termination": 1.0})
    ref = rr.render(rr.prepare(vol, sc, prm), cam, 24, 24).image
    errors = [_rmse(_render(vol, sc, cam, 24, 24, slab_width=s).image, ref)
              for s in (3.0, 2.0, 1.0)]
    assert all(a > b for a, b in zip(errors, errors[1:], strict=False)), errors


@pytest.mark.parametrize("sheets", ["image-aligned", "object-aligned"])
def test_exact_relevant_voxel_culling_does_not_change_the_image(sheets):
    vol = sphere_shell(32)
    cam = _camera(vol)
    for opacity in (SEMI, [[0.5, 0.0], [0.6, 0.9], [0.7, 0.0]]):
        sc = _scenario(opacity, shaded=True)
        culled = _render(vol, sc, cam, 24, 20, sheets=sheets)  # relevance "exact"
        full = _render(vol, sc, cam, 24, 20, sheets=sheets, relevant_only=False)
        assert culled.counters["voxels_skipped"] > 0
        assert full.counters["voxels_skipped"] == 0
        # the same sums, in another order (bricks open by their first key, which depends on
        # the voxels they hold): equal up to float32 rounding
        assert np.abs(culled.image - full.image).max() <= 1e-5


def test_kernel_relevance_keeps_fewer_voxels_and_changes_little():
    """The paper's list (every voxel within the kernel radius transparent) drops voxels that
    still dilute the normalised sheets next to the surface: the image moves, but little."""
    vol = sphere_shell(32)
    cam = _camera(vol)
    sc = _scenario([[0.5, 0.0], [0.6, 0.9], [0.7, 0.0]], shaded=True)
    kernel = _render(vol, sc, cam, 24, 20, relevance="kernel")
    exact = _render(vol, sc, cam, 24, 20, relevance="exact")
    assert kernel.counters["voxels_skipped"] > exact.counters["voxels_skipped"]
    assert 0 < _rmse(kernel.image, exact.image) < 0.03, _rmse(kernel.image, exact.image)


@pytest.mark.parametrize("sheets", ["image-aligned", "object-aligned"])
def test_early_splat_elimination_stays_within_its_bound(sheets):
    vol = sphere_shell(16)
    sc = _scenario(OPAQUE, shaded=True)
    cam = _camera(vol)
    on = _render(vol, sc, cam, 24, 24, sheets=sheets, occlusion_threshold=0.95)
    off = _render(vol, sc, cam, 24, 24, sheets=sheets, early_splat_elimination=False)
    assert on.counters["footprints_culled"] > 0 and on.counters["pixels_skipped"] > 0
    assert off.counters["footprints_culled"] == 0 and off.counters["pixels_skipped"] == 0
    assert on.counters["footprints"] < off.counters["footprints"]
    assert off.counters["splat_voxels_culled_by_blocks"] == 0
    bound = (1 - 0.95) * max(1.0, float(off.image.max())) + 1e-5
    assert np.abs(on.image - off.image).max() <= bound


@pytest.mark.parametrize("opacity", [[[0.0, 0.0], [1.0, 0.0]],  # transparent everywhere
                                     [[1.5, 0.0], [2.0, 1.0]]])  # opaque beyond the data only
def test_transparent_and_empty_transfer_functions_give_an_empty_image(opacity):
    vol = sphere_shell(12)
    out = _render(vol, _scenario(opacity, shaded=True), _camera(vol), 16, 16)
    assert not out.image.any()
    assert out.counters["voxels_projected"] == 0 and out.counters["footprints"] == 0


@pytest.mark.parametrize("sheets", ["image-aligned", "object-aligned"])
@pytest.mark.parametrize("view", [(1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (1.0, 1.0, 1.0),
                                  (0.7071, 0.7071, 0.0)])
def test_axis_and_corner_views_have_no_nan_also_on_a_constant_volume(sheets, view):
    for vol in (sphere_shell(12),
                Volume("const", np.full((9, 10, 11), 0.8, np.float32), (1.0, 1.0, 2.0))):
        out = _render(vol, _scenario(SEMI, shaded=True), _camera(vol, view), 18, 14,
                      sheets=sheets)
        assert np.isfinite(out.image).all()
        assert out.image[..., 3].max() > 0.3
        assert 0.0 <= out.image.min() and out.image[..., 3].max() <= 1.0 + 1e-6


def test_same_frame_twice_gives_identical_bits():
    vol = sphere_shell(16)
    sc = _scenario(SEMI, shaded=True)
    r = SplatRenderer()
    prep = r.prepare(vol, sc, r.make_params({}))
    a = r.render(prep, _camera(vol), 24, 24)
    r.render(prep, _camera(vol, (0.0, 1.0, 0.0)), 24, 24)
    b = r.render(prep, _camera(vol), 24, 24)
    assert np.array_equal(a.image, b.image) and a.counters == b.counters


def _mean_luminance(img):
    return float((0.2126 * img[..., 0] + 0.7152 * img[..., 1] + 0.0722 * img[..., 2]).mean())


def test_object_aligned_sheets_pop_where_the_principal_axis_changes():
    """Across 45 degrees between +x and +y the object-aligned sheets turn by 90 degrees and the
    brightness jumps; 1 degree earlier it does not, and the image-aligned slabs never do."""
    shell = sphere_shell(16)
    ramp = np.linspace(0.7, 1.0, 16, dtype=np.float32)[None, None, :]  # no x-y symmetry
    vol = Volume("ramped shell", np.ascontiguousarray(shell.data * ramp), shell.spacing)
    sc = _scenario(SEMI, shaded=True)
    views = [(math.cos(math.radians(a)), math.sin(math.radians(a)), 0.2)
             for a in (43.5, 44.5, 45.5)]
    jumps = {}
    for sheets in ("image-aligned", "object-aligned"):
        # sigma 0.7: with the narrower default the object-aligned brightness also moves by
        # about as much a degree before 45 (a narrow kernel's footprint sum depends on the
        # view), which hides the step this test isolates
        lum = [_mean_luminance(_render(vol, sc, _camera(vol, v), 24, 24, sheets=sheets,
                                       gaussian_sigma=0.7).image) for v in views]
        jumps[sheets] = (abs(lum[1] - lum[0]) / lum[0], abs(lum[2] - lum[1]) / lum[1])
    obj_before, obj_across = jumps["object-aligned"]
    img_before, img_across = jumps["image-aligned"]
    assert obj_across > 3 * obj_before and obj_across > 3 * img_across, jumps


def test_perspective_is_declared_unsupported():
    sc = scenario_from_dict({"name": "p", "data": {"dataset": "sphere_shell"},
                             "camera": {"projection": "perspective"},
                             "classification": {"opacity": SEMI}})
    reasons = SplatRenderer.unsupported_reasons(sc)
    assert reasons and "camera.projection" in reasons[0]


@pytest.mark.parametrize("sheets", ["image-aligned", "object-aligned"])
def test_conformance_kit(sheets):
    report = check_renderer("splat", params={"sheets": sheets})
    assert report.ok


def test_kernel_relevance_drops_only_voxels_whose_kernel_ball_is_transparent():
    """Brute force on an anisotropic grid: every voxel the 'kernel' list drops has only values
    the transfer function maps to zero opacity within its kernel radius (world distance)."""
    shell = sphere_shell(10)
    vol = Volume("aniso shell", np.ascontiguousarray(shell.data[::2]), (1.0, 1.0, 2.0))
    sc = _scenario([[0.5, 0.0], [0.6, 0.9], [0.7, 0.0]])
    r = SplatRenderer()
    prm = r.make_params({"relevance": "kernel", "kernel_radius": 1.58, "resample": "none"})
    prep = r.prepare(vol, sc, prm)
    kept = np.zeros(vol.shape, dtype=bool)
    kept[prep.ijk[:, 2], prep.ijk[:, 1], prep.ijk[:, 0]] = True
    assert 0 < kept.sum() < kept.size
    lut = build_lookup_table(sc.classification, vol)
    xs = lut.lo + np.arange(lut.rgba.shape[0]) / lut.scale
    reach = prm.kernel_radius * max(vol.spacing)
    nz, ny, nx = vol.shape
    zz, yy, xx = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    for k, j, i in zip(*np.nonzero(~kept), strict=True):
        d2 = ((xx - i) * vol.spacing[0]) ** 2 + ((yy - j) * vol.spacing[1]) ** 2 \
            + ((zz - k) * vol.spacing[2]) ** 2
        vals = vol.data[d2 <= reach * reach]
        inside = (xs >= vals.min() - 1 / lut.scale) & (xs <= vals.max() + 1 / lut.scale)
        assert not lut.rgba[inside, 3].any(), (i, j, k, vals.min(), vals.max())


def test_isotropic_resampling_interpolates_linearly_and_keeps_the_box():
    from vrbench_renderers.splat import isotropic_volume

    rng = np.random.default_rng(3)
    vol = Volume("aniso", rng.random((4, 5, 6), dtype=np.float32), (1.0, 2.0, 3.0))
    iso = isotropic_volume(vol)
    assert iso.spacing == (1.0, 1.0, 1.0) and iso.shape == (10, 9, 6)
    zi = np.arange(10) / 3.0
    want = np.empty((10, 5, 6))
    for j in range(5):
        for i in range(6):
            want[:, j, i] = np.interp(zi, np.arange(4), vol.data[:, j, i])
    yi = np.arange(9) / 2.0
    want = np.stack([np.stack([np.interp(yi, np.arange(5), want[k, :, i]) for i in range(6)],
                              axis=1) for k in range(10)])
    assert np.abs(iso.data - want).max() < 1e-5
    # the same voxel-centre box in world units
    assert [(n - 1) * s for n, s in zip(iso.dims, iso.spacing, strict=True)] == \
        [(n - 1) * s for n, s in zip(vol.dims, vol.spacing, strict=True)]
    assert isotropic_volume(sphere_shell(8)) is not None


def test_isotropic_resampling_renders_close_to_the_grid_as_it_is():
    shell = sphere_shell(16)
    vol = Volume("aniso shell", np.ascontiguousarray(shell.data[::2]), (1.0, 1.0, 2.0))
    sc = _scenario(SEMI, shaded=True)
    cam = _camera(vol)
    iso = _render(vol, sc, cam, 24, 24, kernel_radius=1.58, gaussian_sigma=0.45)
    raw = _render(vol, sc, cam, 24, 24, kernel_radius=1.58, gaussian_sigma=0.45,
                  resample="none")
    assert iso.image[..., 3].max() > 0.3
    assert iso.counters["voxels_projected"] > raw.counters["voxels_projected"]
    assert 0 < _rmse(iso.image, raw.image) < 0.05, _rmse(iso.image, raw.image)


def test_volume_gradient_shades_like_the_splatted_one():
    """The grid's gradient at the sheet pixel and the splatted gradient estimate the same
    normal on a smooth shell: the shaded images agree closely; unshaded, bit for bit."""
    vol = sphere_shell(24)
    cam = _camera(vol)
    sc = _scenario(SEMI, shaded=True)
    spl = _render(vol, sc, cam, 32, 32)
    grid = _render(vol, sc, cam, 32, 32, gradient="volume")
    assert grid.image[..., 3].max() > 0.5
    assert _rmse(spl.image, grid.image) < 0.01, _rmse(spl.image, grid.image)
    plain = _scenario(SEMI)
    assert np.array_equal(_render(vol, plain, cam, 32, 32).image,
                          _render(vol, plain, cam, 32, 32, gradient="volume").image)


@pytest.mark.parametrize("grid", ["source", "resampled"])
def test_splatted_gradients_of_a_resampled_grid(grid):
    """'source': the source grid's central differences (numpy.gradient) linearly interpolated
    between its slices at the resampled voxels (the raycaster's estimator); 'resampled': the
    resampled grid's own central differences, which differ between the source slices."""
    rng = np.random.default_rng(5)
    src = rng.random((5, 6, 7), dtype=np.float32)
    vol = Volume("aniso", src, (1.0, 1.0, 2.0))
    sc = _scenario([[0.0, 0.5], [1.0, 0.5]], shaded=True)
    r = SplatRenderer()
    prep = r.prepare(vol, sc, r.make_params({"gradient_grid": grid, "relevant_only": False}))
    gz, gy, gx = np.gradient(src.astype(np.float64), 2.0, 1.0, 1.0)
    g_src = np.stack([gx, gy, gz], axis=-1)
    i, j, k = prep.ijk[:, 0], prep.ijk[:, 1], prep.ijk[:, 2]
    k0 = np.minimum(k // 2, src.shape[0] - 2)
    t = (k / 2.0 - k0)[:, None]
    want = (1 - t) * g_src[k0, j, i] + t * g_src[k0 + 1, j, i]
    err = np.abs(prep.grad - want).max()
    if grid == "source":
        assert err < 1e-5, err
    else:
        assert err > 0.05, err
        iso = prep.volume.data.astype(np.float64)
        hz, hy, hx = np.gradient(iso, 1.0, 1.0, 1.0)
        own = np.stack([hx[k, j, i], hy[k, j, i], hz[k, j, i]], axis=-1)
        assert np.abs(prep.grad - own).max() < 1e-5


def test_volume_gradient_of_a_resampled_grid_reads_the_source_grid():
    """gradient='volume' with gradient_grid='source' shades with the source grid's gradient:
    on a grid with 2-unit slices it shades like the splatted source gradients, closer than
    the resampled grid's own gradient does."""
    shell = sphere_shell(24)
    vol = Volume("aniso shell", np.ascontiguousarray(shell.data[::2]), (1.0, 1.0, 2.0))
    sc = _scenario(SEMI, shaded=True)
    cam = _camera(vol)
    splatted = _render(vol, sc, cam, 32, 32).image
    source = _render(vol, sc, cam, 32, 32, gradient="volume").image
    resampled = _render(vol, sc, cam, 32, 32, gradient="volume", gradient_grid="resampled").image
    assert splatted[..., 3].max() > 0.5
    assert _rmse(source, splatted) < 0.5 * _rmse(resampled, splatted), (
        _rmse(source, splatted), _rmse(resampled, splatted))
