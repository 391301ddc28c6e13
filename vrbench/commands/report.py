"""``vrbench report DIR``: print the report tables of a run and save them (CSV, Markdown, PNG)."""

from __future__ import annotations

import sys


def main(args) -> int:
    """Build, save and print the report of ``args.run_dir``."""
    from vrbench.report import build_report, print_report, write_report
    from vrbench.results import ResultsError

    try:
        report = build_report(args.run_dir)
    except ResultsError as exc:
        print(f"vrbench report: {exc}", file=sys.stderr)
        return 2
    written = write_report(args.run_dir, report)
    from vrbench.htmlreport import write_html_report

    written.append(write_html_report(args.run_dir)[0])
    print_report(report)
    print("wrote " + ", ".join(str(p) for p in written), file=sys.stderr)
    return 0
