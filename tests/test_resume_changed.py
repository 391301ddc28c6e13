"""``vrbench run --resume`` after a renderer changed: its default parameters or its version.

Before: the resume kept the rows of the old defaults beside the new defaults' rows (one table,
two configurations of one renderer). Now it refuses, naming what changed, and with
``--rerun-changed`` it drops the old rows and runs their cases again.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from shell_scene import SCENARIO

from vrbench.results import read_results
from vrbench.runner import RunError, run_sweep

MODULE = '''
import numpy as np
from pydantic import Field
from vrbench.renderer import Renderer, RendererParams, RendererTraits, RenderOutput


class LevelParams(RendererParams):
    level: float = Field({level}, ge=0, le=1, description="The grey level it draws.")


class Level(Renderer):
    """A uniform grey image of ``level`` (also the sweep's reference)."""
    name = "level"
    summary = "uniform grey"
    traits = RendererTraits(algorithm="test", classification="post", kernel="none",
                            acceleration="none", precision="float32", reference=True)
    Params = LevelParams

    def prepare(self, volume, scenario, params):
        return float(params.level)

    def render(self, prepared, camera, width, height):
        img = np.full((height, width, 4), prepared, np.float32)
        img[..., 3] = 1.0
        return RenderOutput(img, {{}})
'''

SWEEP = """\
schema_version = 1
name = "changing"
scenarios = ["shell.toml"]
magnifications = [1.0]
image_sizes = [16]
repeats = 1
[reference]
renderer = "level"
params = { level = 0.5 }
[[renderers]]
name = "level"
[[views]]
name = "v0"
direction = [0.0, 0.0, 1.0]
[[views]]
name = "v1"
direction = [0.0, 1.0, 0.0]
"""


def plugin(folder: Path, *, level: float, version: str = "0.1", module: str) -> Path:
    """The ``level`` renderer with default ``level`` as an installed distribution in
    ``folder`` (its module named ``module``, so that two versions can live in one process)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{module}.py").write_text(MODULE.format(level=level))
    info = folder / f"vrbench_level-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: vrbench-level\n"
                                   f"Version: {version}\n")
    (info / "entry_points.txt").write_text(f"[vrbench.renderers]\nlevel = {module}:Level\n")
    return folder


def registry(folder: Path, monkeypatch):
    from vrbench.plugins import RendererRegistry, discover_entry_points

    monkeypatch.syspath_prepend(str(folder))
    return RendererRegistry(list(discover_entry_points()) + discover_entry_points([folder]))


@pytest.fixture
def sweep(tmp_path):
    (tmp_path / "shell.toml").write_text(SCENARIO)
    (tmp_path / "sweep.toml").write_text(SWEEP)
    return tmp_path / "sweep.toml"


def go(tmp_path, sweep, reg, **kw):
    return run_sweep(sweep, tmp_path / "run", reference_dir=tmp_path / "refs", registry=reg,
                     progress=False, isolation=False, **kw)


def levels(out: Path) -> list[float]:
    return sorted(json.loads(p)["level"] for p in read_results(out)["params"])


def test_resume_after_a_default_changed_refuses_then_reruns_replacing_the_old_rows(
        tmp_path, sweep, monkeypatch):
    old = registry(plugin(tmp_path / "v1", level=0.25, module="level_v1"), monkeypatch)
    go(tmp_path, sweep, old)
    out = tmp_path / "run"
    assert levels(out) == [0.25, 0.25]
    new = registry(plugin(tmp_path / "v2", level=0.75, module="level_v2"), monkeypatch)
    # before: the resume ran the two new-default cases and kept the two old ones (4 rows)
    with pytest.raises(RunError) as err:
        go(tmp_path, sweep, new, resume=True)
    msg = str(err.value)
    assert "2 finished case(s)" in msg and "level: level 0.25 -> 0.75" in msg
    assert "--rerun-changed" in msg
    assert levels(out) == [0.25, 0.25]  # the refusal changed nothing
    res = go(tmp_path, sweep, new, resume=True, rerun_changed=True)
    assert res.new_cases == 2
    df = read_results(out)
    assert levels(out) == [0.75, 0.75] and (df["status"] == "ok").all()
    assert df["rmse"].round(6).tolist() == [0.25, 0.25]  # against the 0.5 reference
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["rerun_changed"][-1]["rows_dropped"] == 2
    assert manifest["status"] == "complete"
    # a second resume finds nothing changed and nothing to do
    assert go(tmp_path, sweep, new, resume=True).new_cases == 0
    with pytest.raises(RunError, match="--rerun-changed goes with --resume"):
        go(tmp_path, sweep, new, rerun_changed=True, overwrite=True)


def test_resume_after_the_renderers_version_changed_refuses(tmp_path, sweep, monkeypatch):
    go(tmp_path, sweep, registry(plugin(tmp_path / "v1", level=0.25, module="level_a"),
                                 monkeypatch))
    same_defaults = registry(plugin(tmp_path / "v2", level=0.25, version="0.2",
                                    module="level_b"), monkeypatch)
    with pytest.raises(RunError, match=r"distribution vrbench-level 0\.1 -> 0\.2"):
        go(tmp_path, sweep, same_defaults, resume=True)
    assert go(tmp_path, sweep, same_defaults, resume=True, rerun_changed=True).new_cases == 2
    assert len(read_results(tmp_path / "run")) == 2


def test_an_unchanged_resume_is_not_refused(tmp_path, sweep, monkeypatch):
    reg = registry(plugin(tmp_path / "v1", level=0.25, module="level_c"), monkeypatch)
    go(tmp_path, sweep, reg)
    assert go(tmp_path, sweep, reg, resume=True).new_cases == 0


def test_resume_after_the_renderers_code_changed_refuses(tmp_path, sweep, monkeypatch):
    """Same version, same defaults, other source (an editable install being edited)."""
    folder = plugin(tmp_path / "v1", level=0.25, module="level_d")
    reg = registry(folder, monkeypatch)
    go(tmp_path, sweep, reg)
    out = tmp_path / "run"
    first = json.loads((out / "manifest.json").read_text())["renderer_code"]["level"]
    source = folder / "level_d.py"
    source.write_text(source.read_text().replace("img[..., 3] = 1.0", "img[..., 3] = 1.0  # ."))
    with pytest.raises(RunError, match=r"level: its code changed \(source digest "):
        go(tmp_path, sweep, reg, resume=True)
    assert go(tmp_path, sweep, reg, resume=True, rerun_changed=True).new_cases == 2
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["renderer_code"]["level"] != first
    assert go(tmp_path, sweep, reg, resume=True).new_cases == 0  # the new code's rows stand
