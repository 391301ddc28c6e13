"""Speed against accuracy: per scenario, frame time against error with the Pareto front.

One point per renderer label (renderer x parameter point) at one image size and
magnification: the mean over views of the frame time and of the error, with the range over
views (minimum to maximum) as error bars. A point is on the Pareto front when no other point of
the scenario is at least as fast and at least as accurate, and strictly better in one.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from vrbench.htmlreport.data import RunData
from vrbench.htmlreport.figures import label_colors, panel_grid, shared_legend, tidy_log_axis
from vrbench.htmlreport.outputs import pyplot

#: (column of the points table, axis label) of the error axes.
ERROR_AXES = (("flip", "FLIP (mean over views)"), ("one_minus_ssim", "1 - SSIM (mean over views)"))


def points(run: RunData, size: tuple[int, int], magnification: float) -> pd.DataFrame:
    """Per scenario and label: mean, std, min and max over views of time, FLIP, 1 - SSIM."""
    sub = run.at(size, magnification).copy()
    sub["one_minus_ssim"] = 1.0 - sub["ssim"]
    rows = []
    for (scen, lab), g in sub.groupby(["scenario", "label"], sort=False):
        row = {"scenario": scen, "renderer_label": lab, "renderer": g["renderer"].iloc[0],
               "params": g["params"].iloc[0], "views": len(g),
               "time_s": g["time_median_s"].mean(), "time_std_s": g["time_median_s"].std(),
               "time_min_s": g["time_median_s"].min(), "time_max_s": g["time_median_s"].max()}
        for col, _ in ERROR_AXES:
            row[col] = g[col].mean()
            row[col + "_std"] = g[col].std()
            row[col + "_min"] = g[col].min()
            row[col + "_max"] = g[col].max()
        rows.append(row)
    return pd.DataFrame(rows)


def pareto_mask(time: np.ndarray, error: np.ndarray) -> np.ndarray:
    """True where a point is not dominated (lower is better on both axes; NaN never is)."""
    time, error = np.asarray(time, float), np.asarray(error, float)
    valid = np.isfinite(time) & np.isfinite(error)
    keep = np.zeros(len(time), bool)
    for i in np.flatnonzero(valid):
        others = valid & (time <= time[i]) & (error <= error[i]) & (
            (time < time[i]) | (error < error[i]))
        keep[i] = not others.any()
    return keep


def pareto_table(pts: pd.DataFrame, run: RunData) -> pd.DataFrame:
    """The Pareto-front members of every scenario and error axis, fastest first."""
    rows = []
    for scen in run.scenarios:
        s = pts[pts["scenario"] == scen]
        for col, _ in ERROR_AXES:
            if not len(s) or s[col].isna().all():
                continue
            m = pareto_mask(s["time_s"].to_numpy(), s[col].to_numpy())
            for _, r in s[m].sort_values("time_s").iterrows():
                rows.append({"scenario": scen, "error_metric": col,
                             "renderer_label": r["renderer_label"], "time_s": r["time_s"],
                             "error": r[col], "views": r["views"]})
    return pd.DataFrame(rows, columns=["scenario", "error_metric", "renderer_label", "time_s",
                                       "error", "views"])


def tradeoff_figure(run: RunData, pts: pd.DataFrame, metric: str, axis_label: str, title: str):
    """Frame time against one error axis, a panel per scenario, the Pareto front drawn."""
    scen = [s for s in run.scenarios if s in set(pts["scenario"])
            and pts.loc[pts["scenario"] == s, metric].notna().any()]
    if not scen:
        return None
    colors = label_colors(run.labels)
    fig, axes = panel_grid(len(scen))
    for ax, s in zip(axes, scen, strict=True):
        sub = pts[(pts["scenario"] == s) & pts[metric].notna()]
        for _, r in sub.iterrows():
            ax.errorbar(r["time_s"], r[metric],
                        xerr=_bars(r, "time_s", "time_min_s", "time_max_s"),
                        yerr=_bars(r, metric, metric + "_min", metric + "_max"), marker="o",
                        ms=6, capsize=3,
                        color=colors[r["renderer_label"]], label=r["renderer_label"],
                        linestyle="none")
        m = pareto_mask(sub["time_s"].to_numpy(), sub[metric].to_numpy())
        front = sub[m].sort_values("time_s")
        ax.step(front["time_s"], front[metric], where="post", color="k", lw=1, alpha=0.6,
                label="Pareto front")
        ax.scatter(front["time_s"], front[metric], s=140, facecolors="none",
                   edgecolors="k", lw=1)
        if (sub["time_s"] > 0).all():
            ax.set_xscale("log")
        if (sub[metric] > 0).all():
            ax.set_yscale("log")
        tidy_log_axis(ax)
        ax.set_title(s, fontsize=9)
        ax.set_xlabel("frame time (s)")
        ax.set_ylabel(axis_label)
        ax.grid(True, which="both", alpha=0.3)
    shared_legend(fig, axes)
    fig.suptitle(title, fontsize=10)
    return fig


def summary_table(run: RunData, pts: pd.DataFrame) -> pd.DataFrame:
    """Per label, across scenarios: frame time relative to the baseline and mean FLIP.

    ``time_vs_baseline`` is the geometric mean over scenarios of the label's frame time
    divided by the baseline renderer's fastest label in that scenario; ``min``/``max`` give its
    range. Scenarios where the baseline did not run are left out.
    """
    base_labels = [lab for lab in run.labels
                   if run.df.loc[run.df["label"] == lab, "renderer"].iloc[0] == run.baseline]
    rows = []
    for lab in run.labels:
        ratios, flips = [], []
        for scen in run.scenarios:
            s = pts[pts["scenario"] == scen]
            base = s[s["renderer_label"].isin(base_labels)]["time_s"]
            mine = s[s["renderer_label"] == lab]
            if not len(mine) or not len(base) or not base.min() > 0:
                continue
            ratios.append(mine["time_s"].iloc[0] / base.min())
            flips.append(mine["flip"].iloc[0])
        if ratios:
            r = np.asarray(ratios)
            rows.append({"renderer_label": lab, "scenarios": len(r),
                         "time_vs_baseline": float(np.exp(np.log(r).mean())),
                         "time_vs_baseline_min": float(r.min()),
                         "time_vs_baseline_max": float(r.max()),
                         "flip_mean": float(np.nanmean(flips)) if np.isfinite(flips).any()
                         else np.nan,
                         "flip_min": float(np.nanmin(flips)) if np.isfinite(flips).any()
                         else np.nan,
                         "flip_max": float(np.nanmax(flips)) if np.isfinite(flips).any()
                         else np.nan})
    return pd.DataFrame(rows, columns=["renderer_label", "scenarios", "time_vs_baseline",
                                       "time_vs_baseline_min", "time_vs_baseline_max",
                                       "flip_mean", "flip_min", "flip_max"])


def summary_figure(run: RunData, summary: pd.DataFrame):
    """One chart across scenarios: relative frame time against mean FLIP, bars span scenarios."""
    s = summary[summary["flip_mean"].notna()]
    if not len(s):
        return None
    plt = pyplot()
    colors = label_colors(run.labels)
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for _, r in s.iterrows():
        # clipped at zero: the geometric mean of one ratio can differ from it by rounding
        xerr = [[max(0.0, r["time_vs_baseline"] - r["time_vs_baseline_min"])],
                [max(0.0, r["time_vs_baseline_max"] - r["time_vs_baseline"])]]
        yerr = [[max(0.0, r["flip_mean"] - r["flip_min"])],
                [max(0.0, r["flip_max"] - r["flip_mean"])]]
        ax.errorbar(r["time_vs_baseline"], r["flip_mean"], xerr=xerr, yerr=yerr, marker="o",
                    ms=7, capsize=3, color=colors[r["renderer_label"]],
                    label=r["renderer_label"], linestyle="none")
    ax.axvline(1.0, color="gray", lw=0.8, ls="--")
    if (s["time_vs_baseline_min"] > 0).all():
        ax.set_xscale("log")
        tidy_log_axis(ax, "x")
    ax.set_xlabel(f"frame time / {run.baseline} (geometric mean over scenarios; bars: range)")
    ax.set_ylabel("FLIP (mean over scenarios; bars: range)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="renderer")
    ax.set_title("Speed against accuracy across scenarios", fontsize=10)
    fig.tight_layout()
    return fig


def _bars(r, mean: str, lo: str, hi: str) -> list[list[float]]:
    """Asymmetric bar lengths from a point's min and max (zero where missing)."""
    low, high = r[mean] - r[lo], r[hi] - r[mean]
    return [[max(0.0, float(low)) if np.isfinite(low) else 0.0],
            [max(0.0, float(high)) if np.isfinite(high) else 0.0]]
