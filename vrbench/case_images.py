"""Writing a run's images: where each case's EXR and PNG go, and what the EXR records.

A case's image is ``images/<scenario>/<renderer>-<params>/<view>_m<mag>_<W>x<H>.exr`` (float32
premultiplied RGBA with provenance metadata) plus a ``.png`` preview composited over the
scene's background. A reference image rendered during the run gets a preview under
``images/<scenario>/_reference-<renderer>-<params>/``.
"""

from __future__ import annotations

import hashlib
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from vrbench.results import canonical_json

IMAGES_DIR = "images"


def slug(text: str, limit: int = 60) -> str:
    """A file-name-safe version of ``text``."""
    s = re.sub(r"[^A-Za-z0-9._=-]+", "_", str(text)).strip("_") or "x"
    return s[:limit]


def params_slug(params: dict[str, Any]) -> str:
    """``k=v_k=v`` of a parameter point, or a short hash when that gets long."""
    text = "_".join(f"{k}={v}" for k, v in sorted(params.items()))
    if not text:
        return "default"
    if len(text) > 80:
        return hashlib.sha256(canonical_json(params).encode()).hexdigest()[:12]
    return slug(text)


def case_image_stem(scenario_name: str, renderer: str, params: dict[str, Any], case) -> Path:
    """``images/<scenario>/<renderer>-<params>/<view>_m<mag>_<W>x<H>`` (no suffix)."""
    return (Path(IMAGES_DIR) / slug(scenario_name) / f"{slug(renderer)}-{params_slug(params)}"
            / f"{slug(case.view)}_m{case.magnification:g}_{case.width}x{case.height}")


def reference_image_stem(scenario_name: str, renderer: str, params: dict[str, Any],
                         case) -> Path:
    """Where a reference rendered during the run is previewed (no suffix)."""
    stem = case_image_stem(scenario_name, renderer, params, case)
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
