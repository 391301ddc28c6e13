"""The results of a run: the long-form table's schema, its parquet file and the run manifest.

A run directory written by :func:`vrbench.runner.run_sweep` holds

``results.parquet``
    One row per case (scenario x renderer x parameter point x view x magnification x image
    size); the columns are :data:`REQUIRED_COLUMNS` plus one ``counter_<name>`` column per work
    counter a renderer reported. ``status`` says what became of the case (:class:`CaseStatus`):
    ``ok``; ``failed``, with ``error`` set (``"Type: message"``) and NaN timings or metrics
    where it got no further; ``skipped``, the renderer is not installed here (``reason``: its
    install hint); ``unsupported``, the scene is beyond the renderer's declared capabilities
    (``reason``: which features). Only ``ok`` and ``failed`` cases ran.
``manifest.json``
    Where and how the run was made (:func:`machine_info`), the sweep hash, the results schema
    version, the reference tolerance and the report's baseline renderer.
``images/``
    An EXR (float32, with provenance metadata) and a PNG preview per case.
"""

from __future__ import annotations

import json
import os
import platform
import re
import subprocess
import sys
from collections.abc import Iterable
from enum import StrEnum
from importlib import metadata
from pathlib import Path
from typing import Any

import pandas as pd

#: Version of the results table layout; bump it when a column changes meaning or disappears.
#: 2 added ``status`` and ``reason``; tables of version 1 are read with both derived.
RESULTS_SCHEMA_VERSION = 2

RESULTS_FILE = "results.parquet"
MANIFEST_FILE = "manifest.json"

class CaseStatus(StrEnum):
    """What became of a case (the ``status`` column)."""

    OK = "ok"                    #: rendered, timed (and compared, when the reference rendered)
    FAILED = "failed"            #: something went wrong: ``error`` says what
    SKIPPED = "skipped"          #: the renderer is not installed here: ``reason`` is the hint
    UNSUPPORTED = "unsupported"  #: beyond the renderer's capabilities: ``reason`` says which


#: Statuses of cases that ran; a resumed run redoes the others (installs and plugins change).
RAN_STATUSES = (CaseStatus.OK.value, CaseStatus.FAILED.value)

#: Columns that identify a case: two rows with the same key are the same measurement.
CASE_KEY = ("scenario", "renderer", "params", "view", "magnification", "width", "height")

#: Every results table has these columns, in this order (counters follow).
REQUIRED_COLUMNS = (
    "scenario",          # scenario id (Scenario.name)
    "scenario_file",     # the scenario file the sweep named
    "dataset",           # dataset id or file name
    "renderer",          # registered renderer name
    "params",            # renderer parameters, canonical JSON (sorted keys, defaults filled in)
    "view",              # view name in the sweep
    "view_direction",    # JSON [x, y, z], unit vector from the centre towards the eye
    "magnification",
    "width",
    "height",
    "status",            # CaseStatus: ok, failed, skipped or unsupported
    "reason",            # why skipped or unsupported (install hint, unsupported features)
    "repeats",           # timed frames behind the medians
    "time_median_s",     # median frame time (compile excluded)
    "time_min_s",
    "time_max_s",
    "time_spread_s",     # max - min of the timed frames
    "prepare_s",         # Renderer.prepare for this (renderer, scenario, params)
    "compile_s",         # the warm-up render after prepare (vrbench.timing), not a frame
    "rmse",
    "psnr",
    "ssim",
    "flip",
    "bias",
    "structure",
    "noise",
    "data_range",        # the data range the metrics used
    "color_space",       # colour space the metrics compared in
    "reference_renderer",
    "reference_params",  # JSON
    "reference_key",     # reference-cache key (sha256)
    "reference_error",   # why there are no metrics, when the reference failed
    "image",             # EXR path relative to the run directory
    "error",             # "Type: message" when the case failed, else None
)


COUNTER_PREFIX = "counter_"

_FLOAT_COLUMNS = (
    "magnification", "time_median_s", "time_min_s", "time_max_s", "time_spread_s", "prepare_s",
    "compile_s", "rmse", "psnr", "ssim", "flip", "bias", "structure", "noise", "data_range",
)
_INT_COLUMNS = ("width", "height", "repeats")


class ResultsError(RuntimeError):
    """A run directory or results file that cannot be used; the message says what to do."""


def empty_row() -> dict[str, Any]:
    """A row with every required column set to its missing value."""
    return {c: (float("nan") if c in _FLOAT_COLUMNS else None) for c in REQUIRED_COLUMNS}


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no whitespace: equal values give equal strings."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)


def _status_from_error(error) -> str:
    """The status of a row that names none (schema version 1): failed when it has an error."""
    failed = error is not None and error == error  # NaN != NaN
    return CaseStatus.FAILED.value if failed else CaseStatus.OK.value


def results_frame(rows: Iterable[dict[str, Any]]) -> pd.DataFrame:
    """Build the results table from row dicts: required columns first, then counters, sorted.

    Missing required columns are filled with their missing value, and a row without a
    ``status`` gets ``failed`` when it has an ``error``, else ``ok``; dtypes are normalised so
    that tables built at different times concatenate and compare.
    """
    df = pd.DataFrame(list(rows))
    for c in REQUIRED_COLUMNS:
        if c not in df.columns:
            df[c] = float("nan") if c in _FLOAT_COLUMNS else None
    if len(df):
        df["status"] = [s if isinstance(s, str) and s else _status_from_error(e)
                        for s, e in zip(df["status"], df["error"], strict=True)]
    counters = sorted(c for c in df.columns if c.startswith(COUNTER_PREFIX))
    extra = sorted(c for c in df.columns if c not in REQUIRED_COLUMNS and c not in counters)
    df = df[list(REQUIRED_COLUMNS) + counters + extra]
    for c in _FLOAT_COLUMNS + tuple(counters):
        df[c] = pd.to_numeric(df[c], errors="coerce").astype("float64")
    for c in _INT_COLUMNS:
        df[c] = pd.to_numeric(df[c], errors="coerce").astype("Int64")
    for c in REQUIRED_COLUMNS:
        if c not in _FLOAT_COLUMNS and c not in _INT_COLUMNS:
            df[c] = df[c].astype("object").where(df[c].notna(), None)
    return df.reset_index(drop=True)


def write_results(path: str | os.PathLike, df: pd.DataFrame) -> None:
    """Write the table to parquet atomically (a temporary file renamed over ``path``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    df.to_parquet(tmp, index=False)
    os.replace(tmp, path)


def read_results(path: str | os.PathLike) -> pd.DataFrame:
    """Read a results table (a ``results.parquet`` file or a run directory holding one)."""
    path = Path(path)
    if path.is_dir():
        path = path / RESULTS_FILE
    if not path.is_file():
        raise ResultsError(f"{path}: no results table here (run `vrbench run SWEEP --out DIR` "
                           "first, or point at the run directory)")
    try:
        df = pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises several types for a damaged file
        raise ResultsError(f"{path}: cannot read the results table ({exc}); delete it and "
                           "re-run, or resume from a copy") from None
    if "status" not in df.columns and "error" in df.columns:  # schema version 1
        df.insert(df.columns.get_loc("repeats") if "repeats" in df.columns else 0, "status",
                  [_status_from_error(e) for e in df["error"]])
        df.insert(df.columns.get_loc("status") + 1, "reason", None)
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise ResultsError(f"{path}: not a vrbench results table of schema version "
                           f"{RESULTS_SCHEMA_VERSION} (missing columns {missing})")
    return df


def case_key(row: dict[str, Any] | pd.Series) -> tuple:
    """The :data:`CASE_KEY` tuple of a row (magnification as float, sizes as int)."""
    return (str(row["scenario"]), str(row["renderer"]), str(row["params"]), str(row["view"]),
            float(row["magnification"]), int(row["width"]), int(row["height"]))


# -- manifest -----------------------------------------------------------------------------------
#: Packages whose versions every manifest records; plugins add theirs (distribution_packages).
CORE_PACKAGES = ("vrbench", "numpy", "numba", "llvmlite", "pandas", "pyarrow", "pydantic",
             "OpenImageIO", "scikit-image", "flip-evaluator", "matplotlib", "rich")


def cpu_model() -> str:
    """The CPU model name (from ``/proc/cpuinfo`` on Linux, else :func:`platform.processor`)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def package_versions(names: Iterable[str] = CORE_PACKAGES) -> dict[str, str | None]:
    """Installed versions of the packages that affect results (``None`` when absent)."""
    out = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def distribution_packages(distributions: Iterable[str]) -> list[str]:
    """The distributions and every package they require, extras included (names only).

    The runner passes the distributions of the run's renderer plugins, so the manifest
    records the versions of what a plugin wraps (VTK, say) without the core naming it.
    """
    out: list[str] = []
    for dist in distributions:
        out.append(dist)
        try:
            requires = metadata.requires(dist) or []
        except metadata.PackageNotFoundError:
            continue
        for req in requires:
            name = re.match(r"[A-Za-z0-9][A-Za-z0-9._-]*", req.strip())
            if name:
                out.append(name.group(0))
    return list(dict.fromkeys(out))


def git_commit(path: str | os.PathLike | None = None) -> dict[str, Any]:
    """``{"commit": sha or None, "dirty": bool or None}`` of the checkout holding ``path``."""
    cwd = Path(path) if path else Path(__file__).resolve().parent
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                cwd=cwd, capture_output=True, text=True, timeout=10,
                                check=True).stdout
        return {"commit": sha, "dirty": bool(status.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def numba_info() -> dict[str, Any]:
    """numba's threading layer (``None`` before any parallel kernel ran) and thread count."""
    try:
        import numba
    except ImportError:
        return {"threading_layer": None, "num_threads": None}
    try:
        layer = numba.threading_layer()
    except ValueError:  # no parallel kernel has run yet
        layer = None
    return {"threading_layer": layer, "num_threads": int(numba.get_num_threads()),
            "config_threading_layer": numba.config.THREADING_LAYER}


def machine_info() -> dict[str, Any]:
    """Machine, CPU, OS and Python of this process."""
    return {
        "hostname": platform.node(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_model": cpu_model(),
        "cpu_count": os.cpu_count(),
        "python": sys.version.split()[0],
    }


def write_manifest(path: str | os.PathLike, manifest: dict[str, Any]) -> None:
    """Write ``manifest.json`` atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(manifest, indent=2, sort_keys=True, default=str) + "\n")
    os.replace(tmp, path)


def read_manifest(run_dir: str | os.PathLike) -> dict[str, Any]:
    """The manifest of a run directory (``{}`` when it has none)."""
    path = Path(run_dir) / MANIFEST_FILE
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ResultsError(f"{path}: not valid JSON ({exc})") from None
