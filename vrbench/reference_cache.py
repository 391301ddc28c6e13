"""On-disk cache of reference images, keyed by everything that determines them.

A reference image depends on the scenario, the volume (dataset id, generator parameters and the
voxel values themselves), the camera, the image size and the reference renderer with its
parameters. :func:`reference_key` hashes all of that, with :data:`REFERENCE_CACHE_VERSION`, into a
sha256; :class:`ReferenceCache` stores one lossless ``.npy`` image and a ``.json`` description per
key under ``root/<first two hex digits>/``. The key includes the reference renderer's declared
version and a hash of its source (:func:`renderer_version`), so editing the renderer never
reuses stale images; bump :data:`REFERENCE_CACHE_VERSION` when the key recipe changes.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from vrbench.config import cache_dir
from vrbench.results import canonical_json

#: Version of the key recipe and of the cached files.
REFERENCE_CACHE_VERSION = 1


def default_reference_dir() -> Path:
    """``vrbench.config.cache_dir() / "references"`` (``$VRBENCH_CACHE`` moves it)."""
    return cache_dir() / "references"


def volume_identity(volume) -> dict[str, Any]:
    """What identifies a volume's contents: id, shape, spacing, provenance and a data sha256."""
    data = np.ascontiguousarray(volume.data)
    return {
        "name": volume.name,
        "shape_zyx": list(data.shape),
        "spacing": [float(s) for s in volume.spacing],
        "value_range": [float(v) for v in volume.value_range],
        "source_dtype": str(volume.source_dtype),
        "metadata": json.loads(canonical_json(volume.metadata)),
        "analytic": None if volume.analytic is None else {
            "kind": volume.analytic.kind, "params": dict(volume.analytic.params),
            "half_extent": list(volume.analytic.half_extent),
            "value_scale": volume.analytic.value_scale},
        "data_sha256": hashlib.sha256(data.tobytes()).hexdigest(),
    }


def renderer_version(renderer_cls) -> str | None:
    """What identifies a renderer's output version, for the cache key.

    The ``REFERENCE_VERSION`` (or ``VERSION``) its class or module declares, the version of
    the distribution providing it, and a sha256 of its source: the class's module file with its
    sibling ``_<module>_kernels.py`` and ``_common_kernels.py`` when they exist. Any edit to the
    reference renderer's code therefore makes new references instead of reusing stale ones.
    """
    import sys

    module = sys.modules.get(getattr(renderer_cls, "__module__", ""), None)
    declared = None
    for owner in (renderer_cls, module):
        for attr in ("REFERENCE_VERSION", "VERSION"):
            if declared is None and getattr(owner, attr, None) is not None:
                declared = str(getattr(owner, attr))
    digest = hashlib.sha256()
    source = getattr(module, "__file__", None)
    if source:
        src = Path(source)
        for f in (src, src.with_name(f"_{src.stem}_kernels.py"),
                  src.with_name("_common_kernels.py")):
            if f.is_file():
                digest.update(f.name.encode() + b"\0" + f.read_bytes())
    return canonical_json({"declared": declared, "source_sha256": digest.hexdigest()})


def reference_key(*, scenario, volume_id: dict[str, Any], camera: dict[str, Any], width: int,
                  height: int, renderer: str, params: dict[str, Any],
                  renderer_version: str | None = None) -> str:
    """sha256 (hex) of everything that determines a reference image.

    Parameters
    ----------
    scenario : Scenario or dict
        The scenario (its full JSON dump is hashed).
    volume_id : dict
        :func:`volume_identity` of the volume.
    camera : dict
        ``Camera.describe()``.
    width, height : int
        Image size.
    renderer : str
        Reference renderer name.
    params : dict
        Its parameters with defaults filled in.
    renderer_version : str, optional
        The renderer's own output version.
    """
    scen = scenario if isinstance(scenario, dict) else scenario.model_dump(mode="json")
    blob = canonical_json({
        "cache_version": REFERENCE_CACHE_VERSION,
        "scenario": scen,
        "volume": volume_id,
        "camera": camera,
        "width": int(width),
        "height": int(height),
        "renderer": renderer,
        "params": params,
        "renderer_version": renderer_version,
    })
    return hashlib.sha256(blob.encode()).hexdigest()


class ReferenceCache:
    """Reference images on disk, one ``.npy`` (float32 RGBA) and ``.json`` per key.

    Parameters
    ----------
    root : path, optional
        Cache folder; default :func:`default_reference_dir`.

    Attributes
    ----------
    hits, misses : int
        Look-ups answered from disk, and look-ups that found nothing, since creation.
    """

    def __init__(self, root: str | os.PathLike | None = None):
        self.root = Path(root) if root is not None else default_reference_dir()
        self.hits = 0
        self.misses = 0

    def _paths(self, key: str) -> tuple[Path, Path]:
        folder = self.root / key[:2]
        return folder / f"{key}.npy", folder / f"{key}.json"

    def get(self, key: str) -> tuple[np.ndarray, dict[str, Any]] | None:
        """``(rgba, info)`` stored under ``key``, or ``None`` (counted as a miss)."""
        img_path, info_path = self._paths(key)
        if img_path.is_file():
            try:
                rgba = np.load(img_path, allow_pickle=False)
                info = json.loads(info_path.read_text()) if info_path.is_file() else {}
            except (OSError, ValueError):
                rgba = None  # a damaged entry is a miss; it is overwritten on put
            if rgba is not None:
                self.hits += 1
                return rgba, info
        self.misses += 1
        return None

    def put(self, key: str, rgba: np.ndarray, info: dict[str, Any] | None = None) -> Path:
        """Store an image (and its description) under ``key``; returns the image path."""
        img_path, info_path = self._paths(key)
        img_path.parent.mkdir(parents=True, exist_ok=True)
        tmp = img_path.with_name(img_path.name + f".{os.getpid()}.tmp")
        with tmp.open("wb") as f:
            np.save(f, np.ascontiguousarray(rgba, dtype=np.float32), allow_pickle=False)
        os.replace(tmp, img_path)
        tmp = info_path.with_name(info_path.name + f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(info or {}, indent=1, sort_keys=True, default=str))
        os.replace(tmp, info_path)
        return img_path

    def stats(self) -> dict[str, Any]:
        """``{"root", "hits", "misses"}`` for the manifest."""
        return {"root": str(self.root), "hits": self.hits, "misses": self.misses}
