"""Figures 1 and 2 of the paper: frame time against magnification and against image size.

Both plot the median frame time averaged over the views, one panel per scenario and one line
per renderer label; error bars span the minimum to the maximum over the views.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from matplotlib.ticker import FixedFormatter, FixedLocator, NullLocator

from vrbench.htmlreport.data import RunData
from vrbench.htmlreport.outputs import pyplot
from vrbench.htmlreport.tables import over_views


def tidy_log_axis(ax, which: str = "both") -> None:
    """Label a log axis in plain numbers, minor ticks unlabelled.

    Labels sit at 1, 2 and 5 per decade when the axis spans under two decades, else at the
    powers of ten only (call after plotting, so that the limits are known).
    """
    from matplotlib.ticker import LogLocator, NullFormatter, StrMethodFormatter

    axes = {"x": [ax.xaxis], "y": [ax.yaxis], "both": [ax.xaxis, ax.yaxis]}[which]
    for axis in axes:
        if axis.get_scale() != "log":
            continue
        lo, hi = sorted(ax.get_xlim() if axis is ax.xaxis else ax.get_ylim())
        decades = math.log10(hi / lo) if lo > 0 else 99.0
        subs = (1.0, 2.0, 5.0) if decades < 2 else (1.0,)
        axis.set_major_locator(LogLocator(base=10, subs=subs))
        axis.set_major_formatter(StrMethodFormatter("{x:.3g}"))
        axis.set_minor_formatter(NullFormatter())


def range_bars(t: pd.DataFrame) -> np.ndarray:
    """Asymmetric error bars from a view table's ``min`` and ``max`` (never below zero)."""
    lo = (t["mean"] - t["min"]).clip(lower=0).fillna(0).to_numpy()
    hi = (t["max"] - t["mean"]).clip(lower=0).fillna(0).to_numpy()
    return np.vstack([lo, hi])


def panel_grid(n: int, width: float = 4.2, height: float = 3.4):
    """A figure with ``n`` panels, three per row; returns (figure, flat list of axes)."""
    plt = pyplot()
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols + 1.8, height * rows),
                             squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, axes.ravel()[:n]


def label_colors(labels: list[str]) -> dict[str, tuple]:
    """A fixed colour per renderer label (the same in every chart of a report)."""
    plt = pyplot()
    cmap = plt.get_cmap("tab10" if len(labels) <= 10 else "tab20")
    return {lab: cmap(i % cmap.N) for i, lab in enumerate(labels)}


def magnification_figure(run: RunData, size: tuple[int, int]):
    """Figure 1 at image ``size``: frame time against magnification. None if not plottable."""
    ok = run.ok
    ok = ok[(ok["width"] == size[0]) & (ok["height"] == size[1])]
    t = over_views(ok, "time_median_s")
    if t["magnification"].nunique() < 2:
        return None
    colors = label_colors(run.labels)
    scen = [s for s in run.scenarios if s in set(t["scenario"])]
    fig, axes = panel_grid(len(scen))
    for ax, s in zip(axes, scen, strict=True):
        for lab in run.labels:
            sub = t[(t["scenario"] == s) & (t["label"] == lab)].sort_values("magnification")
            if not len(sub):
                continue
            ax.errorbar(sub["magnification"], sub["mean"], yerr=range_bars(sub),
                        marker="o", ms=4, capsize=3, color=colors[lab], label=lab)
        ax.set_title(s, fontsize=9)
        ax.set_xlabel("magnification")
        ax.set_ylabel("frame time (s)")
        ax.set_ylim(bottom=0)
        ax.grid(True, alpha=0.3)
    shared_legend(fig, axes)
    fig.suptitle(f"Figure 1: frame time against magnification ({size[0]}x{size[1]}, mean over "
                 "views, bars: range over views)", fontsize=10)
    return fig


def size_slopes(run: RunData, magnification: float) -> pd.DataFrame:
    """Log-log slope of frame time against pixel count per scenario and renderer label.

    The slope is the least-squares fit of ``log(time) = a + slope * log(pixels)`` through the
    view means; 1 means cost grows in proportion to the pixels. Needs two sizes or more.
    """
    ok = run.ok
    ok = ok[np.isclose(ok["magnification"].astype(float), magnification)]
    t = over_views(ok, "time_median_s")
    rows = []
    for (s, lab), sub in t.groupby(["scenario", "label"], sort=False):
        sub = sub[sub["mean"] > 0]
        pixels = sub["width"].astype(float) * sub["height"].astype(float)
        if pixels.nunique() < 2:
            continue
        slope, intercept = np.polyfit(np.log(pixels), np.log(sub["mean"]), 1)
        rows.append({"scenario": s, "renderer_label": lab, "slope": float(slope),
                     "sizes": int(pixels.nunique()), "magnification": magnification})
    return pd.DataFrame(rows, columns=["scenario", "renderer_label", "slope", "sizes",
                                       "magnification"])


def size_figure(run: RunData, magnification: float):
    """Figure 2 at ``magnification``: frame time against image size, log-log, with slopes."""
    ok = run.ok
    ok = ok[np.isclose(ok["magnification"].astype(float), magnification)]
    t = over_views(ok, "time_median_s")
    if t["size"].nunique() < 2:
        return None
    slopes = size_slopes(run, magnification)
    colors = label_colors(run.labels)
    scen = [s for s in run.scenarios if s in set(t["scenario"])]
    fig, axes = panel_grid(len(scen))
    for ax, s in zip(axes, scen, strict=True):
        for lab in run.labels:
            sub = t[(t["scenario"] == s) & (t["label"] == lab) & (t["mean"] > 0)]
            if not len(sub):
                continue
            sub = sub.assign(px=sub["width"].astype(float) * sub["height"].astype(float))
            sub = sub.sort_values("px")
            k = slopes[(slopes["scenario"] == s) & (slopes["renderer_label"] == lab)]
            text = f"{lab} (slope {k['slope'].iloc[0]:.2f})" if len(k) else lab
            ax.errorbar(np.sqrt(sub["px"]), sub["mean"], yerr=range_bars(sub),
                        marker="o", ms=4, capsize=3, color=colors[lab], label=text)
        ax.set_xscale("log")
        ax.set_yscale("log")
        tidy_log_axis(ax, "y")
        sides = sorted({int(w) for w in t["width"]})
        ax.xaxis.set_major_locator(FixedLocator(sides))
        ax.xaxis.set_minor_locator(NullLocator())
        ax.xaxis.set_major_formatter(FixedFormatter([str(v) for v in sides]))
        ax.set_title(s, fontsize=9)
        ax.set_xlabel("image width (pixels, log)")
        ax.set_ylabel("frame time (s, log)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(f"Figure 2: frame time against image size (magnification {magnification:g}; "
                 "bars: range over views; slope: d log time / d log pixels)", fontsize=10)
    fig.tight_layout()
    return fig


def shared_legend(fig, axes) -> None:
    """One legend for all panels, right of them (each label once, first handle wins)."""
    handles, labels = {}, []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in handles:
                handles[lab] = h
                labels.append(lab)
    fig.tight_layout(rect=(0, 0, 0.82, 0.95))
    if handles:
        fig.legend([handles[lab] for lab in labels], labels, loc="upper left",
                   bbox_to_anchor=(0.83, 0.93), fontsize=8, title="renderer")
