"""``vrbench run SWEEP --out DIR``: run a sweep, then print its report tables."""

from __future__ import annotations

import sys
from pathlib import Path


def main(args) -> int:
    """Run the sweep into ``args.out`` and print the report; 2 on a usage error, 130 on Ctrl-C."""
    from rich.console import Console

    from vrbench.plugins import PluginError
    from vrbench.report import build_report, print_report, write_report
    from vrbench.results import ResultsError
    from vrbench.runner import RunError, Selection, run_sweep
    from vrbench.scenario import ScenarioError

    err = Console(stderr=True)
    renderers = [r.strip() for r in args.renderers.split(",") if r.strip()] if args.renderers \
        else None
    try:
        selection = Selection(
            views=_split(args.views, str), magnifications=_split(args.magnifications, float),
            sizes=_split(args.sizes, int))
    except ValueError as exc:
        print(f"vrbench run: {exc}", file=sys.stderr)
        return 2
    try:
        result = run_sweep(args.sweep, args.out, quick=args.quick, resume=args.resume,
                           overwrite=getattr(args, "overwrite", False), renderers=renderers,
                           selection=selection, data_dir=args.data_dir,
                           reference_dir=getattr(args, "reference_cache", None))
    except (RunError, ScenarioError, PluginError, ResultsError) as exc:
        print(f"vrbench run: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\nvrbench run: interrupted; finished groups are saved in {args.out}. "
              f"Finish with: vrbench run {args.sweep} --out {args.out} --resume", file=sys.stderr)
        return 130
    out = Path(args.out)
    report = build_report(out)
    write_report(out, report)
    print_report(report)
    refs = result.manifest.get("reference", {}).get("cache", {})
    err.print(f"{result.new_cases} case(s) run, {result.skipped_cases} already done, "
              f"{len(result.errors)} failed; references: {result.references_rendered} rendered, "
              f"{refs.get('hits', 0)} from the cache ({refs.get('root')}). "
              f"Results: {out / 'results.parquet'}")
    return 1 if result.errors and len(result.errors) == result.new_cases else 0


def _split(text: str | None, kind):
    """A comma-separated option as a tuple of ``kind`` (None when not given)."""
    if not text:
        return None
    try:
        return tuple(kind(part.strip()) for part in text.split(",") if part.strip())
    except ValueError:
        raise ValueError(f"cannot read {text!r} as a comma-separated list of "
                         f"{kind.__name__} values") from None
