"""On-disk cache of reference images, keyed by everything that determines them.

A reference image depends on the scenario, the volume (dataset id, generator parameters and the
voxel values themselves), the camera, the image size and the reference renderer with its
parameters. :func:`reference_key` hashes all of that, with :data:`REFERENCE_CACHE_VERSION`, into a
sha256; :class:`ReferenceCache` stores one lossless ``.npy`` image and a ``.json`` description per
key under ``root/<first two hex digits>/``. Entries are verified on every read
(:meth:`ReferenceCache.get`): the ``.json`` records the image's sha256, shape and dtype and the
key's inputs, and an entry whose image does not match them, is not finite float32 RGBA in
[0, 1], or records a failure is reported (``rejected`` in :meth:`ReferenceCache.stats`, and a
line on stderr) and treated as a miss, so it is rebuilt. The key includes the vrbench version,
the reference renderer's declared version and a hash of the source of every vrbench and plugin
module it can
load (:func:`renderer_version`), so editing the renderer or the core code it runs never reuses
stale images; bump :data:`REFERENCE_CACHE_VERSION` when the key recipe changes.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import json
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from vrbench.config import cache_dir
from vrbench.results import canonical_json

#: Version of the key recipe and of the cached files.
REFERENCE_CACHE_VERSION = 3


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


def _package_root(top: str) -> Path | None:
    """Folder (package) or file (single-module) of top-level module ``top``, found without
    importing it."""
    try:
        spec = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        return None
    if spec is None:
        return None
    if spec.submodule_search_locations:
        return Path(next(iter(spec.submodule_search_locations)))
    return Path(spec.origin) if spec.origin and spec.origin.endswith(".py") else None


def _module_file(name: str, roots: dict[str, Path | None]) -> Path | None:
    """Source file of module ``name`` if it lies in one of ``roots`` (top-level name -> root)."""
    top, _, rest = name.partition(".")
    root = roots.get(top)
    if root is None:
        return None
    if root.is_file():
        return root if not rest else None
    base = root.joinpath(*rest.split(".")) if rest else root
    for candidate in (base.with_suffix(".py") if rest else None, base / "__init__.py"):
        if candidate is not None and candidate.is_file():
            return candidate
    return None


@functools.lru_cache(maxsize=512)
def _imports_of(source: bytes, module: str, is_package: bool) -> tuple[str, ...]:
    """Absolute names of every module an ``import`` statement in ``source`` may load, wherever
    the statement stands (lazy imports inside functions included); ``from a import b`` yields
    both ``a`` and ``a.b`` (``b`` may be a submodule)."""
    package = module if is_package else module.rpartition(".")[0]
    names: list[str] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names.extend(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".") if package else []
                keep = len(parts) - (node.level - 1)
                if keep < 1:
                    continue
                base = ".".join(parts[:keep] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            names.append(base)
            names.extend(f"{base}.{alias.name}" for alias in node.names if alias.name != "*")
    return tuple(n for n in names if n)


def source_closure(module: str, packages: tuple[str, ...] = ("vrbench",)) -> dict[str, Path]:
    """Every module of ``packages`` and of ``module``'s own top-level package that ``module``
    can load, found by following its ``import`` statements (static: nothing is imported).

    Returns module name -> source file, parents of each module included (importing ``a.b``
    runs ``a/__init__.py``). Imports made from strings (``importlib.import_module``) are not
    seen; a renderer that loads code that way declares it with ``REFERENCE_VERSION``.
    """
    tops = set(packages) | {module.partition(".")[0]}
    roots = {top: _package_root(top) for top in tops}
    found: dict[str, Path] = {}
    todo = [module]
    while todo:
        name = todo.pop()
        if name in found:
            continue
        path = _module_file(name, roots)
        if path is None:
            continue
        found[name] = path
        parts = name.split(".")
        todo.extend(".".join(parts[:i]) for i in range(1, len(parts)))
        todo.extend(_imports_of(path.read_bytes(), name, path.name == "__init__.py"))
    return dict(sorted(found.items()))


def renderer_version(renderer_cls) -> str:
    """What identifies a renderer's output version, for the reference cache key.

    The vrbench version, the ``REFERENCE_VERSION`` (or ``VERSION``) the renderer's class or
    module declares, and a sha256 over the source of every module of vrbench and of the
    renderer's own package that its module can load (:func:`source_closure`: the kernels it
    imports lazily inside ``prepare`` included). Any edit to code the reference runs, in the
    plugin or in the core (camera, classification, kernels), therefore makes new references
    instead of reusing stale ones.
    """
    import vrbench

    module_name = getattr(renderer_cls, "__module__", "")
    module = sys.modules.get(module_name)
    declared = None
    for owner in (renderer_cls, module):
        for attr in ("REFERENCE_VERSION", "VERSION"):
            if declared is None and getattr(owner, attr, None) is not None:
                declared = str(getattr(owner, attr))
    digest = hashlib.sha256()
    modules = source_closure(module_name) if module_name else {}
    if module_name and module_name not in modules and getattr(module, "__file__", None):
        modules[module_name] = Path(module.__file__)  # e.g. a module loaded from a bare path
    for name, path in sorted(modules.items()):
        digest.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return canonical_json({"vrbench": vrbench.__version__, "declared": declared,
                           "modules": sorted(modules), "source_sha256": digest.hexdigest()})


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
    inputs = reference_key_inputs(scenario=scenario, volume_id=volume_id, camera=camera,
                                  width=width, height=height, renderer=renderer, params=params,
                                  renderer_version=renderer_version)
    return key_of_inputs(inputs)


def key_of_inputs(inputs: dict[str, Any]) -> str:
    """sha256 (hex) of :func:`reference_key_inputs`' dict: the reference key."""
    return hashlib.sha256(canonical_json(inputs).encode()).hexdigest()


def reference_key_inputs(*, scenario, volume_id: dict[str, Any], camera: dict[str, Any],
                         width: int, height: int, renderer: str, params: dict[str, Any],
                         renderer_version: str | None = None) -> dict[str, Any]:
    """What :func:`reference_key` hashes (same arguments), as a JSON-able dict; stored with
    each cache entry so a read can check the entry belongs to its key."""
    scen = scenario if isinstance(scenario, dict) else scenario.model_dump(mode="json")
    return json.loads(canonical_json({
        "cache_version": REFERENCE_CACHE_VERSION,
        "scenario": scen,
        "volume": volume_id,
        "camera": camera,
        "width": int(width),
        "height": int(height),
        "renderer": renderer,
        "params": params,
        "renderer_version": renderer_version,
    }))


def image_sha256(rgba: np.ndarray) -> str:
    """sha256 (hex) of an image's bytes (C order)."""
    return hashlib.sha256(np.ascontiguousarray(rgba).tobytes()).hexdigest()


def entry_problem(rgba: np.ndarray, info: dict[str, Any], key: str,
                  shape: tuple[int, ...] | None = None) -> str | None:
    """Why a cache entry (loaded image and its ``.json``) must not be used, or ``None``."""
    if info.get("error"):
        return f"it records a failure ({info['error']}); retrying"
    for field in ("sha256", "shape", "dtype"):
        if field not in info:
            return f"its description lacks {field!r} (written by an older vrbench?)"
    if "key_inputs" in info and key_of_inputs(info["key_inputs"]) != key:
        return "its recorded key inputs do not hash to its key"
    if str(rgba.dtype) != "float32" or info["dtype"] != "float32":
        return f"its image is {rgba.dtype} (recorded {info['dtype']}), expected float32"
    if list(rgba.shape) != list(info["shape"]):
        return f"its image has shape {list(rgba.shape)}, recorded {info['shape']}"
    if shape is not None and tuple(rgba.shape) != tuple(shape):
        return f"its image has shape {list(rgba.shape)}, expected {list(shape)}"
    if rgba.ndim != 3 or rgba.shape[-1] != 4:
        return f"its image has shape {list(rgba.shape)}, expected (height, width, 4)"
    if image_sha256(rgba) != info["sha256"]:
        return "its image bytes do not match the recorded sha256 (damaged or replaced)"
    if not np.isfinite(rgba).all():
        return "its image holds NaN or infinite values"
    if rgba.min() < -1e-3 or rgba.max() > 1 + 1e-3:
        return f"its image spans [{rgba.min():.4g}, {rgba.max():.4g}], outside [0, 1]"
    return None


def print_rejected(entry: str) -> None:
    """Say on stderr that a cache entry (``"<image path>: <why>"``) was refused."""
    path, _, problem = entry.partition(": ")
    print(f"vrbench: reference cache entry {path} rejected: {problem}; rendering it again",
          file=sys.stderr)


class ReferenceCache:
    """Reference images on disk, one ``.npy`` (float32 RGBA) and ``.json`` per key.

    Parameters
    ----------
    root : path, optional
        Cache folder; default :func:`default_reference_dir`.

    Attributes
    ----------
    hits, misses : int
        Look-ups answered from disk, and look-ups that found nothing (rejected entries
        included), since creation.
    rejected : list of str
        ``"<image path>: <why>"`` of every entry a look-up refused (:func:`entry_problem`).
    """

    def __init__(self, root: str | os.PathLike | None = None, *, report: bool = True):
        self.root = Path(root) if root is not None else default_reference_dir()
        self.report = report  # print rejected entries on stderr (a worker leaves it to the run)
        self.hits = 0
        self.misses = 0
        self.rejected: list[str] = []

    def _paths(self, key: str) -> tuple[Path, Path]:
        folder = self.root / key[:2]
        return folder / f"{key}.npy", folder / f"{key}.json"

    def get(self, key: str, shape: tuple[int, ...] | None = None
            ) -> tuple[np.ndarray, dict[str, Any]] | None:
        """``(rgba, info)`` stored under ``key``, or ``None`` (counted as a miss).

        The entry is verified (:func:`entry_problem`; ``shape``, when given, is the expected
        ``(height, width, 4)``); a bad one is reported on stderr, listed in ``rejected`` and
        answered ``None``, so the caller renders it again and :meth:`put` replaces it.
        """
        img_path, info_path = self._paths(key)
        if img_path.is_file():
            try:
                rgba = np.load(img_path, allow_pickle=False)
                info = json.loads(info_path.read_text()) if info_path.is_file() else {}
                problem = entry_problem(rgba, info if isinstance(info, dict) else {}, key,
                                        shape)
            except (OSError, ValueError, TypeError, KeyError) as exc:
                problem = f"it cannot be read ({type(exc).__name__}: {exc})"
            if problem is None:
                self.hits += 1
                return rgba, info
            self.rejected.append(f"{img_path}: {problem}")
            if self.report:
                print_rejected(self.rejected[-1])
        self.misses += 1
        return None

    def put(self, key: str, rgba: np.ndarray, info: dict[str, Any] | None = None, *,
            key_inputs: dict[str, Any] | None = None) -> Path:
        """Store an image (and its description) under ``key``; returns the image path.

        The description gets the image's ``sha256``, ``shape`` and ``dtype``, and
        ``key_inputs`` (:func:`reference_key_inputs`) when given; a read checks all of them.
        """
        img_path, info_path = self._paths(key)
        img_path.parent.mkdir(parents=True, exist_ok=True)
        rgba = np.ascontiguousarray(rgba, dtype=np.float32)
        info = dict(info or {}, sha256=image_sha256(rgba), shape=list(rgba.shape),
                    dtype=str(rgba.dtype))
        if key_inputs is not None:
            info["key_inputs"] = key_inputs
        tmp = info_path.with_name(info_path.name + f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(info, indent=1, sort_keys=True, default=str))
        os.replace(tmp, info_path)
        tmp = img_path.with_name(img_path.name + f".{os.getpid()}.tmp")
        with tmp.open("wb") as f:
            np.save(f, rgba, allow_pickle=False)
        os.replace(tmp, img_path)
        return img_path

    def stats(self) -> dict[str, Any]:
        """``{"root", "hits", "misses", "rejected"}`` for the manifest."""
        return {"root": str(self.root), "hits": self.hits, "misses": self.misses,
                "rejected": list(self.rejected)}
