"""Sweep files: structure, rejections naming the field, parameter grids, hashing."""

from __future__ import annotations

import math

import pytest

from vrbench.scenario import ScenarioError
from vrbench.sweep import RendererSpec, Sweep, load_sweep, sweep_from_dict, sweep_hash


def base(**extra) -> dict:
    raw = {"name": "s", "scenarios": ["a.toml"], "magnifications": [1, 2],
           "image_sizes": [32, 64], "renderers": [{"name": "raycast"}],
           "views": [{"name": "z", "direction": [0, 0, 1]}]}
    raw.update(extra)
    return raw


def problems(raw: dict) -> str:
    with pytest.raises(ScenarioError) as info:
        sweep_from_dict(raw, source="sweep.toml")
    text = str(info.value)
    assert text.startswith("sweep.toml:")
    return text


def test_minimal_sweep_defaults():
    s = sweep_from_dict(base())
    assert s.repeats == 3 and s.reference.renderer == "reference"
    assert s.renderers[0].param_grid() == [{}]


def test_param_grid_is_the_cartesian_product_in_file_order():
    r = RendererSpec(name="raycast", params={"step": [0.5, 1.0], "jitter": True,
                                             "mode": ["a", "b", "c"]})
    grid = r.param_grid()
    assert len(grid) == 6
    assert grid[0] == {"step": 0.5, "jitter": True, "mode": "a"}
    assert grid[1]["mode"] == "b" and grid[3]["step"] == 1.0
    assert all(g["jitter"] is True for g in grid)
    assert len({tuple(g.items()) for g in grid}) == 6


@pytest.mark.parametrize("field, value, expect", [
    ("image_sizes", [64, -128], "image_sizes[1]"),
    ("image_sizes", [0], "image_sizes[0]"),
    ("image_sizes", [], "image_sizes"),
    ("magnifications", [0], "magnifications[0]"),
    ("scenarios", [], "scenarios"),
    ("repeats", 0, "repeats"),
    ("views", [], "views"),
    ("renderers", [{"name": "raycast", "params": {"step": []}}], "renderers[0].params.step"),
    ("scenarios", ["a.toml", "a.toml"], "scenarios"),
])
def test_rejections_name_the_field(field, value, expect):
    text = problems(base(**{field: value}))
    assert f"\n  {expect}" in text, text


def test_non_unit_view_is_rejected_with_a_normalised_suggestion():
    text = problems(base(views=[{"name": "v", "direction": [1, 1, 0]}]))
    assert "views[0].direction" in text and "normalise" in text
    assert "0.707106781187" in text


def test_nearly_unit_view_is_accepted():
    d = [0.6, 0.8 + 4e-7, 0.0]
    assert math.isclose(math.hypot(*d), 1.0, abs_tol=1e-6)
    sweep_from_dict(base(views=[{"name": "v", "direction": d}]))


def test_duplicate_view_names_are_rejected():
    text = problems(base(views=[{"name": "v", "direction": [0, 0, 1]},
                                {"name": "v", "direction": [1, 0, 0]}]))
    assert "\n  views:" in text and "'v'" in text


def test_unknown_field_is_rejected():
    text = problems(base(repeat=3))
    assert "repeat: unknown field" in text and "did you mean 'repeats'" in text


def test_load_resolves_scenarios_against_the_sweep_file(tmp_path):
    (tmp_path / "sw").mkdir()
    f = tmp_path / "sw" / "sweep.toml"
    f.write_text('name = "s"\nscenarios = ["../a.toml", "b.toml"]\nmagnifications = [1]\n'
                 'image_sizes = [8]\n[[renderers]]\nname = "raycast"\n'
                 '[[views]]\nname = "z"\ndirection = [0, 0, 1]\n')
    s = load_sweep(f)
    assert s.scenario_paths() == [tmp_path / "a.toml", tmp_path / "sw" / "b.toml"]
    assert s.scenario_paths(tmp_path) == [tmp_path.parent / "a.toml", tmp_path / "b.toml"]
    assert s.source == f.resolve()


def test_hash_is_canonical_and_sensitive():
    a = sweep_from_dict(base())
    b = sweep_from_dict(dict(reversed(list(base().items()))))  # key order does not matter
    assert sweep_hash(a) == sweep_hash(b)
    assert len(sweep_hash(a)) == 64
    c = sweep_from_dict(base(image_sizes=[32, 65]))
    assert sweep_hash(c) != sweep_hash(a)


def test_paper_sweep(repo_root):
    s = load_sweep(repo_root / "scenarios" / "paper2000" / "sweep.toml")
    assert isinstance(s, Sweep)
    assert len(s.scenarios) == 6
    assert all(p.is_file() for p in s.scenario_paths())
    assert s.image_sizes == [64, 128, 256, 512, 1024, 2048]
    assert 4 <= len(s.magnifications) <= 5 and s.repeats == 3
    assert [r.name for r in s.renderers] == ["raycast", "splat", "vtk-fixedpoint", "volpack",
                                             "texslice", "shearwarp"]
    assert [g["step"] for g in s.renderers[0].param_grid()] == [0.25, 0.5, 1.0, 2.0]
    assert s.reference.renderer == "reference"
    names = [v.name for v in s.views]
    assert names[:24] == [f"random-{i:02d}" for i in range(24)]
    assert {"axis-x", "axis-y", "axis-z", "edge-45", "diagonal", "edge-44.5",
            "edge-45.5"} <= set(names[24:])


def test_every_sweep_field_has_a_description():
    schema = Sweep.model_json_schema()
    models = [schema, *schema["$defs"].values()]
    missing = [f"{m['title']}.{name}" for m in models
               for name, prop in m.get("properties", {}).items() if "description" not in prop]
    assert missing == []
    assert all(m.get("additionalProperties") is False for m in models)


def test_report_baseline_defaults_to_the_first_renderer_and_must_be_one():
    two = [{"name": "raycast"}, {"name": "splat3000"}]
    assert sweep_from_dict(base(renderers=two)).baseline == "raycast"
    s = sweep_from_dict(base(renderers=two, report={"baseline": "splat3000"}))
    assert s.baseline == "splat3000"
    text = problems(base(renderers=two, report={"baseline": "volpack"}))
    assert "report" in text and "'volpack' is not one of the sweep's renderers" in text
    assert "raycast, splat3000" in text
    assert "report.basline" in problems(base(report={"basline": "raycast"}))


def test_hash_leaves_out_the_report_section():
    two = [{"name": "raycast"}, {"name": "splat3000"}]
    a = sweep_from_dict(base(renderers=two))
    b = sweep_from_dict(base(renderers=two, report={"baseline": "splat3000"}))
    assert sweep_hash(a) == sweep_hash(b)  # how a run is reported is not what it measures
