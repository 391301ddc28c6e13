"""Tests of vrbench.imageio: EXR round trips with provenance, PNG previews, clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from vrbench.imageio import ImageIOError, read_exr, write_exr, write_png


def _image(h=5, w=7, seed=0):
    rng = np.random.default_rng(seed)
    rgba = rng.uniform(size=(h, w, 4)).astype(np.float32)
    rgba[..., :3] *= rgba[..., 3:]  # premultiplied
    rgba[0, 0] = [1e-30, 3.0, 0.0, 1.0]  # tiny, above-one and zero values survive
    return rgba


def test_exr_round_trip_is_bit_exact_with_metadata(tmp_path):
    rgba = _image()
    view = np.arange(16, dtype=np.float64).reshape(4, 4) / 7.0
    meta = {"scenario": "paper2000/fuel", "renderer": "raycast", "view": 3,
            "magnification": 1.5, "timings": {"render_s": 0.25, "prepare_s": 1.0},
            "looks_like_number": "12", "view_matrix": view.ravel().tolist()}
    path = write_exr(tmp_path / "a.exr", rgba, meta)
    back, meta_back = read_exr(path)
    assert back.dtype == np.float32 and back.shape == rgba.shape
    assert np.array_equal(back.view(np.uint32), rgba.view(np.uint32))  # bit-exact
    assert meta_back == meta
    assert meta_back["looks_like_number"] == "12"  # a string stays a string


def test_exr_header_has_channels_and_world_to_camera(tmp_path):
    import OpenImageIO as oiio

    from vrbench.camera import Camera

    cam = Camera.looking_at_volume((1.0, 2.0, 3.0), (8, 8, 8), (1.0, 1.0, 1.0))
    path = write_exr(tmp_path / "b.exr", _image(), {"view_matrix": cam.view_matrix()})
    spec = oiio.ImageInput.open(str(path)).spec()
    assert tuple(spec.channelnames) == ("R", "G", "B", "A") and spec.format == oiio.FLOAT
    m = np.array(spec.getattribute("worldToCamera"), dtype=np.float64).reshape(4, 4)
    # OpenEXR: row vectors, +z = viewing direction. The eye maps to the origin and the
    # volume centre (the world origin) lies straight ahead, at +z = the eye distance.
    eye = np.append(cam.eye, 1.0)
    np.testing.assert_allclose(eye @ m, [0, 0, 0, 1], atol=1e-5)
    centre = np.array([0.0, 0.0, 0.0, 1.0]) @ m
    np.testing.assert_allclose(centre[:2], [0, 0], atol=1e-5)
    assert centre[2] == pytest.approx(np.linalg.norm(cam.eye), rel=1e-5)


def test_png_preview_has_the_right_size_and_colours(tmp_path):
    import OpenImageIO as oiio

    rgba = np.zeros((6, 9, 4), dtype=np.float32)
    rgba[:3] = [1.0, 0.0, 0.0, 1.0]  # top half opaque red, bottom half transparent
    path = write_png(tmp_path / "p.png", rgba, background=(0.0, 0.0, 1.0))
    inp = oiio.ImageInput.open(str(path))
    spec = inp.spec()
    px = inp.read_image(oiio.UINT8)
    inp.close()
    assert (spec.width, spec.height, spec.nchannels) == (9, 6, 3)
    assert spec.format == oiio.UINT8
    assert px[0, 0].tolist() == [255, 0, 0]  # row 0 is the top
    assert px[-1, -1].tolist() == [0, 0, 255]  # background shows through


def test_unwritable_path_and_unknown_extension_name_the_path(tmp_path):
    missing = tmp_path / "no" / "such" / "dir" / "x.exr"
    with pytest.raises(ImageIOError, match="x.exr"):
        write_exr(missing, _image(), {})
    with pytest.raises(ImageIOError, match=r"x\.unknownext"):
        write_exr(tmp_path / "x.unknownext", _image(), {})
    with pytest.raises(ImageIOError, match="nothere.exr"):
        read_exr(tmp_path / "nothere.exr")


def test_bad_shape_and_unserialisable_metadata_are_rejected(tmp_path):
    with pytest.raises(ValueError, match="shape"):
        write_exr(tmp_path / "c.exr", np.zeros((4, 4, 3)), {})
    with pytest.raises(ValueError, match="JSON"):
        write_exr(tmp_path / "d.exr", _image(), {"bad": object()})
