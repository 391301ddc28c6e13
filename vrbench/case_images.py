"""Writing a run's images: where each case's EXR and PNG go, and what the EXR records.

A case's image is ``images/<scenario>/<folder>/<view>_m<mag>_<W>x<H>.exr`` (float32
premultiplied RGBA with provenance metadata) plus a ``.png`` preview composited over the
scene's background. A reference image rendered during the run gets a preview under
``images/<scenario>/_reference-<folder>/``.

The folder of a (renderer, parameter point) is ``<renderer>-<parameters>``, readable
(:func:`params_slug`): every parameter (``vtk-fixedpoint-sample_distance=1.0_threads=2``)
when that is short, else the parameters the sweep sets (``raycast-step=1.0``, the rest being
the renderer's defaults; ``-default`` when the sweep sets none), else, when even that is too
long or holds a character unsafe in a file name, a short hash of every parameter
(``raycast-6c046a9ff437``, which is also what runs written before readable names used for
long parameter lists). The results table records each case's image path (column ``image``),
so readers never recompute it and older run directories stay readable.
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from vrbench.results import canonical_json

IMAGES_DIR = "images"
#: Longest parameter part of an image folder name before a hash replaces it.
MAX_PARAMS_NAME = 80
#: Characters a readable parameter part may hold; any other character gives a hash.
_SAFE_NAME = re.compile(r"[A-Za-z0-9._=-]+")


def slug(text: str, limit: int = 60) -> str:
    """A file-name-safe version of ``text``."""
    s = re.sub(r"[^A-Za-z0-9._=-]+", "_", str(text)).strip("_") or "x"
    return s[:limit]


def params_hash(params: dict[str, Any]) -> str:
    """12 hex digits of the sha256 of the parameters' canonical JSON."""
    return hashlib.sha256(canonical_json(params).encode()).hexdigest()[:12]


def _readable(params: dict[str, Any], keys: Iterable[str]) -> str | None:
    """``k=v_k=v`` of ``keys`` (sorted), or None when it is too long or unsafe."""
    text = "_".join(f"{k}={params[k]}" for k in sorted(keys) if k in params)
    if len(text) <= MAX_PARAMS_NAME and _SAFE_NAME.fullmatch(text or "default"):
        return text or "default"
    return None


def params_slug(params: dict[str, Any], named: Iterable[str] | None = None) -> str:
    """The parameter part of an image folder name (see the module docstring).

    Parameters
    ----------
    params : dict
        The parameter point, defaults filled in (as the results table records it).
    named : iterable of str, optional
        The parameters the sweep sets; the others are the renderer's defaults. None: all.
    """
    if not params:
        return "default"
    for keys in (params, named if named is not None else params):
        text = _readable(params, keys)
        if text is not None:
            return text
    return params_hash(params)


def image_folder(renderer: str, params: dict[str, Any],
                 named: Iterable[str] | None = None) -> str:
    """``<renderer>-<params_slug>``: the image folder of a (renderer, parameter point)."""
    return f"{slug(renderer)}-{params_slug(params, named)}"


def hashed_image_folder(renderer: str, params: dict[str, Any]) -> str:
    """The hash-named folder used when readable names of two parameter points would clash."""
    return f"{slug(renderer)}-{params_hash(params)}"


def case_image_stem(scenario_name: str, renderer: str, params: dict[str, Any], case, *,
                    folder: str | None = None) -> Path:
    """``images/<scenario>/<folder>/<view>_m<mag>_<W>x<H>`` (no suffix).

    ``folder`` defaults to :func:`image_folder` of ``renderer`` and every parameter.
    """
    folder = folder or image_folder(renderer, params)
    return (Path(IMAGES_DIR) / slug(scenario_name) / folder
            / f"{slug(case.view)}_m{case.magnification:g}_{case.width}x{case.height}")


def group_image_stem(group, case) -> Path:
    """The image stem of ``case`` of a :class:`vrbench.planning.Group`, in its
    ``image_folder`` (planned, or adopted from the run being resumed)."""
    return case_image_stem(group.scenario.name, group.renderer, group.params, case,
                           folder=getattr(group, "image_folder", None) or None)


def reference_image_stem(scenario_name: str, renderer: str, params: dict[str, Any],
                         case, named: Iterable[str] | None = None) -> Path:
    """Where a reference rendered during the run is previewed (no suffix)."""
    stem = case_image_stem(scenario_name, renderer, params, case,
                           folder=image_folder(renderer, params, named))
    return stem.parent.with_name("_reference-" + stem.parent.name) / stem.name


def _finite(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_case_image(out: Path, stem: Path, image: np.ndarray, meta: dict[str, Any],
                     background) -> Path:
    """Write ``out/stem.exr`` (with ``meta``, non-finite floats as null) and ``out/stem.png``.

    Returns the EXR path relative to ``out``.
    """
    from vrbench.imageio import write_exr, write_png

    out = Path(out)
    (out / stem).parent.mkdir(parents=True, exist_ok=True)
    write_exr(out / stem.with_suffix(".exr"), image, {k: _finite(v) for k, v in meta.items()})
    write_png(out / stem.with_suffix(".png"), image, background)
    return stem.with_suffix(".exr")
