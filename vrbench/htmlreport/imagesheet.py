"""The image sheet (the paper's Figure 3): renderer x scenario thumbnails of one view.

Each cell shows the case's PNG preview (linked at full size), its signed luminance
difference against the reference preview on a diverging colour map with a colour bar, and
its FLIP error map. Both maps are computed from the 8-bit sRGB previews the runner writes
(``images/.../<case>.png`` beside each EXR, and the reference's under ``_reference-*``
folders), i.e. from what the viewer sees. Cases whose previews are missing (results copied
without their images) get a placeholder and the page says how many.

The previews the sheet shows are copied into the report's own ``images/`` folder, so the
report folder is complete without the run's ``images/`` (a published report keeps the one
view's previews, not every case's).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from vrbench.htmlreport.data import RunData
from vrbench.htmlreport.outputs import Outputs, pyplot


@dataclass
class SheetCell:
    """One renderer x scenario cell; paths are relative to the report folder (or None)."""

    scenario: str
    label: str
    image: str | None = None          # the case preview (copied into the report)
    reference: str | None = None      # the reference preview
    diff: str | None = None           # signed difference map (with colour bar)
    flip_map: str | None = None       # FLIP error map (with colour bar)
    note: str | None = None           # why something is missing
    max_abs_diff: float = float("nan")
    mean_flip: float = float("nan")


@dataclass
class ImageSheet:
    """The cells of the sheet and what the page should say about it."""

    view: str | None
    size: tuple[int, int] | None
    magnification: float | None
    scenarios: list[str] = field(default_factory=list)
    labels: list[str] = field(default_factory=list)
    cells: dict[tuple[str, str], SheetCell] = field(default_factory=dict)
    references: dict[str, str | None] = field(default_factory=dict)
    missing: int = 0
    total: int = 0

    def table(self) -> pd.DataFrame:
        """The sheet as a table (for CSV and Markdown)."""
        rows = [{"scenario": c.scenario, "renderer_label": c.label, "image": c.image,
                 "reference": c.reference, "diff_map": c.diff, "flip_map": c.flip_map,
                 "max_abs_luminance_diff": c.max_abs_diff, "mean_flip_of_previews": c.mean_flip,
                 "note": c.note} for c in self.cells.values()]
        return pd.DataFrame(rows)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._=-]+", "_", str(text)).strip("_")[:80] or "x"


def preview_path(run_dir: Path, image: str | None) -> Path | None:
    """The PNG preview beside a case's EXR (``image`` column), or None without one."""
    if not isinstance(image, str) or not image:
        return None
    return (run_dir / image).with_suffix(".png")


def reference_preview(run_dir: Path, image: str | None) -> Path | None:
    """The reference preview of the same scenario, view, magnification and size.

    The runner writes it under a ``_reference-*`` sibling of the case's image folder with the
    same file name; None when no such file exists.
    """
    png = preview_path(run_dir, image)
    if png is None:
        return None
    hits = sorted(png.parent.parent.glob(f"_reference-*/{png.name}"))
    return hits[0] if hits else None


def _copy_preview(out: Outputs, png: Path, stem: str) -> str:
    """Copy a preview into the report's ``images/``; its path relative to the report."""
    import shutil

    target = out.image_path(f"{stem}.png")
    if not target.is_file() or target.read_bytes() != png.read_bytes():
        shutil.copyfile(png, target)
    if target not in out.written:
        out.written.append(target)
    return f"images/{target.name}"


def _read_srgb(path: Path) -> np.ndarray:
    import matplotlib.image as mpimg

    a = np.asarray(mpimg.imread(path), dtype=np.float32)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    if a.dtype.kind in "ui" or a.max() > 1.0:
        a = a / 255.0
    return np.clip(a[..., :3], 0.0, 1.0)


def _linear_luminance(srgb: np.ndarray) -> np.ndarray:
    lin = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
    return lin @ np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)


def flip_map(test_srgb: np.ndarray, ref_srgb: np.ndarray) -> np.ndarray:
    """Per-pixel LDR-FLIP error of two sRGB images in [0, 1] (``(H, W)``)."""
    import contextlib
    import io

    import flip_evaluator

    from vrbench.metrics import FLIP_PIXELS_PER_DEGREE

    with contextlib.redirect_stdout(io.StringIO()):
        err, _, _ = flip_evaluator.evaluate(
            np.ascontiguousarray(ref_srgb, np.float32), np.ascontiguousarray(test_srgb, np.float32),
            "LDR", applyMagma=False, computeMeanError=True,
            parameters={"ppd": float(FLIP_PIXELS_PER_DEGREE)})
    err = np.asarray(err, dtype=np.float32)
    return err[..., 0] if err.ndim == 3 else err


def _map_figure(data: np.ndarray, cmap: str, vmin: float, vmax: float, label: str, path: Path):
    plt = pyplot()
    h, w = data.shape
    fig, ax = plt.subplots(figsize=(2.9, 2.9 * h / w * 0.9 + 0.2))
    im = ax.imshow(data, cmap=cmap, vmin=vmin, vmax=vmax, interpolation="nearest")
    ax.set_axis_off()
    cb = fig.colorbar(im, ax=ax, fraction=0.046, pad=0.03)
    cb.ax.tick_params(labelsize=7)
    cb.set_label(label, fontsize=7)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)


def choose_view(run: RunData, size, magnification) -> str | None:
    """The first view (run order) whose cases at this condition have the most images."""
    sub = run.at(size, magnification)
    if not len(sub):
        return None
    have = sub.assign(has=sub["image"].map(
        lambda p: bool(preview_path(run.run_dir, p) and preview_path(run.run_dir, p).is_file())))
    counts = have.groupby("view", sort=False)["has"].sum()
    return str(counts.idxmax()) if counts.max() > 0 else str(sub["view"].iloc[0])


def build_image_sheet(run: RunData, out: Outputs, size, magnification,
                      view: str | None = None) -> ImageSheet:
    """Compute the difference and FLIP maps of one view and describe every cell."""
    view = view or choose_view(run, size, magnification)
    sheet = ImageSheet(view, size, magnification)
    if view is None:
        return sheet
    sub = run.at(size, magnification)
    sub = sub[sub["view"] == view]
    sheet.scenarios = [s for s in run.scenarios if s in set(sub["scenario"])]
    sheet.labels = [lab for lab in run.labels if lab in set(sub["label"])]
    timing_only = run.timing_only is not None  # no references: images without maps
    pending = []
    for scen in sheet.scenarios:
        for lab in sheet.labels:
            rows = sub[(sub["scenario"] == scen) & (sub["label"] == lab)]
            if not len(rows):
                continue
            row = rows.iloc[0]
            cell = SheetCell(scen, lab)
            sheet.total += 1
            png = preview_path(run.run_dir, row["image"])
            ref = reference_preview(run.run_dir, row["image"])
            if png is None or not png.is_file():
                sheet.missing += 1
                cell.note = (f"preview {png.relative_to(run.run_dir).as_posix()} is not in "
                             "the run directory" if png is not None
                             else "the case recorded no image")
            else:
                cell.image = _copy_preview(out, png, f"{_slug(scen)}__{_slug(lab)}__{_slug(view)}")
            if ref is not None:
                cell.reference = _copy_preview(out, ref,
                                               f"{_slug(scen)}__reference__{_slug(view)}")
                sheet.references.setdefault(scen, cell.reference)
            elif cell.note is None and not timing_only:
                cell.note = "no reference preview in the run directory (reference cache hit?)"
            sheet.cells[(scen, lab)] = cell
            if cell.image and ref is not None:
                pending.append((cell, png, ref))
        sheet.references.setdefault(scen, None)
    # one colour scale per scenario row, so the renderers of a row compare directly
    diffs = {}
    for cell, png, ref in pending:
        t, r = _read_srgb(png), _read_srgb(ref)
        if t.shape != r.shape:
            cell.note = f"preview {t.shape[:2]} and reference {r.shape[:2]} differ in size"
            continue
        diffs[id(cell)] = (cell, _linear_luminance(t) - _linear_luminance(r), t, r)
    scale = {}
    for cell, d, _, _ in diffs.values():
        scale[cell.scenario] = max(scale.get(cell.scenario, 0.0), float(np.abs(d).max()))
    for cell, d, t, r in diffs.values():
        stem = f"{_slug(cell.scenario)}__{_slug(cell.label)}__{_slug(view)}"
        vmax = scale[cell.scenario] or 1e-6
        cell.max_abs_diff = float(np.abs(d).max())
        _map_figure(d, "RdBu_r", -vmax, vmax, "test − ref. (lin. lum.)",
                    out.image_path(stem + "_diff.png"))
        cell.diff = f"images/{stem}_diff.png"
        try:
            fm = flip_map(t, r)
        except Exception as exc:  # flip-evaluator missing or rejecting the input
            cell.note = f"no FLIP map: {type(exc).__name__}: {exc}"
        else:
            cell.mean_flip = float(fm.mean())
            _map_figure(fm, "magma", 0.0, 1.0, "FLIP", out.image_path(stem + "_flip.png"))
            cell.flip_map = f"images/{stem}_flip.png"
        out.written += [out.image_path(stem + "_diff.png")]
        if cell.flip_map:
            out.written.append(out.image_path(stem + "_flip.png"))
    return sheet
