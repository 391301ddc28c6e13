"""Estimate the wall time of the full paper2000 report from a reduced run of it.

Usage (from the repository root, after a reduced `regenerate.sh` into SMOKE)::

    python reports/paper2000/estimate_full_run.py SMOKE [--reference-cache DIR]

The reduced run measured every (renderer, parameter point, scenario) on a few views, at a
few sizes and magnifications. The full run differs in views (24), image sizes (256 for
``main``; 64-1024 for ``figure2``) and magnifications (1, 2, 4, 8 for ``main``). The estimate
scales what was measured:

- frames: ``repeats`` x the mean median frame time of the group at the size and magnification
  measured; a size not measured is extrapolated from the group's fitted log-log slope of frame
  time against pixel count in ``figure2``, or for ``main`` taken from ``figure2``'s
  measurement at that size and magnification 1 times the group's magnification ratio when
  ``figure2`` has it; a magnification not
  measured takes the cost of the largest one measured (zooming in past the volume's extent
  changes the cost per pixel little);
- per case: the run's wall time not spent on frames, set-up or references, divided by its
  cases (image writing, metrics, bookkeeping);
- per group: ``prepare_s + compile_s`` as measured (the full run has the same groups);
- references (``main`` only): the mean ``render_s`` of the references of the reduced run, per
  scenario and magnification, scaled by pixel count to 256x256.

It prints one line per run and the total. An estimate, not a measurement: the machine's load
during the reduced run (in its README) scales it as much as anything.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from datetime import datetime
from pathlib import Path

import numpy as np
import pandas as pd

FULL = {"main": {"views": 24, "sizes": [256], "magnifications": [1.0, 2.0, 4.0, 8.0]},
        "figure2": {"views": 24, "sizes": [64, 128, 256, 512, 1024], "magnifications": [1.0]}}
#: Scenarios of the full sweep; a (renderer, parameter point) measured on fewer counts as the
#: mean of those it was measured on (a reduced run that was stopped early).
SCENARIOS = 6


def _wall_s(manifest: dict, results: Path) -> float:
    """From the run's start to its end (a run still going: to its last saved results)."""
    t0 = datetime.fromisoformat(manifest["started"])
    if manifest.get("finished"):
        return (datetime.fromisoformat(manifest["finished"]) - t0).total_seconds()
    return results.stat().st_mtime - t0.timestamp()


def _reference_seconds(df: pd.DataFrame, cache: Path) -> pd.DataFrame:
    rows = []
    for key in df["reference_key"].dropna().unique():
        info = cache / key[:2] / f"{key}.json"
        if info.is_file():
            d = json.loads(info.read_text())
            d = d.get("info", d)
            rows.append({"scenario": d["scenario"], "magnification": float(d["magnification"]),
                         "pixels": int(d["width"]) * int(d["height"]),
                         "render_s": float(d["render_s"])})
    return pd.DataFrame(rows)


def _frame_model(ok: pd.DataFrame):
    """Per group: {(size, mag): mean frame time}, and its log-log slope against pixels."""
    model = {}
    for key, g in ok.groupby(["renderer", "params", "scenario"]):
        means = g.groupby(["width", "magnification"])["time_median_s"].mean()
        at1 = g[np.isclose(g["magnification"], g["magnification"].min())]
        per_size = at1.groupby("width")["time_median_s"].mean()
        slope = 1.0
        if len(per_size) >= 2 and (per_size > 0).all():
            x = np.log(per_size.index.to_numpy(float) ** 2)
            slope = float(np.polyfit(x, np.log(per_size.to_numpy(float)), 1)[0])
        model[key] = (means.to_dict(), slope, g["prepare_s"].iloc[0] + g["compile_s"].iloc[0])
    return model


def _frame(means: dict, slope: float, size: int, mag: float, fallback=None) -> float:
    mags = sorted({m for _, m in means})
    m_use = max([m for m in mags if m <= mag] or mags)
    sizes = sorted({w for w, m in means if m == m_use})
    if size in sizes:
        return means[(size, m_use)]
    if fallback is not None:  # main: figure2's time at this size, times the mag ratio here
        base = means[(sizes[0], min(mags))]
        return fallback * means[(sizes[0], m_use)] / base if base > 0 else fallback
    near = min(sizes, key=lambda w: abs(math.log(w / size)))
    return means[(near, m_use)] * (size / near) ** (2 * slope)


def estimate(run_dir: Path, which: str, cache: Path, figure2_model=None) -> dict:
    df = pd.read_parquet(run_dir / "results.parquet")
    manifest = json.loads((run_dir / "manifest.json").read_text())
    ok = df[(df["status"] == "ok") & df["time_median_s"].notna()]
    repeats = int(ok["repeats"].max())
    model = _frame_model(ok)
    refs = _reference_seconds(df, cache)
    wall = _wall_s(manifest, run_dir / "results.parquet")
    views = ok["view"].nunique()
    frames_s = float((ok["time_median_s"] * ok["repeats"]).sum())
    setup_s = float(sum(v[2] for v in model.values()))
    refs_s = float(refs["render_s"].sum()) if len(refs) else 0.0
    per_case = max(0.0, (wall - frames_s - setup_s - refs_s) / max(len(df), 1))
    full = FULL[which]
    cases = frames = 0.0
    measured_on = pd.Series([k[:2] for k in model]).value_counts().to_dict()
    for key, (means, slope, _) in model.items():
        weight = SCENARIOS / measured_on[key[:2]]
        for size in full["sizes"]:
            for mag in full["magnifications"]:
                fallback, use_slope = None, slope
                if figure2_model is not None and key in figure2_model and not any(
                        w == size for w, _ in means):
                    f2, use_slope, _ = figure2_model[key]  # figure2 measured more sizes
                    fallback = f2.get((size, 1.0))
                frames += weight * full["views"] * repeats * _frame(means, use_slope, size, mag,
                                                                     fallback)
                cases += weight * full["views"]
    ref_full = 0.0
    if len(refs):
        for _scen, g in refs.groupby("scenario"):
            for mag in full["magnifications"]:
                m_use = max([m for m in g["magnification"].unique() if m <= mag]
                            or g["magnification"].unique())
                r = g[g["magnification"] == m_use]
                ref_full += full["views"] * float((r["render_s"] * 256 * 256 / r["pixels"])
                                                  .mean())
        ref_full *= SCENARIOS / refs["scenario"].nunique()
    setup_full = float(sum(v[2] * SCENARIOS / measured_on[k[:2]] for k, v in model.items()))
    total = frames + cases * per_case + setup_full + ref_full
    return {"run": which, "reduced_cases": len(df), "reduced_views": views,
            "reduced_wall_s": wall, "per_case_overhead_s": per_case, "full_cases": int(cases),
            "full_frames_s": frames, "full_overhead_s": cases * per_case,
            "full_setup_s": setup_full, "full_references": int(
                full["views"] * len(full["magnifications"]) * SCENARIOS) if len(refs) else 0,
            "scenarios_measured": int(ok["scenario"].nunique()),
            "full_references_s": ref_full, "full_total_s": total,
            "model": model}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("smoke", type=Path, help="OUT of a reduced regenerate.sh")
    p.add_argument("--reference-cache", type=Path, default=Path(
        os.environ.get("VRBENCH_CACHE", Path.home() / ".cache" / "vrbench")) / "references")
    args = p.parse_args(argv)
    f2 = estimate(args.smoke / "figure2", "figure2", args.reference_cache)
    main_ = estimate(args.smoke / "main", "main", args.reference_cache, f2["model"])
    for e in (main_, f2):
        print(f"{e['run']}: reduced run {e['reduced_cases']} cases on {e['reduced_views']} "
              f"view(s) and {e['scenarios_measured']} scenario(s) in "
              f"{e['reduced_wall_s'] / 60:.1f} min (per-case overhead "
              f"{e['per_case_overhead_s']:.2f} s); full run {e['full_cases']} cases: frames "
              f"{e['full_frames_s'] / 3600:.1f} h + per-case overhead "
              f"{e['full_overhead_s'] / 3600:.1f} h + set-up {e['full_setup_s'] / 60:.1f} min + "
              f"{e['full_references']} references {e['full_references_s'] / 3600:.1f} h = "
              f"{e['full_total_s'] / 3600:.1f} h")
    print(f"total: {(main_['full_total_s'] + f2['full_total_s']) / 3600:.1f} h")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
