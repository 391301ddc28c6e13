"""``vrbench run SWEEP --out DIR``: run a sweep, then print its report tables."""

from __future__ import annotations

import signal
import sys
from pathlib import Path


def main(args) -> int:
    """Run the sweep into ``args.out`` and print the report; 2 on a usage error, 130 on Ctrl-C."""
    from vrbench.plugins import PluginError
    from vrbench.report import build_report, print_report, write_report
    from vrbench.results import ResultsError
    from vrbench.runner import RunError, Selection, run_sweep
    from vrbench.scenario import ScenarioError

    renderers = [r.strip() for r in args.renderers.split(",") if r.strip()] if args.renderers \
        else None
    try:
        selection = Selection(
            views=_split(args.views, str), magnifications=_split(args.magnifications, float),
            sizes=_split(args.sizes, int))
    except ValueError as exc:
        print(f"vrbench run: {exc}", file=sys.stderr)
        return 2
    def stop(signum, frame):  # SIGTERM ends a run as Ctrl-C does: saved, "interrupted"
        raise KeyboardInterrupt

    previous_handler = signal.signal(signal.SIGTERM, stop)
    try:
        result = run_sweep(args.sweep, args.out, quick=args.quick, resume=args.resume,
                           overwrite=getattr(args, "overwrite", False),
                           retry_failed=getattr(args, "retry_failed", False),
                           rerun_changed=getattr(args, "rerun_changed", False),
                           renderers=renderers, selection=selection, data_dir=args.data_dir,
                           reference_dir=getattr(args, "reference_cache", None),
                           isolation=not getattr(args, "no_isolation", False),
                           case_timeout=getattr(args, "case_timeout", None),
                           group_timeout=getattr(args, "group_timeout", None),
                           reference=not getattr(args, "no_reference", False),
                           **_executor_options(args))
    except (RunError, ScenarioError, PluginError, ResultsError) as exc:
        print(f"vrbench run: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\nvrbench run: interrupted; finished cases are saved in {args.out}. "
              f"Finish with: vrbench run {args.sweep} --out {args.out} --resume", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous_handler)
    out = Path(args.out)
    report = build_report(out)
    write_report(out, report)
    print_report(report, leave_out=("report_not_run",))  # the summary below names them once
    for line in summary_lines(result):  # plain lines: a hint is never wrapped or styled
        print(line, file=sys.stderr)
    ran = result.failed + result.status_counts.get("ok", 0)
    return 1 if result.failed and result.failed == ran else 0


def summary_lines(result) -> list[str]:
    """The run's summary: one line of counts by status, then each renderer that was skipped
    or unsupported once, with its reason (the install hint, the unsupported features)."""
    counts = result.status_counts
    refs = result.manifest.get("reference", {}).get("cache", {})
    lines = [f"{result.new_cases} case(s): {counts.get('ok', 0)} ok, {result.failed} failed, "
             f"{counts.get('skipped', 0)} skipped, {counts.get('unsupported', 0)} unsupported"
             f"{f'; {result.already_done} already done' if result.already_done else ''}; "
             f"references: {result.references_rendered} rendered, {refs.get('hits', 0)} from "
             f"the cache ({refs.get('root')}). Results: {Path(result.out) / 'results.parquet'}"]
    for (renderer, status), reasons in sorted(result.not_run.items()):
        for reason, n in reasons.items():
            what = "not installed here" if status == "skipped" else "cannot render the scene"
            lines.append(f"{status}: {renderer} ({n} case(s)), {what}: {reason}")
    return lines


def _executor_options(args) -> dict:
    """run_sweep's executor keywords from the ``--executor`` options (absent: local)."""
    return {"executor": getattr(args, "executor", None) or "local",
            "scheduler": getattr(args, "scheduler", None),
            "workers": getattr(args, "workers", None),
            "threads_per_worker": getattr(args, "threads_per_worker", None)}


def _split(text: str | None, kind):
    """A comma-separated option as a tuple of ``kind`` (None when not given)."""
    if not text:
        return None
    try:
        return tuple(kind(part.strip()) for part in text.split(",") if part.strip())
    except ValueError:
        raise ValueError(f"cannot read {text!r} as a comma-separated list of "
                         f"{kind.__name__} values") from None
