"""The example third-party plugin, plugins/vrbench-mip, installed the way a user installs one:
``pip install`` into a folder, then found through its entry point next to the built-ins."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
MIP = REPO / "plugins" / "vrbench-mip"


def _bdist_wheel_available() -> bool:
    import importlib.util

    import setuptools

    major, minor = (int(x) for x in setuptools.__version__.split(".")[:2])
    return (major, minor) >= (70, 1) or importlib.util.find_spec("wheel") is not None


@pytest.fixture(scope="module")
def mip_site(tmp_path_factory) -> Path:
    """vrbench-mip pip-installed (no dependencies, no build isolation) into a fresh folder."""
    assert _bdist_wheel_available(), (
        "building plugins/vrbench-mip without build isolation needs setuptools >= 70.1 or the "
        "`wheel` package: pip install -e '.[test]'")
    # build from a copy, so setuptools' build/ and *.egg-info never land in the source tree
    source = tmp_path_factory.mktemp("mip-src") / "vrbench-mip"
    shutil.copytree(MIP, source, ignore=shutil.ignore_patterns(
        "build", "*.egg-info", "__pycache__"))
    target = tmp_path_factory.mktemp("mip-site")
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation",
         "--no-index", "--disable-pip-version-check", "-q", "--target", str(target),
         str(source)],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"pip install of {MIP} failed:\n{proc.stdout}\n{proc.stderr}"
    assert (target / "vrbench_mip" / "_kernels.py").is_file()
    return target


def run_with(site: Path, code: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(site), env.get("PYTHONPATH")) if p)
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, env=env, cwd=REPO, timeout=300)
    assert proc.returncode == 0, f"subprocess failed:\n{proc.stdout}\n{proc.stderr}"
    return proc


def test_mip_is_listed_next_to_the_builtins(mip_site):
    proc = run_with(mip_site, """
        import io, json, sys, contextlib
        from vrbench.cli import main
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            rc = main(["plugins", "--json"])
        heavy = sorted(m for m in sys.modules if m.split(".")[0] == "numba")
        print(json.dumps({"rc": rc, "heavy": heavy, "out": json.loads(buf.getvalue())}))
    """)
    result = json.loads(proc.stdout)
    assert result["rc"] == 0 and result["heavy"] == []
    by = {p["name"]: p for p in result["out"]["plugins"]}
    assert {"raycast", "reference", "mip"} <= set(by)
    mip = by["mip"]
    assert (mip["distribution"], mip["version"], mip["status"]) == ("vrbench-mip", "0.1.0", "ok")
    assert mip["value"] == "vrbench_mip:MIPRenderer"
    assert mip["traits"]["algorithm"] == "maximum intensity projection"
    (step,) = mip["params"]
    assert step["name"] == "step" and step["default"] == 0.5 and step["description"]
    assert by["raycast"]["distribution"] == "vrbench"


def test_mip_passes_the_conformance_kit(mip_site):
    proc = run_with(mip_site, """
        import json
        from vrbench.testing import check_renderer
        report = check_renderer("mip")
        fine = check_renderer("mip", params={"step": 0.25})
        print(json.dumps({"ok": report.ok and fine.ok, "frames": report.frames,
                          "passed": report.passed}))
    """)
    result = json.loads(proc.stdout)
    assert result["ok"] and result["frames"] >= 12
    assert "premultiplied (rgb <= alpha)" in result["passed"]


def numpy_mip(volume, camera, width, height, step, tf):
    """An independent numpy MIP of the same sample lattice: entry point + m * ds."""
    from vrbench.camera import world_to_index_transform
    from vrbench.classification import evaluate_transfer_function

    o, d = camera.pixel_rays(width, height)
    scale, offset = world_to_index_transform(volume.shape, volume.spacing)
    oi, di = o * scale + offset, d * scale
    hi = np.array(volume.shape[::-1], dtype=np.float64) - 1
    data = volume.data.astype(np.float64)
    image = np.zeros((height, width, 4))
    ds = step * volume.voxel
    for r in range(height):
        for c in range(width):
            t0, t1 = 0.0, np.inf
            for a in range(3):
                if di[r, c, a] == 0:
                    if not 0 <= oi[r, c, a] <= hi[a]:
                        t1 = -1.0
                    continue
                ta, tb = sorted(((0 - oi[r, c, a]) / di[r, c, a],
                                 (hi[a] - oi[r, c, a]) / di[r, c, a]))
                t0, t1 = max(t0, ta), min(t1, tb)
            if t1 < t0:
                continue
            t = t0 + ds * np.arange(int(np.floor((t1 - t0) / ds)) + 1)
            p = np.clip(oi[r, c] + t[:, None] * di[r, c], 0, hi)
            i0 = np.minimum(p.astype(int), hi.astype(int) - 1)
            f = p - i0
            v = np.zeros(len(t))
            for corner in range(8):
                bits = np.array([(corner >> b) & 1 for b in range(3)])
                w = np.prod(np.where(bits, f, 1 - f), axis=1)
                idx = i0 + bits
                v += w * data[idx[:, 2], idx[:, 1], idx[:, 0]]
            rgba = evaluate_transfer_function(tf, v.max())
            image[r, c, :3] = rgba[:3] * rgba[3]
            image[r, c, 3] = rgba[3]
    return image


def test_mip_matches_an_independent_numpy_mip(mip_site, monkeypatch):
    """The numba kernel against a per-pixel numpy oracle, on a volume with structure in depth."""
    from vrbench.datasets.procedural import marschner_lobb
    from vrbench.testing import make_camera, unshaded_scenario

    monkeypatch.syspath_prepend(str(mip_site))
    from vrbench_mip import MIPRenderer

    volume = marschner_lobb(resolution=17)
    scenario = unshaded_scenario()
    renderer = MIPRenderer()
    params = renderer.make_params({"step": 0.7})
    prepared = renderer.prepare(volume, scenario, params)
    for view, mag in (((0.48, -0.64, 0.6), 1.3), ((0.0, 1.0, 0.0), 1.0)):
        cam = make_camera(view, volume, magnification=mag)
        got = renderer.render(prepared, cam, 13, 11)
        want = numpy_mip(volume, cam, 13, 11, 0.7, scenario.classification)
        assert got.image.dtype == np.float32 and got.image.shape == (11, 13, 4)
        assert want[..., 3].max() > 0.3 and (want[..., 3] == 0).any()  # a non-trivial image
        # the kernel classifies through the 4096-entry table, the oracle exactly
        assert np.abs(got.image - want).max() < 2e-3
        assert got.counters["rays"] == 13 * 11 and got.counters["samples_reconstructed"] > 0
