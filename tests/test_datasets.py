"""Dataset registry, the built-in catalogue, load_volume and the `vrbench datasets` listing."""

from __future__ import annotations

import gzip
import json
import shutil
import subprocess
import sys
import textwrap
from importlib import metadata as md
from pathlib import Path

import numpy as np
import pytest

from vrbench import cli
from vrbench.datasets import (
    ChecksumMismatchError,
    DatasetCollisionError,
    DatasetParamsError,
    DatasetRegistry,
    DatasetSpec,
    MissingDatasetError,
    UnknownDatasetError,
    default_dataset_registry,
    load_volume,
)
from vrbench.datasets import procedural as proc
from vrbench.datasets.catalog import builtin_specs
from vrbench.scenario import DataSpec

PAPER_IDS = {"fuel", "neghip", "skull", "aneurism", "shockwave", "marschner_lobb"}


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VRBENCH_CACHE", str(tmp_path / "cache"))


@pytest.fixture
def registry() -> DatasetRegistry:
    return default_dataset_registry(entry_points=[])


def _tiny(name="tiny", source="dist-a") -> DatasetSpec:
    return DatasetSpec(name=name, kind="procedural", loader=proc.ramp, params=proc.RampParams,
                       source=source, description="a ramp")


# -- registry -----------------------------------------------------------------------------------
def test_collision_names_both_sources():
    reg = DatasetRegistry([_tiny(source="dist-a")])
    with pytest.raises(DatasetCollisionError) as err:
        reg.register(_tiny(source="dist-b"))
    assert "'tiny'" in str(err.value) and "dist-a" in str(err.value) and "dist-b" in str(err.value)
    assert len(reg) == 1 and reg.get("tiny").source == "dist-a"


def test_unknown_id_suggests_and_points_to_listing(registry):
    with pytest.raises(UnknownDatasetError) as err:
        registry.get("aneurysm")
    msg = str(err.value)
    assert "Did you mean 'aneurism'" in msg and "vrbench datasets" in msg
    with pytest.raises(KeyError):  # also a KeyError for dict-like callers
        registry.load("nothing_like_it")


def test_params_validation(registry):
    model = registry.validate_params("blobs", {"fill_fraction": 0.1, "resolution": 16.0})
    assert model.fill_fraction == 0.1 and model.resolution == 16
    with pytest.raises(DatasetParamsError) as err:
        registry.validate_params("marschner_lobb", {"resolutoin": 10})
    assert "resolutoin" in str(err.value) and "resolution (default 41)" in str(err.value)
    with pytest.raises(DatasetParamsError, match="resolution"):
        registry.validate_params("marschner_lobb", {"resolution": 1})
    with pytest.raises(DatasetParamsError, match="takes no params"):
        registry.validate_params("fuel", {"resolution": 10})


def test_procedural_load_uses_validated_params(registry):
    vol = registry.load("marschner_lobb", {"resolution": 17})
    assert vol.name == "marschner_lobb" and vol.shape == (17, 17, 17)
    assert registry.load("checkerboard", {"resolution": 8, "period": 2}).data[0, 0, 2] == 0.0


def test_catalogue_has_the_paper_and_extra_datasets(registry):
    names = set(registry.names())
    assert PAPER_IDS | {"cthead", "engine", "tooth", "hydrogen_atom", "nucleon", "silicium",
                        "marschner_lobb_uint8", "sphere_shell", "checkerboard", "ramp",
                        "blobs"} <= names
    in_paper = {s.name for s in registry.specs() if s.in_paper}
    assert in_paper == PAPER_IDS | {"marschner_lobb_uint8"}
    assert registry.get("aneurism").paper_name == "Blood vessel"
    cthead = registry.get("cthead")
    assert (cthead.dtype, cthead.endianness, cthead.spacing) == ("uint16", "little",
                                                                (1.0, 1.0, 2.0))
    assert cthead.stand_in_for == "Skull"
    for spec in registry.specs():
        if spec.kind == "procedural":
            assert spec.params is not None and spec.params.model_config.get("extra") == "forbid"
        else:
            assert spec.sha512 and len(spec.sha512) == 128


def test_catalogue_matches_the_manifest(shared_data):
    manifest_path = shared_data / "MANIFEST.json"
    if not manifest_path.is_file():
        pytest.skip(f"{manifest_path} absent")
    manifest = json.loads(manifest_path.read_text())
    by_file = {s.file: s for s in builtin_specs() if s.kind == "file"}
    for entry in manifest["datasets"]:
        spec = by_file[entry["file"].removesuffix(".raw.gz")]
        assert spec.sha512 == entry["sha512"], entry["name"]
        assert list(spec.dims) == entry["dims"] and spec.dtype == entry["dtype"]
        assert list(spec.spacing) == [float(v) for v in entry["voxel_spacing"]]
        assert spec.endianness == entry.get("endianness", "little")
    for entry in manifest["not_found"]:
        spec = default_dataset_registry(entry_points=[]).get(entry["name"])
        assert spec.sha512 == entry["open_scivis_sha512"] and spec.url == entry["url"]


FILE_IDS = [s.name for s in builtin_specs() if s.kind == "file"]


@pytest.mark.parametrize("name", FILE_IDS)
def test_real_dataset_loads_verified(name, registry, shared_data):
    spec = registry.get(name)
    path = registry.locate(name, shared_data)
    if path is None:
        pytest.skip(f"{name}: {' / '.join(spec.file_names)} not in {shared_data}")
    vol = registry.load(name, data_dir=shared_data)
    nx, ny, nz = spec.dims
    assert vol.shape == (nz, ny, nx) and vol.spacing == spec.spacing
    assert vol.metadata["verified"] is True and vol.metadata["sha512"] == spec.sha512
    assert vol.source_dtype == spec.dtype
    assert vol.value_range == ((0.0, 255.0) if spec.dtype == "uint8" else (0.0, 65535.0))
    assert 0 <= vol.data.min() < vol.data.max()
    if name == "cthead":  # little-endian: CT numbers stay in 12 bits
        assert vol.data.max() == 3272.0
    assert registry.file_status(name, shared_data) == "verified"


def test_missing_file_says_where_and_how(registry, tmp_path):
    with pytest.raises(MissingDatasetError) as err:
        registry.load("skull", data_dir=tmp_path)
    msg = str(err.value)
    assert "skull_256x256x256_uint8.raw" in msg and str(tmp_path) in msg
    assert "vrbench" in msg and "datasets fetch skull" in msg and "cthead" in msg
    assert registry.file_status("skull", tmp_path) == "missing"


def test_corrupt_copy_fails_checksum_and_data_dir_is_untouched(registry, shared_data, tmp_path):
    src = shared_data / "fuel_64x64x64_uint8.raw.gz"
    if not src.is_file():
        pytest.skip(f"{src} absent")
    raw = bytearray(gzip.decompress(src.read_bytes()))
    raw[1000] ^= 0xFF
    (tmp_path / "fuel_64x64x64_uint8.raw").write_bytes(bytes(raw))
    (tmp_path / "data").mkdir()
    before = sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises(ChecksumMismatchError) as err:
        registry.load("fuel", data_dir=tmp_path)
    msg = str(err.value)
    assert registry.get("fuel").sha512 in msg and "fetch fuel" in msg
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert registry.file_status("fuel", tmp_path) == "mismatch"


def test_raw_is_preferred_over_gz_and_both_work(registry, shared_data, tmp_path):
    src = shared_data / "nucleon_41x41x41_uint8.raw.gz"
    if not src.is_file():
        pytest.skip(f"{src} absent")
    shutil.copy(src, tmp_path)
    gz_vol = registry.load("nucleon", data_dir=tmp_path)
    (tmp_path / "nucleon_41x41x41_uint8.raw").write_bytes(gzip.decompress(src.read_bytes()))
    assert registry.locate("nucleon", tmp_path).name.endswith(".raw")
    np.testing.assert_array_equal(registry.load("nucleon", data_dir=tmp_path).data, gz_vol.data)


# -- entry points -------------------------------------------------------------------------------
def _fake_distribution(root: Path) -> None:
    dist = root / "fake_datasets-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fake-datasets\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(textwrap.dedent("""\
        [vrbench.datasets]
        good = fake_ds_good:SPECS
        factory = fake_ds_good:make
        broken = fake_ds_broken:SPECS
        clash = fake_ds_good:CLASH
        """))
    (root / "fake_ds_good.py").write_text(textwrap.dedent("""\
        from vrbench.datasets import DatasetSpec
        from vrbench.datasets import procedural as p

        SPECS = [DatasetSpec(name="third_party_ramp", kind="procedural", loader=p.ramp,
                             params=p.RampParams)]
        CLASH = DatasetSpec(name="fuel", kind="procedural", loader=p.ramp)

        def make():
            return DatasetSpec(name="third_party_file", kind="file", file="tp_4x4x4_uint8.raw",
                               dims=(4, 4, 4), dtype="uint8")
        """))
    (root / "fake_ds_broken.py").write_text("raise ImportError('no module named fancy_io')\n")


def test_entry_points_broken_one_is_reported_others_work(tmp_path, monkeypatch):
    _fake_distribution(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    eps = [ep for d in md.distributions(path=[str(tmp_path)]) for ep in d.entry_points
           if ep.group == "vrbench.datasets"]
    reg = default_dataset_registry(entry_points=eps)
    assert reg.get("third_party_ramp").source == "fake-datasets"
    assert reg.load("third_party_ramp", {"resolution": 4}).shape == (4, 4, 4)
    assert reg.get("third_party_file").file == "tp_4x4x4_uint8"
    assert reg.get("fuel").source == "built-in"  # the clash did not replace it
    problems = {p.name: p for p in reg.problems}
    assert set(problems) == {"broken", "clash"}
    assert problems["broken"].distribution == "fake-datasets"
    assert "fancy_io" in problems["broken"].error
    assert "built-in" in problems["clash"].error and "fake-datasets" in problems["clash"].error
    # the installed-environment path finds the same distribution through sys.path
    reg2 = default_dataset_registry()
    assert "third_party_ramp" in reg2 and {p.name for p in reg2.problems} == {"broken", "clash"}


def test_installed_environment_has_no_dataset_problems():
    assert default_dataset_registry().problems == []


# -- load_volume --------------------------------------------------------------------------------
def test_load_volume_dataset_form_with_spacing_override():
    vol = load_volume(DataSpec(dataset="marschner_lobb", params={"resolution": 11},
                               spacing=(1.0, 1.0, 2.0)))
    assert vol.spacing == (1.0, 1.0, 2.0)
    assert vol.analytic.half_extent == (5.0, 5.0, 10.0)  # the field follows the grid


def test_load_volume_file_form(tmp_path):
    data = np.arange(24, dtype=np.uint16).reshape(2, 3, 4)
    path = tmp_path / "custom.raw.gz"
    path.write_bytes(gzip.compress(data.astype(">u2").tobytes()))
    vol = load_volume(DataSpec(file=str(path), dims=(4, 3, 2), dtype="uint16",
                               endianness="big", spacing=(2.0, 2.0, 3.0)))
    np.testing.assert_array_equal(vol.data, data)
    assert vol.spacing == (2.0, 2.0, 3.0) and vol.name == "custom"


def test_load_volume_registered_file(shared_data):
    if not (shared_data / "fuel_64x64x64_uint8.raw.gz").is_file():
        pytest.skip("fuel absent")
    vol = load_volume(DataSpec(dataset="fuel"), data_dir=shared_data)
    assert vol.shape == (64, 64, 64) and vol.metadata["verified"]


# -- the command --------------------------------------------------------------------------------
def test_datasets_json_listing(shared_data, capsys):
    assert cli.main(["--data-dir", str(shared_data), "datasets", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = {r["name"]: r for r in out["datasets"]}
    assert rows["skull"]["status"] == "missing"
    assert rows["marschner_lobb"]["status"] == "procedural"
    assert [p["name"] for p in rows["blobs"]["params"]][:2] == ["resolution", "seed"]
    if (shared_data / "aneurism_256x256x256_uint8.raw.gz").is_file():
        assert rows["aneurism"]["status"] == "verified"
        assert rows["aneurism"]["paper_name"] == "Blood vessel"


def test_datasets_text_listing(tmp_path, capsys):
    (tmp_path / "fuel_64x64x64_uint8.raw").write_bytes(bytes(64 ** 3))  # wrong content
    assert cli.main(["--data-dir", str(tmp_path), "datasets"]) == 0
    out = capsys.readouterr().out
    line = {ln.split()[0]: ln for ln in out.splitlines() if ln.strip()}
    assert "MISMATCH" in line["fuel"] and "Fuel injection" in line["fuel"]
    assert "missing" in line["aneurism"] and "Blood vessel" in line["aneurism"]
    assert "stands in for Skull" in line["cthead"]
    assert str(tmp_path) in out


def test_listing_imports_no_numba():
    code = ("import sys, io, contextlib; from vrbench import cli\n"
            "with contextlib.redirect_stdout(io.StringIO()): cli.main(['datasets', '--json'])\n"
            "assert 'numba' not in sys.modules, 'numba imported'\n")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
