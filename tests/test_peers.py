"""The peer renderers (VTK's fixed-point raycaster, VolPack's shear-warp) render vrbench's scene.

Each peer is compared with the ``reference`` renderer (float64, supersampled; the float64 numpy
ray-march below stands in when it is not installed) on scenes whose front and back look
different, so a peer compositing in the wrong depth order or mirroring the image fails:

- a procedural, asymmetric, non-cubic scene (48 x 40 x 30): two tilted sheets of different
  values (colours) at different depths and an off-centre blob, translucent and Phong-shaded,
  from +z, -z, +x and an oblique view at 48x48;
- the tooth (103 x 94 x 161 micro-CT, when the real datasets are installed), translucent and
  shaded, from +z, -z and an oblique view.

Stated bounds (RMSE over all RGBA channels, per view), and why:

- VolPack: 8-bit data, 8-bit classified opacity and an 8-bit image; pre-classification spreads
  steep opacity ramps over a voxel (the sheets are two voxels thick); slices one voxel apart,
  bilinear within slices; 13-bit quantised normals.
- VTK: 15-bit fixed-point classification tables, its own gradients (direction table, 8-bit
  magnitude) and an image magnified by about 1.7 pixels over its height against vrbench's
  camera (see the plugin's docstring), which shifts thin features.
- Both: their mean error over the views of a scene must stay within twice the other peer's
  (the issue's "VolPack within 2x of VTK").

The sphere shell is still used where symmetry is the point (magnification, empty TF).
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


def layered_volume(dims=(48, 40, 30)) -> Volume:
    """Asymmetric and non-cubic: two tilted sheets of different values at different depths (0.9
    near +z, 0.55 near -z) and an off-centre blob (0.75), values in [0, 1]."""
    nx, ny, nz = dims
    half = 0.5 * (max(dims) - 1)
    z, y, x = np.meshgrid(*[(np.arange(n) - (n - 1) / 2) / half for n in (nz, ny, nx)],
                          indexing="ij")
    f = 0.9 * np.exp(-((z - 0.35 - 0.2 * x) ** 2) / 0.006) * (x ** 2 + y ** 2 < 0.7)
    f += 0.55 * np.exp(-((z + 0.35 + 0.15 * y) ** 2) / 0.006) * ((x + 0.2) ** 2 + y ** 2 < 0.5)
    f += 0.75 * np.exp(-((x - 0.45) ** 2 + (y + 0.3) ** 2 + z ** 2) / 0.03)
    return Volume(name="layered", data=np.clip(f, 0.0, 1.0).astype(np.float32),
                  value_range=(0.0, 1.0))


def _layered_scenario(shaded: bool):
    d = {"name": "test/peers-layered", "data": {"dataset": "sphere_shell"},
         "classification": {
             "domain": [0.0, 1.0],
             "opacity": ([[0.0, 0.0], [0.3, 0.0], [0.5, 0.8], [1.0, 0.9]] if shaded else
                         [[0.0, 0.0], [0.2, 0.0], [0.5, 0.5], [1.0, 0.8]]),
             "color": [[0.0, 1.0, 0.8, 0.2], [0.55, 0.2, 0.9, 0.3], [0.95, 1.0, 0.2, 0.3]]}}
    if shaded:
        d["shading"] = {"model": "phong"}
    return scenario_from_dict(d)


LAYERED_VIEWS = {"+z": (0.0, 0.0, 1.0), "-z": (0.0, 0.0, -1.0), "+x": (1.0, 0.0, 0.0),
                 "oblique": (0.48, -0.64, 0.6)}
LAYERED_SIZE = 48
LAYERED_RMSE = {  # largest RMSE of a view, see the module docstring
    ("volpack", False): 0.034, ("volpack", True): 0.036,
    ("vtk-fixedpoint", False): 0.05, ("vtk-fixedpoint", True): 0.055,
}


def _rmse(a, b) -> float:
    return float(np.sqrt(np.mean((np.asarray(a, np.float64) - np.asarray(b, np.float64)) ** 2)))


@pytest.fixture(scope="module")
def layered():
    return layered_volume()


@pytest.fixture(scope="module")
def layered_errors(layered):
    """RMSE against the reference per (peer, shaded) and view, plus the images."""
    errors, images = {}, {}
    for shaded in (False, True):
        scen = _layered_scenario(shaded)
        cams = {v: _axis_camera(layered, d) for v, d in LAYERED_VIEWS.items()}
        refs = {v: oracle(layered, scen, c, LAYERED_SIZE, LAYERED_SIZE) for v, c in cams.items()}
        for peer in PEERS:
            r = _renderer(peer)
            prepared = r.prepare(layered, scen, r.make_params())
            for v, c in cams.items():
                img = r.render(prepared, c, LAYERED_SIZE, LAYERED_SIZE).image
                images[peer, shaded, v] = img
                errors[peer, shaded, v] = _rmse(img, refs[v])
        images["reference", shaded] = refs
    return errors, images


def test_layered_scene_looks_different_from_behind(layered):
    """The scene is a real front/back test: from -z it is not the +z image mirrored."""
    scen = _layered_scenario(False)
    a = oracle(layered, scen, _axis_camera(layered, (0, 0, 1)), LAYERED_SIZE, LAYERED_SIZE)
    b = oracle(layered, scen, _axis_camera(layered, (0, 0, -1)), LAYERED_SIZE, LAYERED_SIZE)
    assert _rmse(a, b[:, ::-1]) > 0.03  # the same silhouette, another colour in front


@pytest.mark.parametrize("peer", PEERS)
@pytest.mark.parametrize("shaded", [False, True], ids=["translucent", "shaded"])
def test_peer_matches_reference_on_asymmetric_scene(peer, shaded, layered_errors):
    errors, images = layered_errors
    bound = LAYERED_RMSE[peer, shaded]
    for v in LAYERED_VIEWS:
        img = images[peer, shaded, v]
        assert img.shape == (LAYERED_SIZE, LAYERED_SIZE, 4) and img.dtype == np.float32
        assert errors[peer, shaded, v] < bound, (
            f"{peer} view {v}: RMSE {errors[peer, shaded, v]:.4f} >= {bound}")
        if not shaded:  # premultiplied: colours <= 1 never exceed alpha (one 8-bit step)
            assert float((img[..., :3].max(axis=-1) - img[..., 3]).max()) <= 1.5 / 255


@pytest.mark.parametrize("shaded", [False, True], ids=["translucent", "shaded"])
def test_peers_within_twice_each_others_error(shaded, layered_errors):
    errors, _ = layered_errors
    mean = {p: float(np.mean([errors[p, shaded, v] for v in LAYERED_VIEWS])) for p in PEERS}
    assert mean["volpack"] <= 2.0 * mean["vtk-fixedpoint"], mean
    assert mean["vtk-fixedpoint"] <= 2.0 * mean["volpack"], mean


TOOTH_TF = {
    False: {"domain": [0, 255], "opacity": [[0, 0], [110, 0], [160, 0.12], [230, 0.6]],
            "color": [[160, 0.9, 0.75, 0.5], [230, 0.4, 0.6, 1.0]]},
    True: {"domain": [0, 255], "opacity": [[0, 0], [120, 0], [150, 0.95], [255, 1]],
           "color": [[190, 1.0, 0.9, 0.8], [230, 0.5, 0.7, 1.0]]},
}
TOOTH_RMSE = {("volpack", False): 0.025, ("volpack", True): 0.028,
              ("vtk-fixedpoint", False): 0.05, ("vtk-fixedpoint", True): 0.045}


@pytest.mark.parametrize("shaded", [False, True], ids=["translucent", "shaded"])
def test_peers_on_the_tooth(shaded, shared_data):
    """A real, non-cubic volume whose crown and root differ: each view shows its own side."""
    from vrbench.datasets import load_volume

    d = {"name": "test/peers-tooth", "data": {"dataset": "tooth"},
         "classification": TOOTH_TF[shaded]}
    if shaded:
        d["shading"] = {"model": "phong"}
    scen = scenario_from_dict(d)
    volume = load_volume(scen.data)
    assert len(set(volume.shape)) == 3
    size = 48
    views = [(0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (0.48, -0.64, 0.6)]
    cams = [_axis_camera(volume, v) for v in views]
    refs = [oracle(volume, scen, c, size, size) for c in cams]
    mean = {}
    for peer in PEERS:
        r = _renderer(peer)
        prepared = r.prepare(volume, scen, r.make_params())
        errs = [_rmse(r.render(prepared, c, size, size).image, ref)
                for c, ref in zip(cams, refs, strict=True)]
        bound = TOOTH_RMSE[peer, shaded]
        assert max(errs) < bound, f"{peer}: RMSE per view {np.round(errs, 4)} (bound {bound})"
        mean[peer] = float(np.mean(errs))
    assert mean["volpack"] <= 2.0 * mean["vtk-fixedpoint"], mean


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
