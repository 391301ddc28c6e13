"""Issue 11, items 2, 4 and 5: read-only volumes, strict renderer output, verified caches.

Each test reproduces one failure of the issue's list (a plugin writing into ``volume.data``, a
uint8 image cast silently, alpha 7 or negative colour accepted, cached references trusted
blindly) and checks that it is now refused with a message, or detected and rebuilt.
"""

from __future__ import annotations

import json
from importlib.metadata import EntryPoint

import numpy as np
import pytest
from test_runner import write_sweep

from vrbench.measuring import check_image, check_output, colour_gain
from vrbench.plugins import RendererRegistry, discover_entry_points
from vrbench.renderer import RenderOutput
from vrbench.runner import run_sweep
from vrbench.scenario import scenario_from_dict
from vrbench.volume import Volume

FAULTS_MODULE = '''
import numpy as np
from vrbench.renderer import Renderer, RendererTraits, RenderOutput

TRAITS = RendererTraits(algorithm="test", classification="post", kernel="none",
                        acceleration="none", precision="float32")


class _Base(Renderer):
    traits = TRAITS

    def prepare(self, volume, scenario, params):
        return volume

    def image(self, height, width):
        img = np.zeros((height, width, 4), np.float32)
        img[..., 3] = 0.5
        img[..., :3] = 0.25
        return img


class WritesVolume(_Base):
    name = "writes-volume"

    def prepare(self, volume, scenario, params):
        volume.data[...] = 0.0
        return volume

    def render(self, prepared, camera, width, height):
        return RenderOutput(self.image(height, width))


class Uint8(_Base):
    name = "uint8"

    def render(self, prepared, camera, width, height):
        return RenderOutput((self.image(height, width) * 255).astype(np.uint8))


class Alpha7(_Base):
    name = "alpha7"

    def render(self, prepared, camera, width, height):
        img = self.image(height, width)
        img[..., 3] = 7.0
        return RenderOutput(img)


class NegativeColour(_Base):
    name = "negative"

    def render(self, prepared, camera, width, height):
        img = self.image(height, width)
        img[..., 0] = -0.5
        return RenderOutput(img)


class ReturnsNone(_Base):
    name = "none"

    def render(self, prepared, camera, width, height):
        return None
'''

FAULTS = {"writes-volume": "WritesVolume", "uint8": "Uint8", "alpha7": "Alpha7",
          "negative": "NegativeColour", "none": "ReturnsNone"}


@pytest.fixture
def fault_registry(tmp_path, monkeypatch):
    (tmp_path / "vrbench_test_faults.py").write_text(FAULTS_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    return RendererRegistry(list(discover_entry_points()) + [
        EntryPoint(name, f"vrbench_test_faults:{cls}", "vrbench.renderers")
        for name, cls in FAULTS.items()])


def _run(tmp_path, registry, names, *, out="run"):
    renderers = "\n\n".join(f'[[renderers]]\nname = "{n}"' for n in names)
    sweep = write_sweep(tmp_path, renderers=renderers, sizes=(16,), repeats=1)
    return run_sweep(sweep, tmp_path / out, reference_dir=tmp_path / "refs", registry=registry,
                     progress=False).results


# -- item 2: read-only volumes ------------------------------------------------------------------
def test_volume_data_is_read_only_but_the_callers_array_is_not():
    arr = np.zeros((3, 3, 3), np.float32)
    vol = Volume("v", arr)
    with pytest.raises(ValueError, match="read-only"):
        vol.data[0, 0, 0] = 1.0
    arr[0, 0, 0] = 2.0  # the owner's array stays writable (a view is read-only)
    assert vol.data[0, 0, 0] == 2.0


def test_a_renderer_writing_the_volume_fails_naming_it_and_others_see_clean_data(
        tmp_path, fault_registry):
    df = _run(tmp_path, fault_registry, ["writes-volume", "raycast"])
    bad = df[df["renderer"] == "writes-volume"]
    assert (bad["status"] == "failed").all()
    assert bad["error"].str.contains("renderer 'writes-volume' tried to write into "
                                     "volume.data during prepare").all(), bad["error"].tolist()
    ray = df[df["renderer"] == "raycast"]
    assert (ray["status"] == "ok").all()
    # the raycast images match a reference of the clean volume (not a blank one): the shell
    # is visible, and the reference renderer (raycast at a fine step) agrees closely
    assert (ray["rmse"] > 0).all() and (ray["rmse"] < 0.05).all(), ray["rmse"].tolist()


# -- item 5: strict output in the runner --------------------------------------------------------
@pytest.mark.parametrize(("name", "needle"), [
    ("uint8", "returned a uint8 image; expected float32"),
    ("alpha7", "alpha must lie in [0, 1]"),
    ("negative", "negative colour"),
    ("none", "render() returned NoneType"),
])
def test_bad_renderer_output_is_a_failed_case_not_a_number(tmp_path, fault_registry, name,
                                                           needle):
    df = _run(tmp_path, fault_registry, [name])
    assert (df["status"] == "failed").all(), df[["status", "error"]]
    assert df["rmse"].isna().all()
    assert df["error"].str.contains(needle, regex=False).all(), df["error"].tolist()


def _img(h=4, w=5, colour=0.25, alpha=0.5, dtype=np.float32):
    img = np.zeros((h, w, 4), dtype)
    img[..., :3], img[..., 3] = colour, alpha
    return img


def test_check_image_accepts_a_good_image_and_keeps_it_unconverted():
    img = _img()
    assert check_image(img, 5, 4, "r") is img


@pytest.mark.parametrize(("img", "needle"), [
    (_img(dtype=np.float64), "float64"),
    (_img(h=5, w=4), "shape"),
    (_img(alpha=np.nan), "NaN or infinite"),
    (_img(alpha=-0.1), "alpha"),
    (_img(colour=0.9, alpha=0.5), "colour above alpha"),
    ([[0.0]], "type list"),
])
def test_check_image_rejects(img, needle):
    with pytest.raises((ValueError, TypeError), match="renderer 'r'") as info:
        check_image(img, 5, 4, "r")
    assert needle in str(info.value)


def test_check_output_requires_a_render_output():
    with pytest.raises(TypeError, match="RenderOutput"):
        check_output(_img(), 5, 4, "r")
    assert check_output(RenderOutput(_img()), 5, 4, "r").shape == (4, 5, 4)


def test_shaded_scenes_allow_colour_up_to_their_shading_gain():
    base = {"name": "s", "data": {"dataset": "sphere_shell"},
            "classification": {"opacity": [[0.0, 0.5]]}}
    assert colour_gain(scenario_from_dict(base)) == 1.0
    shaded = scenario_from_dict(dict(base, shading={"model": "phong", "ka": 0.5, "kd": 1.0,
                                                    "ks": 1.0}))
    assert colour_gain(shaded) == pytest.approx(2.5)
    check_image(_img(colour=1.0, alpha=0.5), 5, 4, "r", colour_gain(shaded))
    with pytest.raises(ValueError, match="shading gain"):
        check_image(_img(colour=1.0, alpha=0.3), 5, 4, "r", colour_gain(shaded))


# -- item 4: verified reference caches ----------------------------------------------------------
def _damage_flip(img):
    raw = bytearray(np.ascontiguousarray(img).tobytes())
    for i in range(0, len(raw), 97):
        raw[i] ^= 0xFF
    return np.frombuffer(bytes(raw), np.float32).reshape(img.shape)


DAMAGES = {
    "flipped data bytes": _damage_flip,
    "uint8 array": lambda img: (np.clip(img, 0, 1) * 255).astype(np.uint8),
    "wrong shape": lambda img: np.ascontiguousarray(img[:-1]),
    "all NaN": lambda img: np.full_like(img, np.nan),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_a_damaged_cached_reference_is_detected_and_rebuilt(tmp_path, damage, capsys):
    sweep = write_sweep(tmp_path, sizes=(16,), repeats=1)
    refs = tmp_path / "refs"
    first = run_sweep(sweep, tmp_path / "a", reference_dir=refs, progress=False).results
    entries = sorted(refs.rglob("*.npy"))
    assert entries
    for path in entries:  # damage every cached reference, keeping its .json
        np.save(path, DAMAGES[damage](np.load(path)), allow_pickle=False)
    capsys.readouterr()
    second = run_sweep(sweep, tmp_path / "b", reference_dir=refs, progress=False)
    df = second.results
    assert (df["status"] == "ok").all() and df["reference_error"].isna().all()
    assert np.allclose(df["rmse"].to_numpy(), first["rmse"].to_numpy(), rtol=1e-6, atol=1e-9)
    manifest = json.loads((tmp_path / "b" / "manifest.json").read_text())
    rejected = manifest["reference"]["cache"]["rejected"]
    assert len(rejected) == len(entries), rejected
    assert "rejected" in capsys.readouterr().err
    # rebuilt: a third run finds every entry valid
    third = run_sweep(sweep, tmp_path / "c", reference_dir=refs, progress=False)
    manifest = json.loads((tmp_path / "c" / "manifest.json").read_text())
    assert manifest["reference"]["cache"]["rejected"] == []
    assert manifest["reference"]["cache"]["hits"] == len(third.results)


def test_cache_entry_recording_a_failure_is_retried(tmp_path):
    from vrbench.reference_cache import ReferenceCache

    cache = ReferenceCache(tmp_path)
    key = "ab" + "0" * 62
    cache.put(key, _img(), {"error": "RuntimeError: it broke"})
    assert cache.get(key) is None and "records a failure" in cache.rejected[0]
    cache.put(key, _img())
    assert cache.get(key, shape=(4, 5, 4)) is not None
    assert cache.get(key, shape=(5, 5, 4)) is None  # wrong shape for the case asking
    info_path = next(tmp_path.rglob("*.json"))
    info = json.loads(info_path.read_text())
    info["key_inputs"] = {"not": "this key"}
    info_path.write_text(json.dumps(info))
    assert cache.get(key) is None and "key inputs" in cache.rejected[-1]


@pytest.mark.parametrize(("image", "needle"), [
    (np.full((4, 5, 4), np.nan, np.float32), "NaN"),
    (np.full((4, 5, 4), 3.0, np.float32), "outside [0, 1]"),
    (np.zeros((4, 5, 3), np.float32), "(height, width, 4)"),
])
def test_cache_refuses_an_entry_with_a_valid_checksum_but_bad_values(tmp_path, image, needle):
    from vrbench.reference_cache import ReferenceCache

    cache = ReferenceCache(tmp_path)
    key = "cd" + "1" * 62
    cache.put(key, image)  # recorded checksum matches: only the value checks can refuse it
    assert cache.get(key) is None
    assert needle in cache.rejected[0], cache.rejected
