"""``vrbench advise RUN --max-flip 0.02``: the fastest setting per scene under an error bound."""

from __future__ import annotations

import sys


def main(args) -> int:
    """Print (and with ``--out`` save) the advice table; 2 when the bound cannot be applied."""
    from vrbench.advise import AdviseError, advise
    from vrbench.report import to_markdown
    from vrbench.results import ResultsError

    if args.max_flip is not None:
        metric, bound = "flip", args.max_flip
    else:
        metric, bound = "rmse", args.max_rmse
    try:
        table = advise(args.run_dir, metric=metric, bound=bound)
    except (AdviseError, ResultsError) as exc:
        print(f"vrbench advise: {exc}", file=sys.stderr)
        return 2
    print(f"Fastest setting per scenario whose {metric} stays at or under {bound:g} on every "
          "view, and the next-slower one that also does\n")
    cols = ["scenario", "size", "magnification", "choice", "time_s", "worst_error",
            "next_choice", "next_slower_by", "next_worst_error", "note"]
    print(to_markdown(table[cols]))
    if args.out:
        from pathlib import Path

        stem = Path(args.out)
        stem.parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(stem.with_suffix(".csv"), index=False)
        stem.with_suffix(".md").write_text(to_markdown(table))
        print(f"wrote {stem.with_suffix('.csv')}, {stem.with_suffix('.md')}", file=sys.stderr)
    return 0
