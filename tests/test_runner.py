"""End-to-end tests of the sweep runner on tiny procedural scenes.

The reference renderer of these sweeps is ``raycast`` with a fine step (a sweep may name any
renderer as its reference), which keeps the tests fast and independent of the reference
renderer's cost; the runner's handling is the same for every reference renderer.
"""

from __future__ import annotations

import json
import textwrap
from importlib.metadata import EntryPoint

import numpy as np
import pandas as pd
import pytest

from vrbench.imageio import read_exr
from vrbench.plugins import RendererRegistry, discover_entry_points
from vrbench.results import CASE_KEY, REQUIRED_COLUMNS, read_results, write_results
from vrbench.runner import RunError, Selection, run_sweep

SCENARIO = """\
schema_version = 1
name = "test/{name}"
[data]
{data}
[classification]
domain = [0.0, 1.0]
opacity = [[0.1, 0.0], [1.0, 0.3]]
color = [[0.0, 0.2, 0.5, 1.0], [1.0, 1.0, 0.8, 0.2]]
"""

VIEWS = """
[[views]]
name = "a"
direction = [0.835039249301617, 0.538910542058809, -0.110837176902298]

[[views]]
name = "b"
direction = [0.0, 0.0, 1.0]
"""

BOOM_MODULE = '''
from vrbench.renderer import Renderer, RendererTraits, RenderOutput
import numpy as np

class BoomRenderer(Renderer):
    """Renders an empty image, but raises for 24-pixel-wide images."""
    name = "boom"
    summary = "test renderer that fails on purpose"
    traits = RendererTraits(algorithm="test", classification="post", kernel="none",
                            acceleration="none", precision="float32")

    def prepare(self, volume, scenario, params):
        return None

    def render(self, prepared, camera, width, height):
        if width == 24:
            raise RuntimeError("boom at width 24")
        return RenderOutput(np.zeros((height, width, 4), np.float32), {"calls": 1})
'''


STATUS_MODULE = '''
import os
from vrbench.capabilities import Capabilities, Projection
from vrbench.renderer import Renderer, RendererTraits, RenderOutput
import numpy as np

TRAITS = RendererTraits(algorithm="test", classification="post", kernel="none",
                        acceleration="none", precision="float32")

class OrthoRenderer(Renderer):
    """Draws parallel projections only; raises if ever asked for another."""
    name = "ortho"
    traits = TRAITS
    capabilities = Capabilities(projections={Projection.ORTHOGRAPHIC})

    def prepare(self, volume, scenario, params):
        assert scenario.camera.projection == "orthographic", "asked for a perspective scene"
        return None

    def render(self, prepared, camera, width, height):
        return RenderOutput(np.zeros((height, width, 4), np.float32), {})

class FakeReference(OrthoRenderer):
    name = "fakeref"
    traits = TRAITS.model_copy(update={"reference": True})
    reference_tolerance = 0.125

class AbsentRenderer(OrthoRenderer):
    """Not installed unless VRBENCH_TEST_ABSENT_INSTALLED is set."""
    name = "absent"
    capabilities = Capabilities()

    def prepare(self, volume, scenario, params):
        return None

    @classmethod
    def unavailable_reason(cls):
        if os.environ.get("VRBENCH_TEST_ABSENT_INSTALLED"):
            return None
        return "libabsent not found:   apt-get install libabsent1"
'''

PERSPECTIVE = SCENARIO.format(
    name="persp", data='dataset = "sphere_shell"\nparams = { resolution = 16 }') + """
[camera]
projection = "perspective"
"""


def write_sweep(folder, *, renderers='[[renderers]]\nname = "raycast"\nparams = { step = 1.0 }',
                scenarios=("shell.toml",), sizes=(16, 24), repeats=2, name="tiny"):
    """A sweep over tiny scenes (16^3 sphere shell, blobs) in ``folder``."""
    (folder / "shell.toml").write_text(SCENARIO.format(
        name="shell", data='dataset = "sphere_shell"\nparams = { resolution = 16 }'))
    (folder / "blobs.toml").write_text(SCENARIO.format(
        name="blobs", data='dataset = "blobs"\nparams = { resolution = 16, seed = 1 }'))
    (folder / "persp.toml").write_text(PERSPECTIVE)
    (folder / "missing.toml").write_text(SCENARIO.format(
        name="missing", data='file = "no_such_volume_16x16x16_uint8.raw"'))
    text = textwrap.dedent(f"""\
        schema_version = 1
        name = "{name}"
        scenarios = {json.dumps(list(scenarios))}
        magnifications = [1.0]
        image_sizes = {json.dumps(list(sizes))}
        repeats = {repeats}
        [reference]
        renderer = "raycast"
        params = {{ step = 0.25 }}
        """) + renderers + "\n" + VIEWS
    path = folder / "sweep.toml"
    path.write_text(text)
    return path


@pytest.fixture
def refdir(tmp_path):
    return tmp_path / "refs"


def test_small_sweep_writes_table_images_and_manifest(tmp_path, refdir):
    sweep = write_sweep(tmp_path, scenarios=("shell.toml", "blobs.toml"))
    res = run_sweep(sweep, tmp_path / "run", reference_dir=refdir, progress=False)
    df = read_results(tmp_path / "run")
    assert list(df.columns[: len(REQUIRED_COLUMNS)]) == list(REQUIRED_COLUMNS)
    assert len(df) == 2 * 2 * 2 == res.new_cases  # scenarios x views x sizes
    assert df["error"].isna().all(), df["error"].dropna().tolist()
    assert (df["time_median_s"] > 0).all() and (df["time_min_s"] <= df["time_median_s"]).all()
    assert (df["repeats"] == 2).all() and (df["compile_s"] > 0).all()
    assert df[["rmse", "psnr", "ssim", "flip"]].notna().all().all()
    assert any(c.startswith("counter_") for c in df.columns)
    assert (df["counter_rays"] == df["width"] * df["height"]).all()
    assert len(df.drop_duplicates(list(CASE_KEY))) == len(df)

    row = df.iloc[-1]
    rgba, meta = read_exr(tmp_path / "run" / row["image"])
    assert rgba.shape == (row["height"], row["width"], 4)
    assert meta["scenario"] == row["scenario"] and meta["renderer"] == "raycast"
    assert meta["view"] == row["view"] and meta["magnification"] == row["magnification"]
    assert meta["params"] == json.loads(row["params"])
    assert meta["time_median_s"] == pytest.approx(row["time_median_s"])
    assert len(meta["view_matrix"]) == 16
    assert (tmp_path / "run" / row["image"]).with_suffix(".png").is_file()

    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    for key in ("machine", "packages", "numba", "git", "sweep_hash", "results_schema_version",
                "reference"):
        assert key in manifest
    assert manifest["status"] == "complete"
    assert manifest["machine"]["cpu_model"]
    assert manifest["numba"]["num_threads"] >= 1
    assert "tolerance" in manifest["reference"]
    assert manifest["reference"]["tolerance"] is None  # raycast is no reference renderer
    assert manifest["report"] == {"baseline": "raycast", "renderers": ["raycast"]}
    assert set(df["status"]) == {"ok"} and df["reason"].isna().all()


def test_failures_are_recorded_and_other_cases_complete(tmp_path, refdir, monkeypatch):
    (tmp_path / "vrbench_test_boom.py").write_text(BOOM_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    registry = RendererRegistry(list(discover_entry_points()) + [
        EntryPoint("boom", "vrbench_test_boom:BoomRenderer", "vrbench.renderers")])
    renderers = '[[renderers]]\nname = "raycast"\n\n[[renderers]]\nname = "boom"'
    sweep = write_sweep(tmp_path, renderers=renderers, scenarios=("shell.toml", "missing.toml"),
                        repeats=1)
    res = run_sweep(sweep, tmp_path / "run", reference_dir=refdir, registry=registry,
                    progress=False)
    df = res.results
    assert len(df) == 2 * 2 * 2 * 2  # renderers x scenarios x views x sizes
    missing = df[df["scenario"] == "test/missing"]
    assert missing["error"].str.contains("volume").all()
    assert missing["error"].str.contains("no_such_volume").all()
    shell = df[df["scenario"] == "test/shell"]
    boom = shell[shell["renderer"] == "boom"]
    assert boom.loc[boom["width"] == 24, "error"].str.contains("RuntimeError: boom").all()
    good = boom[boom["width"] == 16]
    assert good["error"].isna().all() and (good["time_median_s"] > 0).all()
    assert good["rmse"].notna().all()  # an empty image still compares with the reference
    ray = shell[shell["renderer"] == "raycast"]
    assert ray["error"].isna().all() and ray["rmse"].notna().all()


def test_resume_finishes_without_duplicates_or_rerendering(tmp_path, refdir):
    sweep = write_sweep(tmp_path, scenarios=("shell.toml", "blobs.toml"), repeats=1)
    out = tmp_path / "run"
    seen = []

    def interrupt(row):
        seen.append(row)
        if row["scenario"] == "test/blobs":
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(sweep, out, reference_dir=refdir, progress=False, on_case=interrupt)
    partial = read_results(out)
    # the case finished before the interruption is kept, not only the groups before it
    assert set(partial["scenario"]) == {"test/shell", "test/blobs"}
    assert len(partial) == 5
    assert json.loads((out / "manifest.json").read_text())["status"] == "interrupted"

    with pytest.raises(RunError, match="--resume"):
        run_sweep(sweep, out, reference_dir=refdir, progress=False)

    kept = {r["image"]: (out / r["image"]).stat().st_mtime_ns for _, r in partial.iterrows()}
    res = run_sweep(sweep, out, resume=True, reference_dir=refdir, progress=False)
    assert res.new_cases == 3 and res.already_done == 5
    full = read_results(out)
    assert len(full) == 8 and len(full.drop_duplicates(list(CASE_KEY))) == 8
    assert {p: (out / p).stat().st_mtime_ns for p in kept} == kept  # not re-rendered

    # delete two finished rows: resume renders exactly those again
    write_results(out / "results.parquet", full[full["view"] != "b"].iloc[:-1])
    res = run_sweep(sweep, out, resume=True, reference_dir=refdir, progress=False)
    assert res.new_cases == 5
    again = read_results(out)
    assert len(again) == 8 and len(again.drop_duplicates(list(CASE_KEY))) == 8

    # a changed sweep cannot be resumed into this directory
    sweep.write_text(sweep.read_text().replace("repeats = 1", "repeats = 2"))
    with pytest.raises(RunError, match="different sweep"):
        run_sweep(sweep, out, resume=True, reference_dir=refdir, progress=False)


def test_reference_cache_hit_on_second_run(tmp_path, refdir):
    sweep = write_sweep(tmp_path, sizes=(16,), repeats=1)
    first = run_sweep(sweep, tmp_path / "one", reference_dir=refdir, progress=False)
    assert first.references_rendered == 2 and first.manifest["reference"]["cache"]["misses"] == 2
    second = run_sweep(sweep, tmp_path / "two", reference_dir=refdir, progress=False)
    assert second.references_rendered == 0
    assert second.manifest["reference"]["cache"] == {"root": str(refdir), "hits": 2, "misses": 0,
                                                     "rejected": []}
    a, b = first.results, second.results
    assert list(a["reference_key"]) == list(b["reference_key"])
    np.testing.assert_allclose(a["rmse"], b["rmse"], rtol=1e-6)
    # a different reference parameter is a different key: it renders again
    sweep.write_text(sweep.read_text().replace("step = 0.25", "step = 0.3"))
    third = run_sweep(sweep, tmp_path / "three", reference_dir=refdir, progress=False)
    assert third.references_rendered == 2
    assert not set(third.results["reference_key"]) & set(a["reference_key"])


def test_quick_and_renderer_subset(tmp_path, refdir):
    renderers = ('[[renderers]]\nname = "raycast"\nparams = { step = [1.0, 2.0] }\n\n'
                 '[[renderers]]\nname = "reference"')
    sweep = write_sweep(tmp_path, renderers=renderers)
    res = run_sweep(sweep, tmp_path / "run", quick=True, renderers=["raycast"],
                    reference_dir=refdir, progress=False)
    df = res.results
    assert set(df["renderer"]) == {"raycast"}
    assert len(df) == 2  # two parameter points x first view x smallest size
    assert set(df["view"]) == {"a"} and set(df["width"]) == {16} and (df["repeats"] == 1).all()
    assert sorted(json.loads(p)["step"] for p in df["params"]) == [1.0, 2.0]


def test_selection_runs_only_the_chosen_views_and_sizes(tmp_path, refdir):
    sweep = write_sweep(tmp_path, sizes=(16, 24), repeats=1)
    res = run_sweep(sweep, tmp_path / "run", reference_dir=refdir, progress=False,
                    selection=Selection(views=("b*",), sizes=(24,)))
    df = res.results
    assert set(df["view"]) == {"b"} and set(df["width"]) == {24} and len(df) == 1
    assert res.manifest["selection"]["sizes"] == [24]
    for bad in (Selection(views=("zzz*",)), Selection(sizes=(99,)),
                Selection(magnifications=(3.0,))):
        with pytest.raises(RunError, match="not in sweep|matches no view"):
            run_sweep(sweep, tmp_path / "bad", reference_dir=refdir, progress=False,
                      selection=bad)


@pytest.mark.parametrize("where", ["sweep", "option", "reference"])
def test_unknown_renderer_fails_before_any_work(tmp_path, refdir, where):
    renderers = '[[renderers]]\nname = "raycast"'
    if where == "sweep":
        renderers += '\n\n[[renderers]]\nname = "raycastt"'
    sweep = write_sweep(tmp_path, renderers=renderers)
    if where == "reference":
        sweep.write_text(sweep.read_text().replace('renderer = "raycast"', 'renderer = "nope"'))
    with pytest.raises(RunError) as info:
        run_sweep(sweep, tmp_path / "run", reference_dir=refdir, progress=False,
                  renderers=["raycast", "nope"] if where == "option" else None)
    msg = str(info.value)
    assert ("raycastt" if where == "sweep" else "nope") in msg
    assert "Available renderers" in msg and "raycast" in msg and "reference" in msg
    assert not (tmp_path / "run").exists()


def test_cli_run_prints_table_and_rejects_unknown(tmp_path, refdir, capsys):
    from vrbench.cli import main

    sweep = write_sweep(tmp_path, sizes=(16,), repeats=1)
    out = tmp_path / "run"
    rc = main(["run", str(sweep), "--out", str(out), "--reference-cache", str(refdir)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "Table 3" in text and "test/shell" in text
    assert (out / "report_table3_frame_times.csv").is_file()
    rc = main(["run", str(sweep), "--out", str(tmp_path / "x"), "--renderers", "nope"])
    assert rc == 2
    assert "nope" in capsys.readouterr().err
    df = pd.read_parquet(out / "results.parquet")
    assert len(df) == 2


def test_reference_key_follows_renderer_source(tmp_path, monkeypatch):
    """Editing a reference renderer's code changes the cache key (no stale references)."""
    import importlib

    from vrbench.reference_cache import renderer_version

    monkeypatch.syspath_prepend(str(tmp_path))
    module = tmp_path / "vrbench_test_refver.py"
    module.write_text(BOOM_MODULE)
    mod = importlib.import_module("vrbench_test_refver")
    before = renderer_version(mod.BoomRenderer)
    assert renderer_version(mod.BoomRenderer) == before
    module.write_text(BOOM_MODULE.replace("width == 24", "width == 25"))
    mod = importlib.reload(mod)
    assert renderer_version(mod.BoomRenderer) != before


def status_registry(tmp_path, monkeypatch):
    (tmp_path / "vrbench_test_status.py").write_text(STATUS_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    return RendererRegistry(list(discover_entry_points()) + [
        EntryPoint("ortho", "vrbench_test_status:OrthoRenderer", "vrbench.renderers"),
        EntryPoint("absent", "vrbench_test_status:AbsentRenderer", "vrbench.renderers"),
        EntryPoint("fakeref", "vrbench_test_status:FakeReference", "vrbench.renderers")])


def test_reference_tolerance_is_the_reference_renderers_attribute(tmp_path, monkeypatch):
    from vrbench_renderers.reference import REFERENCE_TOLERANCE

    from vrbench.runner import reference_tolerance

    registry = status_registry(tmp_path, monkeypatch)
    assert reference_tolerance(registry, "fakeref") == 0.125
    assert reference_tolerance(registry, "reference") == REFERENCE_TOLERANCE
    assert reference_tolerance(registry, "raycast") is None  # not marked as a reference
    assert reference_tolerance(registry, "nope") is None
    sweep = write_sweep(tmp_path, sizes=(16,), repeats=1)
    sweep.write_text(sweep.read_text().replace('renderer = "raycast"\nparams = { step = 0.25 }',
                                               'renderer = "fakeref"'))
    res = run_sweep(sweep, tmp_path / "run", reference_dir=tmp_path / "refs",
                    registry=registry, progress=False)
    assert res.manifest["reference"]["tolerance"] == 0.125
    assert res.manifest["reference"]["renderer"] == "fakeref"


def test_unsupported_and_skipped_cases_are_recorded_not_failed(tmp_path, refdir, monkeypatch):
    from vrbench.commands.run import summary_lines

    monkeypatch.delenv("VRBENCH_TEST_ABSENT_INSTALLED", raising=False)
    registry = status_registry(tmp_path, monkeypatch)
    renderers = ('[[renderers]]\nname = "raycast"\n\n[[renderers]]\nname = "ortho"\n\n'
                 '[[renderers]]\nname = "absent"')
    sweep = write_sweep(tmp_path, renderers=renderers, scenarios=("shell.toml", "persp.toml"),
                        sizes=(16,), repeats=1)
    out = tmp_path / "run"
    res = run_sweep(sweep, out, reference_dir=refdir, registry=registry, progress=False)
    df = res.results
    assert len(df) == 3 * 2 * 2  # renderers x scenarios x views
    status = {(r, s): set(g["status"]) for (r, s), g in df.groupby(["renderer", "scenario"])}
    assert status[("raycast", "test/shell")] == status[("raycast", "test/persp")] == {"ok"}
    assert status[("ortho", "test/shell")] == {"ok"}
    assert status[("ortho", "test/persp")] == {"unsupported"}
    assert status[("absent", "test/shell")] == status[("absent", "test/persp")] == {"skipped"}
    assert res.failed == 0 and not res.errors and df["error"].isna().all()
    unsupported = df[df["status"] == "unsupported"]
    assert (unsupported["reason"] == "camera.projection = 'perspective': ortho supports "
            "'orthographic' only").all()
    assert unsupported["time_median_s"].isna().all() and unsupported["image"].isna().all()
    skipped = df[df["status"] == "skipped"]
    assert (skipped["reason"] == "libabsent not found: apt-get install libabsent1").all()
    # the summary names the missing renderer once, with its hint, and counts by status
    lines = summary_lines(res)
    assert lines[0].startswith("12 case(s): 6 ok, 0 failed, 4 skipped, 2 unsupported")
    hints = [ln for ln in lines if "libabsent1" in ln]
    assert hints == ["skipped: absent (4 case(s)), not installed here: libabsent not found: "
                     "apt-get install libabsent1"]
    assert sum("ortho" in ln for ln in lines) == 1

    # once the renderer is installed, resuming runs exactly the skipped cases
    monkeypatch.setenv("VRBENCH_TEST_ABSENT_INSTALLED", "1")
    registry = status_registry(tmp_path, monkeypatch)
    res = run_sweep(sweep, out, resume=True, reference_dir=refdir, registry=registry,
                    progress=False)
    assert res.new_cases == 4 + 2 and res.status_counts == {"ok": 4, "unsupported": 2}
    again = read_results(out)
    assert len(again) == 12 and len(again.drop_duplicates(list(CASE_KEY))) == 12
    assert set(again.loc[again["renderer"] == "absent", "status"]) == {"ok"}


def test_quick_start_without_the_peers_ends_with_0_failed(tmp_path, monkeypatch, capsys):
    """The README's first command on a fresh machine (no VTK, no VolPack), at tiny size: the
    peers' cases are skipped with their install hints, each said once, and nothing failed."""
    from pathlib import Path

    from vrbench_renderers.volpack import VolPackRenderer
    from vrbench_renderers.vtk_fixedpoint import VTKFixedPointRenderer

    from vrbench.cli import main

    hints = {VTKFixedPointRenderer: "the vtk package is not installed: pip install "
             "vrbench[peers]", VolPackRenderer: "VolPack shared library (libvolpack.so.1) not "
             "found: apt-get install libvolpack1"}
    for cls, hint in hints.items():
        monkeypatch.setattr(cls, "unavailable_reason", classmethod(lambda c, h=hint: h))
    repo = Path(__file__).resolve().parents[1]
    text = (repo / "scenarios" / "quick.toml").read_text()
    assert "image_sizes = [64, 128]" in text
    text = text.replace("image_sizes = [64, 128]", "image_sizes = [8]")
    text = text.replace('"procedural/', f'"{repo}/scenarios/procedural/')
    sweep = tmp_path / "quick.toml"
    sweep.write_text(text)
    out = tmp_path / "run"
    rc = main(["run", str(sweep), "--out", str(out), "--reference-cache",
               str(tmp_path / "refs")])
    printed, err = capsys.readouterr()
    assert rc == 0, err
    df = read_results(out)
    assert set(df["status"]) == {"ok", "skipped"}
    assert (df.loc[df["renderer"] == "raycast", "status"] == "ok").all()
    assert " 0 failed" in err and "18 skipped" in err
    for hint in hints.values():  # said once, in the summary
        assert err.count(hint) == 1 and hint not in printed, err
    assert "Table 3" in printed and "Failed cases" not in printed
    assert "RendererUnavailable" not in printed + err
    assert (out / "report_not_run.md").is_file()  # the record keeps them
