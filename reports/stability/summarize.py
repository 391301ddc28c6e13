"""Print the numbers of reports/stability/README.md from the stability run directories.

    python reports/stability/summarize.py RUNS_ROOT
    python reports/stability/summarize.py --failure-maps reports/stability

RUNS_ROOT holds view_angle/, magnification/, sampling/, precision/, animation/ and
failure_map/ (each a `vrbench run` directory); missing ones are skipped. With
``--failure-maps`` it (re)writes, in every sub-folder of the given one that holds a
``results.parquet``, ``failure_map.png`` and ``failure_regions.md`` by the best-method
tolerance and ``failure_regions_own_benign.md`` by the old own-benign one (no images needed).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from vrbench import stability
from vrbench.htmlreport.data import load_run
from vrbench.report import to_markdown as md


def _cases(run_dir: Path) -> pd.DataFrame:
    run = load_run(run_dir)
    return stability.stability_cases(run.df)


def view_angle(run_dir: Path) -> None:
    c = _cases(run_dir)
    rows = []
    for (scen, lab), sub in c.groupby(["scenario", "label"], sort=False):
        sub = sub.sort_values("off_axis_deg")
        a = sub["off_axis_deg"].to_numpy()
        e = sub["rmse"].to_numpy()

        def at(x, a=a, e=e):
            return float(e[np.argmin(np.abs(a - x))])

        first = e[a <= 10].mean()
        rows.append({"scenario": scen, "label": lab, "views": len(sub),
                     "rmse 0-10deg": first, "rmse 44-46deg": e[(a >= 44) & (a <= 46)].mean(),
                     "rmse 45deg": at(45), "rmse 54.7deg": at(54.74),
                     "max": e.max(), "argmax deg": float(a[np.argmax(e)]),
                     "45/0-10": at(45) / first})
    print(md(pd.DataFrame(rows)))


def magnification(run_dir: Path) -> None:
    c = _cases(run_dir)
    t = c.groupby(["scenario", "label", "magnification"])["rmse"].mean().unstack()
    t["16/1"] = t[t.columns.max()] / t[t.columns.min()]
    print(md(t.reset_index()))


def sampling(run_dir: Path) -> None:
    c = _cases(run_dir)
    t = c.groupby(["scenario", "method", "spacing"])["rmse"].mean().unstack()
    print(md(t.reset_index()))


def precision(run_dir: Path) -> None:
    c = _cases(run_dir)
    t = c.groupby(["scenario", "label"], sort=False)["rmse"].agg(["mean", "min", "max"])
    print(md(t.reset_index()))


def animation(run_dir: Path) -> None:
    run = load_run(run_dir)
    summary, _ = stability.temporal_metrics(run_dir, run.df)
    labels = run.df.drop_duplicates(["renderer", "params"]).set_index(
        ["renderer", "params"])["label"]
    summary.insert(1, "label", [labels.get((r, p), r) for r, p in
                                zip(summary["renderer"], summary["params"], strict=True)])
    print(md(summary.drop(columns=["renderer", "params", "magnification", "width", "height",
                                   "missing"])))


def failure_map(run_dir: Path) -> None:
    regions = stability.failure_regions(stability.failure_cases(_cases(run_dir)))
    print(md(regions.drop(columns=["paper_claim"])))


def write_failure_maps(root: Path) -> None:
    """failure_map.png and the regions tables of every run folder under ``root``."""
    from vrbench.htmlreport.outputs import pyplot
    from vrbench.htmlreport.stability import failure_map_figure

    for folder in sorted(p.parent for p in root.glob("*/results.parquet")):
        cases = _cases(folder)
        for tol, name in (("best-method", "failure_regions.md"),
                          ("own-benign", "failure_regions_own_benign.md")):
            f = stability.failure_cases(cases, tolerance=tol)
            regions = stability.failure_regions(f)
            (folder / name).write_text(
                f"## Where each method fails ({tol})\n\nTolerance: "
                f"{stability.tolerance_text(tol)}.\n\n{md(regions)}\n")
            if tol == "best-method" and f["off_axis_deg"].notna().any():
                fig = failure_map_figure(f[f["off_axis_deg"].notna()], stability.FAILURE_FACTOR,
                                         tol)
                fig.savefig(folder / "failure_map.png", dpi=110)
                pyplot().close(fig)
        print(f"{folder}: {len(cases)} cases")


def main() -> None:
    if sys.argv[1] == "--failure-maps":
        write_failure_maps(Path(sys.argv[2]))
        return
    root = Path(sys.argv[1])
    for name, fn in (("view_angle", view_angle), ("magnification", magnification),
                     ("sampling", sampling), ("precision", precision),
                     ("animation", animation), ("failure_map", failure_map)):
        if (root / name / "results.parquet").exists():
            print(f"\n### {name}\n")
            fn(root / name)
            if name in ("magnification", "sampling", "precision"):
                print(f"\nfailure regions ({name}):\n")
                failure_map(root / name)


if __name__ == "__main__":
    main()
