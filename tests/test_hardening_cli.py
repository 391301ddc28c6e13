"""Issue 11, item 7: the CLI's tracebacks become one-line messages (exit 2), and fetch cleans
up, writes readable files and reports the bytes it got.
"""

from __future__ import annotations

import gzip
import http.server
import os
import stat
import threading
import time
from importlib.metadata import EntryPoint

import numpy as np
import pytest
from test_cli_render import SCENARIO

from vrbench import cli, plugins
from vrbench.datasets import FetchError, default_dataset_registry
from vrbench.datasets.fetch import download, fetch_dataset, remove_stale_partials

FUEL = "fuel_64x64x64_uint8"

BROKEN_MODULE = '''
import numpy as np
from vrbench.renderer import Renderer, RendererTraits, RenderOutput

TRAITS = RendererTraits(algorithm="test", classification="post", kernel="none",
                        acceleration="none", precision="float32")


class FailsInPrepare(Renderer):
    name = "fails-prepare"
    traits = TRAITS

    def prepare(self, volume, scenario, params):
        raise RuntimeError("no [project.entry-points.\\"vrbench.renderers\\"] here")

    def render(self, prepared, camera, width, height):
        raise AssertionError("not reached")


class FailsInRender(FailsInPrepare):
    name = "fails-render"

    def prepare(self, volume, scenario, params):
        return None

    def render(self, prepared, camera, width, height):
        raise ZeroDivisionError("division by zero in the kernel")


class WritesVolume(FailsInPrepare):
    name = "writes-volume"

    def prepare(self, volume, scenario, params):
        volume.data[0] = 1.0


class Uint8(FailsInRender):
    name = "uint8"

    def render(self, prepared, camera, width, height):
        return RenderOutput(np.zeros((height, width, 4), np.uint8))
'''


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VRBENCH_CACHE", str(tmp_path / "cache"))


@pytest.fixture
def scenario(tmp_path):
    path = tmp_path / "shell.toml"
    path.write_text(SCENARIO)
    return path


@pytest.fixture
def broken_plugins(tmp_path, monkeypatch):
    (tmp_path / "vrbench_test_broken.py").write_text(BROKEN_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    names = {"fails-prepare": "FailsInPrepare", "fails-render": "FailsInRender",
             "writes-volume": "WritesVolume", "uint8": "Uint8"}
    registry = plugins.RendererRegistry(list(plugins.discover_entry_points()) + [
        EntryPoint(n, f"vrbench_test_broken:{c}", "vrbench.renderers") for n, c in names.items()])
    monkeypatch.setattr(plugins, "default_renderer_registry", lambda: registry)


def _one_line_error(capsys, *needles):
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    for needle in needles:
        assert needle in err, err
    return err


@pytest.mark.parametrize(("renderer", "needles"), [
    ("fails-prepare", ["renderer 'fails-prepare' failed", "RuntimeError",
                       '[project.entry-points."vrbench.renderers"]']),
    ("fails-render", ["renderer 'fails-render' failed", "ZeroDivisionError"]),
    ("writes-volume", ["tried to write into volume.data"]),
    ("uint8", ["uint8 image; expected float32"]),
])
def test_render_reports_renderer_errors(scenario, tmp_path, capsys, broken_plugins, renderer,
                                        needles):
    rc = cli.main(["render", str(scenario), "-r", renderer, "--size", "8",
                   "-o", str(tmp_path / "x.png")])
    assert rc == 2
    _one_line_error(capsys, *needles)
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize(("args", "needle"), [
    (["--size", "100000"], "--size 100000"),
    (["--magnification", "inf"], "--magnification inf"),
    (["--magnification", "nan"], "--magnification nan"),
    (["--repeats", "1000000000"], "--repeats"),
])
def test_render_rejects_out_of_range_options(scenario, tmp_path, capsys, args, needle):
    rc = cli.main(["render", str(scenario), "-r", "raycast", *args,
                   "-o", str(tmp_path / "x.png")])
    assert rc == 2
    _one_line_error(capsys, needle)


def test_render_output_in_a_missing_or_file_folder(scenario, tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    rc = cli.main(["render", str(scenario), "-r", "raycast", "--size", "8",
                   "-o", str(tmp_path / "afile" / "x.png")])
    assert rc == 2
    _one_line_error(capsys, "afile")


def test_run_out_naming_an_existing_file(tmp_path, capsys):
    from test_runner import write_sweep

    sweep = write_sweep(tmp_path, sizes=(16,), repeats=1)
    (tmp_path / "afile").write_text("not a folder")
    rc = cli.main(["run", str(sweep), "--out", str(tmp_path / "afile")])
    assert rc == 2
    _one_line_error(capsys, str(tmp_path / "afile"))


def test_fetch_with_a_url_that_is_not_one(tmp_path, capsys):
    rc = cli.main(["--data-dir", str(tmp_path), "datasets", "fetch", "fuel", "--url", "notaurl"])
    assert rc == 2
    _one_line_error(capsys, "'notaurl'", "http://")


def test_bit_flipped_gz_in_a_file_scenario_names_the_file(tmp_path, capsys):
    raw = np.arange(16 ** 3, dtype=np.uint32).astype(np.uint8).tobytes()
    blob = bytearray(gzip.compress(raw, mtime=0))
    blob[10] ^= 0xFF  # the first deflate byte: zlib.error "invalid code lengths set"
    path = tmp_path / "vol_16x16x16_uint8.raw.gz"
    path.write_bytes(bytes(blob))
    scen = tmp_path / "file.toml"
    scen.write_text(SCENARIO.replace('dataset = "sphere_shell"\nparams = { resolution = 16 }',
                                     f'file = "{path}"').replace("[1.0, 0.3]", "[255.0, 0.3]")
                    .replace("domain = [0.0, 1.0]", "domain = [0.0, 255.0]"))
    rc = cli.main(["render", str(scen), "-r", "raycast", "--size", "8",
                   "-o", str(tmp_path / "x.png")])
    assert rc == 2
    _one_line_error(capsys, str(path), "error", "Fetch or copy it again")


# -- fetch -------------------------------------------------------------------------------------
@pytest.fixture
def registry():
    return default_dataset_registry(entry_points=[])


class _Stall(http.server.BaseHTTPRequestHandler):
    """Sends 5000 of the 262144 bytes it announces, then stalls."""

    def do_GET(self):  # noqa: N802 - http.server's name
        self.send_response(200)
        self.send_header("Content-Length", str(64 ** 3))
        self.end_headers()
        self.wfile.write(bytes(5000))
        self.wfile.flush()
        time.sleep(3)

    def log_message(self, *args):
        pass


def test_a_stalled_download_reports_the_bytes_it_got(registry, tmp_path):
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Stall)
    threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.02},
                     daemon=True).start()
    try:
        url = f"http://127.0.0.1:{server.server_address[1]}/{FUEL}.raw"
        with pytest.raises(FetchError, match="after 5000 bytes"):
            fetch_dataset("fuel", registry=registry, data_dir=tmp_path / "d", url=url,
                          timeout=0.5)
    finally:
        server.shutdown()
        server.server_close()
    assert [p.name for p in (tmp_path / "d").iterdir()] == []


def _dead_pid() -> int:
    pid = os.getpid() + 100000
    while True:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return pid
        except PermissionError:
            pass
        pid += 1


def test_fetch_removes_a_killed_fetchs_partial_file_and_writes_0644(tmp_path):
    src = tmp_path / "src.raw"
    src.write_bytes(bytes(range(256)) * 4)
    data = tmp_path / "d"
    data.mkdir()
    dest = data / "vol.raw"
    killed = data / f".vol.raw.{_dead_pid()}.abcd1234.part"  # left by kill -9
    older = data / ".vol.raw.k2j4h5g6.part"  # an older vrbench's name, no pid
    alive = data / f".vol.raw.{os.getppid()}.abcd1234.part"  # a live fetch's: kept
    for p in (killed, older, alive):
        p.write_bytes(b"partial")
    old_umask = os.umask(0o077)  # even a strict umask gives a shared-readable file
    try:
        n = download(src.as_uri(), dest)
    finally:
        os.umask(old_umask)
    assert n == 1024 and dest.read_bytes() == src.read_bytes()
    assert stat.S_IMODE(dest.stat().st_mode) == 0o644
    assert not killed.exists() and not older.exists() and alive.exists()
    assert remove_stale_partials(dest) == []
