"""Probe of vtk-fixedpoint's empty frames (reports/property/README.md): an all-opaque transfer
function on small volumes, for image sizes, views and magnifications; prints, per image size,
how many of the configurations leave the centre pixel empty (alpha <= 0.5, though its ray
crosses the volume's centre) and the largest projected extent, in pixels, of those volumes."""

from __future__ import annotations

import itertools

import numpy as np

from vrbench.conformance_properties import SPECIAL_VIEWS, PropertyCase
from vrbench.plugins import default_renderer_registry

VOLUMES = [((5, 5, 5), (1.0, 1.0, 1.0)), ((2, 2, 2), (1.0, 1.0, 1.0)),
           ((7, 3, 5), (2.0, 0.75, 1.0)), ((3, 5, 7), (0.5, 1.0, 3.0))]
VIEWS = SPECIAL_VIEWS[:8] + ((0.48, -0.64, 0.6),)
MAGNIFICATIONS = (0.5, 1.0, 4.0, 64.0)
SIZES = (5, 7, 9, 11, 15, 21, 31, 63)


def projected_extent_px(case: PropertyCase, volume, camera) -> float:
    """Smaller side, in pixels, of the volume box's projection onto the image plane."""
    nx, ny, nz = case.dims
    half = 0.5 * np.array([(nx - 1) * case.spacing[0], (ny - 1) * case.spacing[1],
                           (nz - 1) * case.spacing[2]])
    corners = np.array(list(itertools.product(*[(-h, h) for h in half])))
    pixel = 2.0 * camera.half_extent / min(case.width, case.height)
    return float(min(np.ptp(corners @ camera.right), np.ptp(corners @ camera.up)) / pixel)


def main() -> None:
    cls = default_renderer_registry().get("vtk-fixedpoint")
    total = len(VOLUMES) * len(VIEWS) * len(MAGNIFICATIONS)
    print(f"{'size':>5} {'empty centre':>14} {'largest projection of those (px)':>34}")
    for s in SIZES:
        empty = []
        for (dims, spacing), view, mag in itertools.product(VOLUMES, VIEWS, MAGNIFICATIONS):
            case = PropertyCase(label="probe", dims=dims, spacing=spacing, view=view,
                                magnification=mag, opacity=((0.0, 1.0),), width=s, height=s)
            volume = case.volume()
            renderer = cls()
            prepared = renderer.prepare(volume, case.scenario(), cls.make_params({}))
            camera = case.camera(volume)
            alpha = renderer.render(prepared, camera, s, s).image[..., 3]
            if alpha[s // 2, s // 2] <= 0.5:
                empty.append(projected_extent_px(case, volume, camera))
        worst = f"{max(empty):.1f}" if empty else "-"
        print(f"{s:>5} {len(empty):>6} of {total:<5} {worst:>34}")


if __name__ == "__main__":
    main()
