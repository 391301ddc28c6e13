"""Issue 11, item 6: every number of a scenario, a sweep and renderer parameters is finite and
within a stated range, and the message names the field.

Each case is one of the issue's "validation gaps" (``vrbench validate`` said OK, then garbage
or a traceback).
"""

from __future__ import annotations

import math
import textwrap
from types import SimpleNamespace

import numpy as np
import pytest

from vrbench.cli import main
from vrbench.plugins import default_renderer_registry
from vrbench.scenario import ScenarioError, scenario_from_dict
from vrbench.sweep import load_sweep
from vrbench.volume import Volume
from vrbench.workload import MAX_SAMPLES_PER_RAY, check_samples_per_ray

BASE = {"name": "t", "data": {"dataset": "sphere_shell"},
        "classification": {"opacity": [[0.0, 0.5]]}}
PHONG = {"model": "phong"}


def _scenario(**changes):
    raw = {k: v for k, v in BASE.items()}
    raw.update(changes)
    return raw


@pytest.mark.parametrize(("raw", "field"), [
    (_scenario(classification={"opacity": [[math.nan, 0.5]]}), "classification.opacity[0][0]"),
    (_scenario(classification={"opacity": [[0.0, 0.5], [math.inf, 0.5]]}),
     "classification.opacity[1][0]"),
    (_scenario(classification={"opacity": [[0.0, 0.5]], "color": [[math.nan, 1, 1, 1]]}),
     "classification.color[0][0]"),
    (_scenario(classification={"opacity": [[0.0, 0.5]], "domain": [0.0, math.inf]}),
     "classification.domain[1]"),
    (_scenario(classification={"opacity": [[0.0, 0.5]], "unit_distance": math.inf}),
     "classification.unit_distance"),
    (_scenario(camera={"up": [math.nan, 0.0, 0.0]}), "camera.up[0]"),
    (_scenario(shading=PHONG, lights=[{"direction": [math.nan, 0.0, 1.0]}]),
     "lights[0].direction[0]"),
    (_scenario(shading=PHONG, lights=[{"intensity": math.inf}]), "lights[0].intensity"),
    (_scenario(shading=PHONG, lights=[{"intensity": 1e9}]), "lights[0].intensity"),
    (_scenario(shading=dict(PHONG, ns=math.inf)), "shading.ns"),
    (_scenario(shading=dict(PHONG, ns=1e9)), "shading.ns"),
    (_scenario(shading=dict(PHONG, kd=math.inf)), "shading.kd"),
    (_scenario(shading=dict(PHONG, ka=1e6)), "shading.ka"),
    (_scenario(background=[math.nan, 0.0, 0.0]), "background[0]"),
    (_scenario(data={"dataset": "sphere_shell", "params": {"resolution": math.inf}}),
     "data.params"),
])
def test_scenario_rejects_non_finite_or_out_of_range_numbers(raw, field):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(raw)
    assert field in str(info.value), str(info.value)


SWEEP = """\
schema_version = 1
name = "bad"
scenarios = ["s.toml"]
magnifications = {mags}
image_sizes = [16]
repeats = {repeats}
[reference]
renderer = "reference"
[[renderers]]
name = "raycast"
params = {{ step = {step} }}
[[views]]
name = "a"
direction = [0.0, 0.0, 1.0]
"""

SCEN = textwrap.dedent("""\
    schema_version = 1
    name = "s"
    [data]
    dataset = "sphere_shell"
    params = { resolution = 16 }
    [classification]
    domain = [0.0, 1.0]
    opacity = [[0.1, 0.0], [1.0, 0.3]]
    """)


def _sweep(tmp_path, mags="[1.0]", repeats=1, step=1.0):
    (tmp_path / "s.toml").write_text(SCEN)
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP.format(mags=mags, repeats=repeats, step=step))
    return path


@pytest.mark.parametrize(("kw", "field"), [
    ({"mags": "[inf]"}, "magnifications[0]"),
    ({"mags": "[nan]"}, "magnifications[0]"),
    ({"mags": "[1e9]"}, "magnifications[0]"),
    ({"repeats": 1000000000}, "repeats"),
    ({"step": "inf"}, "step"),
])
def test_sweep_rejects_bad_numbers(tmp_path, kw, field):
    with pytest.raises(ScenarioError) as info:
        load_sweep(_sweep(tmp_path, **kw))
    assert field in str(info.value), str(info.value)


@pytest.mark.parametrize(("step", "needle"), [
    ("1e-9", "step"), ("inf", "step"), ("nan", "step"), ("1000.0", "step")])
def test_validate_rejects_a_step_that_makes_the_work_endless(tmp_path, capsys, step, needle):
    rc = main(["validate", str(_sweep(tmp_path, step=step))])
    out = capsys.readouterr().out
    assert rc == 1 and "FAIL" in out and needle in out, out


@pytest.mark.parametrize(("renderer", "field", "value"), [
    ("raycast", "step", 1e-9), ("raycast", "step", math.inf), ("raycast", "termination", math.nan),
    ("raycast", "aa_threshold", math.inf), ("reference", "step", 1e-9),
    ("reference", "ramp_tolerance", math.inf), ("reference", "refine_threshold", math.nan),
    ("mip", "step", 1e-9), ("mip", "step", math.inf),
    ("vtk-fixedpoint", "sample_distance", 1e-9), ("vtk-fixedpoint", "sample_distance", math.nan),
    ("volpack", "min_opacity", math.nan), ("volpack", "max_ray_opacity", math.inf),
])
def test_renderer_params_are_finite_and_bounded(renderer, field, value):
    if renderer == "mip":  # a separate distribution: import it from its folder
        mip = pytest.importorskip("vrbench_mip")
        cls = mip.MIPRenderer
    else:
        cls = default_renderer_registry().get(renderer)
    with pytest.raises(ValueError) as info:
        cls.make_params({field: value})
    assert field in str(info.value)


def test_a_step_taking_too_many_samples_per_ray_names_the_estimate():
    vol = Volume("big", np.zeros((2, 2, 2), np.float32), spacing=(1.0, 1.0, 1.0))
    check_samples_per_ray(vol, 1.0, "r")
    big = SimpleNamespace(shape=(600, 600, 600), spacing=(1.0, 1.0, 1.0))  # no 864 MB array
    with pytest.raises(ValueError) as info:
        check_samples_per_ray(big, 1e-3, "raycast")
    msg = str(info.value)
    assert "raycast" in msg and "step = 0.001" in msg and "samples per ray" in msg
    assert f"{MAX_SAMPLES_PER_RAY:,}" in msg


def test_raycast_prepare_refuses_an_endless_step():
    from vrbench.testing import sphere_volume, unshaded_scenario

    cls = default_renderer_registry().get("raycast")
    vol = sphere_volume()
    r = cls()
    r.prepare(vol, unshaded_scenario(), cls.make_params({"step": 0.5}))
    # 1e-3 is allowed by the params model; on a big volume the per-ray estimate refuses it
    big = SimpleNamespace(name="big", shape=(1200, 1200, 1200), spacing=(1.0, 1.0, 1.0),
                          data=None)  # the check comes first: no 7 GB array needed
    with pytest.raises(ValueError, match="samples per ray"):
        r.prepare(big, unshaded_scenario(), cls.make_params({"step": 1e-3}))
