"""The run a report is built from: results, manifest, case status, baseline and labels.

Tolerant of both results schemas: a ``status`` column (``ok``, ``failed``, ``skipped``,
``unsupported``) is used when present, else the status is derived from the ``error`` column
(missing: ``ok``, else ``failed``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from vrbench.report import renderer_labels, timing_only_reason
from vrbench.results import COUNTER_PREFIX, read_manifest, read_results

STATUS_ORDER = ("ok", "failed", "skipped", "unsupported")


def case_status(df: pd.DataFrame) -> pd.Series:
    """One status string per row: the ``status`` column, or derived from ``error``."""
    if "status" in df.columns:
        return df["status"].astype(object).where(df["status"].notna(), "unknown").astype(str)
    return pd.Series(np.where(df["error"].isna(), "ok", "failed"), index=df.index, dtype=object)


def report_baseline(manifest: dict[str, Any], renderers: list[str]) -> str | None:
    """The renderer others are compared with: the manifest's report baseline, else the first.

    The manifest may record it as ``report.baseline`` (from the sweep's ``[report]`` table) or
    ``report_baseline``; a baseline that did not run falls back to the run's first renderer.
    """
    candidates = []
    rep = manifest.get("report")
    if isinstance(rep, dict):
        candidates.append(rep.get("baseline"))
    candidates += [manifest.get("report_baseline"), manifest.get("baseline")]
    for c in candidates:
        if isinstance(c, str) and c in renderers:
            return c
    return renderers[0] if renderers else None


def view_direction(text) -> tuple[float, float, float] | None:
    """The unit view direction of a ``view_direction`` cell (JSON ``[x, y, z]``), or None."""
    try:
        v = np.asarray(json.loads(text), dtype=float)
    except (TypeError, ValueError):
        return None
    if v.shape != (3,) or not np.isfinite(v).all() or np.linalg.norm(v) == 0:
        return None
    v = v / np.linalg.norm(v)
    return float(v[0]), float(v[1]), float(v[2])


@dataclass
class RunData:
    """A run directory read for reporting.

    ``df`` holds every case with added columns ``status``, ``label`` (renderer plus varying
    parameters), ``size`` (``WxH``) and ``pixels``; ``ok`` the cases with status ``ok`` and a
    frame time. ``labels`` is the label order used everywhere: baseline first, then the
    run's order.
    """

    run_dir: Path
    df: pd.DataFrame
    manifest: dict[str, Any]
    baseline: str | None
    labels: list[str] = field(default_factory=list)

    @property
    def ok(self) -> pd.DataFrame:
        """Cases that finished with a frame time."""
        return self.df[(self.df["status"] == "ok") & self.df["time_median_s"].notna()]

    @property
    def counters(self) -> list[str]:
        """The ``counter_*`` columns of the run."""
        return [c for c in self.df.columns if c.startswith(COUNTER_PREFIX)]

    @property
    def scenarios(self) -> list[str]:
        """Scenarios in run order."""
        return list(dict.fromkeys(self.df["scenario"].astype(str)))

    @property
    def sizes(self) -> list[tuple[int, int]]:
        """Image sizes of the finished cases, smallest first."""
        ok = self.ok
        pairs = {(int(w), int(h)) for w, h in zip(ok["width"], ok["height"], strict=True)}
        return sorted(pairs, key=lambda p: (p[0] * p[1], p))

    @property
    def magnifications(self) -> list[float]:
        """Magnifications of the finished cases, ascending."""
        return sorted({float(m) for m in self.ok["magnification"]})

    def headline(self) -> tuple[tuple[int, int], float] | None:
        """The (size, magnification) the single-condition views use.

        The image size with most finished cases (the largest on a tie) and magnification 1
        when the run has it, else the smallest magnification.
        """
        ok = self.ok
        if not len(ok):
            return None
        counts = ok.groupby(["width", "height"]).size()
        best = max(counts.index, key=lambda k: (counts[k], int(k[0]) * int(k[1])))
        mags = self.magnifications
        mag = 1.0 if 1.0 in mags else mags[0]
        return (int(best[0]), int(best[1])), mag

    def at(self, size: tuple[int, int], magnification: float) -> pd.DataFrame:
        """Finished cases at one image size and magnification."""
        ok = self.ok
        return ok[(ok["width"] == size[0]) & (ok["height"] == size[1])
                  & np.isclose(ok["magnification"].astype(float), magnification)]

    @property
    def timing_only(self) -> str | None:
        """Why the run has no error metrics by design (a timing-only run), else None."""
        return timing_only_reason(self.df, self.manifest)

    def has_error_metrics(self) -> bool:
        """Whether any finished case has error metrics against a reference."""
        return any(m in self.ok.columns and self.ok[m].notna().any()
                   for m in ("flip", "ssim", "rmse"))


def load_run(run_dir) -> RunData:
    """Read a run directory (results and manifest) for reporting."""
    run_dir = Path(run_dir)
    df = read_results(run_dir).copy()
    manifest = read_manifest(run_dir)
    df["status"] = case_status(df)
    df["label"] = renderer_labels(df) if len(df) else pd.Series(dtype=object)
    df["size"] = df["width"].astype(str) + "x" + df["height"].astype(str)
    df["pixels"] = pd.to_numeric(df["width"] * df["height"], errors="coerce")
    renderers = list(dict.fromkeys(df["renderer"].astype(str)))
    baseline = report_baseline(manifest, renderers)
    order = list(dict.fromkeys(df["label"].astype(str)))
    if baseline is not None:
        order = ([lab for lab in order if df.loc[df["label"] == lab, "renderer"].iloc[0]
                  == baseline] + [lab for lab in order if df.loc[df["label"] == lab,
                                                                  "renderer"].iloc[0] != baseline])
    return RunData(run_dir, df, manifest, baseline, order)


def finite(value) -> bool:
    """Whether ``value`` is a finite number."""
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False
