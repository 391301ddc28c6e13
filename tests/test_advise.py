"""``vrbench advise``: the fastest setting under an error bound, on constructed results."""

from __future__ import annotations

import json

import pytest

from vrbench.advise import AdviseError, advise
from vrbench.cli import main
from vrbench.results import empty_row, results_frame, write_manifest, write_results

# (renderer, params) -> (frame time, FLIP on views v0, v1, v2)
SETTINGS = {
    ("quick", '{"step":2.0}'): (0.010, (0.010, 0.030, 0.012)),  # one bad view
    ("quick", '{"step":1.0}'): (0.020, (0.010, 0.015, 0.012)),
    ("careful", "{}"): (0.050, (0.004, 0.005, 0.003)),
    ("slowest", "{}"): (0.200, (0.001, 0.001, 0.001)),
}


def make_run(folder, *, fail=None, scenario="s/one"):
    rows = []
    for (name, params), (t, flips) in SETTINGS.items():
        for i, flip in enumerate(flips):
            row = empty_row()
            row.update(scenario=scenario, dataset="one", renderer=name, params=params,
                       view=f"v{i}", view_direction=json.dumps([0, 0, 1]), magnification=1.0,
                       width=64, height=64, repeats=1, time_median_s=t * (1 + 0.1 * i),
                       flip=flip, rmse=flip / 2, ssim=0.99)
            if fail == (name, params, f"v{i}"):
                row.update(flip=float("nan"), time_median_s=float("nan"),
                           error="RuntimeError: broke")
            rows.append(row)
    folder.mkdir(parents=True, exist_ok=True)
    write_results(folder / "results.parquet", results_frame(rows))
    write_manifest(folder / "manifest.json", {"sweep_name": "constructed"})
    return folder


def test_fastest_setting_under_the_bound_on_every_view(tmp_path):
    run = make_run(tmp_path / "run")
    row = advise(run, metric="flip", bound=0.02).iloc[0]
    # step 2 is faster but one view exceeds 0.02; step 1 stays under on every view
    assert row["choice"] == "quick step=1.0" and row["qualifying"] == 3
    assert row["time_s"] == pytest.approx(0.020 * (1 + 1.1 + 1.2) / 3)
    assert row["worst_error"] == pytest.approx(0.015)
    assert row["next_choice"] == "careful"
    assert row["next_slower_by"] == pytest.approx(0.050 / 0.020)
    assert row["next_worst_error"] == pytest.approx(0.005)
    assert advise(run, metric="flip", bound=0.03).iloc[0]["choice"] == "quick step=2.0"
    # the bound is inclusive; RMSE is bounded the same way
    assert advise(run, metric="rmse", bound=0.0025).iloc[0]["choice"] == "careful"


def test_a_failed_view_disqualifies_and_no_choice_is_explained(tmp_path):
    run = make_run(tmp_path / "run", fail=("quick", '{"step":1.0}', "v2"))
    row = advise(run, metric="flip", bound=0.02).iloc[0]
    assert row["choice"] == "careful" and row["next_choice"] == "slowest"
    row = advise(run, metric="flip", bound=0.0005).iloc[0]
    assert row["choice"] is None and row["qualifying"] == 0
    assert "most accurate is slowest" in row["note"]
    row = advise(run, metric="flip", bound=0.001).iloc[0]
    assert row["choice"] == "slowest" and row["next_choice"] is None
    assert "no slower setting" in row["note"]


def test_cli(tmp_path, capsys):
    run = make_run(tmp_path / "run")
    assert main(["advise", str(run), "--max-flip", "0.02", "--out", str(tmp_path / "adv")]) == 0
    out = capsys.readouterr().out
    assert "quick step=1.0" in out and "careful" in out
    assert (tmp_path / "adv.csv").is_file() and (tmp_path / "adv.md").is_file()
    assert main(["advise", str(run), "--max-flip", "-1"]) == 2
    assert "non-negative" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["advise", str(run)])  # a bound is required
    with pytest.raises(AdviseError, match="cannot bound"):
        advise(run, metric="ssim", bound=0.5)
