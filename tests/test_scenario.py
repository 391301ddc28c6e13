"""The scenario schema: rejections name the field, defaults depend on the right fields."""

from __future__ import annotations

import pytest

from vrbench.scenario import (
    Scenario,
    ScenarioError,
    load_scenario,
    scenario_from_dict,
)


def base(**extra) -> dict:
    raw = {"name": "t", "data": {"dataset": "fuel"},
           "classification": {"opacity": [[0, 0.0], [255, 1.0]]}}
    raw.update(extra)
    return raw


def problems(raw: dict) -> str:
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(raw, source="case.toml")
    text = str(info.value)
    assert text.startswith("case.toml:"), text  # the file is named first
    return text


def test_defaults_of_an_unshaded_scene():
    s = scenario_from_dict(base())
    assert not s.shaded
    assert s.lights is None
    assert s.reconstruction.gradient is None
    assert s.shading.ka is None and s.camera.fov_deg is None


def test_phong_defaults_and_headlight():
    s = scenario_from_dict(base(shading={"model": "phong", "ks": 0.2}))
    assert s.shaded
    assert (s.shading.ka, s.shading.kd, s.shading.ks, s.shading.ns, s.shading.ambient) == (
        0.1, 0.6, 0.2, 20.0, 1.0)
    assert len(s.lights) == 1
    assert s.lights[0].frame == "eye" and s.lights[0].direction == (0.0, 0.0, 1.0)
    assert s.reconstruction.gradient == "central_difference"


def test_perspective_gets_default_fov():
    s = scenario_from_dict(base(camera={"projection": "perspective"}))
    assert s.camera.fov_deg == 30.0


def test_unknown_field_names_field_and_suggests():
    text = problems(base(shading={"model": "phong", "kaa": 0.1}))
    assert "shading.kaa" in text and "unknown field" in text
    assert "did you mean 'ka'" in text


def test_unknown_top_level_field_lists_allowed():
    text = problems(base(colour=[1, 1, 1]))
    assert "  colour: unknown field" in text and "background" in text


def test_lights_without_shading_is_reported_at_lights():
    text = problems(base(lights=[{"direction": [0, 0, 1]}]))
    assert "\n  lights: " in text and "shading.model is 'none'" in text
    assert "(top level)" not in text


def test_gradient_without_shading_is_reported_at_reconstruction():
    text = problems(base(reconstruction={"gradient": "analytic"}))
    assert "\n  reconstruction: " in text and "'analytic'" in text


def test_analytic_gradient_needs_a_procedural_dataset():
    text = problems(base(data={"file": "/x/v.raw"}, shading={"model": "phong"},
                         reconstruction={"gradient": "analytic"}))
    assert "\n  reconstruction: " in text and "procedural" in text


def test_phong_coefficient_without_phong_names_it():
    text = problems(base(shading={"kd": 0.5}))
    assert "shading.kd:" in text and "'none'" in text


def test_unsorted_control_points_name_the_field():
    text = problems(base(classification={"opacity": [[10, 0.0], [5, 1.0]]}))
    assert "classification.opacity:" in text and "strictly increasing" in text
    assert "[got [[10, 0.0], [5, 1.0]]]" in text  # the bad value is shown


def test_duplicate_colour_point_is_rejected():
    text = problems(base(classification={"opacity": [[0, 1.0]],
                                         "color": [[0, 1, 1, 1], [0, 0, 0, 0]]}))
    assert "classification.color:" in text


def test_out_of_domain_point_names_field_and_domain():
    text = problems(base(classification={"domain": [0, 100], "opacity": [[0, 0.0], [150, 1.0]]}))
    assert "classification.opacity:" in text and "150" in text and "[0.0, 100.0]" in text


def test_opacity_outside_unit_interval():
    text = problems(base(classification={"opacity": [[0, 0.0], [10, 1.5]]}))
    assert "classification.opacity[1][1]" in text and "less than or equal to 1" in text


def test_empty_domain_is_rejected():
    text = problems(base(classification={"domain": [5, 5], "opacity": [[5, 1.0]]}))
    assert "classification.domain:" in text


def test_fov_with_orthographic_names_fov():
    text = problems(base(camera={"fov_deg": 40}))
    assert "camera.fov_deg:" in text and "orthographic" in text


@pytest.mark.parametrize("data, word", [
    ({"dataset": "fuel", "file": "fuel.raw"}, "both"),
    ({}, "neither"),
])
def test_exactly_one_data_source(data, word):
    text = problems(base(data=data))
    assert "data.file:" in text and word in text


def test_raw_layout_rejected_for_registered_dataset():
    text = problems(base(data={"dataset": "fuel", "dtype": "uint8"}))
    assert "data.dtype:" in text
    text = problems(base(data={"dataset": "fuel", "endianness": "big"}))
    assert "data.endianness:" in text


def test_params_rejected_for_a_file():
    text = problems(base(data={"file": "/x/fuel.raw", "params": {"resolution": 3}}))
    assert "data.params:" in text


def test_zero_light_direction_and_up():
    text = problems(base(shading={"model": "phong"}, lights=[{"direction": [0, 0, 0]}],
                         camera={"up": [0, 0, 0]}))
    assert "lights[0].direction:" in text and "camera.up:" in text
    assert "2 problem(s)" in text  # every problem is reported, not only the first


def test_every_field_has_a_description():
    schema = Scenario.model_json_schema()
    missing = []

    def walk(node, path):
        if isinstance(node, dict):
            for name, prop in node.get("properties", {}).items():
                if "description" not in prop:
                    missing.append(f"{path}.{name}")
            for key, value in node.items():
                walk(value, f"{path}/{key}")
        elif isinstance(node, list):
            for i, value in enumerate(node):
                walk(value, f"{path}[{i}]")

    walk(schema, "")
    assert missing == []
    for name, sub in schema["$defs"].items():  # nested models forbid extra fields too
        assert sub.get("additionalProperties") is False, name
    assert schema.get("additionalProperties") is False


def test_relative_data_file_resolved_against_scenario(tmp_path):
    (tmp_path / "sub").mkdir()
    f = tmp_path / "sub" / "s.toml"
    f.write_text('name = "s"\n[data]\nfile = "v_4x4x4_uint8.raw"\n'
                 '[classification]\nopacity = [[0, 0.0], [255, 1.0]]\n')
    s = load_scenario(f)
    assert s.data.file == str(tmp_path / "sub" / "v_4x4x4_uint8.raw")


def test_load_errors_name_the_file(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text("name = \n")
    with pytest.raises(ScenarioError, match="broken.toml: not valid TOML"):
        load_scenario(f)
    with pytest.raises(ScenarioError, match="no such file"):
        load_scenario(tmp_path / "absent.toml")


def test_paper_scenarios_validate(repo_root):
    files = sorted((repo_root / "scenarios" / "paper2000").glob("*.toml"))
    sweeps = ("sweep.toml", "figure2_sizes.toml")  # the sweep files beside the scenarios
    scenarios = [load_scenario(f) for f in files if f.name not in sweeps]
    assert len(scenarios) == 6
    names = {s.name for s in scenarios}
    assert names == {f"paper2000/{n}" for n in
                     ("aneurism", "skull", "marschner_lobb", "neghip", "fuel", "shockwave")}
    for s in scenarios:
        if s.shaded:
            sh = s.shading
            assert sh.ka * sh.ambient + sh.kd + sh.ks <= 1.0 + 1e-12, s.name
        assert s.classification.domain is not None, s.name
