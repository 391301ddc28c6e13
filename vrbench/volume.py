"""The in-memory volume every loader produces and every renderer consumes."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class AnalyticField:
    """A continuous scalar field the grid was sampled from, for true reference images.

    ``kind`` names a field the reference renderer knows how to evaluate (e.g.
    ``"marschner_lobb"``); ``params`` are its parameters. The field is evaluated in *unit
    coordinates* ``q = p / half_extent`` where ``p`` is the world position (see
    :mod:`vrbench.camera`) and ``half_extent`` is given per axis (x, y, z), so ``q`` spans
    ``[-1, 1]`` across the voxel-centre box. ``value_scale`` maps the function to data values.
    """

    kind: str
    params: dict[str, float]
    half_extent: tuple[float, float, float]
    value_scale: float = 1.0


@dataclass(frozen=True)
class Volume:
    """A scalar volume on a uniform rectilinear grid.

    Attributes
    ----------
    name : str
        Dataset id it came from.
    data : ndarray
        float32 array of shape ``(nz, ny, nx)``, C-contiguous, original data values. It is a
        read-only view (the array passed in stays writable to its owner): one volume is shared
        by every renderer and the reference of a run, so a write into it raises at once
        (:func:`volume_write_error` turns numpy's error into one naming the renderer).
    spacing : tuple of float
        Voxel spacing ``(sx, sy, sz)`` in world units.
    value_range : tuple of float
        ``(min, max)`` the data type can hold (e.g. 0..255 for uint8); the natural domain for
        transfer functions.
    source_dtype : str
        dtype of the stored data before conversion to float32.
    analytic : AnalyticField or None
        The continuous field behind procedural data, when known.
    metadata : dict
        Provenance (file, checksum, generator parameters).
    """

    name: str
    data: np.ndarray
    spacing: tuple[float, float, float] = (1.0, 1.0, 1.0)
    value_range: tuple[float, float] = (0.0, 1.0)
    source_dtype: str = "float32"
    analytic: AnalyticField | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        data = self.data
        if data.ndim != 3:
            raise ValueError(f"volume {self.name!r}: expected a 3-D array, got shape {data.shape}")
        if data.dtype != np.float32 or not data.flags.c_contiguous:
            object.__setattr__(self, "data", np.ascontiguousarray(data, dtype=np.float32))
        if self.data.flags.writeable:
            view = self.data.view()
            view.setflags(write=False)
            object.__setattr__(self, "data", view)
        if not np.isfinite(self.data).all():
            bad = int((~np.isfinite(self.data)).sum())
            raise ValueError(
                f"volume {self.name!r} contains {bad} NaN or infinite values; "
                "clean the data (e.g. np.nan_to_num) before rendering it"
            )
        sp = tuple(float(s) for s in self.spacing)
        if len(sp) != 3 or not all(s > 0 for s in sp):
            raise ValueError(
                f"volume {self.name!r}: spacing must be three positive numbers, got {sp}")
        object.__setattr__(self, "spacing", sp)

    @property
    def shape(self) -> tuple[int, int, int]:
        """Array shape ``(nz, ny, nx)``."""
        return tuple(self.data.shape)

    @property
    def dims(self) -> tuple[int, int, int]:
        """Grid dimensions ``(nx, ny, nz)`` as file names and manifests state them."""
        nz, ny, nx = self.data.shape
        return nx, ny, nz

    @property
    def voxel(self) -> float:
        """Length of "one voxel": the smallest spacing."""
        return min(self.spacing)


def is_volume_write_error(exc: BaseException) -> bool:
    """Whether ``exc`` is numpy's (or numba's) refusal to write into a read-only array."""
    text = str(exc).lower()
    if isinstance(exc, ValueError) and "read-only" in text:
        return True  # numpy: "assignment destination is read-only"
    return type(exc).__name__ == "TypingError" and "readonly" in text  # numba, at compile time


def volume_write_error(exc: BaseException, renderer: str, stage: str) -> Exception | None:
    """The error to raise instead of ``exc`` when ``exc`` is a write into the read-only volume.

    Returns ``None`` when ``exc`` is something else. ``stage`` names what ran (``"prepare"``,
    ``"render"``).
    """
    if not is_volume_write_error(exc):
        return None
    return VolumeWriteError(
        f"renderer {renderer!r} tried to write into volume.data during {stage}(); volumes are "
        "read-only because every renderer and the reference share them: copy the array first "
        f"(volume.data.copy()) and change the copy ({type(exc).__name__}: "
        f"{' '.join(str(exc).split())[:200]})")


class VolumeWriteError(RuntimeError):
    """A renderer wrote into a volume's (read-only) data."""
