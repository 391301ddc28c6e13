"""Report tables of a run directory: Table 3, errors, ratios to the baseline, failures, cases
not run, the plot."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from vrbench.cli import main
from vrbench.report import (
    build_report,
    error_table,
    failure_table,
    frame_time_table,
    not_run_table,
    ratio_table,
    renderer_labels,
    run_baseline,
    to_markdown,
    write_report,
)
from vrbench.results import empty_row, results_frame, write_manifest, write_results


def _rows():
    """A synthetic results table: 2 scenarios x 3 renderers (raycast at 2 steps) x 2 views."""
    rng = np.random.default_rng(0)
    rows = []
    times = {("raycast", 1.0): 0.02, ("raycast", 0.5): 0.04, ("volpack", None): 0.005}
    for scen in ("s/a", "s/b"):
        for (name, step), t in times.items():
            for view in ("v0", "v1"):
                for size in (64, 128):
                    row = empty_row()
                    row.update(scenario=scen, dataset=scen[2:], renderer=name,
                               params=json.dumps({"step": step} if step else {}), view=view,
                               magnification=1.0, width=size, height=size, repeats=3,
                               time_median_s=t * (size / 64) ** 2 * (1 + 0.1 * (view == "v1")),
                               rmse=0.01 + 0.01 * rng.random(), psnr=40.0, ssim=0.99,
                               flip=0.02)
                    rows.append(row)
    bad = empty_row()
    bad.update(scenario="s/a", dataset="a", renderer="volpack", params="{}", view="v2",
               magnification=1.0, width=64, height=64, error="RuntimeError: broke")
    rows.append(bad)
    return results_frame(rows)


def test_labels_show_only_varying_params():
    df = _rows()
    labels = set(renderer_labels(df))
    assert labels == {"raycast step=1.0", "raycast step=0.5", "volpack"}


def test_frame_time_table_is_mean_over_views():
    df = _rows()
    t = frame_time_table(df)
    assert list(t.columns) == ["size", "magnification", "renderer", "s/a", "s/b"]
    row = t[(t["size"] == "128x128") & (t["renderer"] == "raycast step=1.0")].iloc[0]
    assert row["s/a"] == pytest.approx(0.02 * 4 * (1 + 1.1) / 2)
    # the failed case (no time) is left out, not counted as zero
    v = t[(t["size"] == "64x64") & (t["renderer"] == "volpack")].iloc[0]
    assert v["s/a"] == pytest.approx(0.005 * 2.1 / 2)
    assert list(t["size"].unique()) == ["64x64", "128x128"]  # ordered by pixel count


def test_error_and_ratio_tables():
    df = _rows()
    e = error_table(df)
    sub = df[(df["scenario"] == "s/b") & (df["renderer"] == "volpack")]
    got = e[(e["scenario"] == "s/b") & (e["renderer"] == "volpack")].iloc[0]
    assert got["rmse"] == pytest.approx(sub["rmse"].mean()) and got["cases"] == 4
    r = ratio_table(df, "raycast")
    assert "raycast step=0.5 / volpack" in r.columns
    assert r["raycast step=1.0 / volpack"].to_numpy() == pytest.approx(4.0)
    assert r["raycast step=0.5 / volpack"].to_numpy() == pytest.approx(8.0)
    assert len(r) == 4  # scenarios x sizes
    assert ratio_table(df[df["renderer"] != "volpack"], "raycast").empty
    # any renderer can be the baseline
    r = ratio_table(df, "volpack")
    assert r["volpack / raycast step=1.0"].to_numpy() == pytest.approx(0.25)


def _third_party_rows():
    """The synthetic table plus a renderer no core module has heard of, and cases not run."""
    rows = _rows().to_dict("records")
    for row in [r for r in rows if r["renderer"] == "volpack" and r["status"] == "ok"]:
        rows.append(dict(row, renderer="splat3000", params="{}",
                         time_median_s=row["time_median_s"] * 2))
    for scen in ("s/a", "s/b"):
        skipped = empty_row()
        skipped.update(scenario=scen, dataset=scen[2:], renderer="vtk-fixedpoint", params="{}",
                       view="v0", magnification=1.0, width=64, height=64, status="skipped",
                       reason="the vtk package is not installed: pip install vrbench[peers]")
        rows.append(skipped)
    unsupported = empty_row()
    unsupported.update(scenario="s/b", dataset="b", renderer="mip", params="{}", view="v0",
                       magnification=1.0, width=64, height=64, status="unsupported",
                       reason="shading.model = 'phong': mip supports 'none' only")
    rows.append(unsupported)
    return results_frame(rows)


def test_ratios_cover_every_renderer_and_baseline_comes_from_the_manifest(tmp_path):
    df = _third_party_rows()
    write_results(tmp_path / "results.parquet", df)
    # no manifest: the first renderer of the table is the baseline
    report = build_report(tmp_path)
    assert report.baseline == "raycast"
    assert {"raycast step=1.0 / volpack", "raycast step=1.0 / splat3000"} <= set(
        report.ratios.columns)
    assert report.ratios["raycast step=1.0 / splat3000"].to_numpy() == pytest.approx(2.0)
    assert not any("vtk-fixedpoint" in c or "mip" in c for c in report.ratios.columns)
    # the manifest's renderer order (the sweep's) decides the default ...
    write_manifest(tmp_path / "manifest.json",
                   {"report": {"baseline": None, "renderers": ["splat3000", "raycast"]}})
    assert build_report(tmp_path).baseline == "splat3000"
    # ... and the sweep's [report] baseline, recorded in the manifest, wins
    write_manifest(tmp_path / "manifest.json",
                   {"report": {"baseline": "volpack", "renderers": ["raycast", "volpack"]}})
    assert build_report(tmp_path).baseline == "volpack"
    write_manifest(tmp_path / "manifest.json",
                   {"report": {"baseline": "splat3000",
                               "renderers": ["raycast", "volpack", "splat3000"]}})
    report = build_report(tmp_path)
    assert report.baseline == "splat3000" == run_baseline(df, report.manifest)
    assert report.ratios["splat3000 / volpack"].to_numpy() == pytest.approx(2.0)
    assert report.ratios["splat3000 / raycast step=1.0"].to_numpy() == pytest.approx(0.5)
    assert "splat3000 / other renderer" in report.title("report_ratios")


def test_not_run_cases_are_a_table_not_failures():
    df = _third_party_rows()
    t = not_run_table(df)
    vtk = t[t["renderer"] == "vtk-fixedpoint"].iloc[0]
    assert vtk["status"] == "skipped" and vtk["cases"] == 2 and "pip install" in vtk["reason"]
    assert vtk["scenarios"] == "s/a, s/b"
    assert t[t["renderer"] == "mip"].iloc[0]["status"] == "unsupported"
    failures = failure_table(df)
    assert set(failures["renderer"]) == {"volpack"} and failures["failed"].sum() == 1


def test_version_1_tables_get_a_status(tmp_path):
    df = _rows().drop(columns=["status", "reason"])
    write_results(tmp_path / "results.parquet", df)
    from vrbench.results import read_results

    back = read_results(tmp_path)
    assert set(back["status"]) == {"ok", "failed"}
    assert (back.loc[back["error"].notna(), "status"] == "failed").all()
    assert build_report(tmp_path).failures["failed"].sum() == 1


def test_write_report_and_cli(tmp_path, capsys):
    write_results(tmp_path / "results.parquet", _rows())
    written = write_report(tmp_path)
    names = {p.name for p in written}
    for stem in ("report_table3_frame_times", "report_errors", "report_ratios",
                 "report_failures"):
        assert f"{stem}.csv" in names and f"{stem}.md" in names
    assert "report_speed_error.png" in names
    csv = pd.read_csv(tmp_path / "report_table3_frame_times.csv")
    assert len(csv) == 2 * 3  # sizes x renderer labels
    md = (tmp_path / "report_failures.md").read_text()
    assert "RuntimeError: broke" in md
    png = (tmp_path / "report_speed_error.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["report", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "Table 3" in out and "raycast step=0.5 / volpack" in out
    assert build_report(tmp_path).failures["failed"].sum() == 1


def test_report_of_missing_run_dir_fails_clearly(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nothing")]) == 2
    assert "vrbench run" in capsys.readouterr().err


def test_markdown_escapes_and_formats():
    df = pd.DataFrame({"a": ["x|y"], "b": [0.000012345], "c": [float("nan")]})
    md = to_markdown(df)
    assert "x\\|y" in md and "1.234e-05" in md and md.splitlines()[1] == "|---|---|---|"


def test_an_empty_ratio_table_says_why(tmp_path):
    df = _third_party_rows()
    write_results(tmp_path / "results.parquet", df[df["renderer"] != "volpack"]
                  .loc[lambda d: d["renderer"] != "splat3000"])
    report = build_report(tmp_path)
    assert report.ratios.empty
    assert report.notes == ["no frame-time ratios: no renderer besides the baseline 'raycast' "
                            "finished a case"]
    write_manifest(tmp_path / "manifest.json", {"report": {"baseline": "vtk-fixedpoint"}})
    assert build_report(tmp_path).notes == [
        "no frame-time ratios: the baseline 'vtk-fixedpoint' finished no case"]
