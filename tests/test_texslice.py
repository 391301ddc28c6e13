"""The ``texslice`` renderer (3D texture slicing) against a pre-classified numpy raycast oracle,
and the quality limits of the texture hardware it emulates (framebuffer precision, colour
bleeding without opacity weighting, popping of object-aligned slices)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.ndimage import map_coordinates
from vrbench_renderers.texslice import TexsliceRenderer

from vrbench.camera import Camera, world_to_index_transform
from vrbench.classification import correct_opacity, evaluate_transfer_function, shading_arrays
from vrbench.datasets.procedural import sphere_shell
from vrbench.scenario import scenario_from_dict
from vrbench.testing import check_renderer
from vrbench.volume import Volume

VIEW = (0.3, -0.8, 0.5)
CORNER = (1 / math.sqrt(3),) * 3
SEMI = [[0.3, 0.0], [1.0, 0.6]]
COLOUR = [[0.0, 1.0, 0.5, 0.2], [1.0, 0.2, 0.6, 1.0]]
#: Largest |RGBA| difference between texslice (float framebuffer) and the float64 oracle: float32
#: texture, trilinear weights and compositing against float64 ones.
ORACLE_TOLERANCE = 2e-4


def _scenario(opacity=SEMI, color=COLOUR, shaded=False, projection="orthographic"):
    d = {"name": "test", "data": {"dataset": "sphere_shell"},
         "classification": {"opacity": opacity, "color": color}}
    if shaded:
        d["shading"] = {"model": "phong"}
        d["lights"] = [{"direction": [0, 0, 1]}]
    if projection == "perspective":
        d["camera"] = {"projection": "perspective"}
    return scenario_from_dict(d)


def _camera(vol, view=VIEW, projection="orthographic"):
    return Camera.looking_at_volume(view, vol.shape, vol.spacing, projection=projection,
                                    fov_deg=30.0 if projection == "perspective" else None)


def _render(vol, sc, cam, w, h, **params):
    r = TexsliceRenderer()
    return r.render(r.prepare(vol, sc, r.make_params(params)), cam, w, h)


def _phong_numpy(rgb, grad, sc, cam):
    """Eq. 9 per grid point, orthographic (one view vector), in numpy."""
    sh = shading_arrays(sc, cam)
    v = np.asarray(cam.view_direction)
    g = np.moveaxis(grad, 0, -1)
    norm = np.linalg.norm(g, axis=-1, keepdims=True)
    n = np.where(norm > 1e-12, g / np.maximum(norm, 1e-300), 0.0)
    n = np.where((n @ v)[..., None] < 0, -n, n)
    out = rgb * sh.ka * sh.ambient
    for ldir, lcol in zip(sh.light_dirs, sh.light_colors, strict=True):
        hv = (ldir + v) / np.linalg.norm(ldir + v)
        diff = np.clip(n @ ldir, 0, None)[..., None] * sh.kd * lcol
        spec = np.clip(n @ hv, 0, None)[..., None] ** sh.ns * sh.ks * lcol
        lit = norm > 1e-12
        out = out + np.where(lit, rgb * diff + spec, 0.0)
    return out


def oracle(vol, sc, cam, w, h, *, spacing=1.0, weighted=True, slicing="view-aligned"):
    """Pre-classified raycast, float64: every pixel's ray sampled where it crosses the slice
    planes, the RGBA texture interpolated trilinearly (scipy), composited front to back.
    Returns the image and the number of samples inside the box."""
    nz, ny, nx = vol.shape
    rgba = evaluate_transfer_function(sc.classification, vol.data.astype(np.float64))
    hvec = np.array([(nx - 1) * vol.spacing[0], (ny - 1) * vol.spacing[1],
                     (nz - 1) * vol.spacing[2]]) / 2
    f = np.asarray(cam.forward)
    ds = spacing * vol.voxel
    if slicing == "view-aligned":
        normal = f
        reach = np.abs(f) @ hvec
        depths = np.arange(math.ceil(-reach / ds - 1e-9), math.floor(reach / ds + 1e-9) + 1) * ds
        along = ds
    else:
        a = int(np.argmax(np.abs(f)))
        normal = np.zeros(3)
        normal[a] = np.sign(f[a])
        coords = -hvec[a] + np.arange(math.floor(2 * hvec[a] / ds + 1e-9) + 1) * ds
        depths = np.sort(np.sign(f[a]) * coords)
        along = ds / abs(f[a])
    alpha = correct_opacity(rgba[..., 3], along, sc.classification.unit_distance)
    rgb = rgba[..., :3]
    if sc.shaded:
        grad = np.stack(np.gradient(vol.data.astype(np.float64), *vol.spacing[::-1])[::-1])
        rgb = _phong_numpy(rgb, grad, sc, cam)
    if weighted:
        rgb = rgb * alpha[..., None]
    tex = [rgb[..., 0], rgb[..., 1], rgb[..., 2], alpha]
    o, d = cam.pixel_rays(w, h)
    o = o.reshape(-1, 3)
    d = d.reshape(-1, 3)
    scale, offset = world_to_index_transform(vol.shape, vol.spacing)
    acc = np.zeros((o.shape[0], 4))
    inside_count = 0
    for s in depths:  # front to back: increasing depth along the normal (away from the eye)
        t = (s - o @ normal) / (d @ normal)
        p = o + t[:, None] * d
        inside = np.all(np.abs(p) <= hvec + 1e-9, axis=1)
        inside_count += int(inside.sum())
        idx = p * scale + offset
        coords = [idx[:, 2], idx[:, 1], idx[:, 0]]
        smp = np.stack([map_coordinates(c, coords, order=1, mode="nearest") for c in tex], 1)
        smp[~inside] = 0.0
        a = smp[:, 3]
        wgt = 1.0 - acc[:, 3]
        col = smp[:, :3] if weighted else smp[:, :3] * a[:, None]
        acc[:, :3] += wgt[:, None] * col
        acc[:, 3] += wgt * a
    return acc.reshape(h, w, 4), inside_count


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
@pytest.mark.parametrize("spacing", [0.5, 1.0])
@pytest.mark.parametrize("weighted", [True, False])
def test_float_framebuffer_matches_preclassified_oracle(projection, spacing, weighted):
    vol = sphere_shell(14)
    sc = _scenario(projection=projection)
    cam = _camera(vol, projection=projection)
    out = _render(vol, sc, cam, 18, 14, slice_spacing=spacing, framebuffer_bits="float",
                  opacity_weighted=weighted)
    ref, inside = oracle(vol, sc, cam, 18, 14, spacing=spacing, weighted=weighted)
    assert out.image.dtype == np.float32 and out.image.shape == (14, 18, 4)
    assert ref[..., 3].max() > 0.3  # the scene is visible
    np.testing.assert_allclose(out.image, ref, atol=ORACLE_TOLERANCE, rtol=0)
    # every sample of the oracle inside the box is one fragment (proxy polygons rasterised)
    assert abs(out.counters["fragments"] - inside) <= 0.002 * inside


def test_shaded_headlight_matches_oracle():
    vol = sphere_shell(14)
    sc = _scenario(shaded=True)
    cam = _camera(vol)
    out = _render(vol, sc, cam, 18, 14, framebuffer_bits="float", opacity_weighted=True)
    ref, _ = oracle(vol, sc, cam, 18, 14)
    np.testing.assert_allclose(out.image, ref, atol=ORACLE_TOLERANCE, rtol=0)
    assert out.counters["samples_shaded"] == vol.data.size


@pytest.mark.parametrize("view", [(1.0, 0.0, 0.0), (0.0, 0.0, -1.0), CORNER],
                         ids=["axis+x", "axis-z", "corner"])
def test_axis_and_corner_views_match_oracle(view):
    """Axis views put slices exactly on the box faces (degenerate polygons); the corner-on
    view gives hexagons and triangles through the box corners.
    The box is not a cube (13 x 13 x 11)."""
    vol = Volume("cut", sphere_shell(13).data[:, :, :11].copy(), spacing=(1.0, 1.0, 1.0))
    sc = _scenario()
    cam = _camera(vol, view=view)
    out = _render(vol, sc, cam, 20, 20, framebuffer_bits="float", opacity_weighted=True)
    ref, inside = oracle(vol, sc, cam, 20, 20)
    assert np.isfinite(out.image).all()
    np.testing.assert_allclose(out.image, ref, atol=ORACLE_TOLERANCE, rtol=0)
    assert abs(out.counters["fragments"] - inside) <= 0.01 * inside


@pytest.mark.parametrize("view", [(0.7, 0.2, 0.1), (0.1, -0.3, 0.9)])
def test_object_aligned_matches_oracle(view):
    vol = Volume("cut", sphere_shell(13).data[:, :, :11].copy(), spacing=(1.0, 1.0, 1.5))
    sc = _scenario()
    cam = _camera(vol, view=view)
    out = _render(vol, sc, cam, 20, 20, framebuffer_bits="float", opacity_weighted=True,
                  slicing="object-aligned")
    ref, _ = oracle(vol, sc, cam, 20, 20, weighted=True, slicing="object-aligned")
    np.testing.assert_allclose(out.image, ref, atol=ORACLE_TOLERANCE, rtol=0)


def test_front_is_in_front():
    """Two opaque slabs: red at +x, green at -x; from +x the image is red, from -x green
    (opacity-weighted: without, the empty voxels' TF colour, green, bleeds into the red)."""
    data = np.zeros((12, 12, 16), dtype=np.float32)
    data[:, :, 12:15] = 1.0
    data[:, :, 1:4] = 0.5
    vol = Volume("built", data, spacing=(1.0, 1.0, 1.0))
    sc = _scenario(opacity=[[0.0, 0.0], [0.3, 0.0], [0.4, 0.9], [1.0, 0.9]],
                   color=[[0.5, 0.0, 1.0, 0.0], [1.0, 1.0, 0.0, 0.0]])
    for view, (hi, lo) in {(1.0, 0.0, 0.0): (0, 1), (-1.0, 0.0, 0.0): (1, 0)}.items():
        img = _render(vol, sc, _camera(vol, view=view), 16, 16, opacity_weighted=True).image
        centre = img[8, 8]
        assert centre[3] > 0.9
        assert centre[hi] > 0.8 and centre[lo] < 0.05, (view, centre)


def _bleeding_scene():
    """A thin opaque red layer (2 voxels) next to a transparent region whose TF colour is blue."""
    data = np.zeros((16, 12, 12), dtype=np.float32)
    data[8:10] = 1.0
    vol = Volume("built", data, spacing=(1.0, 1.0, 1.0))
    sc = _scenario(opacity=[[0.0, 0.0], [0.55, 0.0], [1.0, 0.8]],
                   color=[[0.0, 0.0, 0.0, 1.0], [0.5, 0.0, 0.0, 1.0], [0.55, 1.0, 0.0, 0.0],
                          [1.0, 1.0, 0.0, 0.0]])
    return vol, sc


def test_colour_bleeding_without_opacity_weighting():
    vol, sc = _bleeding_scene()
    cam = _camera(vol, view=(0.05, 0.1, 1.0))
    plain = _render(vol, sc, cam, 16, 16, framebuffer_bits="float").image
    weighted = _render(vol, sc, cam, 16, 16, framebuffer_bits="float",
                       opacity_weighted=True).image
    covered = plain[..., 3] > 0.5
    assert covered[8, 8]
    # the transparent voxels' blue bleeds into the red layer's samples without weighting ...
    blue_plain = plain[..., 2][covered] / plain[..., 3][covered]
    assert blue_plain.mean() > 0.1
    # ... and not at all with weighted colours (their blue is weighted by opacity 0)
    assert np.abs(weighted[..., 2]).max() <= 1e-6
    assert np.isfinite(plain).all() and np.isfinite(weighted).all()


def _rmse(a, b):
    return float(np.sqrt(np.mean((a.astype(np.float64) - b) ** 2)))


def test_error_does_not_fall_as_bits_fall_on_low_opacity_scene():
    """Semi-transparent shell of very low opacity (as the shockwave's plateaus): rounding to the
    framebuffer after every slice loses the faint contributions as the bits fall."""
    vol = sphere_shell(20)
    sc = _scenario(opacity=[[0.3, 0.0], [0.4, 0.004], [1.0, 0.02]])
    cam = _camera(vol)
    ref, _ = oracle(vol, sc, cam, 24, 24, weighted=False)
    r = TexsliceRenderer()
    errors = {}
    for bits in ("float", 16, 12, 10, 8):
        p = r.prepare(vol, sc, r.make_params({"framebuffer_bits": bits}))
        errors[bits] = _rmse(r.render(p, cam, 24, 24).image, ref)
    seq = [errors[b] for b in ("float", 16, 12, 10, 8)]
    assert all(b >= a * 0.999 for a, b in zip(seq, seq[1:], strict=False)), errors
    assert errors[8] > 8 * errors[12] and errors[8] > 1e-3, errors
    assert errors["float"] < 1e-5, errors


def test_shockwave_error_does_not_fall_as_bits_fall(shared_data, repo_root):
    from vrbench.datasets import load_volume
    from vrbench.scenario import load_scenario

    sc = load_scenario(repo_root / "scenarios" / "paper2000" / "shockwave.toml")
    vol = load_volume(sc.data)
    cam = _camera(vol, view=(0.6, 0.5, 0.62))
    r = TexsliceRenderer()
    out = {}
    for bits in ("float", 16, 12, 8):
        p = r.prepare(vol, sc, r.make_params({"framebuffer_bits": bits}))
        out[bits] = r.render(p, cam, 24, 24).image
    errors = {b: _rmse(out[b], out["float"]) for b in (16, 12, 8)}
    assert errors[16] <= errors[12] <= errors[8], errors
    assert errors[8] > 5 * errors[12], errors
    assert all(np.isfinite(v).all() for v in out.values())


def test_object_aligned_pops_at_the_axis_switch():
    """Either side of 45 degrees the object-aligned stack switches axes and the image jumps;
    view-aligned slices change smoothly."""
    vol = sphere_shell(16)
    sc = _scenario(opacity=[[0.3, 0.0], [1.0, 0.9]])
    a, b = math.radians(44.0), math.radians(46.0)
    views = [(math.cos(a), math.sin(a), 0.2), (math.cos(b), math.sin(b), 0.2)]
    diff = {}
    for slicing in ("view-aligned", "object-aligned"):
        imgs = [_render(vol, sc, _camera(vol, view=v), 24, 24, slicing=slicing,
                        framebuffer_bits="float", slice_spacing=1.0).image for v in views]
        diff[slicing] = _rmse(imgs[0], imgs[1])
    assert diff["object-aligned"] > 1.5 * diff["view-aligned"], diff


def test_deterministic_and_thread_independent():
    import numba

    vol = sphere_shell(14)
    sc = _scenario()
    cam = _camera(vol)
    r = TexsliceRenderer()
    p = r.prepare(vol, sc, r.make_params({}))
    a = r.render(p, cam, 18, 14)
    b = r.render(p, cam, 18, 14)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        c = r.render(p, cam, 18, 14)
    finally:
        numba.set_num_threads(threads)
    assert np.array_equal(a.image, b.image) and np.array_equal(a.image, c.image)
    assert a.counters == b.counters == c.counters
    assert a.counters["slices"] > 0 and a.counters["fragments"] > 0


def test_eight_bit_framebuffer_holds_only_levels():
    vol = sphere_shell(14)
    img = _render(vol, _scenario(), _camera(vol), 18, 14).image
    np.testing.assert_allclose(img * 255, np.rint(img * 255), atol=1e-3)
    assert np.isfinite(img).all() and img.min() >= 0 and img.max() <= 1


def test_bad_params_are_rejected():
    with pytest.raises(ValueError, match="framebuffer_bits"):
        TexsliceRenderer.make_params({"framebuffer_bits": 9})
    with pytest.raises(ValueError, match="slicing"):
        TexsliceRenderer.make_params({"slicing": "diagonal"})
    with pytest.raises(ValueError, match="slice_spacing"):
        TexsliceRenderer.make_params({"slice_spacing": 0})


def test_conformance_kit():
    check_renderer("texslice")
    check_renderer("texslice", params={"slicing": "object-aligned", "framebuffer_bits": 12})
