"""Issue 11, item 8: infinite PSNR is reported as such and left out of means; error text is
escaped (rich markup used to swallow ``[project.entry-points."vrbench.renderers"]``)."""

from __future__ import annotations

import io
import math

import pytest
from rich.console import Console
from test_report import _rows

from vrbench.report import build_report, error_table, finite_psnr_mean, print_report, write_report
from vrbench.results import empty_row, results_frame, write_manifest, write_results

MARKUP_ERROR = ('PluginError: add [project.entry-points."vrbench.renderers"] and [bold]x[/bold] '
                '<script>alert(1)</script>')


def _with_identical_images():
    df = _rows()
    rows = df.to_dict("records")
    for row in rows:
        if row["renderer"] == "volpack" and row["scenario"] == "s/a" and row["view"] == "v0":
            row["psnr"], row["rmse"] = math.inf, 0.0  # identical to the reference
    for row in rows:
        if row["renderer"] == "volpack" and row["scenario"] == "s/b":
            row["psnr"], row["rmse"] = math.inf, 0.0  # every case identical
    bad = empty_row()
    bad.update(scenario="s/b", dataset="b", renderer="raycast", params='{"step": 1.0}',
               view="v9", magnification=1.0, width=64, height=64, status="failed",
               error=MARKUP_ERROR)
    return results_frame(rows + [bad])


def test_finite_psnr_mean():
    import pandas as pd

    assert finite_psnr_mean(pd.Series([40.0, math.inf, 20.0])) == pytest.approx(30.0)
    assert finite_psnr_mean(pd.Series([math.inf, math.inf])) == math.inf
    assert math.isnan(finite_psnr_mean(pd.Series([math.nan])))


def test_infinite_psnr_is_left_out_of_the_mean_and_counted():
    e = error_table(_with_identical_images())
    a = e[(e["scenario"] == "s/a") & (e["renderer"] == "volpack")].iloc[0]
    assert a["psnr"] == pytest.approx(40.0)  # the finite ones: not inf
    assert a["psnr_identical"] == 2  # v0 at two sizes
    b = e[(e["scenario"] == "s/b") & (e["renderer"] == "volpack")].iloc[0]
    assert b["psnr"] == math.inf and b["psnr_identical"] == 4


def _run_dir(tmp_path):
    write_results(tmp_path / "results.parquet", _with_identical_images())
    write_manifest(tmp_path / "manifest.json", {"sweep_name": "t", "report": {
        "baseline": "raycast", "renderers": ["raycast", "volpack"]}})
    return tmp_path


def test_report_tables_state_the_psnr_rule_and_keep_error_text(tmp_path):
    run = _run_dir(tmp_path)
    report = build_report(run)
    assert "PSNR: mean of the finite values" in report.title("report_errors")
    buf = io.StringIO()
    print_report(report, Console(file=buf, width=400, color_system=None))
    text = buf.getvalue()
    assert '[project.entry-points."vrbench.renderers"]' in text
    assert "[bold]x[/bold]" in text
    assert "psnr_identical" in text
    write_report(run)
    md = (run / "report_errors.md").read_text()
    assert "psnr_identical" in md and "| inf |" in md


def test_html_report_escapes_error_text(tmp_path):
    from vrbench.htmlreport import write_html_report

    run = _run_dir(tmp_path)
    paths = write_html_report(run)
    html = next(p for p in paths if str(p).endswith(".html")).read_text()
    assert "<script>alert(1)</script>" not in html
    assert "&lt;script&gt;" in html
    assert "[project.entry-points." in html

