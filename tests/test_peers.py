"""The peer renderers (VTK's fixed-point raycaster, VolPack's shear-warp) render vrbench's scene.

Each peer is compared with an oracle of the optical model on a smooth scene from an axis view at
64x64. The oracle is the ``reference`` renderer when it is installed, otherwise the float64
numpy ray-march below (fine steps, exact transfer functions, vrbench's gradients and Phong).

Stated tolerances (RMSE over all RGBA channels, max |alpha difference|), and why:

- VolPack, translucent: RMSE 0.015, alpha 0.06 -- 8-bit data, 8-bit classified opacity and an
  8-bit image; slice sampling one voxel apart, bilinear within slices.
- VolPack, shaded opaque-ish: RMSE 0.035, alpha 0.45 -- pre-classification: opacity is
  interpolated between voxels instead of classifying the interpolated value, which spreads the
  steep opacity ramp of the silhouette over a voxel (about 1.3 pixels here); inside, 13-bit
  quantised normals.
- VTK, translucent: RMSE 0.035, alpha 0.2 -- 15-bit fixed-point classification tables and VTK's
  own sample placement (about 5 % more opacity in total than the oracle on this scene).
- VTK, shaded: RMSE 0.04, alpha 0.5 -- as above plus VTK's encoded gradients (direction table,
  8-bit magnitude) and its shading tables; the silhouette of a steep ramp differs most.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from vrbench.camera import Camera, world_to_index_transform
from vrbench.classification import evaluate_transfer_function, shading_arrays
from vrbench.datasets.procedural import sphere_shell
from vrbench.scenario import scenario_from_dict
from vrbench.volume import Volume

pytestmark = pytest.mark.peers

SIZE = 64


def _renderer(name):
    if name == "volpack":
        from vrbench_renderers.volpack import VolPackRenderer as cls
    else:
        from vrbench_renderers.vtk_fixedpoint import VTKFixedPointRenderer as cls
    reason = cls.unavailable_reason()
    if reason:
        pytest.skip(reason)
    return cls()


PEERS = ["volpack", "vtk-fixedpoint"]
TOLERANCE = {  # (rmse, max alpha difference), see the module docstring
    ("volpack", False): (0.015, 0.06),
    ("volpack", True): (0.035, 0.45),
    ("vtk-fixedpoint", False): (0.035, 0.2),
    ("vtk-fixedpoint", True): (0.04, 0.5),
}


def _scenario(shaded: bool, *, opacity=None, dataset="sphere_shell"):
    d = {"name": "test/peers", "data": {"dataset": dataset}}
    if shaded:
        d["classification"] = {
            "opacity": opacity or [[0.0, 0.0], [0.6, 0.0], [0.8, 0.6], [1.0, 0.9]],
            "color": [[0.0, 1.0, 0.5, 0.2], [1.0, 0.3, 0.6, 1.0]]}
        d["shading"] = {"model": "phong"}
    else:
        d["classification"] = {"opacity": opacity or [[0.0, 0.0], [0.5, 0.0], [1.0, 0.08]]}
    return scenario_from_dict(d)


def march(volume, scenario, camera, width, height, step_voxels=0.25):
    """Float64 numpy ray-march of vrbench's optical model (the oracle without ``reference``)."""
    from scipy.ndimage import map_coordinates

    o, d = camera.pixel_rays(width, height)
    o, d = o.reshape(-1, 3), d.reshape(-1, 3)
    scale, offset = world_to_index_transform(volume.shape, volume.spacing)
    ds = step_voxels * volume.voxel
    t0 = camera.eye_distance - camera.radius
    data = volume.data.astype(np.float64)
    tf = scenario.classification
    sh = shading_arrays(scenario, camera)
    if scenario.shaded:
        sx, sy, sz = volume.spacing
        grads = np.gradient(data, sz, sy, sx)[::-1]  # gx, gy, gz
    upper = np.array(volume.dims, dtype=np.float64) - 1
    colour = np.zeros((o.shape[0], 3))
    alpha = np.zeros(o.shape[0])
    for s in range(int(np.ceil(2 * camera.radius / ds)) + 1):
        idx = (o + d * (t0 + s * ds)) * scale + offset
        inside = np.all((idx >= -1e-9) & (idx <= upper + 1e-9), axis=1)
        if not inside.any():
            continue
        coords = idx[inside][:, ::-1].T  # z, y, x
        f = map_coordinates(data, coords, order=1)
        rgba = evaluate_transfer_function(tf, f)
        a = 1.0 - (1.0 - rgba[:, 3]) ** (ds / tf.unit_distance)
        c = rgba[:, :3]
        if scenario.shaded:
            g = np.stack([map_coordinates(x, coords, order=1) for x in grads], axis=1)
            gn = np.linalg.norm(g, axis=1)
            v = -d[inside]
            n = g / np.maximum(gn, 1e-300)[:, None]
            n[np.sum(n * v, axis=1) < 0] *= -1
            out = c * sh.ka * sh.ambient
            for light, il in zip(sh.light_dirs, sh.light_colors, strict=True):
                h = light + v
                h /= np.linalg.norm(h, axis=1)[:, None]
                ndl = np.maximum(n @ light, 0.0)
                ndh = np.maximum(np.sum(n * h, axis=1), 0.0)
                out = out + (c * sh.kd * ndl[:, None] + sh.ks * (ndh ** sh.ns)[:, None]) * il
            zero = gn < 1e-12 * max(float(gn.max()), 1e-30)
            out[zero] = c[zero] * sh.ka * sh.ambient
            c = out
        ai = alpha[inside]
        colour[inside] += ((1.0 - ai) * a)[:, None] * c
        alpha[inside] = ai + (1.0 - ai) * a
    return np.concatenate([colour, alpha[:, None]], axis=1).reshape(height, width, 4)


def oracle(volume, scenario, camera, width, height):
    """The ``reference`` renderer's image when it is installed, else :func:`march`."""
    try:
        from vrbench_renderers.reference import ReferenceRenderer
    except ImportError:
        return march(volume, scenario, camera, width, height)
    ref = ReferenceRenderer()
    prepared = ref.prepare(volume, scenario, ref.make_params())
    return np.asarray(ref.render(prepared, camera, width, height).image, dtype=np.float64)


@pytest.fixture(scope="module")
def shell():
    return sphere_shell(resolution=48)


@pytest.fixture(scope="module")
def blob():
    """An asymmetric volume: a Gaussian blob in the +x +y corner (z centred)."""
    t = np.linspace(-1.0, 1.0, 32)
    z, y, x = np.meshgrid(t, t, t, indexing="ij")
    data = np.exp(-((x - 0.5) ** 2 + (y - 0.45) ** 2 + z ** 2) / 0.04)
    return Volume(name="blob", data=data, value_range=(0.0, 1.0))


def _axis_camera(volume, direction=(0.0, 0.0, 1.0), magnification=1.0):
    return Camera.looking_at_volume(direction, volume.shape, volume.spacing,
                                    magnification=magnification)


@pytest.mark.parametrize("peer", PEERS)
@pytest.mark.parametrize("shaded", [False, True], ids=["translucent", "shaded"])
def test_peer_matches_oracle(peer, shaded, shell):
    r = _renderer(peer)
    scen = _scenario(shaded)
    cam = _axis_camera(shell)
    img = r.render(r.prepare(shell, scen, r.make_params()), cam, SIZE, SIZE).image
    assert img.shape == (SIZE, SIZE, 4) and img.dtype == np.float32
    ref = oracle(shell, scen, cam, SIZE, SIZE)
    rmse = float(np.sqrt(np.mean((img - ref) ** 2)))
    max_alpha = float(np.abs(img[..., 3] - ref[..., 3]).max())
    tol_rmse, tol_alpha = TOLERANCE[(peer, shaded)]
    assert rmse < tol_rmse, f"{peer}: RMSE {rmse:.4f} >= {tol_rmse}"
    assert max_alpha < tol_alpha, f"{peer}: max alpha difference {max_alpha:.3f} >= {tol_alpha}"
    # premultiplied: no colour channel exceeds alpha by more than one 8-bit step when the
    # colours are <= 1 (the unshaded white scene)
    if not shaded:
        assert float((img[..., :3].max(axis=-1) - img[..., 3]).max()) <= 1.5 / 255


def _quadrant(alpha):
    h, w = alpha.shape
    yy, xx = np.mgrid[:h, :w]
    cy, cx = (alpha * yy).sum() / alpha.sum(), (alpha * xx).sum() / alpha.sum()
    return ("top" if cy < h / 2 else "bottom", "left" if cx < w / 2 else "right"), (cy, cx)


@pytest.mark.parametrize("peer", PEERS)
def test_orientation_matches_oracle(peer, blob):
    r = _renderer(peer)
    scen = _scenario(False, opacity=[[0.0, 0.0], [0.3, 0.0], [1.0, 0.5]])
    prepared = r.prepare(blob, scen, r.make_params())
    for direction in [(0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, -1.0, 0.0)]:
        cam = _axis_camera(blob, direction)
        img = r.render(prepared, cam, 48, 48).image
        ref = oracle(blob, scen, cam, 48, 48)
        (q_img, c_img), (q_ref, c_ref) = _quadrant(img[..., 3]), _quadrant(ref[..., 3])
        assert q_img == q_ref, f"{peer} view {direction}: blob in {q_img}, oracle {q_ref}"
        assert np.hypot(*np.subtract(c_img, c_ref)) < 0.5, (direction, c_img, c_ref)
    # from +z with up falling back to +y, +x is right and +y up: the blob is top right
    q, _ = _quadrant(r.render(prepared, _axis_camera(blob), 48, 48).image[..., 3])
    assert q == ("top", "right")


def _gyration_radius(alpha):
    """RMS distance of the alpha mass from the image centre (pixels): scales with the image."""
    h, w = alpha.shape
    yy, xx = np.mgrid[:h, :w]
    r2 = (yy + 0.5 - h / 2) ** 2 + (xx + 0.5 - w / 2) ** 2
    return float(np.sqrt((alpha * r2).sum() / alpha.sum()))


@pytest.mark.parametrize("peer", PEERS)
def test_magnification_two_doubles_apparent_size(peer, shell):
    """Magnification 2 halves the field of view: the object looks twice as large."""
    r = _renderer(peer)
    prepared = r.prepare(shell, _scenario(False), r.make_params())
    r1 = _gyration_radius(r.render(prepared, _axis_camera(shell), SIZE, SIZE).image[..., 3])
    r2 = _gyration_radius(r.render(prepared, _axis_camera(shell, magnification=2.0),
                                   SIZE, SIZE).image[..., 3])
    assert abs(r2 / r1 - 2.0) < 0.06, (r1, r2)


@pytest.mark.parametrize("peer", PEERS)
def test_empty_transfer_function_gives_empty_image(peer, shell):
    r = _renderer(peer)
    scen = _scenario(False, opacity=[[0.0, 0.0], [1.0, 0.0]])
    img = r.render(r.prepare(shell, scen, r.make_params()), _axis_camera(shell), 32, 32).image
    assert float(np.abs(img).max()) == 0.0


@pytest.mark.parametrize("peer", PEERS)
def test_prepare_once_render_many_views(peer, blob):
    r = _renderer(peer)
    scen = _scenario(True, opacity=[[0.0, 0.0], [0.4, 0.0], [0.7, 0.8]])
    prepared = r.prepare(blob, scen, r.make_params())
    views = [(0.0, 0.0, 1.0), (0.3, -0.5, 0.8), (0.0, 0.0, 1.0), (-1.0, 0.2, 0.1)]
    images = [r.render(prepared, _axis_camera(blob, v), 40, 40).image for v in views]
    assert np.array_equal(images[0], images[2]), "the same view must give the same image"
    assert not np.allclose(images[0], images[1], atol=0.05)
    for v, img in zip(views, images, strict=True):
        assert np.isfinite(img).all() and float(img[..., 3].max()) > 0.5, v


def test_volpack_normal_index_port_matches_c():
    from vrbench_renderers.volpack import VolPackRenderer, normal_index

    if VolPackRenderer.unavailable_reason():
        pytest.skip(VolPackRenderer.unavailable_reason())
    from vrbench_renderers._volpack_ctypes import library

    rng = np.random.default_rng(7)
    v = rng.normal(size=(500, 3))
    v[:20] = np.eye(3)[rng.integers(0, 3, 20)] * rng.choice([-1, 1], (20, 1))
    ours = normal_index(v[:, 0], v[:, 1], v[:, 2])
    theirs = [library().vpNormalIndex(*map(float, row)) for row in v]
    assert ours.tolist() == theirs


def test_volpack_rejects_perspective(shell):
    r = _renderer("volpack")
    scen = scenario_from_dict({"name": "p", "data": {"dataset": "sphere_shell"},
                               "classification": {"opacity": [[0, 0], [1, 0.5]]},
                               "camera": {"projection": "perspective"}})
    with pytest.raises(ValueError, match="parallel"):
        r.prepare(shell, scen, r.make_params())


def test_peer_modules_import_no_library():
    code = ("import sys, vrbench_renderers.vtk_fixedpoint as a, vrbench_renderers.volpack as b;"
            "a.VTKFixedPointRenderer.unavailable_reason(); b.VolPackRenderer.unavailable_reason();"
            "bad = [m for m in sys.modules if m.startswith(('vtk', 'numba'))];"
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)
