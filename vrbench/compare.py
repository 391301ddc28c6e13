"""Compare two runs case by case: frame-time ratios and error changes, and a regression gate.

Cases match on :data:`vrbench.results.CASE_KEY` (scenario, renderer, parameters, view,
magnification, image size). For every case that finished in both runs the ratio
``time_median_s(B) / time_median_s(A)`` and the change ``metric(B) - metric(A)`` of each error
metric are computed; they are summarised per renderer x parameters x scenario by the
geometric mean (and range) of the ratios and the mean of the changes.

Frame times only compare on the same hardware and thread count: :func:`check_comparable`
refuses runs whose manifests differ in CPU model, CPU count, architecture or numba thread
count unless told otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from vrbench.htmlreport.data import load_run
from vrbench.report import renderer_labels
from vrbench.results import CASE_KEY

#: Manifest fields that must agree for frame times to be comparable: (section, key).
MACHINE_FIELDS = (("machine", "cpu_model"), ("machine", "cpu_count"), ("machine", "machine"),
                  ("numba", "num_threads"))
#: Error metrics compared; for each, larger is worse.
ERROR_METRICS = ("flip", "rmse")


class CompareError(ValueError):
    """Two runs that cannot be compared as asked; the message says why and what to do."""


def check_comparable(manifest_a: dict, manifest_b: dict, names=("A", "B")) -> list[str]:
    """Raise :class:`CompareError` when two manifests are from different machines or threads.

    Returns the list of differences in fields that do not block the comparison (hostname).
    """
    for m, n in zip((manifest_a, manifest_b), names, strict=True):
        if not m:
            raise CompareError(f"run {n} has no manifest.json, so its machine and thread count "
                               "are unknown; pass --cross-machine to compare anyway")
    diffs = []
    for section, key in MACHINE_FIELDS:
        va = (manifest_a.get(section) or {}).get(key)
        vb = (manifest_b.get(section) or {}).get(key)
        if va != vb:
            diffs.append(f"{section}.{key}: {va!r} vs {vb!r}")
    if diffs:
        raise CompareError("the runs were made on different machines or thread counts ("
                           + "; ".join(diffs) + "): their frame times do not compare. Pass "
                           "--cross-machine to compare them anyway")
    ha = (manifest_a.get("machine") or {}).get("hostname")
    hb = (manifest_b.get("machine") or {}).get("hostname")
    return [f"hostname {ha!r} vs {hb!r}"] if ha != hb else []


@dataclass
class Comparison:
    """Result of :func:`compare_runs`."""

    cases: pd.DataFrame            # one row per case finished in both runs
    summary: pd.DataFrame          # per renderer label x scenario
    only_in_a: int = 0
    only_in_b: int = 0
    newly_failed: pd.DataFrame = field(default_factory=pd.DataFrame)  # ok in A, not in B
    notes: list[str] = field(default_factory=list)
    #: Why a run has no error metrics, per run name ("A", "B"), when one has none: the error
    #: changes of such a comparison are absent (NaN), never zero.
    without_errors: dict[str, str] = field(default_factory=dict)

    def slower_than(self, ratio: float) -> pd.DataFrame:
        """Summary rows whose geometric-mean time ratio exceeds ``ratio``."""
        return self.summary[self.summary["time_ratio"] > ratio]

    def worse_than(self, delta: float, metric: str = "flip") -> pd.DataFrame:
        """Summary rows whose mean ``metric`` grew by more than ``delta``."""
        col = f"{metric}_change"
        if self.without_errors:
            raise CompareError("cannot gate on error: " + "; ".join(
                f"run {n} has no error metrics ({why})" for n, why in
                self.without_errors.items()) + ". Gate on frame time only (--fail-above), or "
                "compare runs that both have references")
        if col not in self.summary.columns or not self.summary[col].notna().any():
            raise CompareError(f"no {metric} in the compared cases; error metrics compared: "
                               f"{', '.join(ERROR_METRICS)}")
        return self.summary[self.summary[col] > delta]


def _key_frame(df: pd.DataFrame) -> pd.DataFrame:
    out = df.copy()
    out["magnification"] = out["magnification"].astype(float)
    out["width"] = out["width"].astype(int)
    out["height"] = out["height"].astype(int)
    for c in ("scenario", "renderer", "params", "view"):
        out[c] = out[c].astype(str)
    return out


def compare_tables(a: pd.DataFrame, b: pd.DataFrame) -> Comparison:
    """Compare two results tables that carry a ``status`` column (see :func:`compare_runs`)."""
    key = list(CASE_KEY)
    a, b = _key_frame(a), _key_frame(b)
    a_ok = a[(a["status"] == "ok") & a["time_median_s"].notna()]
    b_ok = b[(b["status"] == "ok") & b["time_median_s"].notna()]
    cols = key + ["time_median_s"] + [m for m in ERROR_METRICS if m in a.columns]
    m = a_ok[cols].merge(b_ok[cols], on=key, suffixes=("_a", "_b"), how="inner")
    m["time_ratio"] = m["time_median_s_b"] / m["time_median_s_a"]
    for metric in ERROR_METRICS:
        if f"{metric}_a" in m.columns:
            m[f"{metric}_change"] = m[f"{metric}_b"] - m[f"{metric}_a"]
    keys_a = set(map(tuple, a[key].itertuples(index=False)))
    keys_b = set(map(tuple, b[key].itertuples(index=False)))
    bad_b = b[b["status"] != "ok"]
    newly = a_ok[key].merge(bad_b[key + ["status", "error"]], on=key, how="inner")
    summary_rows = []
    for (renderer, params, scen), g in m.groupby(["renderer", "params", "scenario"], sort=False):
        r = g["time_ratio"][g["time_ratio"] > 0]
        row = {"renderer": renderer, "params": params, "scenario": scen, "cases": len(g),
               "time_ratio": float(np.exp(np.log(r).mean())) if len(r) else np.nan,
               "time_ratio_min": float(r.min()) if len(r) else np.nan,
               "time_ratio_max": float(r.max()) if len(r) else np.nan,
               "time_a_s": float(g["time_median_s_a"].mean()),
               "time_b_s": float(g["time_median_s_b"].mean())}
        for metric in ERROR_METRICS:
            if f"{metric}_change" in g.columns:
                row[f"{metric}_a"] = float(g[f"{metric}_a"].mean())
                row[f"{metric}_b"] = float(g[f"{metric}_b"].mean())
                row[f"{metric}_change"] = float(g[f"{metric}_change"].mean())
        summary_rows.append(row)
    summary = pd.DataFrame(summary_rows)
    if len(summary):
        summary.insert(0, "renderer_label", renderer_labels(summary).to_numpy())
    return Comparison(m, summary, only_in_a=len(keys_a - keys_b), only_in_b=len(keys_b - keys_a),
                      newly_failed=newly)


def compare_runs(run_a, run_b, *, cross_machine: bool = False) -> Comparison:
    """Compare run directories ``run_a`` (before) and ``run_b`` (after).

    Raises
    ------
    CompareError
        Different machines or thread counts (unless ``cross_machine``), or no case finished
        in both runs.
    vrbench.results.ResultsError
        A directory without a readable results table.
    """
    a, b = load_run(run_a), load_run(run_b)
    notes = []
    if cross_machine:
        notes.append("--cross-machine: machine and thread checks skipped; frame-time ratios "
                     "mix hardware differences with code differences")
    else:
        notes += [f"different host ({d}), same hardware and threads"
                  for d in check_comparable(a.manifest, b.manifest)]
    comp = compare_tables(a.df, b.df)
    if not len(comp.cases):
        raise CompareError(f"no case finished in both {Path(run_a)} and {Path(run_b)} (cases "
                           f"only in A: {comp.only_in_a}, only in B: {comp.only_in_b}); compare "
                           "runs of the same sweep")
    for name, run in (("A", a), ("B", b)):
        if len(run.ok) and not run.has_error_metrics():
            why = run.timing_only or "no finished case has a reference image"
            comp.without_errors[name] = why
            notes.append(f"run {name} has no error metrics ({why}): frame times compared, "
                         "error changes absent")
    comp.notes = notes
    return comp
