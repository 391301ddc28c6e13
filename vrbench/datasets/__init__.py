"""Datasets: procedural test volumes, the paper's real volumes and user files.

The one function most code needs is :func:`load_volume`, which turns a scenario's ``data``
section (:class:`vrbench.scenario.DataSpec`) into a :class:`vrbench.volume.Volume`::

    from vrbench.datasets import load_volume
    volume = load_volume(scenario.data, data_dir=args.data_dir)

Registered ids are listed by ``vrbench datasets``; see :mod:`vrbench.datasets.registry` for
the registry, :mod:`~vrbench.datasets.loaders` for file formats,
:mod:`~vrbench.datasets.procedural` for the generators and :mod:`~vrbench.datasets.fetch` for
downloads. Importing this package imports no numba and reads no data.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import TYPE_CHECKING

from vrbench.datasets.errors import (
    ChecksumMismatchError,
    DatasetCollisionError,
    DatasetError,
    DatasetFileError,
    DatasetParamsError,
    FetchError,
    MissingDatasetError,
    UnknownDatasetError,
)
from vrbench.datasets.loaders import load_file, load_nrrd, load_raw, parse_scivis_name
from vrbench.datasets.registry import (
    DatasetProblem,
    DatasetRegistry,
    DatasetSpec,
    default_dataset_registry,
)
from vrbench.volume import Volume

if TYPE_CHECKING:
    from vrbench.scenario import DataSpec

__all__ = [
    "ChecksumMismatchError",
    "DatasetCollisionError",
    "DatasetError",
    "DatasetFileError",
    "DatasetParamsError",
    "DatasetProblem",
    "DatasetRegistry",
    "DatasetSpec",
    "FetchError",
    "MissingDatasetError",
    "UnknownDatasetError",
    "default_dataset_registry",
    "load_file",
    "load_nrrd",
    "load_raw",
    "load_volume",
    "parse_scivis_name",
    "with_spacing",
]


def with_spacing(volume: Volume, spacing: tuple[float, float, float]) -> Volume:
    """``volume`` with another voxel spacing; an analytic field's half extent follows it.

    The field stays attached to the same grid points: unit coordinates ``q = p / half_extent``
    still span ``[-1, 1]`` across the voxel-centre box.
    """
    spacing = tuple(float(s) for s in spacing)
    analytic = volume.analytic
    if analytic is not None:
        half = tuple(h * new / old for h, new, old
                     in zip(analytic.half_extent, spacing, volume.spacing, strict=True))
        analytic = dataclasses.replace(analytic, half_extent=half)
    meta = dict(volume.metadata, spacing_override=spacing)
    return dataclasses.replace(volume, spacing=spacing, analytic=analytic, metadata=meta)


def load_volume(spec: DataSpec, *, registry: DatasetRegistry | None = None,
                data_dir: str | os.PathLike | None = None) -> Volume:
    """The volume a scenario's ``data`` section describes.

    Parameters
    ----------
    spec : vrbench.scenario.DataSpec
        Either ``dataset`` (+ ``params``): a registered id, or ``file`` (+ ``dims``, ``dtype``,
        ``endianness``): a ``.raw``, ``.raw.gz`` or ``.nrrd`` path (relative paths are taken
        from the current directory; :func:`vrbench.scenario.load_scenario` has already made
        them absolute). ``spacing``, when given, overrides the dataset's or file's own.
    registry : DatasetRegistry, optional
        Default: :func:`default_dataset_registry`.
    data_dir : path-like, optional
        Overrides the data directory for registered file datasets (``--data-dir``).

    Returns
    -------
    Volume

    Raises
    ------
    DatasetError
        Any subclass: unknown id, bad params, missing or malformed file, checksum mismatch.
    """
    if spec.dataset is not None:
        reg = registry if registry is not None else default_dataset_registry()
        vol = reg.load(spec.dataset, spec.params, data_dir=data_dir)
        return with_spacing(vol, spec.spacing) if spec.spacing is not None else vol
    path = Path(spec.file).expanduser()
    parsed = parse_scivis_name(path.name)
    return load_file(path, dims=spec.dims, dtype=spec.dtype, endianness=spec.endianness,
                     spacing=spec.spacing, name=parsed[0] if parsed else path.name.split(".")[0])
