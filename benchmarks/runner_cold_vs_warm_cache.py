"""Do `vrbench run`'s frame times depend on whether numba compiled in the timing process?

Runs one sweep with ``vrbench run --no-reference`` in pairs: first with an EMPTY
``NUMBA_CACHE_DIR`` (a fresh directory: each group's worker process compiles its renderer's
kernels in its warm-up render and then times the frames with that code), then again with the
same, now warm, directory (the worker loads the kernels from numba's cache). ``NUMBA_CACHE_DIR``
is set explicitly for both, since the plugins' default cache is their ``__pycache__``. The
pairs run one after another, so the sequence is cold, warm, cold, warm, ... and every cold
run has warm runs beside it.

For each pair and (renderer, scenario, view) it takes ``time_median_s`` of the cold run over
the warm run; per renderer it reports the geometric mean over the views of each pair, and the
median, minimum and maximum of that over the pairs. Each run's ``compile_s`` is printed too: a
cold run's is the compile, a warm run's only the cache load and the first frame.

Usage (from the repository root, VRBENCH_DATA set)::

    python benchmarks/runner_cold_vs_warm_cache.py SWEEP.toml --pairs 3 --work /tmp/coldwarm
        [--renderers raycast,shearwarp] [--json out.json]

It writes run directories and cache directories under ``--work`` (deleted first when they
exist) and prints the 1-minute load average before each run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

KEY = ["renderer", "params", "scenario", "view", "width", "magnification"]


def run_sweep(sweep: Path, out: Path, cache: Path, renderers: str | None) -> pd.DataFrame:
    """One ``vrbench run --no-reference`` with ``NUMBA_CACHE_DIR=cache``; its ok rows."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    cmd = [sys.executable, "-m", "vrbench.cli", "run", str(sweep), "--out", str(out),
           "--no-reference", "--overwrite"]
    if renderers:
        cmd += ["--renderers", renderers]
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
    frame = pd.read_parquet(out / "results.parquet")
    frame = frame[frame["status"] == "ok"].copy()
    frame["params"] = frame["params"].astype(str)
    return frame


def geomean(values) -> float:
    values = list(values)
    return math.exp(sum(math.log(v) for v in values) / len(values))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path)
    parser.add_argument("--pairs", type=int, default=3)
    parser.add_argument("--work", type=Path, required=True)
    parser.add_argument("--renderers", default=None)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)

    args.work.mkdir(parents=True, exist_ok=True)
    per_pair: list[pd.DataFrame] = []
    compiles: list[dict] = []
    for pair in range(args.pairs):
        cache = args.work / f"numba-cache-{pair}"
        shutil.rmtree(cache, ignore_errors=True)
        cache.mkdir()
        frames = {}
        for state in ("cold", "warm"):
            out = args.work / f"run-{pair}-{state}"
            shutil.rmtree(out, ignore_errors=True)
            load = os.getloadavg()[0]
            started = time.perf_counter()
            frames[state] = run_sweep(args.sweep, out, cache, args.renderers)
            print(f"pair {pair} {state}: load {load:.2f}, "
                  f"{time.perf_counter() - started:.0f} s", flush=True)
            for renderer, comp in frames[state].groupby("renderer")["compile_s"]:
                compiles.append({"pair": pair, "state": state, "renderer": renderer,
                                 "compile_s": float(comp.iloc[0]), "load": load})
        merged = frames["cold"].merge(frames["warm"], on=KEY, suffixes=("_cold", "_warm"))
        merged["ratio"] = merged["time_median_s_cold"] / merged["time_median_s_warm"]
        merged["pair"] = pair
        per_pair.append(merged)

    allrows = pd.concat(per_pair, ignore_index=True)
    summary = {}
    print("\nrenderer      pair geomeans cold/warm           median  min    max    "
          "compile_s cold / warm (median)")
    for renderer, rows in allrows.groupby("renderer"):
        means = [geomean(g["ratio"]) for _, g in rows.groupby("pair")]
        comp = [c for c in compiles if c["renderer"] == renderer]
        cold_c = statistics.median(c["compile_s"] for c in comp if c["state"] == "cold")
        warm_c = statistics.median(c["compile_s"] for c in comp if c["state"] == "warm")
        summary[renderer] = {"pair_geomeans": means, "median": statistics.median(means),
                             "min": min(means), "max": max(means),
                             "per_view_ratios": rows["ratio"].round(4).tolist(),
                             "compile_s_cold_median": cold_c,
                             "compile_s_warm_median": warm_c}
        print(f"{renderer:12s}  {' '.join(f'{m:.3f}' for m in means):32s}  "
              f"{statistics.median(means):.3f}  {min(means):.3f}  {max(means):.3f}  "
              f"{cold_c:.1f} / {warm_c:.2f}")
    if args.json:
        args.json.write_text(json.dumps({"summary": summary, "compiles": compiles},
                                        indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
