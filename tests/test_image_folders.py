"""Image folders named by readable parameter values, and old run directories still resume.

A (renderer, parameter point)'s images go to ``images/<scenario>/<renderer>-<parameters>``:
every parameter when short (the peers: ``vtk-fixedpoint-sample_distance=1.0_threads=2``),
else the parameters the sweep sets (``raycast-step=1.0``), else a 12-digit hash (too long,
or a character unsafe in a file name). A run directory written with the older hash names
resumes into its own folders.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest
from shell_scene import SCENARIO, shell_sweep

from vrbench.case_images import MAX_PARAMS_NAME, image_folder, params_slug
from vrbench.htmlreport.data import load_run
from vrbench.htmlreport.imagesheet import build_image_sheet
from vrbench.htmlreport.outputs import Outputs
from vrbench.planning import Group, _unique_image_folders
from vrbench.results import canonical_json, read_results, write_results
from vrbench.runner import run_sweep

RAYCAST = {"aa_neighbours": 8, "antialias": "none", "filter_radius": 1.5, "jitter": False,
           "pixel_filter": "gaussian", "refine": 4, "refine_threshold": 0.2, "seed": 0,
           "skip_empty": True, "step": 0.5, "termination": 0.98, "view_bounds": True}


def old_hash(params: dict) -> str:
    """The folder suffix runs used for long parameter lists before readable names."""
    return hashlib.sha256(canonical_json(params).encode()).hexdigest()[:12]


def test_readable_names_and_when_a_hash_replaces_them():
    assert params_slug({"sample_distance": 1.0, "threads": 2}, named=()) == \
        "sample_distance=1.0_threads=2"  # short: every parameter, as the peers' were
    assert params_slug(RAYCAST, named=["step"]) == "step=0.5"  # long: the sweep's ones
    assert params_slug(RAYCAST, named=["sheets", "step"]) == "step=0.5"
    assert params_slug(RAYCAST, named=[]) == "default"  # the sweep sets none
    assert params_slug({}, named=[]) == "default"
    assert image_folder("raycast", dict(RAYCAST, step=1.0), ["step"]) == "raycast-step=1.0"
    # an unsafe character or an over-long name gives the hash of every parameter
    assert params_slug(dict(RAYCAST, pixel_filter="a/b"), ["pixel_filter"]) == \
        old_hash(dict(RAYCAST, pixel_filter="a/b"))
    assert params_slug({"name": "two words"}) == old_hash({"name": "two words"})
    long = dict(RAYCAST, pixel_filter="x" * MAX_PARAMS_NAME)
    assert params_slug(long, ["pixel_filter"]) == old_hash(long)
    assert params_slug(RAYCAST) == old_hash(RAYCAST)  # no sweep names: as before


def test_clashing_readable_names_fall_back_to_hashes():
    def group(params, folder):
        return Group("r", params, canonical_json(params), Path("s.toml"), None, [], 1,
                     image_folder=folder)

    a, b, c = group({"x": "1_y=2"}, "r-x=1_y=2"), group({"x": 1, "y": 2}, "r-x=1_y=2"), \
        group({"x": 3}, "r-x=3")
    _unique_image_folders([a, b, c])
    assert a.image_folder == "r-" + old_hash(a.params) != b.image_folder == "r-" + old_hash(
        b.params)
    assert c.image_folder == "r-x=3"


SWEEP = shell_sweep("tiny-folders")


@pytest.fixture
def sweep(tmp_path) -> Path:
    (tmp_path / "shell.toml").write_text(SCENARIO)
    (tmp_path / "sweep.toml").write_text(SWEEP)
    return tmp_path / "sweep.toml"


def folders(out: Path) -> set[str]:
    return {p.name for p in (out / "images" / "test_shell").iterdir()}


def test_a_run_names_its_image_folders_by_the_sweeps_parameters(sweep, tmp_path):
    out = tmp_path / "run"
    run_sweep(sweep, out, reference_dir=tmp_path / "refs", progress=False, isolation=False)
    assert folders(out) == {"raycast-step=1.0", "raycast-step=0.5",
                            "_reference-raycast-step=0.25"}
    df = read_results(out)
    for _, row in df.iterrows():
        step = json.loads(row["params"])["step"]
        assert row["image"].startswith(f"images/test_shell/raycast-step={step}/")
        assert (out / row["image"]).is_file()


def test_a_run_written_with_hash_folders_resumes_into_them(sweep, tmp_path):
    out = tmp_path / "run"
    n = {"rows": 0}

    def interrupt(row):
        n["rows"] += 1
        if n["rows"] == 6:  # the first group (4 cases) done, two cases of the second
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(sweep, out, reference_dir=tmp_path / "refs", progress=False,
                  isolation=False, on_case=interrupt)
    # make it a run directory as the older naming wrote it: folders named by a hash
    df = read_results(out)
    assert len(df) == 6 and df["params"].nunique() == 2
    renamed = {}
    for params in df["params"].unique():
        folder = "raycast-" + old_hash(json.loads(params))
        new = f"raycast-step={json.loads(params)['step']}"
        shutil.move(out / "images" / "test_shell" / new, out / "images" / "test_shell" / folder)
        renamed[params] = folder
    df["image"] = [f"images/test_shell/{renamed[p]}/{Path(i).name}"
                   for p, i in zip(df["params"], df["image"], strict=True)]
    write_results(out / "results.parquet", df)
    ref = out / "images" / "test_shell" / "_reference-raycast-step=0.25"
    ref.rename(ref.with_name("_reference-raycast-" + old_hash(
        json.loads(df["reference_params"].iloc[0]))))

    res = run_sweep(sweep, out, resume=True, reference_dir=tmp_path / "refs", progress=False,
                    isolation=False)
    assert res.already_done == 6 and res.new_cases == 2
    full = read_results(out)
    assert len(full) == 8
    for params, sub in full.groupby("params"):
        # one folder per parameter point: the one the interrupted run used
        assert {Path(i).parent.name for i in sub["image"]} == {renamed[params]}
    assert all((out / i).is_file() for i in full["image"])
    assert not {"raycast-step=1.0", "raycast-step=0.5"} & folders(out)
    # and its report finds every case preview and the reference previews
    run = load_run(out)
    sheet = build_image_sheet(run, Outputs(out / "report"), (24, 24), 1.0)
    assert sheet.total == 2 and sheet.missing == 0
    assert all(c.image and c.reference and c.diff for c in sheet.cells.values()), sheet.cells
