"""Work counters against frame time: each renderer's fitted cost per unit of work.

For every renderer label and every ``counter_*`` column it reported (non-constant over its
cases), a least-squares line ``time = overhead + cost * counter`` is fitted through all its
finished cases (every scenario, view, size and magnification). ``cost`` is seconds per unit
of work, ``overhead`` the fixed part, ``r2`` the share of the frame-time variance the counter
explains. Counter names are treated generically.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from vrbench.htmlreport.data import RunData
from vrbench.htmlreport.figures import label_colors, shared_legend
from vrbench.htmlreport.outputs import pyplot
from vrbench.results import COUNTER_PREFIX


def fit_line(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """``(slope, intercept, r2)`` of the least-squares line through (x, y)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    slope, intercept = np.polyfit(x, y, 1)
    resid = y - (slope * x + intercept)
    ss = float(((y - y.mean()) ** 2).sum())
    r2 = 1.0 - float((resid ** 2).sum()) / ss if ss > 0 else float("nan")
    return float(slope), float(intercept), r2


def cost_table(run: RunData, min_cases: int = 3) -> pd.DataFrame:
    """One row per (label, counter) with a fit: cost per unit, overhead, r2, cases."""
    ok = run.ok
    rows = []
    for lab in run.labels:
        sub = ok[ok["label"] == lab]
        for c in run.counters:
            pts = sub[[c, "time_median_s"]].dropna()
            if len(pts) < min_cases or pts[c].nunique() < 2:
                continue
            slope, intercept, r2 = fit_line(pts[c].to_numpy(), pts["time_median_s"].to_numpy())
            rows.append({"renderer_label": lab, "counter": c[len(COUNTER_PREFIX):],
                         "cost_ns_per_unit": slope * 1e9, "overhead_s": intercept, "r2": r2,
                         "cases": len(pts), "counter_min": float(pts[c].min()),
                         "counter_max": float(pts[c].max())})
    return pd.DataFrame(rows, columns=["renderer_label", "counter", "cost_ns_per_unit",
                                       "overhead_s", "r2", "cases", "counter_min",
                                       "counter_max"])


def best_counters(costs: pd.DataFrame) -> pd.DataFrame:
    """Per label, the counter whose line explains the frame time best (highest r2)."""
    if not len(costs):
        return costs
    c = costs[costs["r2"].notna()]
    idx = c.groupby("renderer_label", sort=False)["r2"].idxmax()
    return c.loc[idx].reset_index(drop=True)


def counters_figure(run: RunData, costs: pd.DataFrame):
    """A panel per counter: frame time against the counter, a fitted line per label."""
    if not len(costs):
        return None
    plt = pyplot()
    counters = list(dict.fromkeys(costs["counter"]))
    cols = min(len(counters), 4)
    rows = math.ceil(len(counters) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.8 * cols + 1.8, 3.2 * rows), squeeze=False)
    for ax in axes.ravel()[len(counters):]:
        ax.set_visible(False)
    colors = label_colors(run.labels)
    ok = run.ok
    for ax, name in zip(axes.ravel(), counters, strict=False):
        col = COUNTER_PREFIX + name
        for _, fit in costs[costs["counter"] == name].iterrows():
            lab = fit["renderer_label"]
            pts = ok[ok["label"] == lab][[col, "time_median_s"]].dropna()
            ax.scatter(pts[col], pts["time_median_s"], s=10, alpha=0.6, color=colors[lab],
                       label=lab)
            xs = np.linspace(pts[col].min(), pts[col].max(), 20)
            ax.plot(xs, fit["overhead_s"] + fit["cost_ns_per_unit"] * 1e-9 * xs,
                    color=colors[lab], lw=1)
            ax.text(0.02, 0.97 - 0.08 * list(costs[costs["counter"] == name]
                                             ["renderer_label"]).index(lab),
                    f"{fit['cost_ns_per_unit']:.3g} ns/unit, r²={fit['r2']:.2f}",
                    transform=ax.transAxes, fontsize=6.5, color=colors[lab], va="top",
                    bbox={"facecolor": "white", "alpha": 0.75, "edgecolor": "none", "pad": 1})
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("count per frame", fontsize=8)
        ax.set_ylabel("frame time (s)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
    shared_legend(fig, axes.ravel()[:len(counters)])
    fig.suptitle("Work counters against frame time (line: time = overhead + cost x count)",
                 fontsize=10)
    return fig
