"""The HTML report (``RUN/report/index.html``) built from a small real run.

The run: a 16^3 sphere shell, ``raycast`` at two steps, two views, magnifications 1 and 2,
images 24 and 32 pixels wide, the reference a fine-step ``raycast`` (as in test_runner).
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import textwrap
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from shell_scene import SCENARIO, shell_sweep

from vrbench.cli import main
from vrbench.htmlreport import write_html_report
from vrbench.htmlreport.data import case_status, load_run, report_baseline
from vrbench.htmlreport.tradeoff import pareto_mask
from vrbench.results import read_results, write_manifest, write_results
from vrbench.runner import run_sweep

SWEEP = shell_sweep("tiny-report", magnifications=[1.0, 2.0], image_sizes=[24, 32])


@pytest.fixture(scope="module")
def real_run(tmp_path_factory) -> Path:
    """A finished run directory (16 cases) and its report, built once for this module."""
    root = tmp_path_factory.mktemp("htmlreport")
    (root / "shell.toml").write_text(SCENARIO)
    (root / "sweep.toml").write_text(SWEEP)
    run_sweep(root / "sweep.toml", root / "run", reference_dir=root / "refs", progress=False)
    assert main(["report", str(root / "run")]) == 0
    return root / "run"


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.images, self.links = [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.images.append(a.get("src"))
        if tag == "a" and a.get("href") and not a["href"].startswith("#"):
            self.links.append(a["href"])


def _page_links(index: Path) -> _Links:
    p = _Links()
    p.feed(index.read_text())
    return p


def test_page_links_only_existing_relative_files(real_run):
    index = real_run / "report" / "index.html"
    links = _page_links(index)
    assert len(links.images) >= 8  # charts, thumbnails, difference and FLIP maps
    for target in links.images + links.links:
        assert target and not re.match(r"^[a-z]+:|^/", target), f"not a relative link: {target}"
        assert (index.parent / target).is_file(), f"the page links {target}, which is missing"
    charts = [t for t in links.images if t.startswith("figures/")]
    for name in ("figure1_time_vs_magnification", "figure2_time_vs_size", "speed_vs_flip",
                 "speed_vs_one_minus_ssim", "speed_accuracy_summary", "view_sphere",
                 "counters_vs_time"):
        assert f"figures/{name}.png" in charts, f"{name} missing from the page"
    for png in (index.parent / "figures").glob("*.png"):
        assert png.with_suffix(".svg").is_file()
    for csv in (index.parent / "tables").glob("*.csv"):
        assert csv.with_suffix(".md").is_file()
    text = index.read_text()
    assert "tiny-report" in text and "Cases by status" in text
    # the image sheet: a thumbnail per renderer, copied into the report (which so needs
    # nothing of the run's images/), with both maps
    assert not [t for t in links.images + links.links if t.startswith("../")]
    maps = [t for t in links.images if t.startswith("images/")]
    thumbs = [t for t in maps if not t.endswith(("_diff.png", "_flip.png"))]
    assert len(thumbs) == 3  # reference + 2 renderer labels, one scenario
    assert sum(t.endswith("_diff.png") for t in maps) == 2
    assert sum(t.endswith("_flip.png") for t in maps) == 2


def test_tables_agree_with_results(real_run):
    df = read_results(real_run)
    tables = real_run / "report" / "tables"
    t3 = pd.read_csv(tables / "table3_frame_time.csv")
    assert len(t3) == 2 * 2 * 2  # labels x sizes x magnifications, one scenario
    for _, row in t3.iterrows():
        step = json.loads(row["params"])["step"]
        w = int(row["size"].split("x")[0])
        sub = df[(df["params"].map(lambda p: json.loads(p)["step"]) == step)
                 & (df["width"] == w) & (df["magnification"] == row["magnification"])]
        assert row["views"] == len(sub) == 2
        assert row["mean"] == pytest.approx(sub["time_median_s"].mean(), rel=1e-12)
        assert row["std"] == pytest.approx(sub["time_median_s"].std(), rel=1e-9)
        assert row["min"] == pytest.approx(sub["time_median_s"].min(), rel=1e-12)
        assert row["renderer_label"] == f"raycast step={step}"
    flip = pd.read_csv(tables / "error_flip.csv")
    assert flip["mean"].sum() == pytest.approx(
        df.groupby(["params", "width", "magnification"])["flip"].mean().sum(), rel=1e-12)
    counts = pd.read_csv(tables / "case_status.csv")
    assert counts["ok"].sum() == len(df) == counts["total"].sum()
    setup = pd.read_csv(tables / "setup_prepare_compile.csv")
    assert setup["compile_s"].sum() == pytest.approx(
        df.groupby("params")["compile_s"].mean().sum())
    slopes = pd.read_csv(tables / "figure2_slopes.csv")
    sub = df[df["magnification"] == 1.0].groupby(["params", "width"])["time_median_s"].mean()
    for params, g in sub.groupby(level=0):
        px = np.array([w * w for w in g.index.get_level_values(1)], float)
        expect = np.polyfit(np.log(px), np.log(g.to_numpy()), 1)[0]
        label = f"raycast step={json.loads(params)['step']}"
        got = slopes.loc[slopes["renderer_label"] == label, "slope"].iloc[0]
        assert got == pytest.approx(expect)


def test_missing_images_degrade_to_a_note(real_run, tmp_path):
    copy = tmp_path / "copied"
    copy.mkdir()
    for name in ("results.parquet", "manifest.json"):
        shutil.copy(real_run / name, copy / name)
    index = write_html_report(copy)[0]
    text = index.read_text()
    assert "are not in the run directory" in text
    for target in _page_links(index).images:
        assert (index.parent / target).is_file(), target


def test_status_column_and_manifest_baseline_are_used(real_run, tmp_path):
    df = read_results(real_run)
    df["status"] = "ok"
    df.loc[df.index[:3], "status"] = "skipped"
    df.loc[df.index[3], "status"] = "unsupported"
    run = tmp_path / "with_status"
    write_results(run / "results.parquet", df)
    manifest = json.loads((real_run / "manifest.json").read_text())
    write_manifest(run / "manifest.json", dict(manifest, report={"baseline": "raycast"}))
    data = load_run(run)
    assert (data.df["status"] == "skipped").sum() == 3 and len(data.ok) == len(df) - 4
    write_html_report(run)
    counts = pd.read_csv(run / "report" / "tables" / "case_status.csv")
    assert counts["skipped"].sum() == 3 and counts["unsupported"].sum() == 1
    t3 = pd.read_csv(run / "report" / "tables" / "table3_frame_time.csv")
    assert t3["views"].sum() == len(df) - 4  # skipped cases are left out of the means


def test_status_from_error_column_and_baseline_fallback():
    df = pd.DataFrame({"error": [None, "RuntimeError: x", np.nan]})
    assert list(case_status(df)) == ["ok", "failed", "ok"]
    assert report_baseline({}, ["b", "a"]) == "b"
    assert report_baseline({"report": {"baseline": "a"}}, ["b", "a"]) == "a"
    assert report_baseline({"report": {"baseline": "gone"}}, ["b", "a"]) == "b"


def test_pareto_mask():
    t = np.array([1.0, 2.0, 3.0, 2.5, np.nan])
    e = np.array([0.3, 0.1, 0.05, 0.2, 0.0])
    assert list(pareto_mask(t, e)) == [True, True, True, False, False]


CHECK_SCRIPT = textwrap.dedent("""
    <script>
    window.__errors = [];
    window.addEventListener('error', e => window.__errors.push(String(e.message || e)), true);
    window.addEventListener('load', () => {
      const imgs = [...document.images];
      const bad = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src);
      document.body.setAttribute('data-images', String(imgs.length));
      document.body.setAttribute('data-broken', JSON.stringify(bad));
      document.body.setAttribute('data-errors', JSON.stringify(window.__errors));
    });
    </script>
    """)

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run",
                  "--allow-file-access-from-files", "--virtual-time-budget=15000"]


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def test_page_in_headless_browser(real_run, tmp_path):
    browser = _chromium()
    if browser is None:
        pytest.skip("chromium is not installed (Debian: apt-get install -y chromium); the "
                    "page's links are still checked by test_page_links_only_existing_relative_"
                    "files")
    report = real_run / "report"
    check = report / "_browser_check.html"
    check.write_text(CHECK_SCRIPT + (report / "index.html").read_text())
    try:
        dom = subprocess.run([browser, *CHROMIUM_FLAGS, "--enable-logging=stderr", "--v=0",
                              "--dump-dom", check.as_uri()], capture_output=True, text=True,
                             timeout=180)
    finally:
        check.unlink()
    body = re.search(r"<body([^>]*)>", dom.stdout)
    assert body, f"no DOM from chromium: {dom.stderr[-2000:]}"
    attrs = dict(re.findall(r'(data-[a-z]+)="([^"]*)"', body.group(1)))
    assert int(attrs["data-images"]) >= 8
    broken = json.loads(attrs["data-broken"].replace("&quot;", '"'))
    assert broken == [], f"broken images in the browser: {broken}"
    assert json.loads(attrs["data-errors"].replace("&quot;", '"')) == []
    console = [ln for ln in dom.stderr.splitlines() if "CONSOLE" in ln and "ERROR" in ln.upper()]
    assert console == [], console

    shot = tmp_path / "page.png"
    subprocess.run([browser, *CHROMIUM_FLAGS, f"--screenshot={shot}", "--window-size=1400,3000",
                    (report / "index.html").as_uri()], capture_output=True, timeout=180)
    assert shot.is_file(), "chromium wrote no screenshot"
    import matplotlib.image as mpimg

    pixels = np.asarray(mpimg.imread(shot))[..., :3]
    assert pixels.shape[:2] == (3000, 1400)
    not_white = (pixels < 0.95).any(axis=2).mean()
    assert not_white > 0.02, f"the screenshot is nearly blank ({not_white:.1%} non-white)"
    assert len(np.unique((pixels * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 50


def test_run_without_error_metrics_shows_times_only(real_run, tmp_path):
    df = read_results(real_run)
    for m in ("rmse", "psnr", "ssim", "flip"):
        df[m] = float("nan")
    run = tmp_path / "timing_only"
    write_results(run / "results.parquet", df)
    index = write_html_report(run)[0]
    text = index.read_text()
    assert "shows frame times only" in text
    assert not (run / "report" / "figures" / "speed_vs_flip.png").exists()
    assert (run / "report" / "figures" / "figure2_time_vs_size.png").is_file()
    for target in _page_links(index).images:
        assert (index.parent / target).is_file(), target
