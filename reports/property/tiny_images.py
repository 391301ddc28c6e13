"""Alpha of an all-opaque 5x4x3 volume (view (0.48, -0.64, 0.6), magnification 1) at 1x1, 5x5,
9x7 and 31x31 pixels, per renderer: tiny_images.png (reports/property/README.md, known
failure 3)."""

from __future__ import annotations

from pathlib import Path

from vrbench.conformance_properties import PropertyCase
from vrbench.plugins import default_renderer_registry

NAMES = ["raycast", "vtk-fixedpoint", "shearwarp", "splat", "texslice", "volpack"]
SIZES = [(1, 1), (5, 5), (9, 7), (31, 31)]


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    registry = default_renderer_registry()
    fig, ax = plt.subplots(len(SIZES), len(NAMES), figsize=(2 * len(NAMES), 2 * len(SIZES)))
    for i, (width, height) in enumerate(SIZES):
        case = PropertyCase(label="tiny", opacity=((0.0, 1.0),), width=width, height=height)
        volume, scenario = case.volume(), case.scenario()
        for j, name in enumerate(NAMES):
            cls = registry.get(name)
            renderer = cls()
            prepared = renderer.prepare(volume, scenario, cls.make_params({}))
            alpha = renderer.render(prepared, case.camera(volume), width, height).image[..., 3]
            ax[i, j].imshow(alpha, vmin=0, vmax=1, cmap="gray", interpolation="nearest")
            ax[i, j].set_xticks([])
            ax[i, j].set_yticks([])
            ax[i, j].set_title(f"{name} {width}x{height}", fontsize=7)
    fig.tight_layout()
    fig.savefig(Path(__file__).with_suffix(".png"), dpi=80)


if __name__ == "__main__":
    main()
