"""Renderer plugin discovery (vrbench.plugins) and `vrbench plugins`, on fake installed
distributions: ``*.dist-info`` folders (METADATA + entry_points.txt) in a temporary folder, found
through importlib.metadata's path discovery, exactly as pip-installed ones are."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import uuid
from pathlib import Path

import pytest

from vrbench.commands.plugins import collect, format_text
from vrbench.plugins import (
    ENTRY_POINT_GROUP,
    PluginCollisionError,
    PluginError,
    PluginLoadError,
    RendererRegistry,
    UnknownRendererError,
    default_renderer_registry,
    discover_entry_points,
)

REPO = Path(__file__).resolve().parents[1]
BUILTINS = {"raycast", "reference", "vtk-fixedpoint", "volpack"}

RENDERER_MODULE = '''
from pydantic import Field
from vrbench.renderer import Renderer, RendererParams, RendererTraits, RenderOutput


class Params(RendererParams):
    step: float = Field(0.75, gt=0, description="Sample distance in voxels.")
    mode: str = Field("fast", description="Which variant to run.")


class {cls}(Renderer):
    name = "{name}"
    summary = "A fake renderer for registry tests"
    traits = RendererTraits(algorithm="splatting", classification="pre", kernel="gaussian r=2",
                            acceleration="none", precision="float32")
    Params = Params

    @classmethod
    def unavailable_reason(cls):
        return {reason!r}

    def prepare(self, volume, scenario, params):
        return None

    def render(self, prepared, camera, width, height):
        raise NotImplementedError
'''


def unique(prefix: str) -> str:
    """A module name no other test (or earlier import) has used."""
    return f"{prefix}_{uuid.uuid4().hex[:10]}"


def make_dist(site: Path, dist: str, version: str, entry_points: dict[str, str],
              modules: dict[str, str] | None = None) -> None:
    """Write an installed distribution's metadata (and its modules) into ``site``."""
    info = site / f"{dist.replace('-', '_')}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
    lines = [f"[{ENTRY_POINT_GROUP}]"] + [f"{k} = {v}" for k, v in entry_points.items()]
    (info / "entry_points.txt").write_text("\n".join(lines) + "\n")
    for mod, source in (modules or {}).items():
        (site / f"{mod}.py").write_text(textwrap.dedent(source))


def renderer_module(name: str, cls: str = "FakeRenderer", reason: str | None = None) -> str:
    return RENDERER_MODULE.format(name=name, cls=cls, reason=reason)


@pytest.fixture
def site(tmp_path, monkeypatch) -> Path:
    """A fake site-packages folder, importable for the duration of the test."""
    path = tmp_path / "site"
    path.mkdir()
    monkeypatch.syspath_prepend(str(path))
    return path


def test_discovery_reads_metadata_without_importing(site):
    mod = unique("fake_ok")
    make_dist(site, "fake-ok", "1.2.3", {"fake": f"{mod}:FakeRenderer"},
              {mod: renderer_module("fake")})
    reg = RendererRegistry.from_paths([site])
    assert reg.names() == ["fake"]
    (rec,) = reg.records()
    assert (rec.name, rec.value, rec.distribution, rec.version, rec.error) == (
        "fake", f"{mod}:FakeRenderer", "fake-ok", "1.2.3", None)
    assert mod not in sys.modules, "names()/records() must not import plugin code"
    cls = reg.get("fake")
    assert mod in sys.modules and cls.__name__ == "FakeRenderer"
    assert reg.get("fake") is cls  # cached


def test_collision_names_both_distributions(site):
    a, b = unique("fake_a"), unique("fake_b")
    make_dist(site, "alpha-renderers", "1.0", {"shared": f"{a}:FakeRenderer"},
              {a: renderer_module("shared")})
    make_dist(site, "beta-renderers", "2.5", {"shared": f"{b}:FakeRenderer",
                                              "solo": f"{b}:Solo"},
              {b: renderer_module("shared") + renderer_module("solo", "Solo")})
    reg = RendererRegistry.from_paths([site])
    assert reg.names() == ["shared", "solo"]
    recs = [r for r in reg.records() if r.name == "shared"]
    assert sorted(r.distribution for r in recs) == ["alpha-renderers", "beta-renderers"]
    assert all(r.error and "alpha-renderers" in r.error and "beta-renderers" in r.error
               for r in recs)
    with pytest.raises(PluginCollisionError) as info:
        reg.get("shared")
    msg = str(info.value)
    assert "alpha-renderers 1.0" in msg and "beta-renderers 2.5" in msg
    assert "uninstall" in msg.lower()
    assert a not in sys.modules and b not in sys.modules  # a collision imports neither
    desc = reg.describe("shared")
    assert desc["status"] == "collision"
    assert {c["distribution"] for c in desc["claimants"]} == {"alpha-renderers",
                                                             "beta-renderers"}
    assert reg.get("solo").name == "solo"  # the other plugin still works


def test_broken_plugin_is_reported_while_others_load(site):
    good, bad = unique("fake_good"), unique("fake_bad")
    make_dist(site, "good-dist", "0.3", {"good": f"{good}:FakeRenderer"},
              {good: renderer_module("good")})
    make_dist(site, "bad-dist", "9.9", {"bad": f"{bad}:FakeRenderer"},
              {bad: "raise ImportError('needs libfoo, install it with apt-get install libfoo')\n"})
    reg = RendererRegistry.from_paths([site])
    with pytest.raises(PluginLoadError) as info:
        reg.get("bad")
    msg = str(info.value)
    assert "'bad'" in msg and "bad-dist 9.9" in msg and "libfoo" in msg
    assert "ImportError" in msg
    assert isinstance(info.value, PluginError)
    assert reg.get("good").name == "good"
    desc = reg.describe("bad")
    assert desc["status"] == "broken" and "libfoo" in desc["error"]
    assert reg.describe("good")["status"] == "ok"
    with pytest.raises(PluginLoadError):  # the failure is remembered, not retried silently
        reg.get("bad")


@pytest.mark.parametrize(("value", "source", "needle"), [
    ("{mod}:Missing", renderer_module("odd"), "has no attribute 'Missing'"),
    ("{mod}:NotARenderer", "class NotARenderer:\n    name = 'odd'\n",
     "not a subclass of vrbench.renderer.Renderer"),
    ("{mod}:FakeRenderer", renderer_module("other-name"), "name = 'other-name'"),
    ("{mod}", renderer_module("odd"), "not of the form 'package.module:Class'"),
])
def test_load_errors_say_what_is_wrong(site, value, source, needle):
    mod = unique("fake_odd")
    make_dist(site, "odd-dist", "1.0", {"odd": value.format(mod=mod)}, {mod: source})
    reg = RendererRegistry.from_paths([site])
    with pytest.raises(PluginLoadError, match="odd-dist") as info:
        reg.get("odd")
    assert needle in str(info.value)


def test_unknown_name_suggests_close_names(site):
    mod = unique("fake_s")
    make_dist(site, "s-dist", "1.0", {"raymarch": f"{mod}:FakeRenderer"},
              {mod: renderer_module("raymarch")})
    reg = RendererRegistry.from_paths([site])
    with pytest.raises(UnknownRendererError) as info:
        reg.get("raymarhc")
    msg = str(info.value)
    assert "Did you mean 'raymarch'?" in msg and "vrbench plugins" in msg
    assert isinstance(info.value, LookupError) and isinstance(info.value, PluginError)
    with pytest.raises(UnknownRendererError) as info:
        reg.describe("zzzz")
    assert "Did you mean" not in str(info.value)  # nothing close: no bogus suggestion


def test_identical_duplicates_are_merged(tmp_path, monkeypatch):
    """The same distribution seen twice (e.g. an editable install's two metadata folders)."""
    mod = unique("fake_dup")
    first, second = tmp_path / "one", tmp_path / "two"
    make_dist(first, "dup-dist", "1.0", {"dup": f"{mod}:FakeRenderer"},
              {mod: renderer_module("dup")})
    make_dist(second, "dup-dist", "1.0", {"dup": f"{mod}:FakeRenderer"})
    monkeypatch.syspath_prepend(str(first))
    eps = discover_entry_points([first, second])
    assert len(eps) == 2  # both copies were discovered ...
    reg = RendererRegistry(eps)
    assert reg.names() == ["dup"]  # ... and merged into one plugin
    assert len(reg.records()) == 1 and reg.records()[0].error is None
    assert reg.get("dup").name == "dup"


def test_describe_lists_traits_params_and_status(site):
    ok, off = unique("fake_desc"), unique("fake_off")
    make_dist(site, "desc-dist", "4.0", {"desc": f"{ok}:FakeRenderer",
                                         "off": f"{off}:FakeRenderer"},
              {ok: renderer_module("desc"),
               off: renderer_module("off", reason="needs libfoo: apt-get install libfoo1")})
    reg = RendererRegistry.from_paths([site])
    d = reg.describe("desc")
    assert d["status"] == "ok" and d["distribution"] == "desc-dist" and d["version"] == "4.0"
    assert d["summary"] == "A fake renderer for registry tests"
    assert d["traits"]["classification"] == "pre" and d["traits"]["kernel"] == "gaussian r=2"
    params = {p["name"]: p for p in d["params"]}
    assert params["step"]["default"] == 0.75 and params["step"]["type"] == "number"
    assert params["mode"]["description"] == "Which variant to run."
    assert d["params_schema"]["properties"]["step"]["default"] == 0.75
    json.dumps(d)  # JSON-friendly
    u = reg.describe("off")
    assert u["status"] == "unavailable" and "libfoo1" in u["hint"]
    text = format_text(collect(reg))
    assert "desc  [ok]  desc-dist 4.0" in text
    assert "pre-classified" in text and "step = 0.75" in text
    assert "unavailable: needs libfoo" in text
    # capabilities: the defaults, listed by name
    assert d["capabilities"]["projections"] == ["orthographic", "perspective"]
    assert d["capabilities"]["max_lights"] is None
    assert "capabilities:" in text and "max lights:           any number" in text


def test_describe_reports_capabilities_that_are_not_a_model_as_broken(site):
    mod = unique("fake_caps")
    source = renderer_module("caps").replace(
        "    Params = Params\n", "    Params = Params\n    capabilities = {'projections': "
        "['orthographic']}\n")
    make_dist(site, "caps-dist", "1.0", {"caps": f"{mod}:FakeRenderer"}, {mod: source})
    d = RendererRegistry.from_paths([site]).describe("caps")
    assert d["status"] == "broken" and "capabilities are not a Capabilities model" in d["error"]


def test_builtin_capabilities_are_listed():
    d = default_renderer_registry().describe("volpack")
    assert d["capabilities"]["projections"] == ["orthographic"]
    assert d["capabilities"]["max_lights"] == 6


def test_default_registry_lists_the_builtins():
    reg = default_renderer_registry()
    assert reg is default_renderer_registry()
    assert BUILTINS <= set(reg.names())
    for name in BUILTINS:
        assert reg.record(name).distribution == "vrbench"


def _run(code: str, *, pythonpath: Path | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(pythonpath), env.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, cwd=REPO, timeout=120)


LIST_PLUGINS = textwrap.dedent("""
    import json, sys
    from vrbench.cli import main
    rc = main(sys.argv[1:])
    heavy = sorted(m for m in sys.modules if m.split('.')[0] in ('numba', 'llvmlite'))
    print(json.dumps({'rc': rc, 'heavy': heavy}), file=sys.stderr)
""")


def test_vrbench_plugins_json_lists_broken_and_colliding_and_imports_no_numba(tmp_path):
    site = tmp_path / "site"
    good, bad, c1, c2 = (unique(p) for p in ("cli_good", "cli_bad", "cli_c1", "cli_c2"))
    make_dist(site, "cli-good", "1.0", {"cli-good": f"{good}:FakeRenderer"},
              {good: renderer_module("cli-good")})
    make_dist(site, "cli-bad", "1.0", {"cli-bad": f"{bad}:FakeRenderer"},
              {bad: "import no_such_module_anywhere\n"})
    make_dist(site, "cli-one", "1.0", {"cli-twice": f"{c1}:FakeRenderer"},
              {c1: renderer_module("cli-twice")})
    make_dist(site, "cli-two", "2.0", {"cli-twice": f"{c2}:FakeRenderer"},
              {c2: renderer_module("cli-twice")})
    proc = _run(LIST_PLUGINS.replace("sys.argv[1:]", "['plugins', '--json']"), pythonpath=site)
    assert proc.returncode == 0, proc.stderr
    status = json.loads(proc.stderr.strip().splitlines()[-1])
    assert status == {"rc": 0, "heavy": []}, "vrbench plugins must not import numba"
    out = json.loads(proc.stdout)
    assert out["group"] == ENTRY_POINT_GROUP
    by = {p["name"]: p for p in out["plugins"]}
    assert BUILTINS <= set(by), "the built-ins are listed next to third-party plugins"
    assert by["cli-good"]["status"] == "ok" and by["cli-good"]["distribution"] == "cli-good"
    assert by["cli-good"]["params"][0]["name"] == "step"
    assert by["cli-bad"]["status"] == "broken"
    assert "no_such_module_anywhere" in by["cli-bad"]["error"]
    assert by["cli-twice"]["status"] == "collision"
    assert "cli-one" in by["cli-twice"]["error"] and "cli-two" in by["cli-twice"]["error"]
    for name in BUILTINS:
        assert by[name]["distribution"] == "vrbench"
        assert by[name]["status"] != "broken", f"built-in {name}: {by[name]['error']}"

    strict = _run(LIST_PLUGINS.replace("sys.argv[1:]", "['plugins', '--strict']"),
                  pythonpath=site)
    assert json.loads(strict.stderr.strip().splitlines()[-1])["rc"] == 1
    assert "cli-bad" in strict.stderr and "cli-twice" in strict.stderr
    assert "cli-good  [ok]  cli-good 1.0" in strict.stdout


def test_pytest_plugin_import_is_light():
    """pytest imports vrbench.pytest_plugin in every run: no numba, numpy or plugin code."""
    proc = _run("import sys, vrbench.pytest_plugin, json; print(json.dumps(sorted(m for m in "
                "sys.modules if m.split('.')[0] in ('numba', 'numpy', 'pydantic', "
                "'vrbench_renderers') or m == 'vrbench.testing')))")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == []
