"""``vrbench compare``: ratios and error changes on constructed runs with known answers."""

from __future__ import annotations

import json

import pytest

from vrbench.cli import main
from vrbench.compare import CompareError, check_comparable, compare_runs
from vrbench.results import empty_row, results_frame, write_manifest, write_results

MANIFEST = {"machine": {"hostname": "ci-1", "cpu_model": "Test CPU 3000", "cpu_count": 8,
                        "machine": "x86_64"},
            "numba": {"num_threads": 8}, "sweep_name": "constructed"}


def make_run(folder, *, scale=None, flip_shift=None, fail=None, manifest=None):
    """Two scenarios x renderers fast/slow x views v0, v1: times and FLIP set per case.

    ``scale`` / ``flip_shift`` map (renderer, scenario) to a time factor / FLIP offset;
    ``fail`` is a (renderer, scenario, view) made to fail.
    """
    scale, flip_shift = scale or {}, flip_shift or {}
    rows = []
    for scen in ("s/one", "s/two"):
        for name, base in (("fast", 0.01), ("slow", 0.04)):
            for i, view in enumerate(("v0", "v1")):
                row = empty_row()
                row.update(scenario=scen, dataset=scen[2:], renderer=name, params="{}",
                           view=view, view_direction=json.dumps([0, 0, 1]), magnification=1.0,
                           width=64, height=64, repeats=3,
                           time_median_s=base * (1 + i) * scale.get((name, scen), 1.0),
                           flip=0.05 + 0.01 * i + flip_shift.get((name, scen), 0.0),
                           rmse=0.01, ssim=0.99, prepare_s=0.1, compile_s=0.2)
                if fail == (name, scen, view):
                    row.update(time_median_s=float("nan"), flip=float("nan"),
                               error="RuntimeError: broke")
                rows.append(row)
    folder.mkdir(parents=True, exist_ok=True)
    write_results(folder / "results.parquet", results_frame(rows))
    write_manifest(folder / "manifest.json", MANIFEST if manifest is None else manifest)
    return folder


def test_ratio_and_error_change_per_renderer_and_scenario(tmp_path):
    a = make_run(tmp_path / "a")
    b = make_run(tmp_path / "b", scale={("slow", "s/two"): 1.2},
                 flip_shift={("fast", "s/one"): 0.01})
    comp = compare_runs(a, b)
    s = comp.summary.set_index(["renderer", "scenario"])
    assert s.loc[("slow", "s/two"), "time_ratio"] == pytest.approx(1.2)
    assert s.loc[("slow", "s/one"), "time_ratio"] == pytest.approx(1.0)
    assert s.loc[("fast", "s/one"), "flip_change"] == pytest.approx(0.01)
    assert s.loc[("fast", "s/two"), "flip_change"] == pytest.approx(0.0)
    assert (s["cases"] == 2).all() and len(comp.cases) == 8
    assert list(comp.slower_than(1.1)["renderer"]) == ["slow"]


def test_gate_exit_codes(tmp_path, capsys):
    a = make_run(tmp_path / "a")
    b = make_run(tmp_path / "b", scale={("slow", "s/two"): 1.2},
                 flip_shift={("fast", "s/one"): 0.01})
    assert main(["compare", str(a), str(b)]) == 0  # no gate: report only
    assert main(["compare", str(a), str(b), "--fail-above", "1.10"]) == 1
    assert "slow on s/two is 1.200x" in capsys.readouterr().err
    assert main(["compare", str(a), str(b), "--fail-above", "1.25"]) == 0
    assert main(["compare", str(a), str(b), "--fail-error-above", "0.005"]) == 1
    assert "flip rose by 0.01" in capsys.readouterr().err
    assert main(["compare", str(a), str(b), "--fail-error-above", "0.02"]) == 0
    assert main(["compare", str(a), str(b), "--fail-above", "1.25", "--fail-error-above",
                 "0.02", "--out", str(tmp_path / "cmp")]) == 0
    assert (tmp_path / "cmp" / "compare_summary.csv").is_file()
    assert main(["compare", str(a), str(a), "--fail-above", "1.0"]) == 0  # ratio 1 passes


def test_a_case_that_stops_finishing_fails_the_gate(tmp_path, capsys):
    a = make_run(tmp_path / "a")
    b = make_run(tmp_path / "b", fail=("fast", "s/one", "v1"))
    comp = compare_runs(a, b)
    assert len(comp.newly_failed) == 1 and len(comp.cases) == 7
    assert main(["compare", str(a), str(b), "--fail-above", "2"]) == 1
    assert "finished in A but is failed in B" in capsys.readouterr().err


def test_refuses_other_machines_and_threads_unless_asked(tmp_path, capsys):
    a = make_run(tmp_path / "a")
    other = dict(MANIFEST, machine=dict(MANIFEST["machine"], cpu_model="Other CPU"))
    b = make_run(tmp_path / "b", manifest=other)
    with pytest.raises(CompareError, match="cpu_model"):
        compare_runs(a, b)
    assert main(["compare", str(a), str(b), "--fail-above", "1.1"]) == 2
    assert "--cross-machine" in capsys.readouterr().err
    assert main(["compare", str(a), str(b), "--cross-machine", "--fail-above", "1.1"]) == 0
    threads = make_run(tmp_path / "c", manifest=dict(MANIFEST, numba={"num_threads": 4}))
    with pytest.raises(CompareError, match="num_threads"):
        compare_runs(a, threads)
    # another host with the same hardware and threads compares, with a note
    host = dict(MANIFEST, machine=dict(MANIFEST["machine"], hostname="ci-2"))
    assert check_comparable(MANIFEST, host) == ["hostname 'ci-1' vs 'ci-2'"]
    with pytest.raises(CompareError, match="no manifest"):
        check_comparable(MANIFEST, {})


def test_runs_without_common_cases_are_refused(tmp_path, capsys):
    a = make_run(tmp_path / "a")
    b = make_run(tmp_path / "b")
    from vrbench.results import read_results

    df = read_results(b)
    df["scenario"] = "s/other"
    write_results(b / "results.parquet", df)
    assert main(["compare", str(a), str(b)]) == 2
    assert "no case finished in both" in capsys.readouterr().err
    assert main(["compare", str(a), str(tmp_path / "nowhere")]) == 2
