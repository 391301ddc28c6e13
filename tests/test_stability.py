"""Stability sweeps: the committed sweep files, their axes, the temporal metric, failure maps.

``test_small_stability_sweeps_run_end_to_end`` runs small versions (16x16 images, a few views,
Marschner-Lobb only) of every sweep in ``scenarios/stability/`` with ``vrbench run``'s runner
and builds their HTML reports.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vrbench import stability
from vrbench.capabilities import Capabilities, SamplingParameter
from vrbench.views import parse_waypoint, path_views

SWEEPS = Path(__file__).resolve().parents[1] / "scenarios" / "stability"


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


def _to_toml(raw: dict) -> str:
    lines = [f"{k} = {_toml_value(v)}" for k, v in raw.items()
             if not isinstance(v, dict) and not (isinstance(v, list) and v
                                                 and isinstance(v[0], dict))]
    for k, v in raw.items():
        if isinstance(v, dict):
            lines += [f"\n[{k}]"] + [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for item in v:
                lines += [f"\n[[{k}]]"] + [f"{kk} = {_toml_value(vv)}" for kk, vv in item.items()]
    return "\n".join(lines) + "\n"


def _load(name: str) -> dict:
    with open(SWEEPS / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


def small_sweep(tmp_path: Path, name: str, *, views=None, magnifications=None) -> Path:
    """A small copy of ``scenarios/stability/NAME.toml``: 16x16, Marschner-Lobb only."""
    raw = _load(name)
    raw["scenarios"] = [str((SWEEPS / s).resolve()) for s in raw["scenarios"]
                        if "marschner_lobb" in s]
    raw["image_sizes"] = [16]
    if views is not None:
        raw["views"] = [v for v in raw["views"] if v["name"] in views]
        assert len(raw["views"]) == len(views)
    if magnifications is not None:
        raw["magnifications"] = magnifications
    path = tmp_path / f"{name}.toml"
    path.write_text(_to_toml(raw))
    return path


# -- the committed sweep files ------------------------------------------------------------------
def _directions(raw: dict) -> np.ndarray:
    return np.array([v["direction"] for v in raw["views"]])


def test_view_angle_sweep_is_the_generated_path_in_one_degree_steps():
    raw = _load("view_angle")
    dirs = _directions(raw)
    expected = path_views([parse_waypoint(w) for w in ("axis-x", "edge-45", "diagonal")],
                          step_deg=1)
    np.testing.assert_allclose(dirs, expected, atol=1e-12)
    steps = np.degrees(np.arccos(np.clip(np.sum(dirs[1:] * dirs[:-1], axis=1), -1, 1)))
    assert steps.max() <= 1.0 + 1e-9 and np.allclose(steps[:45], 1.0)
    angles = [stability.off_axis_deg(d) for d in dirs]
    assert angles[0] == 0 and math.isclose(angles[45], 45.0, abs_tol=1e-9)
    assert math.isclose(angles[-1], math.degrees(math.acos(1 / math.sqrt(3))), abs_tol=1e-9)
    assert np.all(np.diff(angles) > 0)  # monotonic: the report's x axis


def test_animation_sweep_is_61_frames_from_30_to_60_degrees():
    raw = _load("animation")
    names = [v["name"] for v in raw["views"]]
    assert names == [f"frame-{i:03d}" for i in range(61)]
    az = np.degrees(np.arctan2(_directions(raw)[:, 1], _directions(raw)[:, 0]))
    np.testing.assert_allclose(az, np.linspace(30, 60, 61), atol=1e-9)
    # both sheet/slice orientations of the renderers that have them
    params = {r["name"]: r.get("params", {}) for r in raw["renderers"]}
    assert set(params["splat"]["sheets"]) == {"image-aligned", "object-aligned"}
    assert set(params["texslice"]["slicing"]) == {"view-aligned", "object-aligned"}


def test_sampling_sweep_tables_come_from_the_declared_capabilities():
    raw = _load("sampling")
    from vrbench.plugins import default_renderer_registry

    text = stability.sampling_renderer_tables([0.25, 0.35, 0.5, 0.71, 1, 1.41, 2],
                                              default_renderer_registry())
    generated = tomllib.loads(text)["renderers"]
    assert raw["renderers"] == generated
    for r in generated:  # every value is 0.25 .. 2 voxels of the renderer's own parameter
        cls = default_renderer_registry().get(r["name"])
        (name, values), = r["params"].items()
        assert name == cls.capabilities.sampling.name
        assert all(0.25 <= stability.sample_spacing(cls, {name: v}) <= 2 for v in values)


def test_precision_sweep_covers_the_bit_depths():
    params = {r["name"]: r.get("params", {}) for r in _load("precision")["renderers"]}
    assert params["texslice"]["framebuffer_bits"] == [8, 10, 12, 16, "float"]
    assert set(params["shearwarp"]["precision"]) == {"uint8", "float32"}
    assert _load("magnification")["magnifications"][0] == 1
    assert _load("magnification")["magnifications"][-1] == 16


# -- axes and capabilities ----------------------------------------------------------------------
def test_sampling_parameter_converts_between_value_and_spacing():
    per_voxel = SamplingParameter(name="upsample", unit="per-voxel", integer=True)
    assert per_voxel.spacing(4) == 0.25 and per_voxel.value(0.5) == 2
    assert per_voxel.value(2.0) is None and per_voxel.value(0.35) is None
    voxels = SamplingParameter(name="step")
    assert voxels.spacing(0.5) == 0.5 and voxels.value(1.41) == 1.41
    assert Capabilities().sampling is None


def test_sample_spacing_uses_the_declared_parameter_or_its_default():
    from vrbench.plugins import default_renderer_registry

    reg = default_renderer_registry()
    assert stability.sample_spacing(reg.get("raycast"), {"step": 0.5}) == 0.5
    assert stability.sample_spacing(reg.get("raycast"), {}) == 1.0  # the default
    assert stability.sample_spacing(reg.get("shearwarp"), {"upsample": 4}) == 0.25
    assert stability.sample_spacing(reg.get("reference"), {"step": 0.25}) is None


def test_off_axis_angle():
    assert stability.off_axis_deg((0, 0, -1)) == 0
    assert math.isclose(stability.off_axis_deg((1, -1, 0)), 45.0)
    with pytest.raises(ValueError, match="non-zero"):
        stability.off_axis_deg((0, 0, 0))


# -- failure regions on made-up cases -----------------------------------------------------------
def _cases(rows) -> pd.DataFrame:
    df = pd.DataFrame(rows, columns=["method", "view", "off_axis_deg", "magnification",
                                     "spacing", "rmse"])
    return df.assign(scenario="s", width=16, height=16, family="shear-warp", label=df["method"])


def test_failure_regions_find_the_onset_along_each_axis():
    rows = []
    for i, a in enumerate(range(0, 50, 5)):  # an angle axis: 10 views over 45 degrees
        for m in (1.0, 2.0, 4.0):
            for s in (0.5, 1.0):
                bad_a = a >= 30
                bad_m = m >= 4
                rows.append(("sw", f"v{i}", float(a), m, s,
                             0.01 * (2 if bad_a else 1) * (3 if bad_m else 1)))
                rows.append(("flat", f"v{i}", float(a), m, s, 0.01))
    regions = stability.failure_regions(stability.failure_cases(_cases(rows),
                                                                tolerance="own-benign"))
    sw = regions.set_index("method").loc["sw"]
    assert sw["fails_from_off_axis_deg"] == 30 and sw["fails_from_magnification"] == 4
    assert pd.isna(sw["fails_from_spacing"])
    assert "Nyquist" in sw["paper_claim"]
    flat = regions.set_index("method").loc["flat"]
    assert flat["failing"] == 0 and pd.isna(flat["fails_from_off_axis_deg"])
    with pytest.raises(ValueError, match="positive"):
        stability.failure_cases(_cases(rows), factor=0)


def test_without_an_angle_axis_each_view_is_its_own_benign_condition():
    rows = [("m", "a", 10.0, 1.0, 1.0, 0.01), ("m", "a", 10.0, 8.0, 1.0, 0.011),
            ("m", "b", 30.0, 1.0, 1.0, 0.05), ("m", "b", 30.0, 8.0, 1.0, 0.2)]
    fails = stability.failure_cases(_cases(rows), tolerance="own-benign")
    assert not stability.has_angle_axis(fails)
    assert list(fails["ratio"].round(3)) == [1.0, 1.1, 1.0, 4.0]
    region = stability.failure_regions(fails).iloc[0]
    # one of the two views at magnification 8 fails (ratio 4.0 > 1.5): half of them
    assert region["fails_from_magnification"] == 8 and region["failing"] == 1


def _shared_error_rows():
    """Two methods whose error grows with magnification alike (a reference the grid cannot
    reach); ``sw`` is also 2x worse from 30 degrees off-axis."""
    rows = []
    for i, a in enumerate(range(0, 50, 5)):
        for m in (1.0, 4.0, 16.0):
            shared = 0.02 * m ** 0.5
            rows.append(("ray", f"v{i}", float(a), m, 1.0, shared))
            rows.append(("sw", f"v{i}", float(a), m, 1.0, shared * (2 if a >= 30 else 1.1)))
    return rows


def test_best_method_tolerance_cancels_error_every_method_shares():
    cases = _cases(_shared_error_rows())
    own = stability.failure_regions(stability.failure_cases(cases, tolerance="own-benign"))
    own = own.set_index("method")
    assert own.loc["ray", "fails_from_magnification"] == 4  # the old rule flags the shared rise
    best = stability.failure_cases(cases)  # best-method is the default
    assert best.attrs["tolerance"] == "best-method"
    reg = stability.failure_regions(best).set_index("method")
    assert reg.loc["ray", "failing"] == 0 and pd.isna(reg.loc["ray", "fails_from_magnification"])
    assert reg.loc["sw", "fails_from_off_axis_deg"] == 30
    assert pd.isna(reg.loc["sw", "fails_from_magnification"])
    assert reg.loc["sw", "worst_against"] == "ray"
    assert set(best.loc[best["method"] == "sw", "baseline_method"]) == {"ray"}
    assert np.allclose(best.loc[best["method"] == "ray", "ratio"], 1.0)


def test_best_method_pools_by_sampling_distance_and_floor():
    rows = [("a", "v", 0.0, 1.0, 1.0, 0.010), ("b", "v", 0.0, 1.0, 1.0, 0.030),
            ("a", "v", 0.0, 1.0, 2.0, 0.040), ("b", "v", 0.0, 1.0, 2.0, 0.050),
            ("c", "v", 0.0, 1.0, np.nan, 0.012),   # no sampling distance: in every pool
            ("a", "w", 0.0, 1.0, 1.0, 0.0010), ("b", "w", 0.0, 1.0, 1.0, 0.0040)]
    f = stability.failure_cases(_cases(rows)).set_index(["method", "view", "spacing"])
    assert f.loc[("b", "v", 1.0), "baseline_method"] == "a"
    assert f.loc[("b", "v", 1.0), "ratio"] == pytest.approx(3.0)
    # at spacing 2 the best is c (no sampling distance, 0.012), not a at spacing 1
    assert f.loc[("a", "v", 2.0), "baseline_method"] == "c"
    assert f.loc[("c", "v", np.nan), "ratio"] == pytest.approx(1.2)
    # 4x the best, but an RMSE of 0.004 is under the floor (0.005): no failure
    assert f.loc[("b", "w", 1.0), "ratio"] == pytest.approx(4.0)
    assert not f.loc[("b", "w", 1.0), "fails"]
    assert stability.failure_cases(_cases(rows), floor=0.0).set_index(
        ["method", "view", "spacing"]).loc[("b", "w", 1.0), "fails"]
    with pytest.raises(ValueError, match="unknown failure tolerance"):
        stability.failure_cases(_cases(rows), tolerance="best")
    with pytest.raises(ValueError, match="floor"):
        stability.failure_cases(_cases(rows), floor=-1)
    assert "0.005" in stability.tolerance_text()


# -- end to end ---------------------------------------------------------------------------------
#: The small versions: views, magnifications and (where a sweep has many parameter points) the
#: renderers kept; every sweep keeps Marschner-Lobb only and 16x16 images.
SMALL = {
    "view_angle": {"views": [f"path-{i:03d}" for i in (0, 15, 30, 45, 60, 81)]},
    "magnification": {"views": ["random-00"], "magnifications": [1.0, 16.0],
                      "renderers": ["raycast", "shearwarp"]},
    "sampling": {"views": ["random-00"], "renderers": ["raycast", "shearwarp"]},
    "precision": {"views": ["random-00"]},
    "animation": {"views": [f"frame-{i:03d}" for i in range(28, 35)]},
    "failure_map": {"views": ["path-000", "path-005"], "magnifications": [1.0, 16.0],
                    "renderers": ["shearwarp"]},
}


@pytest.fixture(scope="module")
def small_runs(tmp_path_factory):
    from vrbench.htmlreport import write_html_report
    from vrbench.htmlreport.data import load_run
    from vrbench.htmlreport.outputs import Outputs
    from vrbench.htmlreport.stability import stability_section
    from vrbench.runner import run_sweep

    tmp = tmp_path_factory.mktemp("stability")
    runs = {}
    for name, opts in SMALL.items():
        opts = dict(opts)
        renderers = opts.pop("renderers", None)
        sweep = small_sweep(tmp, name, **opts)
        # a reference dir per run: every reference is previewed in its run (frame-030 is path-045)
        res = run_sweep(sweep, tmp / f"run-{name}", reference_dir=tmp / f"refs-{name}",
                        progress=False,
                        isolation=False, renderers=renderers)
        run_dir = tmp / f"run-{name}"
        if name == "animation":  # the whole report once: the section is hooked into it
            write_html_report(run_dir)
        else:  # the stability section alone (the rest of the report is tested elsewhere)
            html = stability_section(load_run(run_dir), Outputs(run_dir / "report"))
            (run_dir / "report" / "index.html").write_text("<h2>Where methods fail</h2>" + html)
        runs[name] = (run_dir, res.results)
    return runs


def test_small_stability_sweeps_run_end_to_end(small_runs):
    for name, (run_dir, df) in small_runs.items():
        assert set(df["status"]) == {"ok"}, (name, df.loc[df["status"] != "ok", "error"])
        assert df["rmse"].notna().all(), name
        page = (run_dir / "report" / "index.html").read_text()
        assert "Where methods fail" in page and "Failure map" in page, name
        # the tolerance is stated: the best-method rule and its absolute floor
        assert "Tolerance (best-method)" in page and "floor 0.005" in page, name
        regions = pd.read_csv(run_dir / "report" / "tables" / "failure_regions.csv")
        assert regions["paper_claim"].notna().all() and len(regions), name
    figures = {n: {p.name for p in (d / "report" / "figures").glob("*.png")}
               for n, (d, _) in small_runs.items()}
    assert "stability_view_angle.png" in figures["view_angle"]
    assert "stability_magnification.png" in figures["magnification"]
    assert "stability_sampling.png" in figures["sampling"]
    assert "stability_settings.png" in figures["precision"]
    assert {"stability_temporal_rmse.png", "stability_luminance_jump.png"} <= figures["animation"]
    assert all("failure_map.png" in f for f in figures.values())


def test_temporal_metric_of_each_animation(small_runs):
    run_dir, df = small_runs["animation"]
    summary = pd.read_csv(run_dir / "report" / "tables" / "temporal_summary.csv")
    pairs = pd.read_csv(run_dir / "report" / "tables" / "temporal_pairs.csv")
    assert len(summary) == df.groupby(["renderer", "params"]).ngroups
    assert (summary["frames"] == 7).all() and summary["missing"].isna().all()
    assert len(pairs) == 6 * len(summary)
    assert np.isfinite(summary[["temporal_rmse_mean", "temporal_rmse_max",
                                "max_luminance_jump"]].to_numpy()).all()
    # reproducible from the run directory
    again, _ = stability.temporal_metrics(run_dir)
    np.testing.assert_allclose(again["temporal_rmse_max"], summary["temporal_rmse_max"])


def test_temporal_metric_is_zero_for_the_reference_itself_and_sees_a_swapped_frame(small_runs):
    """Point one sequence's images at the run's reference previews: the change matches the
    reference's exactly. Swapping two frames (a pop) makes it non-zero at those frames."""
    from vrbench.case_images import reference_image_stem

    run_dir, df = small_runs["animation"]
    seq = df[df["params"] == df["params"].iloc[0]].copy()
    seq = seq[seq["renderer"] == seq["renderer"].iloc[0]]

    def ref_exr(row):
        case = type("C", (), dict(view=row["view"], magnification=row["magnification"],
                                  width=row["width"], height=row["height"]))
        stem = reference_image_stem(row["scenario"], row["reference_renderer"],
                                    json.loads(row["reference_params"]), case)
        # the folder's name depends on which reference parameters the sweep sets: find it
        found = sorted((run_dir / stem.parent.parent).glob(f"_reference-*/{stem.name}.exr"))
        assert len(found) == 1, found
        return found[0].relative_to(run_dir).as_posix()

    seq["image"] = [ref_exr(r) for _, r in seq.iterrows()]
    assert all((run_dir / p).is_file() for p in seq["image"])
    summary, pairs = stability.temporal_metrics(run_dir, seq)
    assert len(summary) == 1 and summary["temporal_rmse_max"].iloc[0] < 1e-6
    np.testing.assert_allclose(pairs["luminance_jump"], pairs["reference_luminance_jump"],
                               atol=1e-7)
    swapped = seq.copy()
    order = swapped.sort_values("view").index
    a, b = order[3], order[4]
    swapped.loc[[a, b], "image"] = swapped.loc[[b, a], "image"].to_numpy()
    summary, pairs = stability.temporal_metrics(run_dir, swapped)
    assert summary["temporal_rmse_max"].iloc[0] > 1e-3
    assert summary["temporal_rmse_max_frame"].iloc[0] in (30, 31, 32)
