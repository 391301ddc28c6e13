"""Tables of shear-warp's findings from the runner's results (issue 12).

Reads the ``results.parquet`` of runs of ``scenarios/shearwarp_findings_angle.toml`` and
``scenarios/shearwarp_findings_magnification.toml`` and writes their error tables (RMSE and
FLIP against the sweep's reference, per renderer and parameters) as markdown on stdout and as
JSON (``--out``)::

    vrbench run scenarios/shearwarp_findings_angle.toml --out runs/sw_angle
    vrbench run scenarios/shearwarp_findings_magnification.toml --out runs/sw_mag
    python benchmarks/shearwarp_findings_tables.py --angle runs/sw_angle --magnification \\
        runs/sw_mag --out reports/shearwarp/findings_runner.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _label(row) -> str:
    params = row["params"] if isinstance(row["params"], str) else json.dumps(row["params"])
    extra = {k: v for k, v in json.loads(params or "{}").items()
             if (row["renderer"], k) in (("shearwarp", "upsample"), ("raycast", "step"))}
    return row["renderer"] + "".join(f" {k}={v}" for k, v in sorted(extra.items()))


def _load(run: Path):
    import pandas as pd

    df = pd.read_parquet(run / "results.parquet")
    bad = df[df["status"] != "ok"]
    if len(bad):
        print(f"{run}: {len(bad)} case(s) not ok: "
              f"{sorted(set(bad['status']))}", file=sys.stderr)
    df = df[df["status"] == "ok"].copy()
    df["label"] = df.apply(_label, axis=1)
    return df


def angle_table(run: Path) -> tuple[str, list[dict]]:
    df = _load(run)
    df["angle"] = df["view"].str.removeprefix("xy-").astype(float)
    labels = sorted(df["label"].unique())
    rows, lines = [], []
    head = "| angle (deg from +x) | principal axis | " + " | ".join(
        f"{lb} RMSE | {lb} FLIP" for lb in labels) + " |"
    lines += [head, "|" + "---|" * (2 + 2 * len(labels))]
    for angle, g in sorted(df.groupby("angle"), key=lambda t: t[0]):
        sw = g[g["renderer"] == "shearwarp"]
        axis = "xyz"[int(sw["counter_shearwarp_principal_axis"].iloc[0])] if len(sw) else "-"
        rec = {"angle_deg": angle, "principal_axis": axis}
        cells = []
        for lb in labels:
            r = g[g["label"] == lb]
            rm, fl = (float(r["rmse"].iloc[0]), float(r["flip"].iloc[0])) if len(r) else (
                None, None)
            rec[lb] = {"rmse": rm, "flip": fl}
            cells += [f"{rm:.4f}" if rm is not None else "-", f"{fl:.4f}" if fl is not None
                      else "-"]
        rows.append(rec)
        lines.append(f"| {angle:g} | {axis} | " + " | ".join(cells) + " |")
    return "\n".join(lines), rows


def magnification_table(run: Path) -> tuple[str, list[dict]]:
    df = _load(run)
    labels = sorted(df["label"].unique())
    rows, lines = [], []
    for view, gv in df.groupby("view"):
        lines += [f"\nview `{view}`, RMSE / FLIP:\n",
                  "| magnification | " + " | ".join(labels) + " |",
                  "|" + "---|" * (1 + len(labels))]
        for mag, g in sorted(gv.groupby("magnification"), key=lambda t: t[0]):
            rec = {"view": view, "magnification": float(mag)}
            cells = []
            for lb in labels:
                r = g[g["label"] == lb]
                if len(r):
                    rec[lb] = {"rmse": float(r["rmse"].iloc[0]), "flip": float(r["flip"].iloc[0])}
                    cells.append(f"{rec[lb]['rmse']:.4f} / {rec[lb]['flip']:.4f}")
                else:
                    cells.append("-")
            rows.append(rec)
            lines.append(f"| {mag:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines), rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--angle", type=Path, help="run directory of the angle sweep")
    p.add_argument("--magnification", type=Path, help="run directory of the magnification sweep")
    p.add_argument("--out", type=Path, help="JSON output")
    args = p.parse_args(argv)
    out = {}
    if args.angle:
        text, out["angle"] = angle_table(args.angle)
        out["angle_run"] = str(args.angle)
        print("Error against view angle:\n\n" + text + "\n")
    if args.magnification:
        text, out["magnification"] = magnification_table(args.magnification)
        out["magnification_run"] = str(args.magnification)
        print("Error against magnification:\n" + text + "\n")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
