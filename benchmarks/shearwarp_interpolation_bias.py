"""How biased is pre-classification on each paper scene? (numpy; heavy on the 256^3 volumes)

For every pair of neighbouring voxels along x, y and z, the mean opacity of the segment
between them pre-classified (the mean of the two classified opacities) and post-classified
(the table's opacity averaged over the linearly interpolated values, exactly, from the
table's integral). Prints the ratio of the two sums per scene: above 1, interpolating
classified opacities gives more opacity than classifying interpolated values (a convex table
across the cells, such as fuel's knee at 10); below 1, less.

Usage::

    python benchmarks/shearwarp_interpolation_bias.py [--scenes fuel neghip ...]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
SCENES = ("aneurism", "neghip", "skull", "fuel", "shockwave", "marschner_lobb")


def interpolation_bias(data, lut) -> float:
    """Sum over neighbouring voxel pairs of the pre-classified segment opacity over the sum of
    the post-classified one (see the module docstring)."""
    a = lut.rgba[:, 3].astype(np.float64)
    m = a.shape[0]
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1]))])

    def at(u, table):
        u = np.clip(u, 0, m - 1)
        i = np.minimum(u.astype(np.int64), m - 2)
        return table[i] + (u - i) * (table[i + 1] - table[i])

    u = (data.astype(np.float64) - lut.lo) * lut.scale
    pre = post = 0.0
    for axis in range(3):
        u0 = np.moveaxis(u, axis, 0)[:-1].ravel()
        u1 = np.moveaxis(u, axis, 0)[1:].ravel()
        a0, a1 = at(u0, a), at(u1, a)
        du = u1 - u0
        close = np.abs(du) < 1e-9
        mean_post = np.where(close, a0, (at(u1, integral) - at(u0, integral))
                             / np.where(close, 1.0, du))
        pre += float((0.5 * (a0 + a1)).sum())
        post += float(mean_post.sum())
    return pre / post


def main(argv=None) -> int:
    from _bench_support import paper_scene

    from vrbench.classification import build_lookup_table

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", nargs="*", default=list(SCENES), choices=SCENES)
    args = p.parse_args(argv)
    for scene in args.scenes:
        scenario, volume, _ = paper_scene(scene, 1)
        lut = build_lookup_table(scenario.classification, volume)
        print(f"{scene:15s} pre / post classified opacity over the cells "
              f"{interpolation_bias(volume.data, lut):.5f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
