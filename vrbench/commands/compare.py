"""``vrbench compare RUN_A RUN_B``: frame-time ratios and error changes, and a CI gate.

Exit status: 0 when the comparison passes (or no gate was asked for), 1 when a gate fails,
2 when the runs cannot be compared.
"""

from __future__ import annotations

import sys
from pathlib import Path


def main(args) -> int:
    """Compare, print the summary, write it when ``--out`` is given, apply the gates."""
    from vrbench.compare import CompareError, compare_runs
    from vrbench.report import to_markdown
    from vrbench.results import ResultsError

    for name in ("fail_above", "fail_error_above"):
        value = getattr(args, name)
        if value is not None and not value >= 0:
            print(f"vrbench compare: --{name.replace('_', '-')} must be a non-negative number, "
                  f"got {value}", file=sys.stderr)
            return 2
    try:
        comp = compare_runs(args.run_a, args.run_b, cross_machine=args.cross_machine)
    except (CompareError, ResultsError) as exc:
        print(f"vrbench compare: {exc}", file=sys.stderr)
        return 2
    metric = args.error_metric
    cols = ["renderer_label", "scenario", "cases", "time_ratio", "time_ratio_min",
            "time_ratio_max", "time_a_s", "time_b_s"] + [
        c for c in (f"{metric}_a", f"{metric}_b", f"{metric}_change")
        if c in comp.summary.columns]
    print(f"B / A frame-time ratio per renderer x scenario (geometric mean over {len(comp.cases)}"
          " matching cases; above 1: B is slower)\n")
    print(to_markdown(comp.summary[cols]))
    print(f"cases only in A: {comp.only_in_a}, only in B: {comp.only_in_b}, finished in A but "
          f"not in B: {len(comp.newly_failed)}")
    for note in comp.notes:
        print(f"note: {note}")
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        comp.summary.to_csv(out / "compare_summary.csv", index=False)
        (out / "compare_summary.md").write_text(to_markdown(comp.summary))
        comp.cases.to_csv(out / "compare_cases.csv", index=False)
        print(f"wrote {out / 'compare_summary.csv'}, {out / 'compare_summary.md'}, "
              f"{out / 'compare_cases.csv'}", file=sys.stderr)
    failed = False
    if args.fail_above is not None:
        slow = comp.slower_than(args.fail_above)
        for _, r in slow.iterrows():
            print(f"FAIL: {r['renderer_label']} on {r['scenario']} is {r['time_ratio']:.3f}x "
                  f"the frame time of A (limit {args.fail_above:g})", file=sys.stderr)
        failed |= bool(len(slow))
    if args.fail_error_above is not None:
        try:
            worse = comp.worse_than(args.fail_error_above, metric)
        except CompareError as exc:
            print(f"vrbench compare: {exc}", file=sys.stderr)
            return 2
        for _, r in worse.iterrows():
            print(f"FAIL: {r['renderer_label']} on {r['scenario']}: {metric} rose by "
                  f"{r[f'{metric}_change']:.4g} (limit {args.fail_error_above:g})",
                  file=sys.stderr)
        failed |= bool(len(worse))
    if (args.fail_above is not None or args.fail_error_above is not None) and len(
            comp.newly_failed):
        for _, r in comp.newly_failed.head(10).iterrows():
            print(f"FAIL: {r['renderer']} {r['scenario']} view {r['view']} finished in A but is "
                  f"{r['status']} in B: {r['error']}", file=sys.stderr)
        failed = True
    if failed:
        return 1
    if args.fail_above is not None or args.fail_error_above is not None:
        print("gate passed", file=sys.stderr)
    return 0
