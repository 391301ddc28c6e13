"""The ``vrbench`` command line. Argument parsing only; handlers live in :mod:`vrbench.commands`."""

from __future__ import annotations

import argparse
import importlib
import sys

from vrbench import __version__

# command -> "module:function" (imported lazily)
HANDLERS = {
    "plugins": "vrbench.commands.plugins:main",
    "datasets": "vrbench.commands.datasets:main",
    "scenarios": "vrbench.commands.scenarios:list_main",
    "schema": "vrbench.commands.scenarios:schema_main",
    "validate": "vrbench.commands.scenarios:validate_main",
    "render": "vrbench.commands.render:main",
    "run": "vrbench.commands.run:main",
    "report": "vrbench.commands.report:main",
    "compare": "vrbench.commands.compare:main",
    "advise": "vrbench.commands.advise:main",
}


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (no handler is imported to build it)."""
    p = argparse.ArgumentParser(
        prog="vrbench",
        description="Benchmark direct volume rendering algorithms: sweep scenarios x renderers x "
        "views x magnifications x image sizes, and measure speed and error against a reference.")
    p.add_argument("--version", action="version", version=f"vrbench {__version__}")
    p.add_argument("--data-dir", help="folder holding dataset files (default: $VRBENCH_DATA)")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    s = sub.add_parser("plugins", help="list renderer plugins, their traits and parameters")
    s.add_argument("--json", action="store_true", help="machine-readable output")
    s.add_argument("--strict", action="store_true",
                   help="exit with status 1 if any plugin is broken or colliding")

    s = sub.add_parser("datasets", help="list datasets, or fetch one")
    s.add_argument("--json", action="store_true", help="machine-readable output")
    dsub = s.add_subparsers(dest="datasets_command", metavar="ACTION")
    f = dsub.add_parser("fetch", help="download a dataset into the data directory, verified")
    f.add_argument("name", help="dataset id, e.g. fuel")
    f.add_argument("--url", help="download from this URL instead of the registered one")
    f.add_argument("--base-url", help="mirror: fetch BASE_URL/<file name> instead")

    s = sub.add_parser("scenarios", help="list the scenario files shipped in scenarios/")
    s.add_argument("--json", action="store_true", help="machine-readable output")
    s.add_argument("--root", default="scenarios", help="folder to search (default: scenarios)")

    s = sub.add_parser("schema", help="print the JSON Schema of scenario files")
    s.add_argument("--sweep", action="store_true",
                   help="print the JSON Schema of sweep files instead")

    s = sub.add_parser("validate", help="validate scenario and sweep files")
    s.add_argument("files", nargs="+", metavar="FILE")

    s = sub.add_parser("render", help="render one image of a scenario")
    s.add_argument("scenario", help="scenario TOML file")
    s.add_argument("--renderer", "-r", required=True, help="renderer name (see vrbench plugins)")
    s.add_argument("--param", "-p", action="append", default=[], metavar="KEY=VALUE",
                   help="renderer parameter, repeatable")
    s.add_argument("--view", default="0",
                   help="index into the 24 stored random views, a named view, or x,y,z")
    s.add_argument("--size", type=int, default=256, help="image width and height (default 256)")
    s.add_argument("--magnification", "-m", type=float, default=1.0)
    s.add_argument("--repeats", type=int, default=1,
                   help="timed renders after the warm-up (default 1); the median is shown")
    s.add_argument("--output", "-o", required=True, help="output .exr or .png")

    s = sub.add_parser("run", help="run a sweep and write results.parquet")
    s.add_argument("sweep", help="sweep TOML file")
    s.add_argument("--out", required=True, help="run directory")
    s.add_argument("--quick", action="store_true",
                   help="a smoke run: first view, first magnification, smallest size")
    s.add_argument("--resume", action="store_true", help="finish an interrupted run")
    s.add_argument("--renderers", help="comma-separated subset of the sweep's renderers")
    s.add_argument("--views", help="comma-separated view names or patterns, e.g. 'random-*'")
    s.add_argument("--magnifications", help="comma-separated subset of the sweep's magnifications")
    s.add_argument("--sizes", help="comma-separated subset of the sweep's image sizes, e.g. 256")
    s.add_argument("--overwrite", action="store_true",
                   help="start again in a run directory that already holds results")
    s.add_argument("--retry-failed", action="store_true",
                   help="with --resume: run the failed cases again too")
    s.add_argument("--rerun-changed", action="store_true",
                   help="with --resume: re-run (replacing them) the cases whose renderer's "
                   "parameters or version changed since they ran")
    s.add_argument("--case-timeout", type=float, metavar="SECONDS",
                   help="time limit of each case (default: the sweep's case_timeout_s, else 600)")
    s.add_argument("--group-timeout", type=float, metavar="SECONDS",
                   help="time limit of each (renderer, parameters, scenario) group")
    s.add_argument("--no-isolation", action="store_true",
                   help="run every case in this process, without time limits (for debugging)")
    s.add_argument("--reference-cache", metavar="DIR",
                   help="reference image cache (default: $VRBENCH_CACHE/references)")
    s.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local: this machine (default); dask: a Dask cluster (pip install "
                   "'vrbench[dask]')")
    s.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="with --executor dask: the running Dask scheduler to use")
    s.add_argument("--workers", type=int, metavar="N",
                   help="with --executor dask and no --scheduler: a local cluster of N worker "
                   "processes (default: one per core)")
    s.add_argument("--threads-per-worker", type=int, metavar="T",
                   help="with --workers: rendering threads of each worker (default 1)")
    s.add_argument("--no-reference", action="store_true",
                   help="timing only: no reference images and no error metrics (as the "
                        "sweep's `reference = false`), for sizes whose reference is too slow")

    s = sub.add_parser("report", help="tables (CSV, Markdown) and plots of a run directory")
    s.add_argument("run_dir", help="run directory written by vrbench run")

    s = sub.add_parser("compare", help="frame-time ratios and error changes of two runs; a gate")
    s.add_argument("run_a", help="run directory before (the baseline)")
    s.add_argument("run_b", help="run directory after")
    s.add_argument("--cross-machine", action="store_true",
                   help="compare runs from different machines or thread counts anyway")
    s.add_argument("--fail-above", type=float, metavar="RATIO",
                   help="exit 1 when a renderer x scenario got slower than RATIO (e.g. 1.10)")
    s.add_argument("--fail-error-above", type=float, metavar="DELTA",
                   help="exit 1 when a renderer x scenario's mean error rose by more than DELTA")
    s.add_argument("--error-metric", choices=("flip", "rmse"), default="flip",
                   help="error metric of --fail-error-above and the printout (default flip)")
    s.add_argument("--out", metavar="DIR", help="also write the comparison as CSV/Markdown")

    s = sub.add_parser("advise", help="fastest renderer per scenario under an error bound")
    s.add_argument("run_dir", help="run directory written by vrbench run")
    bound = s.add_mutually_exclusive_group(required=True)
    bound.add_argument("--max-flip", type=float, help="largest FLIP allowed on any view")
    bound.add_argument("--max-rmse", type=float, help="largest RMSE allowed on any view")
    s.add_argument("--out", metavar="STEM", help="also write STEM.csv and STEM.md")
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``vrbench`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    module_name, func_name = HANDLERS[args.command].split(":")
    handler = getattr(importlib.import_module(module_name), func_name)
    try:
        return int(handler(args) or 0)
    except KeyboardInterrupt:
        raise
    except Exception as exc:
        message = user_error_message(exc)
        if message is None:
            raise  # a bug in vrbench: keep the traceback
        print(f"vrbench {args.command}: {message}", file=sys.stderr)
        return 2


def user_error_message(exc: BaseException) -> str | None:
    """The one-line message of an error caused by the user's input or machine (a file, a
    folder, a dataset, a scenario, memory), or ``None`` for anything else (a bug)."""
    from vrbench.datasets.errors import DatasetError
    from vrbench.scenario import ScenarioError

    if isinstance(exc, MemoryError):
        return ("out of memory; use smaller image sizes, fewer or smaller datasets, or a machine "
                "with more memory")
    if isinstance(exc, (FileExistsError, NotADirectoryError, IsADirectoryError)):
        where = exc.filename or ""
        return (f"{where}: {exc.strerror or exc} (a file stands where a folder is needed, or "
                "the other way round: choose another path)")
    if isinstance(exc, PermissionError):
        return f"{exc.filename or ''}: permission denied (choose a path you can write)"
    if isinstance(exc, OSError) and exc.filename:
        return f"{exc.filename}: {exc.strerror or exc}"
    if isinstance(exc, (DatasetError, ScenarioError)):
        return " ".join(str(exc).split()) if "\n" not in str(exc) else str(exc)
    return None


if __name__ == "__main__":
    sys.exit(main())
