"""pytest-benchmark setup: one case per (paper scenario, available renderer), 256x256, one view.

Run with ``pytest benchmarks --benchmark-autosave``; compare saved runs with
``pytest-benchmark compare``. See ``benchmarks/README.md``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench_support import SCENARIO_DIR, MissingData, default_data_dir, load_volume  # noqa: E402

os.environ.setdefault("VRBENCH_DATA", str(default_data_dir()))
# VTK's CPU raycaster renders headless through EGL.
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


def pytest_addoption(parser):
    group = parser.getgroup("vrbench benchmarks")
    group.addoption("--bench-size", type=int, default=256,
                    help="image width and height in pixels (default 256)")
    group.addoption("--bench-renderers", default=None,
                    help="comma-separated renderer names (default: every available one, "
                    "the reference renderer excluded)")
    group.addoption("--bench-include-reference", action="store_true",
                    help="also time the reference renderer (slow by design)")


def _scenario_files() -> list[Path]:
    """The paper's scenario files; sweep files (a top-level ``scenarios`` key) are left out."""
    from vrbench.scenario import read_toml

    files = []
    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        try:
            if "scenarios" in read_toml(path):
                continue
        except Exception:  # unreadable: keep it, the scene fixture reports the problem
            pass
        files.append(path)
    return files


def _renderer_names(config) -> list[str]:
    from vrbench.plugins import default_renderer_registry

    chosen = config.getoption("--bench-renderers")
    if chosen:
        return [n.strip() for n in chosen.split(",") if n.strip()]
    return default_renderer_registry().names()


def pytest_generate_tests(metafunc):
    if "scenario_file" in metafunc.fixturenames:
        files = _scenario_files()
        params = [pytest.param(f, id=f.stem) for f in files] or [pytest.param(
            None, id="no-scenarios",
            marks=pytest.mark.skip(reason=f"no scenario files in {SCENARIO_DIR}"))]
        metafunc.parametrize("scenario_file", params, scope="module")
    if "renderer_name" in metafunc.fixturenames:
        metafunc.parametrize("renderer_name", _renderer_names(metafunc.config))


@pytest.fixture(scope="session")
def image_size(pytestconfig) -> int:
    """Image width and height of the benchmark renders."""
    return int(pytestconfig.getoption("--bench-size"))


_VOLUMES: dict = {}


@pytest.fixture(scope="module")
def scene(scenario_file):
    """``(scenario, volume)`` of one paper scenario; skipped when its data are missing."""
    from vrbench.scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(scenario_file)
    except ScenarioError as exc:
        pytest.skip(f"{scenario_file.name} does not validate: {exc}")
    key = str(scenario_file)
    if key not in _VOLUMES:
        _VOLUMES.clear()  # keep one 256^3 volume in memory at a time
        try:
            _VOLUMES[key] = load_volume(scenario)
        except MissingData as exc:
            pytest.skip(f"data for {scenario.name} missing: {exc}")
    return scenario, _VOLUMES[key]


@pytest.fixture
def renderer_class(renderer_name, pytestconfig):
    """The renderer class, or a skip naming why it cannot run here."""
    from vrbench.plugins import PluginError, default_renderer_registry

    try:
        cls = default_renderer_registry().get(renderer_name)
    except PluginError as exc:
        pytest.skip(f"renderer {renderer_name!r} not loadable: {exc}")
    reason = cls.unavailable_reason()
    if reason:
        pytest.skip(f"renderer {renderer_name!r} unavailable: {reason}")
    if cls.traits.reference and not pytestconfig.getoption("--bench-include-reference"):
        pytest.skip(f"{renderer_name!r} is the reference renderer (slow by design); pass "
                    "--bench-include-reference to time it")
    return cls
