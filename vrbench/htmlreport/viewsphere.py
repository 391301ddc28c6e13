"""View-sphere maps: frame time and error over the sweep's view directions.

Each view direction (unit vector from the volume's centre towards the eye, the
``view_direction`` column) is placed by longitude ``atan2(y, x)`` and latitude ``asin(z)`` on
matplotlib's Mollweide projection, which is equal-area. Frame time is shown relative to the
label's mean over views in each scenario (then averaged over scenarios), so view dependence
shows on one scale for every scene; error is the mean FLIP over scenarios.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from vrbench.htmlreport.data import RunData, view_direction
from vrbench.htmlreport.outputs import pyplot


def view_values(run: RunData, size, magnification) -> pd.DataFrame:
    """Per label and view: direction angles, relative frame time and mean FLIP."""
    sub = run.at(size, magnification).copy()
    if not len(sub):
        return pd.DataFrame()
    mean = sub.groupby(["scenario", "label"])["time_median_s"].transform("mean")
    sub["time_rel"] = sub["time_median_s"] / mean
    rows = []
    for (lab, view), g in sub.groupby(["label", "view"], sort=False):
        d = view_direction(g["view_direction"].iloc[0])
        if d is None:
            continue
        rows.append({"renderer_label": lab, "view": view, "x": d[0], "y": d[1], "z": d[2],
                     "longitude_deg": float(np.degrees(np.arctan2(d[1], d[0]))),
                     "latitude_deg": float(np.degrees(np.arcsin(np.clip(d[2], -1, 1)))),
                     "time_vs_mean": float(g["time_rel"].mean()),
                     "time_s": float(g["time_median_s"].mean()),
                     "flip": float(g["flip"].mean()) if g["flip"].notna().any() else np.nan,
                     "scenarios": int(g["scenario"].nunique())})
    return pd.DataFrame(rows)


def view_sphere_figure(run: RunData, values: pd.DataFrame, size, magnification):
    """One row per label: relative frame time and FLIP on the equal-area sphere map."""
    if not len(values):
        return None
    plt = pyplot()
    labels = [lab for lab in run.labels if lab in set(values["renderer_label"])]
    has_flip = values["flip"].notna().any()
    cols = 2 if has_flip else 1
    fig = plt.figure(figsize=(6.2 * cols, 3.1 * len(labels) + 0.6))
    tmin, tmax = values["time_vs_mean"].min(), values["time_vs_mean"].max()
    span = max(abs(tmin - 1), abs(tmax - 1), 1e-3)
    fmax = float(values["flip"].max()) if has_flip else 1.0
    for i, lab in enumerate(labels):
        v = values[values["renderer_label"] == lab]
        lon, lat = np.radians(v["longitude_deg"]), np.radians(v["latitude_deg"])
        ax = fig.add_subplot(len(labels), cols, i * cols + 1, projection="mollweide")
        sc = ax.scatter(lon, lat, c=v["time_vs_mean"], cmap="coolwarm", vmin=1 - span,
                        vmax=1 + span, s=50, edgecolors="k", linewidths=0.4)
        _style(ax, f"{lab}: frame time / mean over views")
        fig.colorbar(sc, ax=ax, fraction=0.03, pad=0.04).ax.tick_params(labelsize=7)
        if has_flip:
            ax = fig.add_subplot(len(labels), cols, i * cols + 2, projection="mollweide")
            sc = ax.scatter(lon, lat, c=v["flip"], cmap="magma", vmin=0, vmax=fmax or 1, s=50,
                            edgecolors="k", linewidths=0.4)
            _style(ax, f"{lab}: FLIP")
            fig.colorbar(sc, ax=ax, fraction=0.03, pad=0.04).ax.tick_params(labelsize=7)
    fig.suptitle(f"View dependence ({size[0]}x{size[1]}, magnification {magnification:g}; "
                 "Mollweide equal-area: longitude atan2(y, x), latitude asin(z))", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return fig


def _style(ax, title: str) -> None:
    ax.grid(True, alpha=0.4)
    ax.set_title(title, fontsize=9, pad=12)
    ax.tick_params(labelsize=6)
