"""Fetching against a local HTTP server on 127.0.0.1 (there is no internet here)."""

from __future__ import annotations

import functools
import gzip
import http.server
import socket
import threading
from pathlib import Path

import pytest

from vrbench import cli
from vrbench.datasets import ChecksumMismatchError, FetchError, default_dataset_registry
from vrbench.datasets.fetch import candidate_urls, fetch_dataset

FUEL = "fuel_64x64x64_uint8"


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VRBENCH_CACHE", str(tmp_path / "cache"))


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):  # keep pytest output clean
        pass


@pytest.fixture
def serve():
    """``serve(folder) -> base URL`` of a threaded HTTP server on 127.0.0.1 for ``folder``."""
    servers = []

    def start(folder: Path) -> str:
        handler = functools.partial(_QuietHandler, directory=str(folder))
        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.02},
                         daemon=True).start()
        servers.append(server)
        return f"http://127.0.0.1:{server.server_address[1]}"

    yield start
    for server in servers:
        server.shutdown()
        server.server_close()


@pytest.fixture
def registry():
    return default_dataset_registry(entry_points=[])


def _need(shared_data: Path, stem: str) -> Path:
    path = shared_data / f"{stem}.raw.gz"
    if not path.is_file():
        pytest.skip(f"{path} absent")
    return path


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_candidate_urls(registry):
    spec = registry.get("fuel")
    assert candidate_urls(spec) == [spec.url]
    assert candidate_urls(spec, base_url="http://m/x/") == [f"http://m/x/{FUEL}.raw",
                                                            f"http://m/x/{FUEL}.raw.gz"]
    assert candidate_urls(spec, url="http://a/b.raw", base_url="http://m") == ["http://a/b.raw"]
    with pytest.raises(FetchError, match="procedural"):
        candidate_urls(registry.get("blobs"))
    with pytest.raises(FetchError, match="no registered download URL"):
        candidate_urls(registry.get("cthead"))


def test_fetch_from_mirror_tries_raw_then_gz(registry, shared_data, serve, tmp_path):
    _need(shared_data, FUEL)
    base = serve(shared_data)  # it holds only .raw.gz files: .raw answers 404
    data_dir = tmp_path / "data"
    res = fetch_dataset("fuel", registry=registry, data_dir=data_dir, base_url=base)
    assert res.downloaded and res.verified and res.url == f"{base}/{FUEL}.raw.gz"
    assert res.path == data_dir / f"{FUEL}.raw.gz"
    assert res.path.read_bytes() == (shared_data / f"{FUEL}.raw.gz").read_bytes()
    assert _leftovers(data_dir) == []
    vol = registry.load("fuel", data_dir=data_dir)
    assert vol.metadata["verified"] and vol.shape == (64, 64, 64)
    again = fetch_dataset("fuel", registry=registry, data_dir=data_dir, base_url=base)
    assert not again.downloaded and again.path == res.path


def test_fetch_plain_raw_with_url(registry, shared_data, serve, tmp_path):
    src = _need(shared_data, "nucleon_41x41x41_uint8")
    mirror = tmp_path / "mirror"
    mirror.mkdir()
    (mirror / "n.raw").write_bytes(gzip.decompress(src.read_bytes()))
    base = serve(mirror)
    seen = []
    res = fetch_dataset("nucleon", registry=registry, data_dir=tmp_path / "d",
                        url=f"{base}/n.raw", progress=lambda done, total: seen.append(total))
    assert res.path.name == "nucleon_41x41x41_uint8.raw" and res.nbytes == 41 ** 3
    assert seen and seen[-1] == 41 ** 3


def test_checksum_mismatch_removes_the_temporary_file(registry, shared_data, serve, tmp_path):
    src = _need(shared_data, FUEL)
    raw = bytearray(gzip.decompress(src.read_bytes()))
    raw[123] ^= 0x01
    mirror = tmp_path / "mirror"
    mirror.mkdir()
    (mirror / f"{FUEL}.raw.gz").write_bytes(gzip.compress(bytes(raw)))
    base = serve(mirror)
    data_dir = tmp_path / "data"
    with pytest.raises(ChecksumMismatchError) as err:
        fetch_dataset("fuel", registry=registry, data_dir=data_dir, base_url=base)
    msg = str(err.value)
    assert registry.get("fuel").sha512 in msg and "removed" in msg
    assert list(data_dir.iterdir()) == []


def test_http_404_everywhere_is_reported(registry, serve, tmp_path):
    base = serve(tmp_path)  # empty folder
    with pytest.raises(FetchError) as err:
        fetch_dataset("fuel", registry=registry, data_dir=tmp_path / "d", base_url=base)
    msg = str(err.value)
    assert msg.count("HTTP 404") == 2 and f"{FUEL}.raw.gz" in msg
    assert list((tmp_path / "d").iterdir()) == []


def test_unreachable_host_says_no_network(registry, tmp_path):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(FetchError, match="cannot connect"):
        fetch_dataset("fuel", registry=registry, data_dir=tmp_path,
                      url=f"http://127.0.0.1:{port}/{FUEL}.raw", timeout=5)
    assert _leftovers(tmp_path) == []


def test_wrong_size_download_is_rejected(registry, serve, tmp_path):
    mirror = tmp_path / "m"
    mirror.mkdir()
    (mirror / f"{FUEL}.raw").write_bytes(bytes(1000))
    with pytest.raises(FetchError, match="1000 bytes, expected 262144"):
        fetch_dataset("fuel", registry=registry, data_dir=tmp_path / "d",
                      base_url=serve(mirror))


def test_cli_fetch(shared_data, serve, tmp_path, capsys):
    _need(shared_data, FUEL)
    base = serve(shared_data)
    data_dir = tmp_path / "data"
    assert cli.main(["--data-dir", str(data_dir), "datasets", "fetch", "fuel",
                     "--base-url", base]) == 0
    assert "SHA-512 verified" in capsys.readouterr().out
    assert (data_dir / f"{FUEL}.raw.gz").is_file()
    assert cli.main(["--data-dir", str(data_dir), "datasets", "fetch", "ramp"]) == 2
    assert "procedural" in capsys.readouterr().err


def test_multi_member_gzip_in_small_chunks(registry, shared_data, serve, tmp_path, monkeypatch):
    src = _need(shared_data, FUEL)
    raw = gzip.decompress(src.read_bytes())
    mirror = tmp_path / "m"
    mirror.mkdir()
    (mirror / f"{FUEL}.raw.gz").write_bytes(gzip.compress(raw[:1000]) + gzip.compress(raw[1000:]))
    monkeypatch.setattr("vrbench.datasets.fetch.CHUNK", 77)  # members straddle chunk borders
    res = fetch_dataset("fuel", registry=registry, data_dir=tmp_path / "d",
                        url=f"{serve(mirror)}/{FUEL}.raw.gz")
    assert res.verified
    assert registry.load("fuel", data_dir=tmp_path / "d").metadata["verified"]
