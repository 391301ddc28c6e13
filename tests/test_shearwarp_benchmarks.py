"""Helpers of the shear-warp benchmark scripts (no numba, no data)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from shearwarp_composite_ab import child_arguments  # noqa: E402
from shearwarp_composite_micro import aligned_empty  # noqa: E402


@pytest.mark.parametrize("align,pad", [(64, 0), (4096, 0), (4096, 1088)])
def test_aligned_empty_is_aligned_and_zero(align, pad):
    a = aligned_empty(1000, np.float32, align, pad=pad)
    assert a.shape == (1000,) and a.dtype == np.float32
    assert a.ctypes.data % align == pad
    assert not a.any()
    a[:] = 1.0  # writable, and the whole range is its own
    assert a.sum() == 1000.0


def test_aligned_empty_huge_is_2mib_aligned():
    a = aligned_empty(3 << 18, np.int32, 2 << 20, huge=True)
    assert a.ctypes.data % (2 << 20) == 0
    assert a.size == 3 << 18 and not a.any()


def test_child_arguments_drop_the_driver_options():
    argv = ["--a", "HEAD~1", "--processes", "4", "--out=x.json", "--folder", "/tmp/f",
            "--rounds", "10", "--only", "a", "--scenes", "skull"]
    assert child_arguments(argv) == ["--a", "HEAD~1", "--rounds", "10", "--scenes", "skull"]
