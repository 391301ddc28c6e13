"""Turn a scenario's transfer functions, shading and lights into plain arrays for kernels.

Kernels take arrays and scalars only (so numba's cache works): transfer functions become lookup
tables, lights become arrays of world-frame directions and colours.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vrbench.camera import Camera
from vrbench.scenario import Scenario, TransferFunction
from vrbench.volume import Volume

LUT_SIZE = 4096


def transfer_domain(tf: TransferFunction, volume: Volume) -> tuple[float, float]:
    """The data-value domain of a transfer function: its own, else the voxel type's range."""
    lo, hi = tf.domain if tf.domain is not None else volume.value_range
    return float(lo), float(hi)


def evaluate_transfer_function(tf: TransferFunction, values: np.ndarray) -> np.ndarray:
    """Exact piecewise-linear evaluation: RGBA (colour not opacity-weighted), shape ``(..., 4)``.

    Opacity refers to the unit distance ``tf.unit_distance``; see :func:`correct_opacity`.
    """
    values = np.asarray(values, dtype=np.float64)
    op = np.asarray(tf.opacity, dtype=np.float64)
    col = np.asarray(tf.color, dtype=np.float64)
    out = np.empty(values.shape + (4,), dtype=np.float64)
    for c in range(3):
        out[..., c] = np.interp(values, col[:, 0], col[:, c + 1])
    out[..., 3] = np.interp(values, op[:, 0], op[:, 1])
    return out


@dataclass(frozen=True)
class LookupTable:
    """A transfer function sampled on a uniform grid of data values.

    ``rgba[k]`` is the transfer function at ``lo + k / scale``; look up a value ``f`` at the
    fractional index ``(f - lo) * scale`` (clamped to the table).
    """

    rgba: np.ndarray  # float32 (LUT_SIZE, 4), colour not opacity-weighted
    lo: float
    hi: float
    scale: float
    unit_distance: float


def build_lookup_table(tf: TransferFunction, volume: Volume, size: int = LUT_SIZE) -> LookupTable:
    """Sample a transfer function into a :class:`LookupTable` over its domain."""
    lo, hi = transfer_domain(tf, volume)
    values = np.linspace(lo, hi, size)
    rgba = evaluate_transfer_function(tf, values).astype(np.float32)
    return LookupTable(rgba=rgba, lo=lo, hi=hi, scale=(size - 1) / (hi - lo),
                       unit_distance=float(tf.unit_distance))


def correct_opacity(alpha, step: float, unit_distance: float):
    """Opacity of a sample taken ``step`` apart: ``1 - (1 - alpha) ** (step / unit_distance)``."""
    return 1.0 - np.power(1.0 - np.asarray(alpha), step / unit_distance)


@dataclass(frozen=True)
class ShadingArrays:
    """Phong parameters and lights for one view, as kernels take them.

    ``light_dirs`` are unit world-frame vectors towards the lights, shape ``(L, 3)``;
    ``light_colors`` are ``color * intensity``, shape ``(L, 3)``. For an unshaded scene
    ``shaded`` is False and the light arrays are empty.
    """

    shaded: bool
    ka: float
    kd: float
    ks: float
    ns: float
    ambient: float
    light_dirs: np.ndarray
    light_colors: np.ndarray


def shading_arrays(scenario: Scenario, camera: Camera) -> ShadingArrays:
    """Resolve the scenario's shading and lights for one camera (eye-frame lights follow it)."""
    sh = scenario.shading
    if not scenario.shaded:
        empty = np.zeros((0, 3), dtype=np.float64)
        return ShadingArrays(False, 1.0, 0.0, 0.0, 1.0, 1.0, empty, empty)
    dirs, cols = [], []
    for light in scenario.lights:
        d = np.asarray(light.direction, dtype=np.float64)
        if light.frame == "eye":
            d = camera.eye_to_world(d)
        dirs.append(d / np.linalg.norm(d))
        cols.append(np.asarray(light.color, dtype=np.float64) * light.intensity)
    return ShadingArrays(True, sh.ka, sh.kd, sh.ks, sh.ns, sh.ambient,
                         np.array(dirs), np.array(cols))
