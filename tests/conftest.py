"""Shared test setup: point the data directory at ../shared/datasets when it is not set."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "datasets"

if not os.environ.get("VRBENCH_DATA") and SHARED_DATA.is_dir():
    os.environ["VRBENCH_DATA"] = str(SHARED_DATA)


@pytest.fixture
def repo_root() -> Path:
    """The repository root (for scenario and sweep files)."""
    return REPO


@pytest.fixture
def shared_data() -> Path:
    """The real-data directory; skips the test when it is absent."""
    path = Path(os.environ.get("VRBENCH_DATA", SHARED_DATA))
    if not path.is_dir():
        pytest.skip(f"real datasets not found in {path} (set VRBENCH_DATA)")
    return path
