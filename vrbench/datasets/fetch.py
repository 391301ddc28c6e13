"""Download a registered dataset into the data directory, verified, atomically.

The download streams into a hidden temporary file *in the data directory* (so the final rename
is atomic on one file system), the SHA-512 of the decompressed bytes is computed on the fly
(a ``.gz`` download is gunzipped in memory chunk by chunk just for the digest and kept
compressed on disk), and only a verified file is renamed to ``<file>.raw`` or
``<file>.raw.gz``, readable by everyone (mode 0644: data directories are shared). On any failure
the temporary file is removed, and the leftovers of an earlier fetch that was killed (its
process is gone) are removed before a new download starts. A stalled or broken download reports
the bytes that did arrive.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import urllib.error
import urllib.parse
import urllib.request
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from vrbench import __version__, config
from vrbench.datasets.checksum import CHUNK, cached_sha512, remember_sha512
from vrbench.datasets.errors import ChecksumMismatchError, DatasetError, FetchError
from vrbench.datasets.registry import DatasetRegistry, DatasetSpec, default_dataset_registry

__all__ = ["FetchResult", "candidate_urls", "download", "fetch_dataset",
           "remove_stale_partials"]


@dataclass(frozen=True)
class FetchResult:
    """What :func:`fetch_dataset` did.

    Attributes
    ----------
    name : str
        Dataset id.
    path : Path
        The verified file in the data directory.
    url : str or None
        Where it came from; None when it was already present and verified.
    verified : bool
        Its SHA-512 matched the registered one (False only when none is registered).
    downloaded : bool
        False when the file was already present and verified.
    nbytes : int
        Bytes written (as downloaded, i.e. compressed for ``.gz``).
    """

    name: str
    path: Path
    url: str | None
    verified: bool
    downloaded: bool
    nbytes: int = 0


def candidate_urls(spec: DatasetSpec, *, url: str | None = None,
                   base_url: str | None = None) -> list[str]:
    """URLs to try in order: ``url``; else ``BASE/<file>.raw`` and ``BASE/<file>.raw.gz``;
    else the registered URL.

    Raises
    ------
    FetchError
        Not a file dataset, or no URL is known.
    """
    if spec.kind != "file":
        raise FetchError(f"dataset {spec.name!r} is procedural: it is generated on load, there "
                         "is nothing to fetch")
    if url:
        return [url]
    if base_url:
        base = base_url.rstrip("/")
        return [f"{base}/{name}" for name in spec.file_names]
    if spec.url:
        return [spec.url]
    raise FetchError(f"dataset {spec.name!r} has no registered download URL; pass --url URL or "
                     f"--base-url MIRROR (a folder holding {' or '.join(spec.file_names)}), or "
                     "copy the file into the data directory yourself")


class _Digest:
    """SHA-512 of the decompressed stream, for plain or gzip input fed in chunks."""

    def __init__(self, gzipped: bool):
        self.hash = hashlib.sha512()
        self.size = 0
        self._z = zlib.decompressobj(wbits=31) if gzipped else None

    def update(self, chunk: bytes) -> None:
        if self._z is None:
            self._feed(chunk)
            return
        while chunk:
            if self._z.eof:  # a further gzip member follows the finished one
                self._z = zlib.decompressobj(wbits=31)
            self._feed(self._z.decompress(chunk))
            chunk = self._z.unused_data if self._z.eof else b""

    def _feed(self, data: bytes) -> None:
        self.hash.update(data)
        self.size += len(data)

    def finish(self) -> tuple[str, int]:
        if self._z is not None:
            if not self._z.eof:
                raise FetchError("the download ended inside the gzip stream (truncated file)")
            self._feed(self._z.flush())
        return self.hash.hexdigest(), self.size


def download(url: str, dest: Path, *, sha512: str | None = None,
             expected_size: int | None = None, timeout: float = 60.0,
             progress: Callable[[int, int | None], None] | None = None) -> int:
    """Stream ``url`` into ``dest`` through a temporary file beside it, verified.

    Parameters
    ----------
    url : str
        ``http(s)://`` or ``file://``. A path ending in ``.gz`` is kept compressed; the digest
        and size are of the decompressed bytes.
    dest : Path
        Final path; replaced atomically only after verification.
    sha512 : str, optional
        Expected SHA-512 of the decompressed bytes.
    expected_size : int, optional
        Expected decompressed size in bytes.
    timeout : float
        Socket timeout in seconds.
    progress : callable, optional
        Called as ``progress(bytes_so_far, total_or_None)`` after every chunk.

    Returns
    -------
    int
        Bytes written to ``dest``.

    Raises
    ------
    FetchError
        HTTP error, unreachable host, truncated download, unwritable folder, wrong size.
    ChecksumMismatchError
        The digest differs; nothing is left behind.
    """
    scheme = urllib.parse.urlsplit(url).scheme.lower()
    if scheme not in ("http", "https", "file"):
        raise FetchError(f"{url!r} is not a URL vrbench can fetch; give an http://, https:// or "
                         "file:// URL")
    gzipped = url.split("?")[0].endswith(".gz")
    folder = dest.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
        remove_stale_partials(dest)
        fd, tmp_name = tempfile.mkstemp(dir=folder, prefix=f".{dest.name}.{os.getpid()}.",
                                        suffix=PART_SUFFIX)
    except OSError as exc:
        raise FetchError(f"cannot write into the data directory {folder} ({exc}); choose a "
                         "writable one with --data-dir or $VRBENCH_DATA") from exc
    tmp = Path(tmp_name)
    written = 0
    try:
        req = urllib.request.Request(url, headers={"User-Agent": f"vrbench/{__version__}"})
        try:
            resp = urllib.request.urlopen(req, timeout=timeout)
        except ValueError as exc:
            raise FetchError(f"{url!r}: not a valid URL ({exc})") from exc
        except urllib.error.HTTPError as exc:
            raise FetchError(f"{url}: HTTP {exc.code} {exc.reason}") from exc
        except (TimeoutError, urllib.error.URLError, ConnectionError) as exc:
            reason = getattr(exc, "reason", exc)
            raise FetchError(
                f"{url}: cannot connect ({reason}). Is there network access? Without it, "
                "download the file elsewhere and copy it into the data directory, or point "
                "--base-url at a local mirror.") from exc
        digest = _Digest(gzipped)
        with resp, os.fdopen(fd, "wb") as out:
            fd = -1
            total = resp.headers.get("Content-Length")
            total = int(total) if total and total.isdigit() else None
            # read1: return what has arrived (up to CHUNK) instead of waiting for a full chunk,
            # so a stalled download reports the bytes it got
            read = getattr(resp, "read1", resp.read)
            try:
                while chunk := read(CHUNK):
                    out.write(chunk)
                    digest.update(chunk)
                    written += len(chunk)
                    if progress is not None:
                        progress(written, total)
            except zlib.error as exc:
                raise FetchError(f"{url}: not a valid gzip stream ({exc})") from exc
            except OSError as exc:  # includes timeouts
                raise FetchError(f"{url}: download interrupted after {written} bytes "
                                 f"({exc}); try again") from exc
        actual, size = digest.finish()
        if total is not None and written != total:
            raise FetchError(f"{url}: got {written} of {total} bytes; try again")
        if expected_size is not None and size != expected_size:
            raise FetchError(
                f"{url}: {size} {'decompressed ' if gzipped else ''}bytes, expected "
                f"{expected_size} (dims x dtype size); is this the right file?")
        if sha512 is not None and actual != sha512.lower():
            raise ChecksumMismatchError(
                f"{url}: SHA-512 of the {'decompressed ' if gzipped else ''}download does not "
                f"match the registered one.\n  expected {sha512.lower()}\n  actual   {actual}\n"
                "The temporary file was removed and nothing was installed. The mirror may hold "
                "a different version or a corrupt copy: try another --url/--base-url.")
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, dest)
        remember_sha512(dest, actual)
        return written
    except BaseException:
        if fd >= 0:
            os.close(fd)
        tmp.unlink(missing_ok=True)
        raise


#: Mode of fetched files: readable by every user of a shared data directory.
FILE_MODE = 0o644
#: Suffix of a download in progress (``.<file>.<pid>.<random>.part``).
PART_SUFFIX = ".part"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's live process
    return True


def remove_stale_partials(dest: Path) -> list[Path]:
    """Remove the hidden partial downloads of ``dest`` whose fetching process is gone.

    A partial file is ``.<dest name>.<pid>.<random>.part`` beside ``dest``; one whose pid is
    not a live process (a fetch killed with ``kill -9``), or that carries no pid (older
    vrbench), is removed. Returns the removed paths.
    """
    removed = []
    for part in dest.parent.glob(f".{dest.name}.*{PART_SUFFIX}"):
        middle = part.name[len(dest.name) + 2:-len(PART_SUFFIX)]
        pid_text = middle.split(".", 1)[0]
        if pid_text.isdigit() and _pid_alive(int(pid_text)):
            continue  # a download in progress (this process's own included)
        try:
            part.unlink()
            removed.append(part)
        except OSError:
            pass
    return removed


def fetch_dataset(name: str, *, registry: DatasetRegistry | None = None,
                  data_dir: str | os.PathLike | None = None, url: str | None = None,
                  base_url: str | None = None, force: bool = False, timeout: float = 60.0,
                  progress: Callable[[int, int | None], None] | None = None) -> FetchResult:
    """Download dataset ``name`` into the data directory unless a verified copy is there.

    Parameters
    ----------
    name : str
        A registered file dataset.
    registry : DatasetRegistry, optional
        Default: :func:`~vrbench.datasets.registry.default_dataset_registry`.
    data_dir : path-like, optional
        Target folder; default :func:`vrbench.config.data_dir`.
    url, base_url : str, optional
        See :func:`candidate_urls`. With ``base_url``, ``BASE/<file>.raw`` is tried first,
        then ``BASE/<file>.raw.gz`` when the first answers HTTP 404 (or any HTTP error).
    force : bool
        Download even when a verified copy is present.
    timeout : float
        Socket timeout in seconds.
    progress : callable, optional
        See :func:`download`.

    Returns
    -------
    FetchResult

    Raises
    ------
    FetchError, ChecksumMismatchError, UnknownDatasetError
    """
    reg = registry if registry is not None else default_dataset_registry()
    spec = reg.get(name)
    urls = candidate_urls(spec, url=url, base_url=base_url)
    folder = config.data_dir(data_dir)
    existing = reg.locate(name, folder)
    if existing is not None and not force and spec.sha512 is not None:
        try:
            if cached_sha512(existing) == spec.sha512:
                return FetchResult(name, existing, None, True, False)
        except (OSError, EOFError):
            pass  # unreadable: download a fresh copy
    failures = []
    for u in urls:
        dest = folder / (spec.file + (".raw.gz" if u.split("?")[0].endswith(".gz") else ".raw"))
        try:
            n = download(u, dest, sha512=spec.sha512, expected_size=spec.nbytes,
                         timeout=timeout, progress=progress)
        except FetchError as exc:
            cause = exc.__cause__
            if isinstance(cause, urllib.error.HTTPError) and u != urls[-1]:
                failures.append(str(exc))
                continue
            if failures:
                raise FetchError("; ".join([*failures, str(exc)])) from exc
            raise
        except ChecksumMismatchError:
            raise
        _drop_stale_twin(spec, dest)
        return FetchResult(name, dest, u, spec.sha512 is not None, True, n)
    raise DatasetError("unreachable")  # pragma: no cover - the loop returns or raises


def _drop_stale_twin(spec: DatasetSpec, dest: Path) -> None:
    """Remove the other variant (.raw vs .raw.gz) when it does not verify: it would shadow
    (or be shadowed by) the fresh download."""
    for fname in spec.file_names:
        other = dest.parent / fname
        if other == dest or not other.is_file():
            continue
        try:
            stale = spec.sha512 is not None and cached_sha512(other) != spec.sha512
        except (OSError, EOFError):
            stale = True
        if stale:
            other.unlink(missing_ok=True)
