"""The HTML page of a report: ``RUN/report/index.html``, static, with relative links only."""

from __future__ import annotations

import html
import json
import math
from datetime import UTC, datetime

import numpy as np
import pandas as pd


def esc(value) -> str:
    """HTML-escaped text of a value."""
    return html.escape(str(value), quote=True)


def fmt(value) -> str:
    """A number to 4 significant digits (exponent form when tiny or huge); text as is."""
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return str(bool(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        if math.isnan(value):
            return ""
        a = abs(value)
        if a != 0 and (a < 1e-3 or a >= 1e5):
            return f"{value:.3e}"
        return f"{value:.4g}"
    if pd.isna(value) if not isinstance(value, list | dict | tuple) else False:
        return ""
    return str(value)


def table_html(df: pd.DataFrame, links: dict[str, str] | None = None,
               caption: str | None = None) -> str:
    """An HTML table of ``df`` with optional CSV/Markdown links under it."""
    if df is None or not len(df):
        return "<p class='note'>(empty)</p>"
    head = "".join(f"<th>{esc(c)}</th>" for c in df.columns)
    body = []
    for row in df.itertuples(index=False):
        cells = []
        for v in row:
            num = isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)
            cells.append(f"<td class='{'num' if num else 'txt'}'>{esc(fmt(v))}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    cap = f"<caption>{esc(caption)}</caption>" if caption else ""
    out = f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"
    if links:
        out += "<p class='links'>" + " · ".join(
            f"<a href='{esc(href)}'>{esc(name)}</a>" for name, href in links.items()) + "</p>"
    return out


def figure_html(files: dict[str, str] | None, alt: str, caption: str = "") -> str:
    """A chart (PNG shown, linked to its SVG) or nothing."""
    if not files:
        return ""
    return (f"<figure><a href='{esc(files['svg'])}'><img src='{esc(files['png'])}' "
            f"alt='{esc(alt)}'></a><figcaption>{esc(caption)} "
            f"<a href='{esc(files['png'])}'>PNG</a> · <a href='{esc(files['svg'])}'>SVG</a>"
            "</figcaption></figure>")


def manifest_html(manifest: dict) -> str:
    """The run manifest as a definition list (machine, threads, versions, commit, sweep, ref)."""
    if not manifest:
        return "<p class='note'>This run directory has no manifest.json.</p>"
    mach = manifest.get("machine") or {}
    nb = manifest.get("numba") or {}
    git = manifest.get("git") or {}
    ref = manifest.get("reference") or {}
    pk = manifest.get("packages") or {}
    items = [
        ("sweep", f"{manifest.get('sweep_name')} ({manifest.get('sweep_file')}), hash "
                  f"{str(manifest.get('sweep_hash'))[:16]}"
                  + (", quick" if manifest.get("quick") else "")),
        ("status", f"{manifest.get('status')}; started {manifest.get('started')}, finished "
                   f"{manifest.get('finished')}"),
        ("machine", f"{mach.get('hostname')}: {mach.get('cpu_model')}, {mach.get('cpu_count')} "
                    f"CPUs, {mach.get('platform')}, Python {mach.get('python')}"),
        ("threads", f"numba {nb.get('num_threads')} threads, layer {nb.get('threading_layer')}"),
        ("commit", f"{git.get('commit')}" + (" (uncommitted changes)" if git.get("dirty")
                                             else "")),
        ("reference", f"none: {ref['off']}" if ref.get("off") else
                      f"{ref.get('renderer')} {json.dumps(ref.get('params'), sort_keys=True)}"),
    ]
    extra = {k: v for k, v in ref.items() if k not in ("renderer", "params", "off")}
    if extra:
        items.append(("reference checks", json.dumps(extra, sort_keys=True, default=str)))
    if manifest.get("report"):
        items.append(("report settings", json.dumps(manifest["report"], sort_keys=True)))
    executor = manifest.get("executor") or {}
    if executor.get("kind") == "dask":  # where the rows were timed (vrbench.dask_executor)
        workers = "; ".join(f"{w.get('host')} pid {w.get('pid')} ({w.get('cpu')}, "
                            f"{w.get('threads')} threads)" for w in executor.get("workers") or [])
        items.append(("executor", f"dask, scheduler {executor.get('scheduler')}; workers: "
                                  f"{workers}"))
        if executor.get("shared_note"):
            items.append(("shared cores", executor["shared_note"]))
    items.append(("versions", ", ".join(f"{k} {v}" for k, v in pk.items() if v)))
    return "<dl>" + "".join(f"<dt>{esc(k)}</dt><dd>{esc(v)}</dd>" for k, v in items) + "</dl>"


CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:1.5em auto;
max-width:1300px;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
h3{font-size:1.05em;margin-top:1.4em}
table{border-collapse:collapse;margin:.6em 0;font-size:.85em}
th,td{border:1px solid #ddd;padding:.25em .5em}th{background:#f3f3f3}
td.num{text-align:right;font-variant-numeric:tabular-nums}caption{text-align:left;
font-weight:600;padding:.3em 0}
dl{display:grid;grid-template-columns:max-content auto;gap:.2em 1em;font-size:.9em}
dt{font-weight:600}dd{margin:0;word-break:break-word}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #eee}
figcaption{font-size:.85em;color:#555}
.note{background:#fff8e1;border-left:4px solid #f0b400;padding:.4em .8em}
.links{font-size:.8em;margin-top:0}
.sheet td{vertical-align:top;text-align:center;font-size:.8em}
.sheet img{width:180px;display:block;margin:2px auto;image-rendering:pixelated}
.sheet .maps img{width:190px;image-rendering:auto}
.missing{width:170px;height:120px;display:flex;align-items:center;justify-content:center;
background:#f4f4f4;color:#888;font-size:.8em;margin:2px auto;padding:4px;
word-break:break-all}
nav a{margin-right:.8em}
"""


def page(title: str, sections: list[tuple[str, str, str]]) -> str:
    """The whole document: ``sections`` are (anchor, heading, inner HTML)."""
    nav = "<nav>" + "".join(f"<a href='#{esc(a)}'>{esc(h)}</a>" for a, h, _ in sections) + "</nav>"
    body = "".join(f"<section id='{esc(a)}'><h2>{esc(h)}</h2>{inner}</section>"
                   for a, h, inner in sections)
    stamp = datetime.now(UTC).isoformat(timespec="seconds")
    return ("<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
            f"<title>{esc(title)}</title><style>{CSS}</style></head><body>"
            f"<h1>{esc(title)}</h1>{nav}{body}"
            f"<footer><p class='links'>Written by vrbench report at {esc(stamp)}.</p>"
            "</footer></body></html>\n")
