"""Settings read from the environment (and overridden by CLI options)."""

from __future__ import annotations

import os
from pathlib import Path

DATA_DIR_ENV = "VRBENCH_DATA"
CACHE_DIR_ENV = "VRBENCH_CACHE"


def data_dir(override: str | os.PathLike | None = None) -> Path:
    """The data directory holding dataset files.

    Order: ``override`` (the ``--data-dir`` option), ``$VRBENCH_DATA``, then
    ``~/.local/share/vrbench/datasets``.
    """
    if override:
        return Path(override).expanduser()
    env = os.environ.get(DATA_DIR_ENV)
    if env:
        return Path(env).expanduser()
    return Path.home() / ".local" / "share" / "vrbench" / "datasets"


def cache_dir(override: str | os.PathLike | None = None) -> Path:
    """Where reference images are cached: ``override``, ``$VRBENCH_CACHE``, ``~/.cache/vrbench``."""
    if override:
        return Path(override).expanduser()
    env = os.environ.get(CACHE_DIR_ENV)
    if env:
        return Path(env).expanduser()
    return Path.home() / ".cache" / "vrbench"
