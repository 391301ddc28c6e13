"""Assemble ``RUN/report/``: tables, charts, image sheet, view-sphere maps, counters, page."""

from __future__ import annotations

from pathlib import Path

from vrbench.htmlreport import costmodel, figures, imagesheet, tables, tradeoff, viewsphere
from vrbench.htmlreport.data import RunData, load_run
from vrbench.htmlreport.outputs import Outputs
from vrbench.htmlreport.page import esc, figure_html, manifest_html, page, table_html
from vrbench.htmlreport.stability import stability_section

REPORT_DIR = "report"
INDEX = "index.html"

METRIC_TITLES = {"flip": "FLIP (lower is better)", "ssim": "SSIM (higher is better)",
                 "rmse": "RMSE, linear RGB (lower is better)"}


def _note(text: str) -> str:
    return f"<p class='note'>{esc(text)}</p>"


def _tidy_and_pivots(run: RunData, out: Outputs, tidy, stem: str, title: str) -> str:
    links = out.table(tidy, stem, title)
    p = tables.pivot(tidy, run.labels)
    return (table_html(p, caption=f"{title} (mean ± std over views)")
            + f"<p class='links'><a href='{links['csv']}'>CSV</a> · "
            f"<a href='{links['md']}'>Markdown</a> (one row per scenario, renderer, size, "
            "magnification: mean, std, min, max, views)</p>")


def header_section(run: RunData, out: Outputs) -> str:
    """Manifest and case counts by status."""
    counts = tables.status_counts(run)
    links = out.table(counts, "case_status", "Cases by status")
    parts = [manifest_html(run.manifest),
             f"<p>Baseline renderer: <b>{esc(run.baseline)}</b> "
             "(the manifest's report baseline, else the run's first renderer).</p>",
             table_html(counts, {"CSV": links["csv"], "Markdown": links["md"]},
                        caption="Cases by status")]
    fails = tables.failure_examples(run)
    if len(fails):
        fl = out.table(fails, "case_failures", "Cases that did not finish")
        parts.append(table_html(fails, {"CSV": fl["csv"], "Markdown": fl["md"]},
                                caption="Cases that did not finish (first message)"))
    if run.timing_only:
        reason = run.timing_only
        parts.append(_note(f"{reason[:1].upper()}{reason[1:]}. This page shows frame times "
                           "only."))
    elif not run.has_error_metrics():
        parts.append(_note("This run has no error metrics (no case has a reference image; "
                           "see reference_error in the results): the report shows frame "
                           "times only."))
    return "".join(parts)


def tables_section(run: RunData, out: Outputs) -> str:
    """Table 3 and the error, prepare and compile tables."""
    parts = ["<h3>Table 3: frame time (seconds)</h3>",
             _tidy_and_pivots(run, out, tables.frame_time_table(run), "table3_frame_time",
                              "Table 3: median frame time (s), mean over views")]
    if run.timing_only:
        parts.append(_note("No error tables (FLIP, SSIM, RMSE): timing-only run."))
    for metric, tidy in tables.error_tables(run).items():
        parts.append(f"<h3>{esc(METRIC_TITLES[metric])}</h3>")
        parts.append(_tidy_and_pivots(run, out, tidy, f"error_{metric}",
                                      f"{metric.upper()} against the reference, mean over views"))
    setup = tables.setup_cost_table(run)
    links = out.table(setup, "setup_prepare_compile", "prepare_s and compile_s (seconds)")
    parts.append("<h3>Setup cost: prepare_s and compile_s (seconds)</h3>")
    parts.append(table_html(setup, {"CSV": links["csv"], "Markdown": links["md"]}))
    return "".join(parts)


def figures_section(run: RunData, out: Outputs) -> str:
    """Figures 1 and 2, or why they are absent."""
    head = run.headline()
    parts = []
    if len(run.magnifications) < 2:
        parts.append(_note("Figure 1 needs more than one magnification; this run has "
                           f"{run.magnifications or 'none'}."))
    else:
        size = head[0]
        fig = figures.magnification_figure(run, size)
        parts.append(figure_html(out.figure(fig, "figure1_time_vs_magnification"),
                                 "Figure 1", "Figure 1: frame time against magnification.")
                     if fig else _note(f"Figure 1: no scenario has two magnifications at "
                                       f"{size[0]}x{size[1]}."))
    if len(run.sizes) < 2:
        parts.append(_note("Figure 2 needs more than one image size; this run has "
                           f"{[f'{w}x{h}' for w, h in run.sizes] or 'none'}."))
    else:
        mag = head[1]
        fig = figures.size_figure(run, mag)
        if fig:
            parts.append(figure_html(out.figure(fig, "figure2_time_vs_size"), "Figure 2",
                                     "Figure 2: frame time against image size, log-log."))
            slopes = figures.size_slopes(run, mag)
            links = out.table(slopes, "figure2_slopes", "Fitted log-log slope of frame time "
                              "against pixel count")
            parts.append(table_html(slopes, {"CSV": links["csv"], "Markdown": links["md"]},
                                    caption="Fitted slope d log(time) / d log(pixels) "
                                            "(1: cost proportional to pixels)"))
        else:
            parts.append(_note(f"Figure 2: no scenario has two sizes at magnification {mag:g}."))
    return "".join(parts)


def tradeoff_section(run: RunData, out: Outputs) -> str:
    """Speed against accuracy per scenario, the Pareto table, the summary chart."""
    if not run.has_error_metrics():
        return _note(("Timing-only run" if run.timing_only else "No error metrics in this run")
                     + ": speed against accuracy needs references.")
    size, mag = run.headline()
    pts = tradeoff.points(run, size, mag)
    links = out.table(pts, "speed_accuracy_points", "Speed and accuracy per scenario and "
                      f"renderer ({size[0]}x{size[1]}, magnification {mag:g})")
    parts = [f"<p>At {size[0]}x{size[1]}, magnification {mag:g}: one point per renderer and "
             "parameter setting, mean over views, bars = range over views; ringed points are "
             "on the Pareto front (nothing else is both faster and more accurate). "
             f"<a href='{links['csv']}'>points CSV</a> · <a href='{links['md']}'>Markdown</a>"
             "</p>"]
    for metric, axis in tradeoff.ERROR_AXES:
        fig = tradeoff.tradeoff_figure(run, pts, metric, axis,
                                       f"Frame time against {axis.split(' (')[0]}")
        if fig:
            parts.append(figure_html(out.figure(fig, f"speed_vs_{metric}"),
                                     f"speed vs {metric}", f"Frame time against {axis}."))
    front = tradeoff.pareto_table(pts, run)
    fl = out.table(front, "pareto_front", "Pareto-front members per scenario")
    parts.append(table_html(front, {"CSV": fl["csv"], "Markdown": fl["md"]},
                            caption="Pareto-front members (fastest first)"))
    summary = tradeoff.summary_table(run, pts)
    sl = out.table(summary, "speed_accuracy_summary", "Across scenarios")
    fig = tradeoff.summary_figure(run, summary)
    if fig:
        parts.append(figure_html(out.figure(fig, "speed_accuracy_summary"), "summary",
                                 "Across scenarios: frame time relative to the baseline "
                                 "against FLIP."))
    parts.append(table_html(summary, {"CSV": sl["csv"], "Markdown": sl["md"]},
                            caption=f"Across scenarios (frame time relative to {run.baseline})"))
    return "".join(parts)


def sheet_section(run: RunData, out: Outputs) -> str:
    """The image sheet of one view."""
    head = run.headline()
    sheet = imagesheet.build_image_sheet(run, out, *head)
    if sheet.view is None:
        return _note("No finished case to show.")
    links = out.table(sheet.table(), "image_sheet", "Image sheet cells")
    if run.timing_only:
        what = ("Per cell: the image (click for full size). No reference column and no "
                "difference or FLIP maps: timing-only run. ")
    else:
        what = ("Per cell: the image (click for full size), test − reference in linear "
                "luminance (blue: darker than the reference, red: brighter; one scale per "
                "row), and the FLIP error map (0–1). Maps are computed from the 8-bit "
                "previews. ")
    parts = [f"<p>View <b>{esc(sheet.view)}</b> at {head[0][0]}x{head[0][1]}, magnification "
             f"{head[1]:g}. {what}<a href='{links['csv']}'>cells CSV</a></p>"]
    if sheet.missing:
        parts.append(_note(f"{sheet.missing} of {sheet.total} case images are not in the run "
                           "directory (the results were copied without their images?); their "
                           "cells are placeholders."))
    with_ref = not run.timing_only
    head_row = ("<th>scenario</th>" + ("<th>reference</th>" if with_ref else "")
                + "".join(f"<th>{esc(lab)}</th>" for lab in sheet.labels))
    rows = []
    for scen in sheet.scenarios:
        ref = sheet.references.get(scen)
        ref_html = _img(ref, "reference " + scen, "no reference preview in the run directory")
        cells = [f"<td>{esc(scen)}</td>"] + ([f"<td>{ref_html}</td>"] if with_ref else [])
        for lab in sheet.labels:
            c = sheet.cells.get((scen, lab))
            if c is None:
                cells.append("<td></td>")
                continue
            inner = _img(c.image, f"{lab} {scen}", c.note)
            maps = ""
            if c.diff:
                maps += f"<a href='{esc(c.diff)}'><img src='{esc(c.diff)}' alt='difference'></a>"
            if c.flip_map:
                maps += (f"<a href='{esc(c.flip_map)}'><img src='{esc(c.flip_map)}' "
                         "alt='FLIP map'></a>")
            if c.note and c.image:
                maps += f"<div>{esc(c.note)}</div>"
            cells.append(f"<td>{inner}<div class='maps'>{maps}</div></td>")
        rows.append("<tr>" + "".join(cells) + "</tr>")
    parts.append(f"<table class='sheet'><thead><tr>{head_row}</tr></thead>"
                 f"<tbody>{''.join(rows)}</tbody></table>")
    return "".join(parts)


def _img(path: str | None, alt: str, note: str | None = None) -> str:
    if path:
        return f"<a href='{esc(path)}'><img src='{esc(path)}' alt='{esc(alt)}'></a>"
    return f"<div class='missing'>{esc(note or 'no image')}</div>"


def viewsphere_section(run: RunData, out: Outputs) -> str:
    """View-sphere maps per renderer label."""
    size, mag = run.headline()
    values = viewsphere.view_values(run, size, mag)
    if not len(values):
        return _note("No view directions recorded.")
    links = out.table(values, "view_sphere", "Frame time and FLIP per view")
    fig = viewsphere.view_sphere_figure(run, values, size, mag)
    parts = [figure_html(out.figure(fig, "view_sphere"), "view sphere",
                         "Frame time (relative to the mean over views) and FLIP per view "
                         "direction.")]
    if values["view"].nunique() < 3:
        parts.append(_note(f"Only {values['view'].nunique()} view(s) in this run: the maps "
                           "show little."))
    parts.append(f"<p class='links'><a href='{links['csv']}'>per-view CSV</a> · "
                 f"<a href='{links['md']}'>Markdown</a></p>")
    return "".join(parts)


def counters_section(run: RunData, out: Outputs) -> str:
    """Counters against frame time with the fitted cost per unit."""
    if not run.counters:
        return _note("No renderer in this run reported work counters.")
    costs = costmodel.cost_table(run)
    if not len(costs):
        return _note("No counter varies over three or more finished cases of a renderer: "
                     "nothing to fit.")
    links = out.table(costs, "counter_costs", "Fitted cost per unit of work")
    best = costmodel.best_counters(costs)
    bl = out.table(best, "counter_best", "Counter that explains each renderer's frame time best")
    fig = costmodel.counters_figure(run, costs)
    return (figure_html(out.figure(fig, "counters_vs_time"), "counters",
                        "Frame time against each work counter, with the fitted line per "
                        "renderer.")
            + table_html(best, {"CSV": bl["csv"], "Markdown": bl["md"]},
                         caption="Best single-counter cost model per renderer (highest r²; below "
                                 "about 0.5 no single counter explains the frame time)")
            + table_html(costs, {"CSV": links["csv"], "Markdown": links["md"]},
                         caption="Every fit: time = overhead_s + cost_ns_per_unit × 1e-9 × "
                                 "count"))


SECTIONS = (
    ("run", "Run", header_section),
    ("tables", "Tables", tables_section),
    ("figures", "Figures 1 and 2", figures_section),
    ("tradeoff", "Speed against accuracy", tradeoff_section),
    ("sheet", "Image sheet", sheet_section),
    ("views", "View-sphere maps", viewsphere_section),
    ("counters", "Counters and cost model", counters_section),
    ("stability", "Where methods fail", stability_section),
)


def write_html_report(run_dir) -> list[Path]:
    """Write ``RUN/report/index.html`` and its tables, charts and maps; the files written.

    The page is static: every link is relative, so the folder opens from disk or from any
    web server. The first path returned is the page.
    """
    run = load_run(run_dir)
    out = Outputs(Path(run_dir) / REPORT_DIR)
    sections = []
    for anchor, title, build in SECTIONS:
        if anchor != "run" and not len(run.ok):
            continue
        sections.append((anchor, title, build(run, out)))
    if not len(run.ok):
        sections.append(("empty", "No results", _note("No case finished: nothing to plot.")))
    name = run.manifest.get("sweep_name") or Path(run_dir).resolve().name
    index = out.root / INDEX
    index.write_text(page(f"vrbench report: {name}", sections))
    return [index] + out.written
