"""Timing-only runs: ``reference = false`` in a sweep, and ``vrbench run --no-reference``.

Such a run renders no reference image and records no error metric: its error columns are NaN
and ``reference_error`` says why, its manifest says the references were off, and the text
report, the HTML report, ``compare`` and ``advise`` say it is timing-only instead of showing
empty or wrong error numbers. The runs: a 16^3 sphere shell, ``raycast`` at two steps, two
views, images 16 and 24 pixels wide (as in test_runner).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from shell_scene import SCENARIO, shell_sweep

from vrbench.advise import AdviseError, advise
from vrbench.cli import main
from vrbench.compare import CompareError, compare_runs
from vrbench.report import build_report, write_report
from vrbench.results import read_results
from vrbench.runner import RunError, run_sweep
from vrbench.scenario import ScenarioError
from vrbench.sweep import sweep_from_dict, sweep_hash

METRICS = ["rmse", "psnr", "ssim", "flip"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """``timing``: a sweep saying ``reference = false`` (in process); ``no_reference``: a
    sweep with a reference run with ``--no-reference`` through the CLI (worker processes)."""
    root = tmp_path_factory.mktemp("timing_only")
    (root / "shell.toml").write_text(SCENARIO)
    (root / "timing.toml").write_text(shell_sweep("tiny-timing", reference="reference = false"))
    (root / "with_ref.toml").write_text(shell_sweep("tiny-timing"))
    refs = root / "refs"
    run_sweep(root / "timing.toml", root / "timing", reference_dir=refs, progress=False,
              isolation=False)
    assert main(["run", str(root / "with_ref.toml"), "--out", str(root / "no_reference"),
                 "--no-reference", "--reference-cache", str(refs)]) == 0
    return {"root": root, "refs": refs, "timing": root / "timing",
            "no_reference": root / "no_reference"}


@pytest.mark.parametrize("which, says", [("timing", "reference = false"),
                                         ("no_reference", "--no-reference")])
def test_cases_are_timed_and_have_no_error_metrics_with_the_reason(runs, which, says):
    out = runs[which]
    df = read_results(out)
    assert len(df) == 2 * 2 * 2 and (df["status"] == "ok").all()
    assert (df["time_median_s"] > 0).all()
    assert df[METRICS].isna().all().all(), "a timing-only case has an error metric"
    assert df["reference_error"].str.contains("timing-only run").all()
    assert df["reference_error"].str.contains(says, regex=False).all()
    assert df["reference_key"].isna().all() and df["reference_renderer"].isna().all()
    assert all((out / p).is_file() for p in df["image"])  # the images are still written
    assert not list((out / "images").glob("*/_reference-*")), "a reference preview was written"
    assert not list(runs["refs"].rglob("*.exr")), "a reference was rendered into the cache"
    ref = json.loads((out / "manifest.json").read_text())["reference"]
    assert ref["renderer"] is None and says in ref["off"] and ref["rendered"] == 0


def test_a_timing_only_run_does_not_resume_with_references(runs):
    with pytest.raises(RunError, match="reference"):
        run_sweep(runs["root"] / "with_ref.toml", runs["no_reference"], resume=True,
                  reference_dir=runs["refs"], progress=False, isolation=False)


def test_text_report_shows_times_only_and_says_so(runs):
    (runs["timing"] / "report_errors.csv").write_text("stale")  # from an earlier report
    report = build_report(runs["timing"])
    write_report(runs["timing"], report)
    assert len(report.table3) and not len(report.errors)
    assert report.notes and "timing-only run" in report.notes[0]
    assert not (runs["timing"] / "report_errors.csv").exists()
    text = (runs["timing"] / "report.md").read_text()
    assert "timing-only run" in text and "Error against the reference" not in text


def test_html_report_shows_times_only_and_says_so(runs):
    assert main(["report", str(runs["no_reference"])]) == 0
    index = runs["no_reference"] / "report" / "index.html"
    page = index.read_text()
    assert "Timing-only run (vrbench run --no-reference)" in page
    assert "This page shows frame times only" in page
    assert "none: timing-only run" in page  # the manifest's reference line
    tables = index.parent / "tables"
    assert (tables / "table3_frame_time.csv").is_file()
    assert not list(tables.glob("error_*.csv")) and not (tables / "pareto_front.csv").exists()
    assert "<th>reference</th>" not in page  # the image sheet has no reference column
    assert "_diff.png" not in page and "_flip.png" not in page


def test_compare_gives_time_ratios_and_refuses_an_error_gate(runs, capsys):
    comp = compare_runs(runs["timing"], runs["no_reference"])
    assert len(comp.cases) == 8 and np.isfinite(comp.summary["time_ratio"]).all()
    assert set(comp.without_errors) == {"A", "B"}
    assert any("no error metrics" in n for n in comp.notes)
    assert comp.summary["flip_change"].isna().all()  # absent, never 0
    with pytest.raises(CompareError, match="cannot gate on error"):
        comp.worse_than(0.01)
    args = ["compare", str(runs["timing"]), str(runs["no_reference"])]
    assert main(args + ["--fail-above", "1e9"]) == 0
    capsys.readouterr()
    assert main(args + ["--fail-error-above", "0.01"]) == 2  # not a silent "gate passed"
    err = capsys.readouterr().err
    assert "cannot gate on error" in err and "timing-only run" in err


def test_advise_says_the_run_is_timing_only(runs, capsys):
    with pytest.raises(AdviseError, match="timing-only run"):
        advise(runs["timing"], metric="flip", bound=0.1)
    assert main(["advise", str(runs["timing"]), "--max-rmse", "0.1"]) == 2
    assert "timing-only run" in capsys.readouterr().err


BASE = {"name": "s", "scenarios": ["a.toml"], "magnifications": [1, 2], "image_sizes": [32, 64],
        "renderers": [{"name": "raycast"}], "views": [{"name": "z", "direction": [0, 0, 1]}],
        "reference": {"renderer": "raycast", "params": {"step": 0.25}}}


def test_sweep_reference_false_and_its_hash():
    on = sweep_from_dict(BASE)
    off = sweep_from_dict(dict(BASE, reference=False))
    table = sweep_from_dict(dict(BASE, reference={"enabled": False}))
    assert not on.timing_only and off.timing_only and table.timing_only
    assert sweep_hash(off) == sweep_hash(table) != sweep_hash(on)
    # sweeps written before the flag existed keep their hash (and so their runs resume)
    assert "enabled" not in on.model_dump(mode="json")["reference"]
    assert sweep_hash(on) == "cd813bf9f6a1cf460412a5eea39c1324179ae6eaffcc53ba1caa16ac98a267ce"
    assert sweep_hash(sweep_from_dict(
        dict(BASE, reference=dict(BASE["reference"], enabled=True)))) == sweep_hash(on)
    assert sweep_from_dict(off.model_dump(mode="json")).timing_only  # round trip
    with pytest.raises(ScenarioError, match="reference = false"):
        sweep_from_dict(dict(BASE, reference=True))
