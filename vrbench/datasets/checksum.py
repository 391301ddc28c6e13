"""SHA-512 of a data file's *decompressed* bytes, streamed, with an optional result cache.

The cache lives under :func:`vrbench.config.cache_dir` (never in the data directory, which may
be read-only) and maps a resolved path, its size and its modification time to the digest, so
that listing datasets does not decompress every file each time.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import os
import tempfile
import zlib
from pathlib import Path

from vrbench import config

CHUNK = 1 << 20
CACHE_FILE = "dataset-sha512.json"


def open_decompressed(path: str | os.PathLike):
    """Open ``path`` for binary reading, transparently gunzipping a ``.gz`` file."""
    path = Path(path)
    if path.suffix == ".gz":
        return gzip.open(path, "rb")
    return open(path, "rb")


def sha512_file(path: str | os.PathLike) -> str:
    """Hex SHA-512 of the file's bytes after decompression (``.gz`` files are gunzipped).

    Parameters
    ----------
    path : path-like
        A ``.raw``, ``.raw.gz`` or any other file.

    Returns
    -------
    str
        128 lowercase hex digits.
    """
    h = hashlib.sha512()
    try:
        with open_decompressed(path) as f:
            while chunk := f.read(CHUNK):
                h.update(chunk)
    except (EOFError, zlib.error) as exc:
        from vrbench.datasets.errors import DatasetFileError

        raise DatasetFileError(f"{path}: cannot be decompressed ({type(exc).__name__}: {exc}); "
                               "the file is damaged or truncated: fetch or copy it again") from exc
    return h.hexdigest()


def _cache_path() -> Path:
    return config.cache_dir() / CACHE_FILE


def _key(path: Path) -> tuple[str, int, int]:
    st = path.stat()
    return str(path.resolve()), st.st_size, st.st_mtime_ns


def _read_cache() -> dict:
    try:
        return json.loads(_cache_path().read_text())
    except (OSError, ValueError):
        return {}


def remember_sha512(path: str | os.PathLike, digest: str) -> None:
    """Record ``digest`` for ``path`` in the cache; an unwritable cache is silently skipped."""
    path = Path(path)
    try:
        key, size, mtime = _key(path)
        cache = _read_cache()
        if cache.get(key) == {"size": size, "mtime_ns": mtime, "sha512": digest}:
            return  # already known: no rewrite on every load
        cache[key] = {"size": size, "mtime_ns": mtime, "sha512": digest}
        target = _cache_path()
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=".sha512-", suffix=".json")
        with os.fdopen(fd, "w") as f:
            json.dump(cache, f, indent=1)
        os.replace(tmp, target)
    except OSError:
        pass


def cached_sha512(path: str | os.PathLike) -> str:
    """:func:`sha512_file`, answered from the cache when size and mtime are unchanged."""
    path = Path(path)
    key, size, mtime = _key(path)
    hit = _read_cache().get(key)
    if hit and hit.get("size") == size and hit.get("mtime_ns") == mtime:
        return hit["sha512"]
    digest = sha512_file(path)
    remember_sha512(path, digest)
    return digest
