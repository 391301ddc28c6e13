"""The report section "Where methods fail": stability curves, failure maps and flicker.

Built from any run; each part shows up when the run varies what it needs:

* error against the view's angle to the nearest axis, when the views form an angle axis
  (:func:`vrbench.stability.has_angle_axis`);
* error against magnification, when the run has two or more;
* error against the sampling distance in voxels, for renderers that declare a sampling
  parameter and ran two or more values of it;
* error per parameter setting (precision, sheet and slice orientation), when none of the
  three axes varies;
* the temporal metric, when the run has an animation (views ``frame-000``, ...);
* the failure map and the table of failing regions with the paper's claim per algorithm
  family (:mod:`vrbench.stability`).

No renderer is named here: axes come from declared capabilities, claims from traits.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from matplotlib.ticker import FuncFormatter

from vrbench import stability
from vrbench.htmlreport.data import RunData
from vrbench.htmlreport.figures import label_colors, panel_grid, shared_legend
from vrbench.htmlreport.outputs import Outputs, pyplot
from vrbench.htmlreport.page import esc, figure_html, table_html

METRIC = stability.FAILURE_METRIC
#: What each tolerance divides a case's error by, for axis labels and titles.
BASELINE_NAME = {"best-method": "the best method's at the condition",
                 "own-benign": "the method's benign-condition error"}


def _note(text: str) -> str:
    return f"<p class='note'>{esc(text)}</p>"


def _links(links: dict[str, str]) -> dict[str, str]:
    return {"CSV": links["csv"], "Markdown": links["md"]}


def _curve_figure(cases: pd.DataFrame, x: str, hue: str, xlabel: str, title: str, *,
                  logx: bool = False, mark: float | None = None):
    """Mean RMSE over views against ``x``, one panel per scenario, one line per ``hue``."""
    t = (cases.groupby(["scenario", hue, x])[METRIC].agg(["mean", "min", "max"])
         .reset_index())
    scen = list(dict.fromkeys(cases["scenario"]))
    hues = list(dict.fromkeys(cases[hue]))
    colors = label_colors(hues)
    fig, axes = panel_grid(len(scen))
    for ax, s in zip(axes, scen, strict=True):
        for h in hues:
            sub = t[(t["scenario"] == s) & (t[hue] == h)].sort_values(x)
            if not len(sub):
                continue
            style = "-" if len(sub) > 12 else "-o"
            ax.plot(sub[x], sub["mean"], style, ms=3, lw=1.2, color=colors[h], label=h)
            if (sub["max"] > sub["min"]).any():
                ax.fill_between(sub[x], sub["min"], sub["max"], color=colors[h], alpha=0.12)
        if mark is not None:
            ax.axvline(mark, color="0.4", lw=0.8, ls=":")
        if logx:
            ax.set_xscale("log", base=2)
            ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.set_title(s, fontsize=9)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("RMSE vs reference (linear RGB)")
        ax.set_ylim(bottom=0)
        ax.grid(True, alpha=0.3)
    shared_legend(fig, axes)
    fig.suptitle(title, fontsize=10)
    return fig


def _benign(cases: pd.DataFrame, *, keep: tuple[str, ...]) -> pd.DataFrame:
    """The cases at their method's smallest magnification and sampling distance, except along
    the axes in ``keep``."""
    parts = []
    for _, sub in cases.groupby(["scenario", "method"], sort=False):
        mask = np.ones(len(sub), bool)
        if "magnification" not in keep:
            mask &= np.isclose(sub["magnification"], sub["magnification"].min())
        if "spacing" not in keep and sub["spacing"].notna().any():
            mask &= np.isclose(sub["spacing"], sub["spacing"].min())
        parts.append(sub[mask])
    return pd.concat(parts) if parts else cases.iloc[:0]


def curves_html(run: RunData, cases: pd.DataFrame, out: Outputs) -> str:
    """The stability curves the run can draw."""
    parts = []
    angle_axis = stability.has_angle_axis(cases)
    if angle_axis:
        c = _benign(cases, keep=("spacing",))
        # a short axis label: with several panels a long one runs into its neighbour's
        fig = _curve_figure(c, "off_axis_deg", "label", "angle to nearest axis (deg)",
                            "Error against the view angle (dotted: 45 deg, the principal-axis "
                            "switch)", mark=45.0)
        parts.append(figure_html(out.figure(fig, "stability_view_angle"), "error vs view angle",
                                 "RMSE against the view's angle to its nearest volume axis: "
                                 "0 deg axis-on, 45 deg edge-on, 54.7 deg corner-on."))
    if cases["magnification"].nunique() >= 2:
        c = _benign(cases, keep=("magnification", "spacing"))
        fig = _curve_figure(c, "magnification", "label", "magnification", "Error against "
                            "magnification (mean over views, band: range over views)", logx=True)
        parts.append(figure_html(out.figure(fig, "stability_magnification"),
                                 "error vs magnification", "RMSE against magnification."))
    spaced = cases[cases["spacing"].notna()]
    varied = spaced.groupby(["scenario", "method"])["spacing"].nunique()
    if len(varied) and (varied >= 2).any():
        keep = {k for k, n in varied.items() if n >= 2}
        c = _benign(spaced, keep=("spacing",))
        c = c[[(s, m) in keep for s, m in zip(c["scenario"], c["method"], strict=True)]]
        # a short axis label: with several panels a long one runs into its neighbour's
        fig = _curve_figure(c, "spacing", "method", "sampling distance (voxels)", "Error "
                            "against the sampling distance (mean over views)", logx=True,
                            mark=1.0)
        parts.append(figure_html(out.figure(fig, "stability_sampling"), "error vs sampling",
                                 "RMSE against the sampling distance in voxels (each "
                                 "renderer's declared sampling parameter)."))
    if not parts:
        parts.append(_parameter_bars(cases, out))
    table = (cases.groupby(["scenario", "label", "magnification", "spacing"], dropna=False)
             [METRIC].agg(["mean", "min", "max", "count"]).reset_index()
             .rename(columns={"count": "views"}))
    links = out.table(table, "stability_errors", "RMSE per setting (over views)")
    parts.append(f"<p class='links'>Error per setting: <a href='{links['csv']}'>CSV</a> · "
                 f"<a href='{links['md']}'>Markdown</a></p>")
    return "".join(parts)


def _parameter_bars(cases: pd.DataFrame, out: Outputs) -> str:
    """Mean RMSE per label, one panel per scenario (for runs that vary parameters only)."""
    t = cases.groupby(["scenario", "label"], sort=False)[METRIC].agg(["mean", "min", "max"])
    t = t.reset_index()
    scen = list(dict.fromkeys(t["scenario"]))
    labels = list(dict.fromkeys(t["label"]))
    colors = label_colors(labels)
    fig, axes = panel_grid(len(scen), width=5.0, height=0.32 * len(labels) + 1.4)
    for ax, s in zip(axes, scen, strict=True):
        sub = t[t["scenario"] == s].set_index("label").reindex(labels)
        y = np.arange(len(labels))
        ax.barh(y, sub["mean"], color=[colors[lab] for lab in labels],
                xerr=np.vstack([(sub["mean"] - sub["min"]).fillna(0),
                                (sub["max"] - sub["mean"]).fillna(0)]), capsize=2)
        ax.set_yticks(y, labels, fontsize=7)
        ax.invert_yaxis()
        ax.set_xlabel("RMSE vs reference (mean over views, bars: range)")
        ax.set_title(s, fontsize=9)
        ax.grid(True, axis="x", alpha=0.3)
    fig.suptitle("Error per renderer setting", fontsize=10)
    fig.tight_layout()
    return figure_html(out.figure(fig, "stability_settings"), "error per setting",
                       "RMSE per renderer setting (precision, orientation, ...).")


def temporal_html(run: RunData, out: Outputs) -> str:
    """The temporal metric of the run's animations, or nothing when it has none."""
    if not run.df["view"].map(stability.animation_index).notna().any():
        return ""
    summary, pairs = stability.temporal_metrics(run.run_dir, run.df)
    if not len(summary):
        return _note("The run has animation frames, but no sequence of three or more "
                     "finished frames.")
    labels = run.df.drop_duplicates(["renderer", "params"]).set_index(
        ["renderer", "params"])["label"]
    summary.insert(0, "label", [labels.get((r, p), r) for r, p in
                                zip(summary["renderer"], summary["params"], strict=True)])
    pairs.insert(0, "label", [labels.get((r, p), r) for r, p in
                              zip(pairs["renderer"], pairs["params"], strict=True)])
    sl = out.table(summary, "temporal_summary", "Temporal metric per animation")
    pl = out.table(pairs, "temporal_pairs", "Temporal metric per consecutive frame pair")
    parts = ["<h3>Animation: the temporal metric</h3>",
             "<p>Per pair of consecutive frames: <b>temporal_rmse</b>, the RMS of (this "
             "renderer's frame-to-frame change − the reference's), linear RGB over the "
             "background; <b>luminance jump</b>, the mean |ΔY| between the two frames (the "
             "reference's for comparison). Popping is a spike in both.</p>"]
    for value, stem, ylabel in (("temporal_rmse", "temporal_rmse", "temporal RMSE"),
                                ("luminance_jump", "luminance_jump", "mean |ΔY| to next frame")):
        scen = list(dict.fromkeys(pairs["scenario"]))
        hues = list(dict.fromkeys(pairs["label"]))
        colors = label_colors(hues)
        fig, axes = panel_grid(len(scen), width=5.2)
        for ax, s in zip(axes, scen, strict=True):
            for h in hues:
                sub = pairs[(pairs["scenario"] == s) & (pairs["label"] == h)].sort_values(
                    "frame")
                ax.plot(sub["frame"], sub[value], lw=1.1, color=colors[h], label=h)
            if value == "luminance_jump":
                ref = pairs[pairs["scenario"] == s].groupby("frame")[
                    "reference_luminance_jump"].first()
                ax.plot(ref.index, ref.to_numpy(), "k--", lw=1.0, label="reference")
            ax.set_title(s, fontsize=9)
            ax.set_xlabel("frame pair (frame i -> i+1)")
            ax.set_ylabel(ylabel)
            ax.set_ylim(bottom=0)
            ax.grid(True, alpha=0.3)
        shared_legend(fig, axes)
        fig.suptitle(f"Animation: {ylabel} per frame pair", fontsize=10)
        parts.append(figure_html(out.figure(fig, f"stability_{stem}"), ylabel,
                                 f"{ylabel} between consecutive frames."))
    shown = summary.drop(columns=["renderer", "params", "magnification", "width", "height"])
    parts.append(table_html(shown, {**_links(sl), "pairs CSV": pl["csv"]},
                            caption="Temporal metric per animation (max: largest over the "
                                    "frame pairs, _frame: the pair's first frame)"))
    return "".join(parts)


def failure_map_figure(failures: pd.DataFrame, factor: float,
                       tolerance: str = stability.DEFAULT_TOLERANCE):
    """Per (scenario, method) and sampling distance: ratio over the baseline error (the
    tolerance's) on the (view angle, magnification) plane; failing cases crossed."""
    from matplotlib.colors import TwoSlopeNorm

    plt = pyplot()
    panels = []
    for (scen, method), sub in failures.groupby(["scenario", "method"], sort=False):
        spacings = sorted(sub["spacing"].dropna().unique()) or [math.nan]
        for s in spacings:
            part = sub if math.isnan(s) else sub[np.isclose(sub["spacing"], s)]
            panels.append((scen, method, s, part))
    cols = min(4, len(panels))
    rows = math.ceil(len(panels) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.3 * cols + 1.0, 2.7 * rows), squeeze=False)
    vmax = max(2 * factor, float(np.nanmax(failures["ratio"])) if failures["ratio"].notna().any()
               else 2 * factor)
    # a best-method ratio is 1 or more by construction
    norm = TwoSlopeNorm(vmin=1.0 if tolerance == "best-method" else 0.0, vcenter=factor,
                        vmax=vmax)
    mappable = None
    for ax, (scen, method, s, part) in zip(axes.ravel(), panels, strict=False):
        g = (part.groupby(["off_axis_deg", "magnification"])
             .agg(ratio=("ratio", "median"), fails=("fails", "mean")).reset_index())
        g = g[np.isfinite(g["off_axis_deg"]) & (g["magnification"] > 0)]
        if not len(g):  # no case of this panel records its view direction
            ax.set_visible(False)
            continue
        mappable = ax.scatter(g["off_axis_deg"], g["magnification"], c=g["ratio"], cmap="RdYlGn_r",
                              norm=norm, marker="s", s=60, edgecolors="0.3", linewidths=0.3)
        bad = g[g["fails"] >= 0.5]
        ax.scatter(bad["off_axis_deg"], bad["magnification"], marker="x", c="k", s=18, lw=0.8)
        ax.set_yscale("log", base=2)
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.set_xlim(-3, 58)
        ax.set_title(f"{method}" + ("" if math.isnan(s) else f", spacing {s:g}")
                     + f"\n{scen}", fontsize=7)
        ax.set_xlabel("angle to nearest axis (deg)", fontsize=7)
        ax.set_ylabel("magnification", fontsize=7)
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
    for ax in axes.ravel()[len(panels):]:
        ax.set_visible(False)
    fig.tight_layout(rect=(0, 0, 0.9, 0.95))
    if mappable is not None:
        cax = fig.add_axes((0.92, 0.15, 0.015, 0.7))
        fig.colorbar(mappable, cax=cax, label=f"{METRIC} / {BASELINE_NAME[tolerance]}")
    fig.suptitle(f"Failure map: {METRIC} over {BASELINE_NAME[tolerance]} (x: fails, above "
                 f"{factor:g}x and the floor)", fontsize=10)
    return fig


def failure_html(cases: pd.DataFrame, out: Outputs,
                 factor: float = stability.FAILURE_FACTOR,
                 tolerance: str = stability.DEFAULT_TOLERANCE,
                 floor: float = stability.FAILURE_FLOOR) -> str:
    """The failure map, the table of regions with the paper's claims, and every case."""
    failures = stability.failure_cases(cases, factor, tolerance=tolerance, floor=floor)
    regions = stability.failure_regions(failures)
    if not len(regions):
        return _note("No case has an error against a reference: no failure map.")
    cl = out.table(failures.drop(columns=[c for c in failures.columns if c not in (
        "scenario", "method", "family", "view", "off_axis_deg", "magnification", "spacing",
        "width", "height", METRIC, "baseline_rmse", "baseline_method", "ratio", "fails")]),
        "failure_cases", f"Every case against {BASELINE_NAME[tolerance]}")
    rl = out.table(regions, "failure_regions", "Where each method fails")
    placed = failures[np.isfinite(failures["off_axis_deg"])]
    map_html = (figure_html(out.figure(failure_map_figure(placed, factor, tolerance),
                                       "failure_map"),
                            "failure map", f"Ratio to {BASELINE_NAME[tolerance]} per (view "
                            "angle, magnification), per method and sampling distance.")
                if len(placed) else
                _note("No case records its view direction: no failure map."))
    return ("<h3>Failure map</h3>"
            f"<p>Tolerance ({esc(tolerance)}): "
            f"{esc(stability.tolerance_text(tolerance, factor, floor))}. fails_from_*: the "
            "smallest value along that axis where at least half of the cases (over the views) "
            "fail, the other axes at their smallest values (empty: never, or the axis did not "
            "vary); worst_against: the method the worst case was compared with. The paper's "
            "claim is that of the method's algorithm family (its traits).</p>"
            + map_html
            + table_html(regions, {**_links(rl), "every case CSV": cl["csv"]},
                         caption="Where each method fails, next to the paper's claim"))


def stability_section(run: RunData, out: Outputs) -> str:
    """The "Where methods fail" section of a run's report."""
    if not run.has_error_metrics():
        return _note("No error metrics in this run: stability needs references.")
    cases = stability.stability_cases(run.df)
    if not len(cases):
        return _note("No finished case with an RMSE.")
    return (curves_html(run, cases, out) + temporal_html(run, out)
            + failure_html(cases, out))
