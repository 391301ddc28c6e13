"""Procedural generators: exact Marschner-Lobb, checkerboard, ramp and the blobs scene."""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from vrbench.datasets import procedural as p


def _unit(n):
    t = np.linspace(-1.0, 1.0, n)
    z, y, x = np.meshgrid(t, t, t, indexing="ij")
    return x, y, z


def test_marschner_lobb_matches_the_regenerated_uint8_file(shared_data: Path):
    path = shared_data / "marschner_lobb_41x41x41_uint8.raw.gz"
    if not path.is_file():
        pytest.skip(f"{path} absent")
    file_bytes = np.frombuffer(gzip.decompress(path.read_bytes()), np.uint8).reshape(41, 41, 41)
    rho = p.marschner_lobb_field(*_unit(41), 6.0, 0.25)  # float64
    np.testing.assert_array_equal(np.floor(255.0 * rho).astype(np.uint8), file_bytes)
    vol = p.marschner_lobb()  # default parameters are the paper's
    assert vol.shape == (41, 41, 41)
    np.testing.assert_allclose(vol.data, rho, atol=1e-7)


def test_marschner_lobb_keeps_signature_and_analytic_field():
    vol = p.marschner_lobb(resolution=21, f_m=4.0, alpha=0.5)
    assert vol.analytic.kind == "marschner_lobb"
    assert vol.analytic.params == {"f_m": 4.0, "alpha": 0.5}
    assert vol.analytic.half_extent == (10.0, 10.0, 10.0)
    assert 0.0 <= vol.data.min() and vol.data.max() <= 1.0
    shell = p.sphere_shell()
    assert shell.shape == (32, 32, 32) and shell.analytic.kind == "sphere_shell"


def test_checkerboard_cells():
    vol = p.checkerboard(resolution=12, period=3, low=0.0, high=1.0)
    d = vol.data
    assert set(np.unique(d)) == {0.0, 1.0}
    assert d[0, 0, 0] == 1.0 and d[2, 2, 2] == 1.0          # one 3-voxel cell
    assert d[0, 0, 3] == 0.0 and d[0, 3, 3] == 1.0 and d[3, 3, 3] == 0.0
    for axis in range(3):  # every cell border flips the value, inside a cell it stays
        diff = np.abs(np.diff(d, axis=axis))
        flips = np.nonzero(diff.any(axis=tuple(a for a in range(3) if a != axis)))[0]
        np.testing.assert_array_equal(flips, [2, 5, 8])
    assert abs(d.mean() - 0.5) < 1e-6
    assert vol.analytic is None


def test_ramp_is_linear_along_the_axis():
    vol = p.ramp(resolution=9)
    d = vol.data.astype(np.float64)
    np.testing.assert_allclose(d[0, 0], np.linspace(0, 1, 9), atol=1e-7)
    assert np.ptp(d, axis=(0, 1)).max() == 0  # constant across y and z
    z = p.ramp(resolution=5, axis="z", low=2.0, high=-2.0).data
    np.testing.assert_allclose(z[:, 0, 0], np.linspace(2, -2, 5), atol=1e-6)
    assert np.ptp(z, axis=(1, 2)).max() == 0


@pytest.mark.parametrize("hull, fill", [("sphere", 0.05), ("sphere", 0.3), ("cube", 0.8),
                                        ("sphere", 1.0)])
def test_blobs_fill_fraction_near_target(hull, fill):
    n, radius = 40, 0.85
    vol = p.blobs(resolution=n, seed=3, hull=hull, hull_radius=radius, fill_fraction=fill,
                  n_blobs=16, blob_radius=0.2)
    x, y, z = _unit(n)
    if hull == "sphere":
        inside = np.sqrt(x * x + y * y + z * z) <= radius
    else:
        inside = np.maximum(np.maximum(abs(x), abs(y)), abs(z)) <= radius
    level = vol.metadata["level"]
    obj = vol.data >= level / 2
    achieved = (obj & inside).sum() / inside.sum()
    assert abs(achieved - fill) < 0.002, achieved
    assert not (obj & ~inside).any()  # nothing outside the hull
    assert vol.metadata["achieved_fill_fraction"] == pytest.approx(achieved)
    assert vol.data.min() >= 0 and vol.data.max() <= level * (1 + 1e-6)


def test_blobs_are_deterministic_per_seed():
    a = p.blobs(resolution=24, seed=7)
    b = p.blobs(resolution=24, seed=7)
    c = p.blobs(resolution=24, seed=8)
    np.testing.assert_array_equal(a.data, b.data)
    assert not np.array_equal(a.data, c.data)


@pytest.mark.parametrize("n_voxels", [1, 5, 20])
def test_blobs_voxels_per_ray_sets_pixel_content(n_voxels):
    # A completely filled cube hull: a ray along x crosses ~ (n-1)*hull_radius object voxels.
    vol = p.blobs(resolution=64, hull="cube", hull_radius=0.95, fill_fraction=1.0,
                  voxels_per_ray=n_voxels)
    row = vol.data[32, 32].astype(np.float64)  # along x through the middle
    alpha = np.clip(row, 0, 1)  # identity opacity TF, one sample per voxel
    accumulated = 1.0 - np.cumprod(1.0 - alpha)
    first_object = int(np.argmax(row > 0))
    reached = int(np.argmax(accumulated >= 0.95 - 1e-6))
    contributing = reached - first_object + 1
    assert abs(contributing - n_voxels) <= 1, (contributing, n_voxels)


def test_params_models_forbid_unknown_and_check_ranges():
    assert p.MarschnerLobbParams().resolution == 41
    with pytest.raises(ValidationError):
        p.BlobsParams(fill=0.2)
    with pytest.raises(ValidationError):
        p.BlobsParams(fill_fraction=1.5)
    with pytest.raises(ValidationError):
        p.CheckerboardParams(period=0)
    for model in (p.MarschnerLobbParams, p.SphereShellParams, p.CheckerboardParams,
                  p.RampParams, p.BlobsParams):
        assert all(f.description for f in model.model_fields.values()), model


def test_generators_accept_their_params_models():
    for gen, model in ((p.marschner_lobb, p.MarschnerLobbParams), (p.ramp, p.RampParams),
                       (p.checkerboard, p.CheckerboardParams),
                       (p.sphere_shell, p.SphereShellParams), (p.blobs, p.BlobsParams)):
        vol = gen(**model(resolution=16).model_dump())
        assert vol.shape == (16, 16, 16)
        assert np.isfinite(vol.data).all()

