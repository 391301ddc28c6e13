"""The report's tables: Table 3 (frame time), error (FLIP, SSIM, RMSE), prepare and compile.

Every table is tidy: one row per (scenario, renderer label, image size, magnification) with
the mean over the views and its spread (sample standard deviation, minimum, maximum, number of
views). :func:`pivot` turns one into the page's dataset x renderer layout.
"""

from __future__ import annotations

import pandas as pd

from vrbench.htmlreport.data import STATUS_ORDER, RunData

CONDITION = ["size", "width", "height", "magnification"]
ERROR_METRICS = ("flip", "ssim", "rmse")


def over_views(ok: pd.DataFrame, value: str) -> pd.DataFrame:
    """Mean, spread and count of ``value`` over the views of each case group.

    Groups are (scenario, dataset, label, renderer, params, size, magnification); rows without
    a value are left out (a case without a reference has no error).
    """
    keys = ["scenario", "dataset", "label", "renderer", "params"] + CONDITION
    sub = ok[ok[value].notna()]
    if not len(sub):
        return pd.DataFrame(columns=keys + ["mean", "std", "min", "max", "views"])
    g = sub.groupby(keys, sort=False, dropna=False)[value]
    out = pd.DataFrame({"mean": g.mean(), "std": g.std(ddof=1), "min": g.min(),
                        "max": g.max(), "views": g.count()}).reset_index()
    return out


def value_table(run: RunData, value: str) -> pd.DataFrame:
    """Tidy table of ``value`` (a results column) averaged over views, in report order."""
    t = over_views(run.ok, value)
    if not len(t):
        return t
    t["_l"] = t["label"].map({lab: i for i, lab in enumerate(run.labels)})
    t["_s"] = t["scenario"].map({s: i for i, s in enumerate(run.scenarios)})
    t["_p"] = t["width"].astype(int) * t["height"].astype(int)
    t = t.sort_values(["_p", "magnification", "_s", "_l"]).drop(columns=["_l", "_s", "_p"])
    cols = ["scenario", "dataset", "label", "size", "magnification", "mean", "std", "min",
            "max", "views", "renderer", "params"]
    return t[cols].rename(columns={"label": "renderer_label"}).reset_index(drop=True)


def frame_time_table(run: RunData) -> pd.DataFrame:
    """Table 3: the median frame time (seconds) averaged over the views."""
    return value_table(run, "time_median_s")


def error_tables(run: RunData) -> dict[str, pd.DataFrame]:
    """``{metric: tidy table}`` for FLIP, SSIM and RMSE, each metric the run has values of."""
    out = {}
    for m in ERROR_METRICS:
        if m in run.ok.columns and run.ok[m].notna().any():
            out[m] = value_table(run, m)
    return out


def setup_cost_table(run: RunData) -> pd.DataFrame:
    """``prepare_s`` and ``compile_s`` per scenario and renderer label (mean over cases).

    Both are measured once per (renderer, parameters, scenario) group, so the mean is that one
    value unless the run was resumed and the group ran again.
    """
    ok = run.ok
    rows = []
    for (scen, label), sub in ok.groupby(["scenario", "label"], sort=False):
        rows.append({"scenario": scen, "dataset": sub["dataset"].iloc[0],
                     "renderer_label": label, "prepare_s": sub["prepare_s"].mean(),
                     "compile_s": sub["compile_s"].mean(), "cases": len(sub)})
    t = pd.DataFrame(rows, columns=["scenario", "dataset", "renderer_label", "prepare_s",
                                    "compile_s", "cases"])
    if len(t):
        t["_l"] = t["renderer_label"].map({lab: i for i, lab in enumerate(run.labels)})
        t["_s"] = t["scenario"].map({s: i for i, s in enumerate(run.scenarios)})
        t = t.sort_values(["_s", "_l"]).drop(columns=["_l", "_s"]).reset_index(drop=True)
    return t


def status_counts(run: RunData) -> pd.DataFrame:
    """Number of cases per renderer label and status (one column per status seen)."""
    df = run.df
    t = df.groupby(["label", "status"]).size().unstack(fill_value=0)
    cols = [s for s in STATUS_ORDER if s in t.columns] + sorted(
        c for c in t.columns if c not in STATUS_ORDER)
    t = t[cols].reindex([lab for lab in run.labels if lab in t.index])
    t["total"] = t.sum(axis=1)
    return t.rename_axis(index="renderer_label", columns=None).reset_index()


def failure_examples(run: RunData, limit: int = 20) -> pd.DataFrame:
    """The first error message of each (label, scenario) with failed cases."""
    bad = run.df[run.df["status"] != "ok"]
    if not len(bad):
        return pd.DataFrame()
    g = bad.groupby(["label", "scenario", "status"], sort=False)
    t = pd.DataFrame({"cases": g.size(), "error": g["error"].first()}).reset_index()
    return t.rename(columns={"label": "renderer_label"}).head(limit)


def pivot(tidy: pd.DataFrame, labels: list[str], digits: int = 4) -> pd.DataFrame:
    """The page's layout: one row per (size, magnification, scenario), one column per label.

    Cells are ``"mean ± std"`` strings (std over views; absent with one view).
    """
    if not len(tidy):
        return pd.DataFrame()
    cell = tidy.apply(lambda r: _cell(r["mean"], r["std"], digits), axis=1)
    p = tidy.assign(cell=cell).pivot_table(
        index=["size", "magnification", "scenario", "dataset"], columns="renderer_label",
        values="cell", aggfunc="first", sort=False)
    p = p[[lab for lab in labels if lab in p.columns]]
    return p.rename_axis(columns=None).reset_index()


def _cell(mean, std, digits) -> str:
    if pd.isna(mean):
        return ""
    text = f"{mean:.{digits}g}"
    if pd.notna(std):
        text += f" ± {std:.2g}"
    return text
