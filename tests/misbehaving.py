"""Renderers that misbehave on purpose, and a tiny sweep over them, for the isolation and
run-directory tests.

:func:`install` writes them as an installed plugin (a ``.dist-info`` with entry points) into a
folder, so that both a registry in the test process and a ``vrbench run`` subprocess (with the
folder on ``PYTHONPATH``) find them. Each renderer draws a blank image and misbehaves only on
24-pixel-wide images, so the 16-pixel case of its group (and its warm-up) succeeds.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

MODULE = '''
import os, pathlib, signal, time
import numpy as np
from vrbench.renderer import Renderer, RendererTraits, RenderOutput

TRAITS = RendererTraits(algorithm="test", classification="post", kernel="none",
                        acceleration="none", precision="float32")
HERE = pathlib.Path(__file__).parent


class Zero(Renderer):
    """A blank image; the sweeps' reference."""
    name = "zero"
    summary = "blank image"
    traits = TRAITS.model_copy(update={"reference": True})

    def prepare(self, volume, scenario, params):
        return None

    def render(self, prepared, camera, width, height):
        if width == 24:
            self.misbehave()
        return RenderOutput(np.zeros((height, width, 4), np.float32), {})

    def misbehave(self):
        pass


class Slow(Zero):
    name = "slow"

    def render(self, prepared, camera, width, height):
        time.sleep(float(os.environ.get("VRBENCH_TEST_SLOW_S", "0.03")))
        return super().render(prepared, camera, width, height)


class Hang(Zero):
    name = "hang"

    def misbehave(self):
        time.sleep(3600)


class Exit(Zero):
    name = "exit"

    def misbehave(self):
        raise SystemExit(3)


class Segv(Zero):
    name = "segv"

    def misbehave(self):
        os.kill(os.getpid(), signal.SIGSEGV)


class Flaky(Zero):
    """Fails until the file ``flaky_fixed`` exists next to this module."""
    name = "flaky"

    def misbehave(self):
        if not (HERE / "flaky_fixed").exists():
            raise RuntimeError("flaky: not fixed yet")


class Kernel(Zero):
    """Spins in a numba kernel (which sees no signals) for minutes."""
    name = "kernel"

    def misbehave(self):
        from numba import njit

        @njit(nogil=False)
        def spin(n):
            x = 0.5
            for _ in range(n):
                x = 3.9 * x * (1.0 - x)
            return x

        spin(10)  # compile first, then say where we are
        (HERE / "kernel_pid").write_text(str(os.getpid()))
        spin(10 ** 13)
'''

NAMES = {"zero": "Zero", "slow": "Slow", "hang": "Hang", "exit": "Exit", "segv": "Segv",
         "flaky": "Flaky", "kernel": "Kernel"}

SCENARIO = """\
schema_version = 1
name = "iso/{name}"
[data]
dataset = "{dataset}"
params = {{ resolution = 16 }}
[classification]
domain = [0.0, 1.0]
opacity = [[0.1, 0.0], [1.0, 0.3]]
color = [[0.0, 0.2, 0.5, 1.0], [1.0, 1.0, 0.8, 0.2]]
"""


def install(folder: Path) -> Path:
    """Write the module and its ``.dist-info`` into ``folder``; returns ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "vrbench_misbehaving.py").write_text(MODULE)
    info = folder / "vrbench_misbehaving-0.1.dist-info"
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: vrbench-misbehaving\n"
                                   "Version: 0.1\n")
    (info / "entry_points.txt").write_text("[vrbench.renderers]\n" + "".join(
        f"{n} = vrbench_misbehaving:{c}\n" for n, c in NAMES.items()))
    return folder


def registry(folder: Path):
    """A registry of the installed plugins plus the misbehaving ones in ``folder``."""
    from vrbench.plugins import RendererRegistry, discover_entry_points

    return RendererRegistry(list(discover_entry_points()) + discover_entry_points([folder]))


def write_sweep(folder: Path, renderers=("zero",), *, scenarios=("shell",), sizes=(16, 24),
                views=2, extra: str = "") -> Path:
    """A sweep over 16^3 procedural scenes with the reference ``zero``; returns its path."""
    datasets = {"shell": "sphere_shell", "blobs": "blobs"}
    for name in scenarios:
        (folder / f"{name}.toml").write_text(SCENARIO.format(name=name, dataset=datasets[name]))
    dirs = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]][:views]
    text = textwrap.dedent(f"""\
        schema_version = 1
        name = "iso"
        scenarios = {json.dumps([f"{n}.toml" for n in scenarios])}
        magnifications = [1.0]
        image_sizes = {json.dumps(list(sizes))}
        repeats = 1
        {extra}
        [reference]
        renderer = "zero"
        """)
    text += "".join(f'\n[[renderers]]\nname = "{r}"\n' for r in renderers)
    text += "".join(f'\n[[views]]\nname = "v{i}"\ndirection = {json.dumps(d)}\n'
                    for i, d in enumerate(dirs))
    path = folder / "sweep.toml"
    path.write_text(text)
    return path


def cli_env(plugin_dir: Path, cache: Path) -> dict[str, str]:
    """The environment of a ``vrbench`` subprocess that sees the misbehaving plugin."""
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(plugin_dir), str(root), str(root / "plugins"), env.get("PYTHONPATH", "")])
    env["VRBENCH_CACHE"] = str(cache)
    return env


def vrbench(args, *, plugin_dir: Path, cache: Path, env=None, **kw) -> subprocess.Popen:
    """Start ``python -m vrbench.cli ARGS`` as a subprocess that sees the plugin (``env``:
    more environment variables)."""
    return subprocess.Popen([sys.executable, "-m", "vrbench.cli", *map(str, args)],
                            env=dict(cli_env(plugin_dir, cache), **(env or {})), **kw)
