"""Pick a renderer per scene: the fastest setting whose error stays under a bound on every view.

For each scenario, image size and magnification of a run, every renderer label (renderer x
parameter point) is a candidate. A candidate qualifies when every one of its cases at that
condition finished with the error metric present and at most the bound, on every view. The
advice is the qualifying candidate with the lowest mean frame time over the views; the
next-slower qualifying candidate is listed with what it buys (its worst-view error) and what
it costs (its frame time relative to the choice).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from vrbench.htmlreport.data import RunData, load_run

#: Metrics a bound can be put on (larger is worse for each).
BOUND_METRICS = ("flip", "rmse")


class AdviseError(ValueError):
    """A bound that cannot be applied; the message says what to do."""


def candidates(run: RunData, metric: str) -> pd.DataFrame:
    """Per (scenario, size, magnification, label): views, finished views, time, worst error."""
    df = run.df
    rows = []
    keys = ["scenario", "size", "width", "height", "magnification", "label"]
    for k, g in df.groupby(keys, sort=False):
        ok = g[(g["status"] == "ok") & g["time_median_s"].notna()]
        scored = ok[ok[metric].notna()]
        rows.append(dict(zip(keys, k, strict=True), renderer=g["renderer"].iloc[0],
                         params=g["params"].iloc[0], views=int(g["view"].nunique()),
                         views_scored=int(scored["view"].nunique()),
                         time_s=float(ok["time_median_s"].mean()) if len(ok) else np.nan,
                         worst=float(scored[metric].max()) if len(scored) else np.nan,
                         mean_error=float(scored[metric].mean()) if len(scored) else np.nan))
    return pd.DataFrame(rows)


def advise(run: RunData | str, *, metric: str, bound: float) -> pd.DataFrame:
    """One row per (scenario, size, magnification): the advised setting and the next-slower.

    Columns: ``scenario, size, magnification, metric, bound, choice, time_s, worst_error``
    (the choice's largest error over the views), ``next_choice, next_time_s,
    next_slower_by`` (its time / the choice's), ``next_worst_error``, ``qualifying`` (how
    many candidates qualify), ``candidates``, and ``note`` (why there is no choice, when
    none qualifies: the most accurate candidate and its worst error).
    """
    if metric not in BOUND_METRICS:
        raise AdviseError(f"cannot bound {metric!r}; bounds apply to {', '.join(BOUND_METRICS)}")
    if not (np.isfinite(bound) and bound >= 0):
        raise AdviseError(f"the bound on {metric} must be a non-negative number, got {bound!r}")
    run = load_run(run) if not isinstance(run, RunData) else run
    if metric not in run.df.columns or not run.df[metric].notna().any():
        why = (run.timing_only or "was it run without references? see reference_error in its "
               "results")
        raise AdviseError(f"run {run.run_dir} has no {metric} values ({why}); advice needs "
                          "error metrics: run the sweep with its reference (without "
                          "--no-reference or `reference = false`)")
    cand = candidates(run, metric)
    order = {lab: i for i, lab in enumerate(run.labels)}
    out = []
    for (scen, size, mag), g in cand.groupby(["scenario", "size", "magnification"], sort=False):
        g = g.assign(_o=g["label"].map(order))
        good = g[(g["views_scored"] == g["views"]) & (g["worst"] <= bound)
                 & g["time_s"].notna()].sort_values(["time_s", "_o"])
        row = {"scenario": scen, "size": size, "magnification": mag, "metric": metric,
               "bound": bound, "choice": None, "params": None, "time_s": np.nan,
               "worst_error": np.nan, "next_choice": None, "next_time_s": np.nan,
               "next_slower_by": np.nan, "next_worst_error": np.nan,
               "qualifying": len(good), "candidates": len(g), "note": ""}
        if len(good):
            best = good.iloc[0]
            row.update(choice=best["label"], params=best["params"], time_s=best["time_s"],
                       worst_error=best["worst"])
            if len(good) > 1:
                nxt = good.iloc[1]
                row.update(next_choice=nxt["label"], next_time_s=nxt["time_s"],
                           next_slower_by=nxt["time_s"] / best["time_s"]
                           if best["time_s"] > 0 else np.nan,
                           next_worst_error=nxt["worst"])
            else:
                row["note"] = "no slower setting also stays under the bound"
        else:
            scored = g[g["worst"].notna()].sort_values("worst")
            if len(scored):
                acc = scored.iloc[0]
                row["note"] = (f"no setting stays under {metric} <= {bound:g} on every view; "
                               f"the most accurate is {acc['label']} (worst view "
                               f"{acc['worst']:.4g})")
            else:
                row["note"] = f"no candidate has {metric} on every view"
        out.append(row)
    return pd.DataFrame(out)
