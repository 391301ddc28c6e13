"""Read volume files (headerless raw, gzipped raw, NRRD) into :class:`vrbench.volume.Volume`.

Every loader returns float32 data indexed ``[z, y, x]`` (x fastest on disk, as the Open SciVis
files and the manifest of ``shared/datasets`` store it). ``value_range`` is the full range of
the stored integer type (0..255 for uint8, 0..65535 for uint16), or the data's min/max for
floating-point files. ``metadata`` records the path, the SHA-512 of the decompressed bytes and
whether it was checked against an expected digest.
"""

from __future__ import annotations

import hashlib
import os
import re
import zlib
from pathlib import Path

import numpy as np

from vrbench.datasets.checksum import CHUNK, open_decompressed, remember_sha512
from vrbench.datasets.errors import ChecksumMismatchError, DatasetFileError
from vrbench.volume import Volume

RAW_DTYPES = ("uint8", "int8", "uint16", "int16", "uint32", "int32", "float32", "float64")

_SCIVIS_NAME = re.compile(
    r"^(?P<name>.+?)_(?P<nx>\d+)x(?P<ny>\d+)x(?P<nz>\d+)_(?P<dtype>" + "|".join(RAW_DTYPES)
    + r")(?:\.raw)?(?:\.gz)?$")


def parse_scivis_name(filename: str | os.PathLike) -> tuple[str, tuple[int, int, int], str] | None:
    """Split an Open SciVis file name such as ``fuel_64x64x64_uint8.raw`` into its parts.

    Parameters
    ----------
    filename : str or path-like
        File name or path; only the last component is looked at. ``.raw``, ``.raw.gz`` or no
        suffix are accepted.

    Returns
    -------
    (name, dims, dtype) or None
        ``dims`` is ``(nx, ny, nz)``; None when the name does not follow the convention.
    """
    m = _SCIVIS_NAME.match(Path(filename).name)
    if not m:
        return None
    return m["name"], (int(m["nx"]), int(m["ny"]), int(m["nz"])), m["dtype"]


def dtype_value_range(dtype: np.dtype | str, data: np.ndarray | None = None) -> tuple[float, float]:
    """The natural data range: the type's full range for integers, data min/max for floats.

    A constant float volume gets ``(v, v + 1)`` so that transfer-function domains stay non-empty.
    """
    dt = np.dtype(dtype)
    if dt.kind in "ui":
        info = np.iinfo(dt)
        return float(info.min), float(info.max)
    if data is None or data.size == 0:
        return 0.0, 1.0
    lo, hi = float(np.min(data)), float(np.max(data))
    return (lo, hi) if hi > lo else (lo, lo + 1.0)


def _check_finite(data: np.ndarray, path: Path) -> None:
    if np.issubdtype(data.dtype, np.floating):
        bad = ~np.isfinite(data)
        if bad.any():
            n_nan = int(np.isnan(data).sum())
            raise DatasetFileError(
                f"{path}: {int(bad.sum())} of {data.size} voxels are not finite ({n_nan} NaN, "
                f"{int(bad.sum()) - n_nan} infinite); renderers need finite values. Clean the "
                "file (e.g. numpy.nan_to_num) and save it again.")


def _verify(path: Path, actual: str, expected: str | None) -> bool:
    if expected is None:
        return False
    if actual.lower() != expected.lower():
        raise ChecksumMismatchError(
            f"{path}: SHA-512 of the decompressed bytes does not match the registered one.\n"
            f"  expected {expected.lower()}\n  actual   {actual}\n"
            "The file is corrupt, truncated or a different version. Delete it and fetch it again "
            "(`vrbench datasets fetch NAME`), or load it through `file = ...` if it is "
            "intentionally different.")
    return True


def read_raw_bytes(path: Path, expected_bytes: int, layout: str) -> tuple[bytearray, str]:
    """Read exactly ``expected_bytes`` decompressed bytes and their SHA-512, streamed.

    ``layout`` ("64x64x64 uint8") only words the error when the size is wrong.
    """
    buf = bytearray(expected_bytes)
    view = memoryview(buf)
    h = hashlib.sha512()
    n = 0
    extra = 0
    try:
        with open_decompressed(path) as f:
            while n < expected_bytes:
                k = f.readinto(view[n:n + CHUNK])
                if not k:
                    break
                h.update(view[n:n + k])
                n += k
            while chunk := f.read(CHUNK):
                extra += len(chunk)
    except (OSError, EOFError, zlib.error) as exc:  # gzip.BadGzipFile is an OSError
        raise DatasetFileError(f"{path}: cannot be read ({type(exc).__name__}: {exc}); is it a "
                               "complete, undamaged file? Fetch or copy it again") from exc
    actual = n + extra
    if actual != expected_bytes:
        hint = ""
        if actual > expected_bytes and extra <= 4096:
            hint = f" {extra} extra bytes look like a header: strip it, or load the file as NRRD."
        raise DatasetFileError(
            f"{path}: expected {expected_bytes} bytes of voxels ({layout}) but the "
            f"{'decompressed ' if path.suffix == '.gz' else ''}file has {actual}. Likely causes: "
            "wrong dims or dtype (check the file name or the `dims`/`dtype` fields), or a file "
            f"with a header.{hint}")
    return buf, h.hexdigest()


def load_raw(path: str | os.PathLike, *, dims: tuple[int, int, int] | None = None,
             dtype: str | None = None, endianness: str = "little",
             spacing: tuple[float, float, float] | None = None, name: str | None = None,
             sha512: str | None = None) -> Volume:
    """Load a headerless ``.raw`` or ``.raw.gz`` volume.

    Parameters
    ----------
    path : path-like
        The file. x varies fastest on disk, then y, then z.
    dims : (nx, ny, nz), optional
        Grid size; parsed from an Open SciVis name (``fuel_64x64x64_uint8.raw``) when omitted.
    dtype : str, optional
        Voxel type, one of :data:`RAW_DTYPES`; parsed from the name when omitted.
    endianness : {"little", "big"}
        Byte order of multi-byte voxels.
    spacing : (sx, sy, sz), optional
        Voxel spacing; default 1, 1, 1.
    name : str, optional
        Volume name; default the name part of the file name.
    sha512 : str, optional
        Expected SHA-512 of the decompressed bytes; a mismatch raises
        :class:`ChecksumMismatchError`.

    Returns
    -------
    Volume
        float32 data ``[z, y, x]``; ``metadata`` has ``path``, ``sha512``, ``verified``.
    """
    path = Path(path)
    if not path.is_file():
        raise DatasetFileError(f"{path}: no such file")
    parsed = parse_scivis_name(path.name)
    if dims is None or dtype is None:
        if parsed is None:
            missing = " and ".join(k for k, v in (("dims", dims), ("dtype", dtype)) if v is None)
            raise DatasetFileError(
                f"{path}: give {missing} (e.g. dims = [64, 64, 64], dtype = 'uint8'); they can "
                "only be guessed from Open SciVis names like 'fuel_64x64x64_uint8.raw'.")
        dims = dims or parsed[1]
        dtype = dtype or parsed[2]
    if dtype not in RAW_DTYPES:
        raise DatasetFileError(f"{path}: unsupported dtype {dtype!r}; use one of {RAW_DTYPES}")
    if endianness not in ("little", "big"):
        raise DatasetFileError(f"{path}: endianness must be 'little' or 'big', got {endianness!r}")
    nx, ny, nz = (int(d) for d in dims)
    dt = np.dtype(dtype).newbyteorder("<" if endianness == "little" else ">")
    expected = nx * ny * nz * dt.itemsize
    buf, digest = read_raw_bytes(path, expected, f"{nx}x{ny}x{nz} {dtype}, {dt.itemsize} bytes "
                                 "per voxel")
    raw = np.frombuffer(buf, dtype=dt).reshape(nz, ny, nx)
    _check_finite(raw, path)
    verified = _verify(path, digest, sha512)
    if verified:
        remember_sha512(path, digest)
    return Volume(
        name=name or (parsed[0] if parsed else path.name.split(".")[0]),
        data=raw.astype(np.float32),
        spacing=tuple(spacing) if spacing is not None else (1.0, 1.0, 1.0),
        value_range=dtype_value_range(dt, raw),
        source_dtype=np.dtype(dtype).name,
        metadata={"path": str(path), "sha512": digest, "verified": verified,
                  "dims": (nx, ny, nz), "endianness": endianness},
    )


def _nrrd_spacing(header: dict, path: Path) -> tuple[float, float, float]:
    if header.get("spacings") is not None:
        sp = [float(s) for s in header["spacings"]]
    elif header.get("space directions") is not None:
        sp = []
        for row in header["space directions"]:
            row = np.asarray(row, dtype=float)
            if row.ndim == 0 or not np.isfinite(row).all():  # 'none' axis
                raise DatasetFileError(f"{path}: a spatial axis has no space direction")
            sp.append(float(np.linalg.norm(row)))
    else:
        return 1.0, 1.0, 1.0
    if len(sp) != 3 or not all(np.isfinite(s) and s > 0 for s in sp):
        raise DatasetFileError(f"{path}: cannot use NRRD spacing {sp}; give `spacing` explicitly")
    return sp[0], sp[1], sp[2]


def load_nrrd(path: str | os.PathLike, *, spacing: tuple[float, float, float] | None = None,
              name: str | None = None, sha512: str | None = None) -> Volume:
    """Load a 3-D scalar NRRD file (``.nrrd`` or ``.nhdr``) with pynrrd.

    The data is read in C order (``index_order='C'``), so the array is ``[z, y, x]`` while the
    header lists axes x, y, z. Spacing comes from ``spacings`` or from the lengths of the
    ``space directions`` vectors, unless ``spacing`` overrides it. ``sha512`` is checked against
    the digest of the whole file (header included).
    """
    import nrrd  # lazily: listing datasets needs no NRRD reader

    path = Path(path)
    if not path.is_file():
        raise DatasetFileError(f"{path}: no such file")
    try:
        data, header = nrrd.read(str(path), index_order="C")
    except Exception as exc:  # pynrrd raises NRRDError and assorted others
        raise DatasetFileError(f"{path}: not a readable NRRD file ({exc})") from exc
    if data.ndim != 3:
        raise DatasetFileError(
            f"{path}: expected a 3-D scalar volume, got {data.ndim} axes of sizes "
            f"{tuple(reversed(data.shape))} (x first); vector or time-varying data is not "
            "supported.")
    _check_finite(data, path)
    from vrbench.datasets.checksum import sha512_file

    digest = sha512_file(path)
    verified = _verify(path, digest, sha512)
    sp = tuple(spacing) if spacing is not None else _nrrd_spacing(header, path)
    return Volume(
        name=name or path.name.split(".")[0],
        data=data.astype(np.float32),
        spacing=sp,
        value_range=dtype_value_range(data.dtype, data),
        source_dtype=data.dtype.name,
        metadata={"path": str(path), "sha512": digest, "verified": verified,
                  "dims": tuple(int(s) for s in reversed(data.shape))},
    )


def load_file(path: str | os.PathLike, *, dims=None, dtype=None, endianness: str = "little",
              spacing=None, name: str | None = None, sha512: str | None = None) -> Volume:
    """Load ``path`` by its suffix: ``.nrrd``/``.nhdr`` with :func:`load_nrrd`, else raw.

    See :func:`load_raw` for the parameters; ``dims``, ``dtype`` and ``endianness`` are
    rejected for NRRD files, whose header states them.
    """
    path = Path(path)
    if path.suffix.lower() in (".nrrd", ".nhdr"):
        if dims is not None or dtype is not None:
            raise DatasetFileError(f"{path}: an NRRD header states dims and dtype; remove "
                                   "`dims`/`dtype` from the data section")
        return load_nrrd(path, spacing=spacing, name=name, sha512=sha512)
    if not path.is_file():
        raise DatasetFileError(
            f"{path}: no such file (relative paths in a scenario are resolved against the "
            "scenario file's folder)")
    return load_raw(path, dims=dims, dtype=dtype, endianness=endianness, spacing=spacing,
                    name=name, sha512=sha512)
