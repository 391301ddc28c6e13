"""Benchmark of ``vrbench run --executor dask``: wall time in process against a 2-worker
local cluster, and the scheduler's overhead per task.

Run from the repository root (VRBENCH_DATA set)::

    python reports/dask/benchmark.py --out reports/dask/results.json

It measures, on one 2-worker ``LocalCluster`` (started once; its start-up is reported apart):

1. the scheduler's overhead per task: no-op tasks, all at once (throughput) and one after the
   other (round trip);
2. the quick sweep (``--quick-renderers``: a subset of its renderers, all of its scenes, views
   and sizes), run by the local executor and then by the cluster, each with a fresh
   reference cache, so both render the same references;
3. the paper sweep's references at 256^2 (``--datasets`` x the first ``--views`` random
   views; a cheap raycast step-2 case per view makes them needed), the same way.

The numba kernels are cached on disk (``cache=True``), so neither side pays compilation once a
first run has filled the cache; run the command twice and keep the second when the cache was
cold.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def load() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def paper_reference_sweep(folder: Path, datasets: list[str], views: int) -> Path:
    """A sweep of the paper's scenarios ``datasets`` at 256^2 over its first ``views`` random
    views, with the paper's reference and one cheap case per view."""
    paper = REPO / "scenarios" / "paper2000"
    sweep = tomllib.loads((paper / "sweep.toml").read_text())
    random_views = [v for v in sweep["views"] if v["name"].startswith("random-")][:views]
    lines = ['schema_version = 1', 'name = "paper2000-references"',
             "scenarios = " + json.dumps([str(paper / f"{d}.toml") for d in datasets]),
             "magnifications = [1.0]", "image_sizes = [256]", "repeats = 1",
             "[reference]", f'renderer = "{sweep["reference"]["renderer"]}"',
             "[[renderers]]", 'name = "raycast"', "params = { step = 2.0 }"]
    for v in random_views:
        lines += ["[[views]]", f'name = "{v["name"]}"', f"direction = {v['direction']}"]
    path = folder / "paper_references.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def timed_run(sweep, out, refs, **kw):
    from vrbench.runner import run_sweep

    started = time.perf_counter()
    result = run_sweep(sweep, out, reference_dir=refs, progress=False, **kw)
    wall = time.perf_counter() - started
    counts = dict(result.status_counts)
    return {"wall_s": round(wall, 2), "cases": result.new_cases, "statuses": counts,
            "references_rendered": result.references_rendered,
            "tasks": result.manifest.get("executor", {}).get("tasks"), "load_after": load()}


def task_overhead(client, n_batch: int = 200, n_serial: int = 30) -> dict:
    def noop(i):
        return i

    client.gather(client.map(noop, range(20), pure=False))  # warm the workers
    started = time.perf_counter()
    client.gather(client.map(noop, range(n_batch), pure=False))
    batch = (time.perf_counter() - started) / n_batch
    trips = []
    for i in range(n_serial):
        started = time.perf_counter()
        client.submit(noop, i, pure=False).result()
        trips.append(time.perf_counter() - started)
    return {"batch_tasks": n_batch, "per_task_batch_ms": round(batch * 1e3, 2),
            "serial_tasks": n_serial,
            "round_trip_median_ms": round(statistics.median(trips) * 1e3, 2)}


def main() -> int:
    import dask
    import distributed

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="write the figures as JSON here")
    ap.add_argument("--quick-renderers", default="raycast",
                    help="comma-separated renderers of the quick sweep to run (default raycast)")
    ap.add_argument("--datasets", default="fuel,marschner_lobb",
                    help="paper datasets whose references to render (default fuel,marschner_lobb)")
    ap.add_argument("--views", type=int, default=4, help="random views per dataset (of 24)")
    ap.add_argument("--parts", default="quick,paper",
                    help="which sweeps to time: quick, paper or both (default both)")
    ap.add_argument("--modes", default="in_process,dask_2_workers",
                    help="which executors to time (default both, in that order)")
    args = ap.parse_args()
    figures = {"load_before": load(), "cpu_count": os.cpu_count(),
               "command": " ".join(sys.argv)}
    work = Path(tempfile.mkdtemp(prefix="vrbench-dask-bench-"))
    try:
        started = time.perf_counter()
        with dask.config.set({"distributed.worker.daemon": False}):
            cluster = distributed.LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                silence_logs=50, env={"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"})
        client = distributed.Client(cluster, set_as_default=False)
        client.wait_for_workers(2, timeout=120)
        figures["cluster_start_s"] = round(time.perf_counter() - started, 2)
        figures["scheduler_overhead"] = task_overhead(client)
        address = cluster.scheduler_address
        quick = REPO / "scenarios" / "quick.toml"
        renderers = [r for r in args.quick_renderers.split(",") if r]
        paper = paper_reference_sweep(work, args.datasets.split(","), args.views)
        parts, modes = args.parts.split(","), args.modes.split(",")
        for name, sweep, kw in (("quick", quick, {"renderers": renderers}),
                                ("paper_references_256", paper, {})):
            if name.split("_")[0] not in parts:
                continue
            figures[name] = {"sweep": str(sweep), **{k: v for k, v in kw.items()}}
            for mode, extra in (("in_process", {}),
                                ("dask_2_workers", {"executor": "dask",
                                                    "scheduler": address})):
                if mode not in modes:
                    continue
                run = work / f"{name}-{mode}"
                figures[name][mode] = timed_run(sweep, run, work / f"refs-{name}-{mode}",
                                                **kw, **extra)
                print(name, mode, figures[name][mode], flush=True)
            if all(m in figures[name] for m in ("in_process", "dask_2_workers")):
                a = figures[name]["in_process"]["wall_s"]
                b = figures[name]["dask_2_workers"]["wall_s"]
                figures[name]["speedup"] = round(a / b, 2) if b else None
        client.close()
        cluster.close()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    figures["load_after"] = load()
    text = json.dumps(figures, indent=1)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
