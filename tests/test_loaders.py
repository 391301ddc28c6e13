"""Loaders: raw / raw.gz / NRRD layout, byte order, checksums and error messages."""

from __future__ import annotations

import gzip
import hashlib

import numpy as np
import pytest

from vrbench.datasets import (
    ChecksumMismatchError,
    DatasetFileError,
    load_file,
    load_nrrd,
    load_raw,
    parse_scivis_name,
)
from vrbench.datasets.checksum import cached_sha512, sha512_file


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VRBENCH_CACHE", str(tmp_path / "cache"))


def _ramp_zyx(shape, dtype):
    rng = np.random.default_rng(1)
    info = np.iinfo(dtype) if np.dtype(dtype).kind in "ui" else None
    hi = info.max if info else 1.0
    return (rng.random(shape) * hi).astype(dtype)


@pytest.mark.parametrize("name, expected", [
    ("fuel_64x64x64_uint8.raw", ("fuel", (64, 64, 64), "uint8")),
    ("hydrogen_atom_128x128x128_uint8.raw.gz", ("hydrogen_atom", (128, 128, 128), "uint8")),
    ("/some/dir/silicium_98x34x34_uint8.raw", ("silicium", (98, 34, 34), "uint8")),
    ("chameleon_1024x1024x1080_uint16.raw", ("chameleon", (1024, 1024, 1080), "uint16")),
    ("x_2x3x4_float32", ("x", (2, 3, 4), "float32")),
    ("bonsai.raw", None),
    ("fuel_64x64_uint8.raw", None),
    ("fuel_64x64x64_complex64.raw", None),
])
def test_parse_scivis_name(name, expected):
    assert parse_scivis_name(name) == expected


def test_raw_layout_from_name_is_zyx(tmp_path):
    data = _ramp_zyx((4, 3, 5), np.uint8)  # nz=4, ny=3, nx=5
    path = tmp_path / "thing_5x3x4_uint8.raw"
    path.write_bytes(data.tobytes())
    vol = load_raw(path)
    assert vol.shape == (4, 3, 5) and vol.dims == (5, 3, 4)
    assert vol.data.dtype == np.float32
    np.testing.assert_array_equal(vol.data, data.astype(np.float32))
    assert vol.name == "thing"
    assert vol.value_range == (0.0, 255.0)
    assert vol.source_dtype == "uint8"
    assert vol.metadata["sha512"] == hashlib.sha512(data.tobytes()).hexdigest()
    assert vol.metadata["verified"] is False


def test_gz_equals_raw_and_checksum_is_of_decompressed_bytes(tmp_path):
    data = _ramp_zyx((6, 5, 4), np.uint16)
    raw = tmp_path / "a_4x5x6_uint16.raw"
    raw.write_bytes(data.tobytes())
    gz = tmp_path / "b_4x5x6_uint16.raw.gz"
    gz.write_bytes(gzip.compress(data.tobytes()))
    digest = hashlib.sha512(data.tobytes()).hexdigest()
    assert sha512_file(gz) == sha512_file(raw) == digest
    vol = load_raw(gz, sha512=digest.upper())
    np.testing.assert_array_equal(vol.data, data.astype(np.float32))
    assert vol.metadata["verified"] is True
    assert vol.value_range == (0.0, 65535.0)
    assert cached_sha512(gz) == digest  # the verified digest went into the cache


def test_wrong_size_says_expected_actual_and_causes(tmp_path):
    path = tmp_path / "small_4x4x4_uint16.raw"
    path.write_bytes(bytes(100))
    with pytest.raises(DatasetFileError) as err:
        load_raw(path)
    msg = str(err.value)
    assert str(path) in msg and "expected 128 bytes" in msg and "has 100" in msg
    assert "dims or dtype" in msg and "header" in msg


def test_extra_leading_bytes_suggest_a_header(tmp_path):
    path = tmp_path / "vol.raw"
    path.write_bytes(b"X: 4 Y: 4 Z: 4\n.\n" + bytes(64))
    with pytest.raises(DatasetFileError, match="look like a header"):
        load_raw(path, dims=(4, 4, 4), dtype="uint8")


def test_truncated_gz_is_reported(tmp_path):
    path = tmp_path / "t_8x8x8_uint8.raw.gz"
    path.write_bytes(gzip.compress(bytes(512))[:-12])
    with pytest.raises(DatasetFileError, match=str(path)):
        load_raw(path)


def test_wrong_checksum_names_expected_and_actual(tmp_path):
    data = _ramp_zyx((2, 2, 2), np.uint8)
    path = tmp_path / "c_2x2x2_uint8.raw"
    path.write_bytes(data.tobytes())
    wrong = "ab" * 64
    with pytest.raises(ChecksumMismatchError) as err:
        load_raw(path, sha512=wrong)
    msg = str(err.value)
    assert wrong in msg and hashlib.sha512(data.tobytes()).hexdigest() in msg
    assert "fetch" in msg


def test_big_endian_uint16(tmp_path):
    data = np.array([1, 256, 513, 65535, 4660, 0, 7, 9], dtype=np.uint16).reshape(2, 2, 2)
    path = tmp_path / "be_2x2x2_uint16.raw"
    path.write_bytes(data.astype(">u2").tobytes())
    big = load_raw(path, endianness="big")
    np.testing.assert_array_equal(big.data, data.astype(np.float32))
    little = load_raw(path, endianness="little")
    np.testing.assert_array_equal(little.data, data.byteswap().astype(np.float32))
    assert big.value_range == (0.0, 65535.0)


def test_dims_and_dtype_required_without_scivis_name(tmp_path):
    path = tmp_path / "plain.raw"
    path.write_bytes(bytes(8))
    with pytest.raises(DatasetFileError, match="give dims and dtype"):
        load_raw(path)
    assert load_raw(path, dims=(2, 2, 2), dtype="uint8").shape == (2, 2, 2)


def test_float_raw_range_is_data_min_max(tmp_path):
    data = np.linspace(-3.5, 2.25, 27, dtype=np.float32).reshape(3, 3, 3)
    path = tmp_path / "f_3x3x3_float32.raw"
    path.write_bytes(data.tobytes())
    vol = load_raw(path)
    assert vol.value_range == (-3.5, 2.25)
    np.testing.assert_array_equal(vol.data, data)


def test_nan_in_float_raw_is_rejected_with_count_and_file(tmp_path):
    data = np.ones((3, 3, 3), dtype=np.float32)
    data[0, 0, 0] = np.nan
    data[1, 2, 0] = np.nan
    data[2, 2, 2] = np.inf
    path = tmp_path / "n_3x3x3_float32.raw"
    path.write_bytes(data.tobytes())
    with pytest.raises(DatasetFileError) as err:
        load_raw(path)
    msg = str(err.value)
    assert str(path) in msg and "3 of 27" in msg and "2 NaN" in msg and "1 infinite" in msg


def test_nrrd_written_with_pynrrd_spacings(tmp_path):
    nrrd = pytest.importorskip("nrrd")
    data = _ramp_zyx((2, 3, 4), np.int16)  # nz=2, ny=3, nx=4
    path = tmp_path / "vol.nrrd"
    nrrd.write(str(path), data, {"spacings": [0.5, 1.0, 2.0]}, index_order="C")
    vol = load_nrrd(path)
    assert vol.shape == (2, 3, 4) and vol.dims == (4, 3, 2)
    np.testing.assert_array_equal(vol.data, data.astype(np.float32))
    assert vol.spacing == (0.5, 1.0, 2.0)
    assert vol.value_range == (-32768.0, 32767.0)
    assert vol.source_dtype == "int16"


def test_nrrd_space_directions_and_fortran_writer(tmp_path):
    nrrd = pytest.importorskip("nrrd")
    data_zyx = _ramp_zyx((3, 4, 5), np.uint8)
    path = tmp_path / "dir.nrrd"
    header = {"space": "left-posterior-superior",
              "space directions": np.diag([0.25, 0.75, 1.5]),
              "space origin": np.zeros(3)}
    nrrd.write(str(path), data_zyx.transpose(2, 1, 0), header)  # Fortran order: data[x, y, z]
    vol = load_file(path)
    np.testing.assert_array_equal(vol.data, data_zyx.astype(np.float32))
    assert vol.spacing == pytest.approx((0.25, 0.75, 1.5))
    assert load_file(path, spacing=(1, 2, 3)).spacing == (1.0, 2.0, 3.0)


def test_nrrd_rejects_layout_fields_and_4d(tmp_path):
    nrrd = pytest.importorskip("nrrd")
    path = tmp_path / "v.nrrd"
    nrrd.write(str(path), np.zeros((2, 2, 2, 2), np.uint8), index_order="C")
    with pytest.raises(DatasetFileError, match="3-D scalar"):
        load_nrrd(path)
    with pytest.raises(DatasetFileError, match="NRRD header"):
        load_file(path, dims=(2, 2, 2))


def test_missing_file_is_named(tmp_path):
    with pytest.raises(DatasetFileError, match="no such file"):
        load_file(tmp_path / "nope_2x2x2_uint8.raw")
