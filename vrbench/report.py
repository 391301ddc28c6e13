"""Tables and plots of a run directory: the paper's Table 3, errors, peer ratios, speed vs error.

:func:`build_report` turns a results table into

``table3``
    Mean frame time (``time_median_s`` averaged over the views) per scenario x renderer, one
    block per image size and magnification: the layout of Meissner et al.'s Table 3.
``errors``
    Mean RMSE, PSNR, SSIM and FLIP against the reference per scenario x renderer. An infinite
    PSNR (an image identical to its reference) is left out of the PSNR mean and counted in
    ``psnr_identical``; the PSNR is ``inf`` only when every case is identical. Empty, with
    a note saying why, when no case has an error metric (a timing-only run,
    :func:`timing_only_reason`, or references that all failed).
``ratios``
    Frame-time ratio ``baseline / other`` per scenario, image size and magnification, for every
    other renderer of the run: below 1 means the baseline is faster. The baseline is the
    sweep's ``[report] baseline``, recorded in the run manifest; by default the sweep's first
    renderer.
``failures``
    Number of failed cases per renderer (only when some failed).
``not_run``
    Cases that did not run, per renderer and status (``skipped``: not installed here;
    ``unsupported``: beyond its capabilities), with the reason (only when there are some).

:func:`write_report` saves each table as CSV and Markdown in the run directory, plus the
speed-versus-error scatter plot ``report_speed_error.png`` (log time axis).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from vrbench.results import CaseStatus, read_manifest, read_results

PLOT_FILE = "report_speed_error.png"
ERROR_METRICS = ("rmse", "psnr", "ssim", "flip")


@dataclass
class Report:
    """The tables of one run (each a tidy :class:`pandas.DataFrame`)."""

    table3: pd.DataFrame
    errors: pd.DataFrame
    ratios: pd.DataFrame
    failures: pd.DataFrame
    manifest: dict = field(default_factory=dict)
    not_run: pd.DataFrame = field(default_factory=pd.DataFrame)
    baseline: str | None = None  #: the renderer the ratio table divides by
    notes: list[str] = field(default_factory=list)  #: why a table is empty, when it is

    def tables(self) -> dict[str, pd.DataFrame]:
        """``{file stem: table}`` of the non-empty tables, in report order."""
        out = {"report_table3_frame_times": self.table3, "report_errors": self.errors,
               "report_ratios": self.ratios, "report_failures": self.failures,
               "report_not_run": self.not_run}
        return {k: v for k, v in out.items() if len(v)}

    def title(self, stem: str) -> str:
        """The heading of the table ``stem`` (the ratio table's names its baseline)."""
        if stem == "report_ratios" and self.baseline:
            return (f"Frame-time ratio {self.baseline} / other renderer (below 1: "
                    f"{self.baseline} is faster)")
        return TITLES[stem]


def renderer_labels(df: pd.DataFrame) -> pd.Series:
    """One label per row: the renderer name, plus its parameters when it ran several points.

    ``raycast`` with a single parameter point stays ``raycast``; with steps 1 and 2 it becomes
    ``raycast step=1`` and ``raycast step=2`` (only the parameters that vary are shown).
    """
    labels = df["renderer"].astype(str).copy()
    for name, sub in df.groupby("renderer", sort=False):
        points = sub["params"].unique()
        if len(points) < 2:
            continue
        decoded = {p: json.loads(p) for p in points}
        keys = sorted({k for d in decoded.values() for k in d})
        varying = [k for k in keys if len({json.dumps(d.get(k)) for d in decoded.values()}) > 1]
        for p, d in decoded.items():
            text = " ".join(f"{k}={d.get(k)}" for k in varying)
            labels[(df["renderer"] == name) & (df["params"] == p)] = f"{name} {text}"
    return labels


def _ok(df: pd.DataFrame) -> pd.DataFrame:
    ok = df[(df["status"] == CaseStatus.OK.value) & df["time_median_s"].notna()].copy()
    ok["label"] = renderer_labels(ok) if len(ok) else pd.Series(dtype=object)
    return ok


def frame_time_table(df: pd.DataFrame) -> pd.DataFrame:
    """Table 3: mean over views of the median frame time, seconds.

    Rows are (image size, magnification, renderer); columns are scenarios.
    """
    ok = _ok(df)
    if not len(ok):
        return pd.DataFrame()
    ok["size"] = ok["width"].astype(str) + "x" + ok["height"].astype(str)
    ok["pixels"] = ok["width"].astype(int) * ok["height"].astype(int)
    t = ok.pivot_table(index=["pixels", "size", "magnification", "label"], columns="scenario",
                       values="time_median_s", aggfunc="mean")
    t = t.droplevel("pixels").rename_axis(index=["size", "magnification", "renderer"],
                                          columns=None)
    return t.reset_index()


def error_table(df: pd.DataFrame) -> pd.DataFrame:
    """Mean error metrics against the reference per (scenario, renderer), over every case."""
    ok = _ok(df)
    metrics = [m for m in ERROR_METRICS if m in ok.columns]
    if not len(ok):
        return pd.DataFrame()
    g = ok.groupby(["scenario", "label"], sort=True)
    t = g[[m for m in metrics if m != "psnr"]].mean()
    if "psnr" in metrics:
        t.insert(metrics.index("psnr"), "psnr", g["psnr"].agg(finite_psnr_mean))
        t.insert(metrics.index("psnr") + 1, "psnr_identical",
                 g["psnr"].agg(lambda s: int(np.isposinf(s.to_numpy(float)).sum())))
    t["cases"] = g.size()
    t["with_reference"] = g["rmse"].count()
    return t.rename_axis(index=["scenario", "renderer"]).reset_index()


def has_error_metrics(df: pd.DataFrame) -> bool:
    """Whether any finished case of the table has an error metric against a reference."""
    ok = _ok(df)
    return any(m in ok.columns and ok[m].notna().any() for m in ERROR_METRICS)


def timing_only_reason(df: pd.DataFrame, manifest: dict | None = None) -> str | None:
    """Why a run has no error metrics by design (a timing-only run), or None.

    The manifest's ``reference.off`` (written by ``vrbench run --no-reference`` or a sweep
    with ``reference = false``), else the reason every finished case's ``reference_error``
    gives when they all say the references were off. A run whose references *failed* is not
    timing-only: its ``reference_error`` says what failed.
    """
    off = ((manifest or {}).get("reference") or {}).get("off")
    if off:
        return str(off)
    ok = _ok(df)
    if not len(ok) or "reference_error" not in ok.columns:
        return None
    errors = ok["reference_error"].dropna().astype(str)
    marker = "ReferencesOff: "
    if len(errors) == len(ok) and errors.str.startswith(marker).all():
        return errors.iloc[0][len(marker):]
    return None


def no_error_metrics_note(df: pd.DataFrame, manifest: dict | None = None) -> str | None:
    """The report's note when no finished case has error metrics, else None."""
    if not len(_ok(df)) or has_error_metrics(df):
        return None
    reason = timing_only_reason(df, manifest)
    if reason:
        return reason
    first = None
    if "reference_error" in df.columns:
        errs = _ok(df)["reference_error"].dropna()
        first = str(errs.iloc[0]) if len(errs) else None
    return ("no error metrics: no finished case has a reference image"
            + (f" (first reference error: {first})" if first else ""))


def finite_psnr_mean(psnr: pd.Series) -> float:
    """Mean of the finite PSNRs; ``inf`` when every value is ``+inf`` (identical images), NaN
    when there are none. Infinite values (identical images) never enter a mean."""
    values = psnr.to_numpy(dtype=float)
    values = values[~np.isnan(values)]
    finite = values[np.isfinite(values)]
    if len(finite):
        return float(finite.mean())
    return math.inf if len(values) and np.isposinf(values).all() else math.nan


def run_renderers(df: pd.DataFrame, manifest: dict | None = None) -> list[str]:
    """The renderers of a run in the sweep's order (the manifest's), then any others in the
    order they first appear in the table."""
    listed = list(((manifest or {}).get("report") or {}).get("renderers") or [])
    present = list(dict.fromkeys(df["renderer"].astype(str)))
    return [r for r in listed if r in present] + [r for r in present if r not in listed]


def run_baseline(df: pd.DataFrame, manifest: dict | None = None) -> str | None:
    """The run's report baseline: the manifest's (the sweep's ``[report] baseline``), else the
    first renderer of the run; None for an empty table."""
    baseline = ((manifest or {}).get("report") or {}).get("baseline")
    if baseline:
        return str(baseline)
    renderers = run_renderers(df, manifest)
    return renderers[0] if renderers else None


def ratio_table(df: pd.DataFrame, baseline: str,
                others: list[str] | None = None) -> pd.DataFrame:
    """Frame-time ratios ``baseline / other`` per scenario, image size and magnification.

    ``others`` defaults to every other renderer with finished cases, in table order. Each side
    is the mean over views of the median frame time; a renderer with several parameter points
    gives one column per point.
    """
    ok = _ok(df)
    if not len(ok) or baseline not in set(ok["renderer"]):
        return pd.DataFrame()
    peers = [r for r in (others if others is not None else dict.fromkeys(ok["renderer"]))
             if r != baseline]
    keys = ["scenario", "width", "height", "magnification"]
    hosts = ok["worker_host"].dropna().unique() if "worker_host" in ok else []
    if len(hosts) > 1:  # timed on several machines: a ratio pairs rows of one host only
        ok = ok[ok["worker_host"].notna()]
        keys = keys + ["worker_host"]
    mean = ok.groupby(keys + ["renderer", "label"])["time_median_s"].mean().reset_index()
    base = mean[mean["renderer"] == baseline]
    out = None
    for peer in peers:
        other = mean[mean["renderer"] == peer]
        if not len(other):
            continue
        for blabel, b in base.groupby("label"):
            for plabel, p in other.groupby("label"):
                m = b.merge(p, on=keys, suffixes=("_b", "_p"))
                col = f"{blabel} / {plabel}"
                m[col] = m["time_median_s_b"] / m["time_median_s_p"]
                m = m[keys + [col]]
                out = m if out is None else out.merge(m, on=keys, how="outer")
    if out is None:
        return pd.DataFrame()
    out["size"] = out["width"].astype(str) + "x" + out["height"].astype(str)
    out = out.sort_values(["scenario", "width", "magnification"])
    cols = ["scenario", "size", "magnification"] + [k for k in keys if k == "worker_host"] \
        + [c for c in out.columns if " / " in c]
    return out[cols].reset_index(drop=True)


def failure_table(df: pd.DataFrame) -> pd.DataFrame:
    """Failed cases per (renderer, scenario) with the first error message."""
    bad = df[df["status"] == CaseStatus.FAILED.value]
    if not len(bad):
        return pd.DataFrame()
    g = bad.groupby(["renderer", "scenario"])
    t = pd.DataFrame({"failed": g.size(), "error": g["error"].first()})
    return t.reset_index()


def not_run_table(df: pd.DataFrame) -> pd.DataFrame:
    """Cases that did not run, per (renderer, status, reason): ``skipped`` (not installed)
    and ``unsupported`` (beyond the renderer's capabilities), with the scenarios concerned."""
    rest = df[df["status"].isin([CaseStatus.SKIPPED.value, CaseStatus.UNSUPPORTED.value])]
    if not len(rest):
        return pd.DataFrame()
    rest = rest.assign(reason=rest["reason"].fillna(""))
    g = rest.groupby(["renderer", "status", "reason"], sort=True)
    t = pd.DataFrame({"cases": g.size(),
                      "scenarios": g["scenario"].agg(lambda s: ", ".join(sorted(set(s))))})
    return t.reset_index()[["renderer", "status", "cases", "scenarios", "reason"]]


def build_report(run_dir) -> Report:
    """Read a run directory and build every table."""
    df = read_results(run_dir)
    manifest = read_manifest(run_dir)
    baseline = run_baseline(df, manifest)
    notes = []
    ratios = pd.DataFrame()
    if baseline is not None:
        ratios = ratio_table(df, baseline, run_renderers(df, manifest))
        finished = set(df.loc[df["status"] == CaseStatus.OK.value, "renderer"])
        if len(ratios):
            pass
        elif baseline not in finished:
            notes.append(f"no frame-time ratios: the baseline {baseline!r} finished no case")
        elif not finished - {baseline}:
            notes.append(f"no frame-time ratios: no renderer besides the baseline {baseline!r} "
                         "finished a case")
        else:
            notes.append(f"no frame-time ratios: the baseline {baseline!r} has no finished "
                         "case in common with another renderer")
    shared = ((manifest or {}).get("executor") or {}).get("shared_hosts") or {}
    if shared:
        notes.append(f"frame times from {', '.join(sorted(shared))} were measured by several "
                     "workers sharing one machine's cores at once; they are not comparable "
                     "with a quiet machine's")
    errors = error_table(df)
    note = no_error_metrics_note(df, manifest)
    if note is not None:
        errors = pd.DataFrame()  # a table of empty cells says nothing the note does not
        notes.insert(0, note)
    return Report(frame_time_table(df), errors, ratios, failure_table(df), manifest,
                  not_run_table(df), baseline, notes)


# -- output -------------------------------------------------------------------------------------
def _fmt(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float | np.floating):
        if math.isnan(value):
            return ""
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        a = abs(value)
        if a != 0 and (a < 1e-3 or a >= 1e5):
            return f"{value:.3e}"
        return f"{value:.4g}"
    return str(value).replace("|", "\\|")


def to_markdown(df: pd.DataFrame) -> str:
    """A GitHub Markdown table of a DataFrame (numbers to 4 significant digits)."""
    cols = [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in df.itertuples(index=False):
        lines.append("| " + " | ".join(_fmt(v) for v in row) + " |")
    return "\n".join(lines) + "\n"


TITLES = {
    "report_table3_frame_times": "Table 3: mean frame time over the views (seconds)",
    "report_errors": "Error against the reference (mean over views, sizes, magnifications; "
                     "PSNR: mean of the finite values, psnr_identical counts the cases "
                     "identical to their reference, whose PSNR is infinite)",
    "report_ratios": "Frame-time ratio baseline / other renderer (below 1: the baseline is "
                     "faster)",
    "report_failures": "Failed cases",
    "report_not_run": "Cases not run (skipped: not installed here; unsupported: beyond the "
                      "renderer's capabilities)",
}


def speed_error_plot(df: pd.DataFrame, path) -> Path | None:
    """Scatter of median frame time against RMSE (log axes), one colour per renderer.

    The RMSE axis is logarithmic too when every error is positive: errors across scenes span
    two decades or more.
    """
    ok = _ok(df)
    ok = ok[ok["rmse"].notna() & (ok["time_median_s"] > 0)]
    if not len(ok):
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 5), dpi=110)
    markers = "osD^v<>pP*Xh"
    scen = sorted(ok["scenario"].unique())
    for label, sub in ok.groupby("label"):
        color = None
        for i, s in enumerate(scen):
            pts = sub[sub["scenario"] == s]
            if not len(pts):
                continue
            h = ax.scatter(pts["time_median_s"], pts["rmse"], marker=markers[i % len(markers)],
                           color=color, alpha=0.75, s=28,
                           label=label if color is None else None)
            color = h.get_facecolor()[0]
    ax.set_xscale("log")
    ax.set_xlabel("median frame time (s, log scale)")
    if (ok["rmse"] > 0).all():
        ax.set_yscale("log")
        ax.set_ylabel("RMSE against the reference (linear RGB, log scale)")
    else:
        ax.set_ylabel("RMSE against the reference (linear RGB)")
    ax.grid(True, which="both", alpha=0.3)
    # legends beside the axes, so that they hide no points
    leg = ax.legend(title="renderer", fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.add_artist(leg)
    handles = [plt.Line2D([], [], marker=markers[i % len(markers)], linestyle="", color="gray",
                          label=s) for i, s in enumerate(scen)]
    ax.legend(handles=handles, title="scenario", fontsize=7, loc="lower left",
              bbox_to_anchor=(1.01, 0.0))
    ax.set_title("Speed vs error")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path


def write_report(run_dir, report: Report | None = None) -> list[Path]:
    """Write every table as CSV and Markdown, ``report.md`` with all of them, and the plot."""
    run_dir = Path(run_dir)
    report = report or build_report(run_dir)
    written = []
    parts = [f"# Report of {run_dir.name}\n"]
    m = report.manifest
    if m:
        mach = m.get("machine", {})
        parts.append(f"Sweep `{m.get('sweep_name')}` (hash `{str(m.get('sweep_hash'))[:12]}`), "
                     f"{'quick, ' if m.get('quick') else ''}commit "
                     f"`{str((m.get('git') or {}).get('commit'))[:10]}`, "
                     f"{mach.get('cpu_model')} ({mach.get('cpu_count')} CPUs), numba threads "
                     f"{(m.get('numba') or {}).get('num_threads')}.\n")
    for stem in TITLES:  # a table of an earlier report that is empty now must not linger
        if stem not in report.tables():
            for suffix in (".csv", ".md"):
                (run_dir / f"{stem}{suffix}").unlink(missing_ok=True)
    for stem, table in report.tables().items():
        csv = run_dir / f"{stem}.csv"
        table.to_csv(csv, index=False)
        md = run_dir / f"{stem}.md"
        md.write_text(f"## {report.title(stem)}\n\n" + to_markdown(table))
        written += [csv, md]
        parts.append(f"## {report.title(stem)}\n\n" + to_markdown(table))
    for note in report.notes:
        parts.append(f"Note: {note}.\n")
    plot = speed_error_plot(read_results(run_dir), run_dir / PLOT_FILE)
    if plot is None:
        (run_dir / PLOT_FILE).unlink(missing_ok=True)
    else:
        written.append(plot)
        parts.append(f"![speed vs error]({PLOT_FILE})\n")
    summary = run_dir / "report.md"
    summary.write_text("\n".join(parts))
    written.append(summary)
    return written


def print_report(report: Report, console=None, *, leave_out: tuple[str, ...] = ()) -> None:
    """Print the tables with rich, except those whose file stems ``leave_out`` names."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    if console is None:
        console = Console()
        if not console.is_terminal:  # a pipe or a log file: do not squeeze into 80 columns
            console = Console(width=160)
    for stem, table in report.tables().items():
        if stem in leave_out:
            continue
        # every text is escaped: error messages hold brackets rich would read as markup
        t = Table(title=escape(report.title(stem)), title_justify="left")
        for c in table.columns:
            numeric = pd.api.types.is_numeric_dtype(table[c])
            t.add_column(escape(str(c)), justify="right" if numeric else "left")
        for row in table.itertuples(index=False):
            t.add_row(*(escape(_fmt(v)) for v in row))
        console.print(t)
    for note in report.notes:
        console.print(escape(f"note: {note}"))
    if not report.tables():
        console.print("no finished cases to report")
