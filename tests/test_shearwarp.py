"""The shear-warp renderer against a numpy oracle of the same algorithm, a pre-classified ray
caster on axis-aligned views, the reference (front and back faces), and its own invariants."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from naive import gradient_volume, trilinear
from vrbench_renderers.shearwarp import (
    AXES,
    ShearWarpRenderer,
    post_classified_mask,
    principal_axis,
)

from vrbench.camera import Camera, bounding_radius, world_to_index_transform
from vrbench.classification import build_lookup_table, shading_arrays
from vrbench.datasets.procedural import sphere_shell
from vrbench.scenario import scenario_from_dict
from vrbench.testing import check_renderer
from vrbench.volume import Volume

SEMI = [[0.3, 0.0], [1.0, 0.6]]
COLOURS = [[0.0, 1.0, 0.5, 0.2], [1.0, 0.2, 0.6, 1.0]]


def _scenario(opacity=SEMI, shaded=False, color=COLOURS, projection="orthographic"):
    d = {"name": "test", "data": {"dataset": "sphere_shell"},
         "classification": {"opacity": opacity, "color": color}}
    if shaded:
        d["shading"] = {"model": "phong"}
        d["lights"] = [{"direction": [0, 0, 1]},
                       {"direction": [1, 1, 0.5], "frame": "world", "color": [1, 0.5, 0.5]}]
    if projection == "perspective":
        d["camera"] = {"projection": "perspective"}
    return scenario_from_dict(d)


def _camera(vol, view, magnification=1.0):
    return Camera.looking_at_volume(view, vol.shape, vol.spacing, magnification=magnification)


def _render(vol, sc, cam, w, h, **params):
    r = ShearWarpRenderer()
    return r.render(r.prepare(vol, sc, r.make_params(params)), cam, w, h)


# ------------------------------------------------------------------------------ numpy oracle
def _lookup(lut, values):
    """vrbench.kernels.transfer.lookup in numpy (float64)."""
    n = lut.rgba.shape[0]
    u = np.clip((values - lut.lo) * lut.scale, 0.0, n - 1)
    li = np.minimum(u.astype(int), n - 2)
    f = (u - li)[..., None]
    return lut.rgba[li].astype(np.float64) * (1 - f) + lut.rgba[li + 1] * f


def _octahedral_index(n, res):
    s = np.maximum(np.abs(n).sum(axis=-1), 1e-300)
    p, q = n[..., 0] / s, n[..., 1] / s
    neg = n[..., 2] < 0
    p2 = (1 - np.abs(q)) * np.where(p >= 0, 1.0, -1.0)
    q2 = (1 - np.abs(p)) * np.where(q >= 0, 1.0, -1.0)
    p, q = np.where(neg, p2, p), np.where(neg, q2, q)
    iu = np.clip(((p + 1) * 0.5 * res).astype(int), 0, res - 1)
    iv = np.clip(((q + 1) * 0.5 * res).astype(int), 0, res - 1)
    return 1 + iv * res + iu


def _octahedral_normal(index, res):
    c = index - 1
    p = (c % res + 0.5) / res * 2 - 1
    q = (c // res + 0.5) / res * 2 - 1
    z = 1 - np.abs(p) - np.abs(q)
    neg = z < 0
    p2 = (1 - np.abs(q)) * np.where(p >= 0, 1.0, -1.0)
    q2 = (1 - np.abs(p)) * np.where(q >= 0, 1.0, -1.0)
    p, q = np.where(neg, p2, p), np.where(neg, q2, q)
    v = np.stack([p, q, z], axis=-1)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _phong(colour, normal, camera, sh):
    """Eq. 9, two-sided, float64; colour (..., 3), unit normal (..., 3) or 0 (ambient only)."""
    v = camera.view_direction
    n = np.where((normal @ v < 0)[..., None], -normal, normal)
    amb = sh.ka * sh.ambient
    diff = np.full(colour.shape, amb)
    spec = np.zeros(colour.shape)
    for ld, lc in zip(sh.light_dirs, sh.light_colors, strict=True):
        h = ld + v
        h = h / np.linalg.norm(h)
        diff += sh.kd * np.maximum(n @ ld, 0)[..., None] * lc
        spec += sh.ks * (np.maximum(n @ h, 0) ** sh.ns)[..., None] * lc
    has = (np.abs(normal).sum(axis=-1) > 0)[..., None]
    return np.where(has, colour * diff + spec, colour * amb)


def _slice_taps(pixel, upsample, shift, n):
    """The voxel ``i0`` and weight ``f`` of the taps ``i0``, ``i0 + 1`` that intermediate
    pixels ``pixel`` read from a slice translated by ``shift`` (position
    ``pixel / upsample + shift``), and whether the position lies in ``[0, n - 1]``, the slice's
    voxel-centre extent. The position is split into integer and fraction, in units of
    ``1 / upsample``, without rounding (exact for an ``upsample`` that is a power of two):
    ``pixel / upsample + shift`` in floating point rounds a position a few ulps beyond the last
    voxel centre onto it (a slice edge that falls on a pixel, e.g. shear -3/8 at slice 8) and
    takes in a sample that lies outside the slice."""
    scaled = shift * upsample
    whole = np.floor(scaled)
    frac = scaled - whole
    p = pixel.astype(np.int64) + int(whole)  # the position is (p + frac) / upsample
    inside = (p >= 0) & ((p < (n - 1) * upsample) | ((p == (n - 1) * upsample) & (frac == 0)))
    i0 = p // upsample
    f = (p - i0 * upsample + frac) / upsample
    return np.where(inside, i0, 0), np.where(inside, f, 0.0), inside


def shearwarp_oracle(vol, sc, cam, width, height, *, min_voxel_opacity=0.002,
                     max_ray_opacity=0.99, upsample=1, normal_resolution=64,
                     classification="pre"):
    """The shear-warp algorithm of :mod:`vrbench_renderers.shearwarp`, dense, float64.
    ``classification="post"``: each slice sample classifies the bilinearly interpolated value
    and takes the interpolated shading terms (colour factor, specular) of its four voxels."""
    lut = build_lookup_table(sc.classification, vol)
    data = vol.data.astype(np.float64)
    rgba = _lookup(lut, data)
    alpha = np.where(rgba[..., 3] > min_voxel_opacity, rgba[..., 3], 0.0)
    colour = rgba[..., :3]
    # the shading terms of each voxel: colour factor and specular term
    terms = np.concatenate([np.ones(data.shape + (3,)), np.zeros(data.shape + (3,))], -1)
    if sc.shaded:
        g = gradient_volume(vol.data, vol.spacing)
        gn = np.linalg.norm(g, axis=-1)
        unit = g / np.maximum(gn, 1e-300)[..., None]
        idx = np.where(gn > 1e-9, _octahedral_index(unit, normal_resolution), 0)
        normal = np.where((idx > 0)[..., None], _octahedral_normal(np.maximum(idx, 1),
                                                                   normal_resolution), 0.0)
        colour = _phong(colour, normal, cam, shading_arrays(sc, cam))
        spec = _phong(np.zeros(data.shape + (3,)), normal, cam, shading_arrays(sc, cam))
        factor = _phong(np.ones(data.shape + (3,)), normal, cam, shading_arrays(sc, cam)) - spec
        terms = np.concatenate([factor, spec], -1)
    spacing = np.asarray(vol.spacing, dtype=np.float64)
    r = cam.forward / spacing
    c = principal_axis(r)
    # VolPack's order: every voxel's opacity is corrected for the slice distance, then the
    # corrected, opacity-weighted voxels are interpolated and composited
    exponent = spacing[c] / abs(cam.forward[c]) / lut.unit_distance
    alpha = 1 - (1 - alpha) ** exponent
    premult = np.concatenate([colour * alpha[..., None], alpha[..., None]], axis=-1)
    a_ax, b_ax = AXES[c]
    order = {0: (2, 0, 1), 1: (1, 0, 2), 2: (0, 1, 2)}[c]
    vox = np.transpose(premult, order + (3,))  # (nc, nb, na, 4)
    nc, nb, na = vox.shape[:3]
    # post: the value and the six shading terms of each voxel, in the same order
    post = np.zeros((nc, nb + 1, na + 1, 7))
    post[:, :nb, :na] = np.transpose(np.concatenate([data[..., None], terms], -1), order + (3,))
    si, sj = r[a_ax] / r[c], r[b_ax] / r[c]
    ua, vb = min(0.0, -si * (nc - 1)), min(0.0, -sj * (nc - 1))
    wi = int(np.floor(((na - 1) + abs(si) * (nc - 1)) * upsample + 1e-9)) + 2
    hi = int(np.floor(((nb - 1) + abs(sj) * (nc - 1)) * upsample + 1e-9)) + 2
    img = np.zeros((hi, wi, 4))
    vv, uu = np.mgrid[0:hi, 0:wi].astype(np.float64)
    padded = np.zeros((nc, nb + 1, na + 1, 4))
    padded[:, :nb, :na] = vox
    slices = range(nc) if r[c] > 0 else range(nc - 1, -1, -1)
    for w in slices:
        i0, fa, in_a = _slice_taps(uu, upsample, ua + si * w, na)
        j0, fb, in_b = _slice_taps(vv, upsample, vb + sj * w, nb)
        ok = in_a & in_b
        fa, fb = fa[..., None], fb[..., None]
        field = padded if classification == "pre" else post
        s = ((1 - fa) * (1 - fb) * field[w, j0, i0] + fa * (1 - fb) * field[w, j0, i0 + 1]
             + (1 - fa) * fb * field[w, j0 + 1, i0] + fa * fb * field[w, j0 + 1, i0 + 1])
        if classification == "post":
            cls = _lookup(lut, s[..., 0])
            ok = ok & (cls[..., 3] > min_voxel_opacity)
            sa = (1 - (1 - cls[..., 3]) ** exponent)[..., None]
            s = np.concatenate([sa * (cls[..., :3] * s[..., 1:4] + s[..., 4:7]), sa], -1)
        s = np.where(ok[..., None], s, 0.0)
        sa = s[..., 3]
        live = (sa > 0) & (img[..., 3] < max_ray_opacity)
        img = np.where(live[..., None], img + (1 - img[..., 3])[..., None] * s, img)
    # warp: the ray through each pixel centre meets the base plane c = 0
    scale_w, offset = world_to_index_transform(vol.shape, vol.spacing)
    out = np.zeros((height, width, 4))
    cols, rows = Camera.ndc_axes(width, height)
    h = cam.half_extent
    pimg = np.zeros((hi + 2, wi + 2, 4))
    pimg[1:-1, 1:-1] = img
    for row in range(height):
        for col in range(width):
            p = h * (cols[col] * cam.right + rows[row] * cam.up)
            x = p * scale_w + offset
            t = -x[c] / r[c]
            px = (x[a_ax] + t * r[a_ax] - ua) * upsample + 1
            py = (x[b_ax] + t * r[b_ax] - vb) * upsample + 1
            if not (0 <= px < wi + 1 and 0 <= py < hi + 1):
                continue
            x0, y0 = int(px), int(py)
            fx, fy = px - x0, py - y0
            out[row, col] = ((1 - fx) * (1 - fy) * pimg[y0, x0] + fx * (1 - fy) * pimg[y0, x0 + 1]
                             + (1 - fx) * fy * pimg[y0 + 1, x0] + fx * fy * pimg[y0 + 1, x0 + 1])
    return out


@pytest.mark.parametrize("shaded", [False, True])
@pytest.mark.parametrize("view,upsample", [((0.3, -0.8, 0.5), 1), ((-0.7, 0.2, -0.4), 2),
                                           ((0.5, 0.45, -0.74), 1)])
def test_matches_numpy_oracle(shaded, view, upsample):
    vol = sphere_shell(11)
    sc = _scenario(shaded=shaded)
    cam = _camera(vol, view)
    out = _render(vol, sc, cam, 18, 14, upsample=upsample)
    ref = shearwarp_oracle(vol, sc, cam, 18, 14, upsample=upsample)
    assert out.image.dtype == np.float32 and out.image.shape == (14, 18, 4)
    assert ref[..., 3].max() > 0.5
    np.testing.assert_allclose(out.image, ref, atol=2e-5, rtol=0)


@pytest.mark.parametrize("shaded", [False, True])
@pytest.mark.parametrize("view", [(0.3, -0.8, 0.5), (0.5, 0.45, -0.74), (0, 0, 1)])
def test_post_classification_matches_numpy_oracle(shaded, view):
    vol = sphere_shell(11)
    sc = _scenario(shaded=shaded)
    cam = _camera(vol, view)
    out = _render(vol, sc, cam, 18, 14, classification="post")
    ref = shearwarp_oracle(vol, sc, cam, 18, 14, classification="post")
    assert ref[..., 3].max() > 0.5
    np.testing.assert_allclose(out.image, ref, atol=2e-5, rtol=0)
    # off axis it is not the pre-classified image (SEMI has a kink at 0.3); axis-on the
    # samples lie on the voxels and the two are the same
    pre = shearwarp_oracle(vol, sc, cam, 18, 14)
    if np.count_nonzero(view) > 1:
        assert np.abs(out.image - pre).max() > 1e-3
    else:
        np.testing.assert_allclose(out.image, pre, atol=2e-5, rtol=0)


@pytest.mark.parametrize("opacity", [[[0.1, 0.0], [0.3, 0.7], [0.5, 0.0]],
                                     [[0.05, 0.0], [0.1, 0.9], [0.2, 0.0], [0.6, 0.0],
                                      [0.7, 0.5]]])
def test_post_classification_matches_oracle_with_other_tables(opacity):
    """Band tables: the voxels left out of the encoding are not only the lowest values, so a
    sample that read a left-out voxel as class 0 would show."""
    vol = sphere_shell(11)
    sc = _scenario(opacity, shaded=True)
    cam = _camera(vol, (0.3, -0.8, 0.5))
    out = _render(vol, sc, cam, 18, 14, classification="post")
    np.testing.assert_allclose(out.image, shearwarp_oracle(vol, sc, cam, 18, 14,
                                                           classification="post"),
                               atol=2e-5, rtol=0)


def test_post_classification_skipping_does_not_change_the_image():
    vol = sphere_shell(16)
    sc = _scenario([[0.3, 0.0], [0.6, 0.9], [1.0, 1.0]], shaded=True)
    cam = _camera(vol, (0.3, -0.8, 0.5))
    images = [_render(vol, sc, cam, 24, 24, classification="post", skip_transparent=st,
                      skip_opaque=so, max_ray_opacity=0.9).image
              for st in (True, False) for so in (True, False)]
    assert images[0][..., 3].max() > 0.5
    for im in images[1:]:
        assert np.array_equal(im, images[0])


def test_post_classification_needs_upsample_1():
    with pytest.raises(ValueError, match="upsample 1 only"):
        ShearWarpRenderer.make_params({"classification": "post", "upsample": 2})


def test_post_classified_mask_keeps_every_cell_that_can_be_visible():
    """Every in-slice cell some value of whose range the table maps above the threshold has
    all four corners stored (brute force over the cell's value range)."""
    rng = np.random.default_rng(3)
    vol = Volume("noise", rng.uniform(0, 1, (3, 7, 9)).astype(np.float32))
    sc = _scenario([[0.0, 0.0], [0.45, 0.0], [0.5, 0.4], [0.55, 0.0], [1.0, 0.0]])
    lut = build_lookup_table(sc.classification, vol)
    mask = post_classified_mask(vol.data, lut, 0.002)
    assert 0 < mask.sum() < mask.size
    v = vol.data.astype(np.float64)
    for k in range(v.shape[0]):
        for j in range(v.shape[1] - 1):
            for i in range(v.shape[2] - 1):
                quad = v[k, j:j + 2, i:i + 2]
                values = np.linspace(quad.min(), quad.max(), 2001)
                if (_lookup(lut, values)[..., 3] > 0.002).any():
                    assert mask[k, j:j + 2, i:i + 2].all(), (k, j, i)


@pytest.mark.parametrize("fraction", [0.01, 0.3, 0.7, 0.99, 1.5])
def test_post_classified_mask_keeps_a_cell_reaching_just_into_the_ramp(fraction):
    """A cell whose largest value lies a fraction of a table entry above the start of the
    opacity ramp can be visible (threshold 0): its voxels are stored."""
    sc = _scenario([[0.0, 0.0], [0.45, 0.0], [0.5, 0.4], [1.0, 0.4]])
    probe = Volume("range", np.array([[[0.0, 1.0], [0.0, 1.0]]], dtype=np.float32))
    lut = build_lookup_table(sc.classification, probe)
    top = 0.45 + fraction / lut.scale
    vol = np.array([[[0.2, 0.2], [0.2, top]]], dtype=np.float32)
    assert _lookup(lut, np.array([top]))[0, 3] > 0
    assert post_classified_mask(vol, lut, 0.0).all()
    assert not post_classified_mask(vol * 0 + 0.2, lut, 0.0).any()


def test_anisotropic_spacing_matches_oracle():
    base = sphere_shell(12)
    vol = Volume("aniso", np.ascontiguousarray(base.data[:, :, 2:11]), spacing=(1.0, 0.7, 1.6))
    sc = _scenario(shaded=True)
    cam = _camera(vol, (0.4, 0.5, -0.6))
    out = _render(vol, sc, cam, 16, 16)
    np.testing.assert_allclose(out.image, shearwarp_oracle(vol, sc, cam, 16, 16), atol=2e-5)


# ------------------------------------------------------------- a volume visible to its border
OPAQUE_BORDER = [[0.0, 0.5], [0.4, 0.0]]
#: principal axis y, shears -3/8 and -5/8 (to rounding): at slice 8 the last voxel column of
#: the slice falls on an intermediate pixel, a few ulps outside the slice in float64
EDGE_TIE_VIEW = (0.3, -0.8, 0.5)


def _border_volume():
    """9 x 12 x 7 voxels of a smooth asymmetric field that :data:`OPAQUE_BORDER` maps to
    opacity 0.2-0.35 everywhere: the volume's faces are as visible as its inside."""
    z, y, x = np.mgrid[0:7, 0:12, 0:9].astype(np.float64)
    data = 0.16 + 0.08 * np.sin(0.7 * x + 0.3) * np.cos(0.5 * y - 0.2) + 0.05 * z / 6
    return Volume("border", data.astype(np.float32))


def _edge_offsets(vol, cam):
    """Distance of each slice's translation along a and b from the nearest integer."""
    r = cam.forward / np.asarray(vol.spacing, dtype=np.float64)
    c = principal_axis(r)
    a_ax, b_ax = AXES[c]
    nc = vol.shape[::-1][c]
    si, sj = r[a_ax] / r[c], r[b_ax] / r[c]
    w = np.arange(nc)
    shifts = np.concatenate([min(0.0, -si * (nc - 1)) + si * w, min(0.0, -sj * (nc - 1)) + sj * w])
    return np.abs(shifts - np.round(shifts))


@pytest.mark.parametrize("shaded,classification,upsample", [
    (False, "pre", 1), (True, "pre", 1), (False, "post", 1), (False, "pre", 2)])
@pytest.mark.parametrize("view", [EDGE_TIE_VIEW, (0.5, 0.45, -0.74), (0.7, 0.71, 0.1)])
def test_opaque_border_matches_numpy_oracle(view, shaded, classification, upsample):
    """With the border voxels visible, the slices' edges show: a sample at the last voxel
    centre of a slice counts, one a rounding error beyond it does not. At EDGE_TIE_VIEW the
    edge of slice 8 lies within 1e-12 voxel of intermediate pixels (and not on them): oracle
    and renderer (both paths, upsample 1 and above) must place the sample exactly where the
    shear puts it, or the whole edge voxel column (an opacity 0.2-0.35 step) appears in one
    image and not in the other."""
    vol = _border_volume()
    sc = _scenario(OPAQUE_BORDER, shaded=shaded)
    cam = _camera(vol, view)
    off = _edge_offsets(vol, cam)
    if view == EDGE_TIE_VIEW:
        assert ((off > 0) & (off < 1e-12)).any()
    out = _render(vol, sc, cam, 20, 20, classification=classification, upsample=upsample)
    ref = shearwarp_oracle(vol, sc, cam, 20, 20, classification=classification,
                           upsample=upsample)
    assert ref[..., 3].max() > 0.5
    np.testing.assert_allclose(out.image, ref, atol=2e-5, rtol=0)


# --------------------------------------------------- axis-aligned: a pre-classified raycaster
def _preclassified_raycast(vol, sc, cam, width, height, max_ray_opacity):
    """Rays through the pixel centres, samples one voxel apart on the slices (step 1), each the
    trilinear interpolation of the opacity-weighted, unshaded classified voxels."""
    lut = build_lookup_table(sc.classification, vol)
    rgba = _lookup(lut, vol.data.astype(np.float64))
    alpha = np.where(rgba[..., 3] > 0.002, rgba[..., 3], 0.0)
    field = np.concatenate([rgba[..., :3] * alpha[..., None], alpha[..., None]], axis=-1)
    scale, offset = world_to_index_transform(vol.shape, vol.spacing)
    cols, rows = Camera.ndc_axes(width, height)
    n = np.array(vol.shape[::-1])
    out = np.zeros((height, width, 4))
    for row in range(height):
        for col in range(width):
            p = cam.half_extent * (cols[col] * cam.right + rows[row] * cam.up)
            x = p * scale + offset
            d = cam.forward * scale
            c = int(np.argmax(np.abs(d)))
            acc = np.zeros(4)
            ks = range(n[c]) if d[c] > 0 else range(n[c] - 1, -1, -1)
            for k in ks:
                q = x + (k - x[c]) / d[c] * d
                if np.any(q < -1e-9) or np.any(q > n - 1 + 1e-9) or acc[3] >= max_ray_opacity:
                    continue
                q = np.clip(q, 0, n - 1)
                s = trilinear(field, q[0:1], q[1:2], q[2:3])[0]
                acc = acc + (1 - acc[3]) * s
            out[row, col] = acc
    return out


@pytest.mark.parametrize("view", [(1, 0, 0), (0, -1, 0), (0, 0, 1)])
def test_axis_views_match_preclassified_raycast(view):
    """Axis-on the sample distance is one voxel (no correction), and with one pixel per voxel,
    pixel centres on voxel centres, the warp is the identity: shear-warp is the raycaster."""
    vol = sphere_shell(11)
    sc = _scenario()
    width = 15  # 11 voxels + 2 on each side: pixel centres on voxel centres
    radius = bounding_radius(vol.shape, vol.spacing)
    cam = _camera(vol, view, magnification=2 * radius / width)  # one voxel per pixel
    out = _render(vol, sc, cam, width, width, max_ray_opacity=0.95)
    ref = _preclassified_raycast(vol, sc, cam, width, width, 0.95)
    assert ref[..., 3].max() > 0.5
    np.testing.assert_allclose(out.image, ref, atol=2e-5, rtol=0)


# ---------------------------------------------------------------------- invariants
def test_skipping_does_not_change_the_image():
    vol = sphere_shell(16)
    sc = _scenario([[0.3, 0.0], [0.6, 0.9], [1.0, 1.0]], shaded=True)
    cam = _camera(vol, (0.3, -0.8, 0.5))
    images, counters = [], []
    for st in (True, False):
        for so in (True, False):
            out = _render(vol, sc, cam, 24, 24, skip_transparent=st, skip_opaque=so,
                          max_ray_opacity=0.9)
            images.append(out.image)
            counters.append(out.counters)
    for im in images[1:]:
        assert np.array_equal(im, images[0])
    assert counters[0]["pixels_skipped"] > 0 and counters[1]["pixels_skipped"] == 0
    assert counters[0]["shearwarp_pixels_opaque"] > 0


VIEWS_TIES = [(1, 0, 0), (0, -1, 0), (0, 0, -1), (1, 1, 0), (0, -1, 1), (1, 1, 1),
              (-1, -1, -1), (1, -1, 1)]


@pytest.mark.parametrize("view", VIEWS_TIES)
def test_axis_45_degree_and_corner_views_are_finite(view):
    vol = Volume("box", np.ascontiguousarray(sphere_shell(12).data[:, 1:, 2:]))
    sc = _scenario(shaded=True)
    out = _render(vol, sc, _camera(vol, view), 20, 16)
    assert np.isfinite(out.image).all()
    assert out.image[..., 3].max() > 0.3
    assert 0 <= out.image.min() and out.image[..., 3].max() <= 1
    d = np.abs(np.asarray(view, dtype=float))
    assert out.counters["shearwarp_principal_axis"] == int(np.argmax(d))


def test_deterministic_and_independent_of_threads():
    vol = sphere_shell(20)
    sc = _scenario(shaded=True)
    cam = _camera(vol, (0.3, -0.8, 0.5))
    r = ShearWarpRenderer()
    prep = r.prepare(vol, sc, r.make_params({}))
    a = r.render(prep, cam, 32, 32).image
    b = r.render(prep, cam, 32, 32).image
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        c = r.render(prep, cam, 32, 32).image
    finally:
        numba.set_num_threads(old)
    assert np.array_equal(a, b) and np.array_equal(a, c)


def test_uint8_precision_rounds_the_intermediate_image():
    vol = sphere_shell(16)
    sc = _scenario(shaded=True)
    cam = _camera(vol, (1, 0, 0))
    f = _render(vol, sc, cam, 14, 14).image
    q = _render(vol, sc, cam, 14, 14, precision="uint8").image
    assert not np.array_equal(f, q)
    assert np.sqrt(((f - q) ** 2).mean()) < 0.02


def test_perspective_is_unsupported():
    reasons = ShearWarpRenderer.unsupported_reasons(_scenario(projection="perspective"))
    assert reasons and "perspective" in reasons[0]


def test_front_faces_are_seen_from_every_side():
    """A box whose six faces have six values (colours): from each axis the face nearest the
    eye fills the centre of the image, as in the reference renderer."""
    nz, ny, nx = 10, 13, 16
    data = np.zeros((nz, ny, nx), dtype=np.float32)
    faces = {(-1, 0): 1, (1, 0): 2, (-1, 1): 3, (1, 1): 4, (-1, 2): 5, (1, 2): 6}
    data[:, :, 0], data[:, :, -1] = 1, 2
    data[:, 0, 1:-1], data[:, -1, 1:-1] = 3, 4
    data[0, 1:-1, 1:-1], data[-1, 1:-1, 1:-1] = 5, 6
    vol = Volume("faces", data)
    ramp = [[0.0, 0.0], [0.5, 0.0], [0.6, 1.0], [6.0, 1.0]]
    palette = {1: (1, 0, 0), 2: (0, 1, 0), 3: (0, 0, 1), 4: (1, 1, 0), 5: (1, 0, 1), 6: (0, 1, 1)}
    color = [[0.0, 0, 0, 0]] + [[float(v), *map(float, palette[v])] for v in range(1, 7)]
    d = {"name": "faces", "data": {"dataset": "faces"},
         "classification": {"opacity": ramp, "color": color, "domain": [0.0, 6.0]}}
    sc = scenario_from_dict(d)
    for (sign, axis), value in faces.items():
        view = [0.0, 0.0, 0.0]
        view[axis] = float(sign)
        out = _render(vol, sc, _camera(vol, view), 24, 24).image
        centre = out[12, 12]
        assert centre[3] > 0.95
        np.testing.assert_allclose(centre[:3] / centre[3], palette[value], atol=0.02,
                                   err_msg=f"view {view}")


def test_conformance_kit():
    assert check_renderer("shearwarp").ok


# ------------------------------------------------------------------------- voxel records
def _many_valued_volume(n=42):
    """A smooth float32 field with (almost) every voxel value distinct."""
    z, y, x = np.mgrid[0:n, 0:n, 0:n].astype(np.float64) / (n - 1)
    data = (np.sin(3 * x + 1) * np.cos(2 * y) + 0.5 * z + 1e-4 * np.arange(n ** 3).reshape(
        n, n, n) / n ** 3).astype(np.float32)
    return Volume("many_valued", data)


def test_voxel_records_decode_to_each_voxels_class_and_normal():
    """Each stored voxel's record ``class << 16 | normal`` gives back its own opacity, colour
    and normal index; more than 65536 classes switch the records to int64."""
    from vrbench_renderers import _shearwarp_kernels as sk
    from vrbench_renderers.shearwarp import TRANSPOSE

    for vol, rec_type in ((sphere_shell(12), np.uint32), (_many_valued_volume(), np.int64)):
        sc = _scenario(opacity=[[0.0, 0.05], [1.0, 0.6]], shaded=True)
        r = ShearWarpRenderer()
        p = r.prepare(vol, sc, r.make_params({}))
        lut = p.lut
        alpha = np.empty(vol.data.shape, dtype=np.float32)
        sk.classify_opacity(vol.data, lut.rgba, np.float32(lut.lo), np.float32(lut.scale), alpha)
        for axis, enc in enumerate(p.encodings):
            assert enc.voxels.dtype == rec_type
            at = np.transpose(alpha, TRANSPOSE[axis])
            mask = at > 0.002
            values = np.ascontiguousarray(np.transpose(vol.data, TRANSPOSE[axis])[mask],
                                          dtype=np.float32)
            rgb = np.empty((len(values), 3), dtype=np.float32)
            sk.classify_colours(values, lut.rgba, np.float32(lut.lo), np.float32(lut.scale),
                                rgb)
            cls = (enc.voxels >> 16).astype(np.int64)
            nrm = (enc.voxels & 0xFFFF).astype(np.int64)
            np.testing.assert_array_equal(enc.class_alpha[cls], at[mask])
            np.testing.assert_array_equal(enc.class_rgb[cls], rgb)
            assert nrm.max() > 0 and nrm.max() <= 1 + 64 * 64
        if rec_type is np.int64:
            assert len(p.encodings[0].class_alpha) > 1 << 16


def test_int64_voxel_records_match_oracle():
    vol = _many_valued_volume(42)
    sc = _scenario(opacity=[[0.0, 0.02], [1.0, 0.3]], shaded=True)
    cam = _camera(vol, (0.4, 0.5, -0.6))
    out = _render(vol, sc, cam, 16, 16)
    ref = shearwarp_oracle(vol, sc, cam, 16, 16)
    assert ref[..., 3].max() > 0.5
    np.testing.assert_allclose(out.image, ref, atol=2e-5, rtol=0)


@pytest.mark.parametrize("light_cols", [[[1.0, 1.0, 1.0]], [[0.7, 0.7, 0.7], [1.0, 0.5, 0.5]]])
def test_view_tables_equal_the_full_tables_bit_for_bit(light_cols):
    """``view_tables`` (one Phong call per row for grey lights, normals from prepare, only the
    correction entries the classes read) gives the values of ``shade_table``,
    ``correction_table`` and ``class_table`` computed in full."""
    from vrbench_renderers import _shearwarp_kernels as sk

    from vrbench.kernels.shading import half_vectors, integer_exponent

    res = 16
    rows = np.arange(0, 1 + res * res, 3, dtype=np.int64)
    normals = np.empty((rows.shape[0], 3), dtype=np.float32)
    sk.shade_normals(rows, res, normals)
    lcols = np.asarray(light_cols, dtype=np.float32)
    ldirs64 = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8]])[:lcols.shape[0]]
    halves = np.zeros(ldirs64.shape, dtype=np.float32)
    fwd = np.array([0.3, -0.2, -0.93])
    half_vectors(ldirs64, fwd[0], fwd[1], fwd[2], halves)
    v = (-fwd).astype(np.float32)
    f32 = np.float32
    args = (1, v[0], v[1], v[2], f32(0.1), f32(0.6), f32(0.4), f32(20.0), integer_exponent(20.0),
            ldirs64.astype(np.float32), halves, lcols)
    rng = np.random.default_rng(3)
    class_alpha = np.sort(rng.random(40, dtype=np.float32))
    class_alpha[-1] = 1.0
    class_rgb = rng.random((40, 3), dtype=np.float32)
    shade = np.zeros((1 + res * res, 8), dtype=np.float32)
    corr = np.empty(4096, dtype=np.float32)
    classes = np.empty((40, 4), dtype=np.float32)
    sk.view_tables(rows, normals, *args, shade, 1.3, corr, class_alpha, class_rgb, classes)
    full = np.zeros_like(shade)
    sk.shade_table(res, *args, full)
    full_corr = np.empty_like(corr)
    sk.correction_table(4096, 1.3, full_corr)
    full_classes = np.empty_like(classes)
    sk.class_table(class_alpha, class_rgb, full_corr, full_classes)
    assert np.array_equal(shade[rows].view(np.uint32), full[rows].view(np.uint32))
    assert np.array_equal(classes.view(np.uint32), full_classes.view(np.uint32))
