"""``vrbench render``: one image of a scenario, with provenance, timings and counters."""

from __future__ import annotations

import numpy as np
import pytest

from vrbench.cli import main
from vrbench.commands.render import ParamError, parse_params
from vrbench.imageio import read_exr

SCENARIO = """\
schema_version = 1
name = "test/shell"
[data]
dataset = "sphere_shell"
params = { resolution = 16 }
[classification]
domain = [0.0, 1.0]
opacity = [[0.1, 0.0], [1.0, 0.3]]
"""


@pytest.fixture
def scenario(tmp_path):
    path = tmp_path / "shell.toml"
    path.write_text(SCENARIO)
    return path


def test_render_writes_exr_with_provenance_and_prints_timings(scenario, tmp_path, capsys):
    out = tmp_path / "img.exr"
    rc = main(["render", str(scenario), "-r", "raycast", "-p", "step=2", "-p", "jitter=true",
               "--view", "axis-z", "--size", "24", "-m", "1.5", "-o", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    for word in ("prepare_s", "compile_s", "frame_s", "counter samples"):
        assert word in text
    rgba, meta = read_exr(out)
    assert rgba.shape == (24, 24, 4) and rgba[..., 3].max() > 0
    assert meta["renderer"] == "raycast" and meta["scenario"] == "test/shell"
    assert meta["params"]["step"] == 2.0 and meta["params"]["jitter"] is True
    assert meta["view"] == "axis-z" and meta["magnification"] == 1.5
    assert meta["counters"]["rays"] == 24 * 24


def test_render_png_preview(scenario, tmp_path):
    out = tmp_path / "sub" / "img.png"
    assert main(["render", str(scenario), "-r", "raycast", "--size", "16", "-o", str(out)]) == 0
    assert out.is_file() and out.stat().st_size > 0


def test_parse_params_types_and_errors():
    from vrbench_renderers.raycast import RaycastRenderer

    P = RaycastRenderer.Params
    got = parse_params(["step=0.5", "skip_empty=false", "seed=3"], P)
    assert got == {"step": 0.5, "skip_empty": False, "seed": 3}
    assert isinstance(got["seed"], int) and isinstance(got["step"], float)
    with pytest.raises(ParamError, match="KEY=VALUE"):
        parse_params(["step"], P)
    with pytest.raises(ParamError, match="unknown parameter.*step"):
        parse_params(["stepp=1"], P)
    with pytest.raises(ParamError, match="seed=abc"):
        parse_params(["seed=abc"], P)


@pytest.mark.parametrize("argv,needle", [
    (["-r", "nope"], "nope"),
    (["-r", "raycast", "-p", "stepp=1"], "stepp"),
    (["-r", "raycast", "--view", "sideways"], "sideways"),
])
def test_render_rejects_bad_input(scenario, tmp_path, capsys, argv, needle):
    out = tmp_path / "x.exr"
    assert main(["render", str(scenario), *argv, "-o", str(out)]) == 2
    assert needle in capsys.readouterr().err
    assert not out.exists()


def test_render_matches_runner_image(scenario, tmp_path):
    """The command and the runner render the same camera: identical pixels."""
    from vrbench_renderers.raycast import RaycastRenderer

    from vrbench.datasets import load_volume
    from vrbench.runner import make_camera
    from vrbench.scenario import load_scenario
    from vrbench.views import resolve_view

    out = tmp_path / "img.exr"
    assert main(["render", str(scenario), "-r", "raycast", "--view", "3", "--size", "16",
                 "-o", str(out)]) == 0
    scen = load_scenario(scenario)
    vol = load_volume(scen.data)
    r = RaycastRenderer()
    prepared = r.prepare(vol, scen, r.make_params({}))
    img = r.render(prepared, make_camera(scen, vol, resolve_view("3")[1], 1.0), 16, 16).image
    np.testing.assert_array_equal(read_exr(out)[0], img)


def test_render_refuses_a_scene_beyond_the_renderers_capabilities(tmp_path, capsys):
    scenario = tmp_path / "persp.toml"
    scenario.write_text(SCENARIO + '[camera]\nprojection = "perspective"\n')
    out = tmp_path / "x.exr"
    assert main(["render", str(scenario), "-r", "volpack", "--size", "8", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "cannot render" in err and "camera.projection = 'perspective'" in err
    assert "'orthographic' only" in err and not out.exists()


def test_render_repeats_report_median_min_and_spread(scenario, tmp_path, capsys):
    out = tmp_path / "img.exr"
    assert main(["render", str(scenario), "-r", "raycast", "--size", "8", "--repeats", "3",
                 "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "frame_s (median of 3)" in text and "spread" in text
    meta = read_exr(out)[1]
    assert meta["repeats"] == 3 and meta["time_min_s"] <= meta["time_median_s"]
    assert meta["compile_s"] > 0
