"""Stability of renderers where methods fail: sweep axes, the temporal metric, failure maps.

The stability sweeps (``scenarios/stability/``) vary one thing at a time: the view angle, the
magnification, the sampling distance, the arithmetic precision, or the frame of an animation.
This module turns a run of any of them into numbers, without naming renderers: a renderer's
sampling distance comes from its declared :attr:`vrbench.capabilities.Capabilities.sampling`,
its algorithm family from its traits.

Axes
    ``off_axis_deg``: the angle between the view direction and its nearest volume axis,
    ``arccos(max |d_i|)`` in degrees: 0 axis-on, 45 edge-on, 54.74 corner-on (the body
    diagonal); it rises monotonically along the view-angle sweep's path. ``spacing``: the
    sampling distance in voxels of a renderer that declares a sampling parameter
    (:func:`sample_spacing`).
Temporal metric (:func:`temporal_metrics`)
    For the frames of an animation (views named ``frame-000``, ``frame-001``, ... as
    ``python -m vrbench.views --path ... --frames N --prefix frame`` writes them), per pair
    of consecutive frames ``i, i+1`` of one renderer setting, with both images and both
    references composited over the scene's background (linear RGB): ``temporal_rmse`` is the
    RMS over pixels and channels of ``(T[i+1] - T[i]) - (R[i+1] - R[i])``, the error of the
    frame-to-frame change against the reference's; ``luminance_jump`` is the mean over pixels of
    ``|Y(T[i+1]) - Y(T[i])|`` (Rec. 709 luminance), and ``reference_luminance_jump`` the same
    of the references. Per sequence it reports the mean and the largest ``temporal_rmse``
    and the largest luminance jump, with the frame pair where each occurs. Images are read one
    pair at a time (two test and two reference images in memory).
Failure maps (:func:`failure_cases`, :func:`failure_regions`)
    A *method* is a renderer with its parameters except the sampling one (so the sampling
    distance is an axis, not a label). Two tolerances (:data:`TOLERANCES`), both with an
    absolute floor (:data:`FAILURE_FLOOR`: a case whose RMSE is at or below it never fails):

    ``best-method`` (the default)
        A case fails where its RMSE exceeds :data:`FAILURE_FACTOR` times the smallest RMSE
        among the run's methods at the same condition: scenario, view, magnification, image
        size and sampling distance (a case without a sampling distance is compared with every
        method at its view and magnification, and is in every sampling distance's pool). Error
        every method shares (a reference the grid cannot reach) cancels; a method fails where
        it is worse than the best of the methods that ran.
    ``own-benign``
        A case fails where its RMSE exceeds the factor times its method's own RMSE at its most
        benign condition in the same scenario: the smallest off-axis angle, magnification and
        sampling distance it ran.

    A method's region is where it fails, per axis, with the paper's claim for its algorithm
    family (:data:`PAPER_CLAIMS`) next to it.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

#: View names of animation frames: ``frame-000``, ``frame-001``, ...
ANIMATION_VIEW = re.compile(r"^frame-(\d+)$")
#: A case fails where its RMSE exceeds this many times its baseline RMSE (the tolerance's).
FAILURE_FACTOR = 1.5
#: An RMSE (linear RGB in [0, 1]) at or below this never fails, whatever its ratio: about 1.3
#: levels of an 8-bit channel, so that tiny errors of a nearly exact case are not failures.
FAILURE_FLOOR = 0.005
#: The failure tolerances: the baseline a case's RMSE is divided by (module docstring).
TOLERANCES = ("best-method", "own-benign")
#: The tolerance the report and the command line use unless told otherwise.
DEFAULT_TOLERANCE = "best-method"
#: The error metric of the failure maps.
FAILURE_METRIC = "rmse"
#: Rec. 709 luminance weights of linear RGB.
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])

#: The paper's claim (Meissner et al. 2000, and docs/ALGORITHMS.md) about where each algorithm
#: family fails, keyed by ``RendererTraits.algorithm``.
PAPER_CLAIMS: dict[str, str] = {
    "raycasting": "Quality independent of view and magnification; the step size sets the "
                  "quality (below Nyquist for steps over about one voxel).",
    "shear-warp": "Sample distance along the ray fixed by the view: 1.0 axis-on, 1.41 edge-on "
                  "(45 deg), 1.73 corner-on, and not refinable: Nyquist violated off-axis, "
                  "staircasing at 45 deg; the base plane at volume resolution is magnified by "
                  "the warp: excessive blur, for Marschner-Lobb beyond magnification 6. "
                  "8-12 bit precision in VolPack.",
    "splatting": "Smoother than raycasting and better under large magnification; traditional "
                 "object-aligned sheets pop when the principal axis changes, image-aligned "
                 "sheets (Mueller et al. 1999) do not.",
    "3D texture slicing": "Limited by the framebuffer's 8-12 bits per channel (36 bits or more "
                          "desirable): banding and lost low-opacity contributions, worse with "
                          "more slices; 2D (object-aligned) stacks pop where the axis switches.",
}


# -- axes ---------------------------------------------------------------------------------------
def off_axis_deg(direction: Sequence[float]) -> float:
    """Degrees between a view direction and its nearest volume axis (0 to 54.74)."""
    d = np.abs(np.asarray(direction, dtype=np.float64))
    n = float(np.linalg.norm(d))
    if d.shape != (3,) or not math.isfinite(n) or n == 0:
        raise ValueError(f"a view direction must be a finite non-zero 3-vector, got {direction}")
    return math.degrees(math.acos(min(1.0, float(d.max()) / n)))


def sampling_of(renderer_cls):
    """The renderer class's declared sampling parameter, or None."""
    caps = getattr(renderer_cls, "capabilities", None)
    return getattr(caps, "sampling", None)


def sample_spacing(renderer_cls, params: dict[str, Any]) -> float | None:
    """The sampling distance in voxels of a renderer at ``params`` (its declared sampling
    parameter's value, or that parameter's default), or None when it declares none."""
    sampling = sampling_of(renderer_cls)
    if sampling is None:
        return None
    value = params.get(sampling.name)
    if value is None:
        field = renderer_cls.Params.model_fields.get(sampling.name)
        value = None if field is None else field.default
    try:
        return sampling.spacing(float(value))
    except (TypeError, ValueError, ZeroDivisionError):
        return None


def sampling_renderer_tables(spacings: Sequence[float], registry=None,
                             names: Iterable[str] | None = None) -> str:
    """``[[renderers]]`` TOML tables that vary each renderer's own sampling parameter over
    ``spacings`` voxels (the renderers that declare one; references left out).

    A spacing an integer parameter cannot express (``1 / spacing`` not a whole number for a
    ``per-voxel`` one) is left out for that renderer, and said so in a comment.
    """
    if registry is None:
        from vrbench.plugins import default_renderer_registry

        registry = default_renderer_registry()
    out = [f"# generated by: python -m vrbench.stability sampling-tables --spacings "
           f"{' '.join(f'{s:g}' for s in spacings)}"]
    for name in (names if names is not None else registry.names()):
        try:
            cls = registry.get(name)
        except Exception:  # broken plugins are listed by `vrbench plugins`
            continue
        sampling = sampling_of(cls)
        if sampling is None or getattr(cls.traits, "reference", False):
            continue
        values = [(s, sampling.value(s)) for s in spacings]
        kept = [v for _, v in values if v is not None]
        dropped = [s for s, v in values if v is None]
        if not kept:
            continue
        text = ", ".join(str(int(v)) if sampling.integer else f"{v:.6g}" for v in kept)
        out.append(f"\n# {name}: {sampling.name} ({sampling.unit})"
                   + (f"; cannot express spacings {dropped}" if dropped else ""))
        out.append(f'[[renderers]]\nname = "{name}"\nparams = {{ {sampling.name} = [{text}] }}')
    return "\n".join(out) + "\n"


# -- the temporal metric ------------------------------------------------------------------------
def animation_index(view: str) -> int | None:
    """The frame number of an animation view name (``frame-012`` -> 12), else None."""
    m = ANIMATION_VIEW.match(str(view))
    return int(m.group(1)) if m else None


class _Images:
    """Reads a run's case images and their references, one at a time."""

    def __init__(self, run_dir: Path, manifest: dict[str, Any], cache_dir=None):
        from vrbench.reference_cache import ReferenceCache

        self.run_dir = Path(run_dir)
        roots = [cache_dir] if cache_dir is not None else []
        ref = manifest.get("reference") if isinstance(manifest, dict) else None
        root = ((ref or {}).get("cache") or {}).get("root") if isinstance(ref, dict) else None
        if cache_dir is None and root:
            roots.append(root)
        if cache_dir is None:
            roots.append(None)  # the default reference cache
        self.caches = [ReferenceCache(r, report=False) for r in roots]
        self.backgrounds: dict[str, tuple[float, float, float]] = {}

    def background(self, row) -> tuple[float, float, float]:
        from vrbench.scenario import load_scenario

        key = str(row["scenario_file"])
        if key not in self.backgrounds:
            self.backgrounds[key] = tuple(load_scenario(key).background)
        return self.backgrounds[key]

    def test(self, row) -> np.ndarray:
        from vrbench.imageio import read_exr

        return read_exr(self.run_dir / str(row["image"]))[0]

    def reference(self, row) -> np.ndarray:
        from types import SimpleNamespace

        from vrbench.case_images import reference_image_stem
        from vrbench.imageio import read_exr

        shape = (int(row["height"]), int(row["width"]), 4)
        key = row.get("reference_key")
        if isinstance(key, str) and key:
            for cache in self.caches:
                hit = cache.get(key, shape=shape)
                if hit is not None:
                    return hit[0]
        case = SimpleNamespace(view=row["view"], magnification=float(row["magnification"]),
                               width=int(row["width"]), height=int(row["height"]))
        stem = reference_image_stem(row["scenario"], row["reference_renderer"],
                                    json.loads(row["reference_params"] or "{}"), case)
        path = self.run_dir / stem.with_suffix(".exr")
        if path.is_file():
            return read_exr(path)[0]
        raise FileNotFoundError(f"reference {str(key)[:12]} of {row['view']} is neither in the "
                                f"reference cache nor in the run directory ({path}); run the "
                                "sweep again (with --resume) to render it")


def _composite(rgba: np.ndarray, background) -> np.ndarray:
    from vrbench.metrics import composite_over

    return composite_over(rgba, background).astype(np.float64)


def temporal_metrics(run_dir, df: pd.DataFrame | None = None, *, cache_dir=None
                     ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The temporal metric of every animation in a run directory: ``(summary, pairs)``.

    ``pairs`` has one row per consecutive frame pair of one (scenario, renderer, params,
    magnification, size): ``frame`` (the first frame's number), ``temporal_rmse``,
    ``luminance_jump``, ``reference_luminance_jump`` (see the module docstring). ``summary``
    has one row per sequence: ``frames``, ``temporal_rmse_mean``, ``temporal_rmse_max`` and
    the frame where it occurs (``temporal_rmse_max_frame``), ``max_luminance_jump`` (and
    ``_frame``), ``reference_max_luminance_jump``, and ``missing`` with why frames were left
    out (a frame that did not finish, or whose image or reference cannot be read, breaks the
    sequence: no pair spans it). Sequences need three or more frames.

    Only ``ok`` rows with an image count; references come from the reference cache (the one
    the manifest names, else the default) or the run's reference previews.
    """
    from vrbench.results import read_manifest, read_results

    run_dir = Path(run_dir)
    if df is None:
        df = read_results(run_dir)
    manifest = read_manifest(run_dir)
    cols = ["scenario", "renderer", "params", "magnification", "width", "height"]
    empty = (pd.DataFrame(columns=cols + ["frames", "temporal_rmse_mean", "temporal_rmse_max",
                                          "temporal_rmse_max_frame", "max_luminance_jump",
                                          "max_luminance_jump_frame",
                                          "reference_max_luminance_jump", "missing"]),
             pd.DataFrame(columns=cols + ["frame", "temporal_rmse", "luminance_jump",
                                          "reference_luminance_jump"]))
    if not len(df):
        return empty
    frames = df["view"].map(animation_index)
    anim = df[frames.notna()].assign(frame=frames[frames.notna()].astype(int))
    if "status" in anim.columns:
        anim = anim[anim["status"] == "ok"]
    anim = anim[anim["image"].notna()]
    if not len(anim):
        return empty
    images = _Images(run_dir, manifest, cache_dir)
    summaries, pairs = [], []
    for key, seq in anim.groupby(cols, sort=False):
        seq = seq.sort_values("frame")
        if len(seq) < 3:
            continue
        ident = dict(zip(cols, key, strict=True))
        prev = None  # (frame, composited test, composited reference)
        missing: list[str] = []
        seq_pairs = []
        for _, row in seq.iterrows():
            try:
                bg = images.background(row)
                cur = (int(row["frame"]), _composite(images.test(row), bg),
                       _composite(images.reference(row), bg))
            except Exception as exc:  # the pair is absent with the reason
                missing.append(f"frame {int(row['frame'])}: {type(exc).__name__}: {exc}")
                prev = None
                continue
            if prev is not None and cur[0] == prev[0] + 1:
                d_test, d_ref = cur[1] - prev[1], cur[2] - prev[2]
                seq_pairs.append(dict(ident, frame=prev[0],
                                      temporal_rmse=float(np.sqrt(np.mean((d_test - d_ref)
                                                                          ** 2))),
                                      luminance_jump=float(np.mean(np.abs(d_test @ LUMINANCE))),
                                      reference_luminance_jump=float(
                                          np.mean(np.abs(d_ref @ LUMINANCE)))))
            elif prev is not None:
                missing.append(f"frames {prev[0] + 1}..{cur[0] - 1} not in the run")
            prev = cur
        pairs += seq_pairs
        if not seq_pairs:
            summaries.append(dict(ident, frames=len(seq), missing="; ".join(missing) or None))
            continue
        p = pd.DataFrame(seq_pairs)
        i_t, i_j = int(p["temporal_rmse"].idxmax()), int(p["luminance_jump"].idxmax())
        summaries.append(dict(
            ident, frames=len(seq), temporal_rmse_mean=float(p["temporal_rmse"].mean()),
            temporal_rmse_max=float(p["temporal_rmse"].max()),
            temporal_rmse_max_frame=int(p.loc[i_t, "frame"]),
            max_luminance_jump=float(p["luminance_jump"].max()),
            max_luminance_jump_frame=int(p.loc[i_j, "frame"]),
            reference_max_luminance_jump=float(p["reference_luminance_jump"].max()),
            missing="; ".join(missing) or None))
    if not summaries:
        return empty
    return (pd.DataFrame(summaries).reindex(columns=empty[0].columns),
            pd.DataFrame(pairs).reindex(columns=empty[1].columns))


# -- failure maps -------------------------------------------------------------------------------
#: Fewest distinct off-axis angles, and smallest span of them in degrees, for a run's views to
#: count as a view-angle axis (else each view is compared with itself at the benign condition).
ANGLE_AXIS_MIN_VIEWS = 6
ANGLE_AXIS_MIN_SPAN_DEG = 20.0


def _renderer_info(registry, name: str) -> tuple[Any, str]:
    try:
        cls = registry.get(name)
    except Exception:  # not installed where the report is built
        return None, "unknown"
    return cls, str(getattr(getattr(cls, "traits", None), "algorithm", "unknown"))


def stability_cases(df: pd.DataFrame, registry=None) -> pd.DataFrame:
    """The finished cases with the stability axes and their method.

    Adds ``off_axis_deg``, ``spacing`` (voxels, NaN for a renderer without a declared
    sampling parameter), ``family`` (the renderer's algorithm family, ``unknown`` when it is
    not installed here) and ``method``: the renderer plus the parameters, other than its
    sampling parameter, that vary among its points in the run.
    """
    if registry is None:
        from vrbench.plugins import default_renderer_registry

        registry = default_renderer_registry()
    ok = df
    if "status" in ok.columns:
        ok = ok[ok["status"] == "ok"]
    ok = ok[ok[FAILURE_METRIC].notna()].copy() if FAILURE_METRIC in ok.columns else ok.iloc[:0]
    if not len(ok):
        return ok.assign(off_axis_deg=[], spacing=[], family=[], method=[])
    # rows without a recorded direction (older or hand-made results) have no angle
    ok["off_axis_deg"] = [off_axis_deg(json.loads(d)) if isinstance(d, str) else math.nan
                          for d in ok["view_direction"]]
    spacing, family, method = [], [], {}
    for name, sub in ok.groupby("renderer", sort=False):
        cls, fam = _renderer_info(registry, name)
        sampling = sampling_of(cls) if cls is not None else None
        points = {p: json.loads(p) for p in sub["params"].unique()}
        stripped = {p: {k: v for k, v in d.items() if sampling is None or k != sampling.name}
                    for p, d in points.items()}
        keys = sorted({k for d in stripped.values() for k in d})
        varying = [k for k in keys if len({json.dumps(d.get(k)) for d in stripped.values()}) > 1]
        for p, d in stripped.items():
            method[(name, p)] = " ".join([name] + [f"{k}={d.get(k)}" for k in varying])
    for _, row in ok.iterrows():
        cls, fam = _renderer_info(registry, row["renderer"])
        s = sample_spacing(cls, json.loads(row["params"])) if cls is not None else None
        spacing.append(np.nan if s is None else s)
        family.append(fam)
    ok["spacing"] = spacing
    ok["family"] = family
    ok["method"] = [method[(r, p)] for r, p in zip(ok["renderer"], ok["params"], strict=True)]
    return ok


def has_angle_axis(cases: pd.DataFrame) -> bool:
    """Whether the run's views form a view-angle axis (:data:`ANGLE_AXIS_MIN_VIEWS` distinct
    off-axis angles spanning :data:`ANGLE_AXIS_MIN_SPAN_DEG` or more)."""
    if not len(cases):
        return False
    angles = cases.groupby("view")["off_axis_deg"].first().round(3).unique()
    return len(angles) >= ANGLE_AXIS_MIN_VIEWS and float(np.ptp(angles)) >= ANGLE_AXIS_MIN_SPAN_DEG


def tolerance_text(tolerance: str = DEFAULT_TOLERANCE, factor: float = FAILURE_FACTOR,
                   floor: float = FAILURE_FLOOR) -> str:
    """One sentence stating the failure tolerance, for reports."""
    _check_tolerance(tolerance, factor, floor)
    base = ("the smallest RMSE among the run's methods at the same scenario, view, "
            "magnification, image size and sampling distance (cases without a sampling "
            "distance: among all methods at that view and magnification)"
            if tolerance == "best-method" else
            "the method's own RMSE at its most benign condition in the same scenario "
            "(smallest magnification and sampling distance; with an angle axis the view "
            "nearest an axis, otherwise the same view)")
    return (f"a case fails where its RMSE exceeds {factor:g}x {base}, and its RMSE is above "
            f"the absolute floor {floor:g} (linear RGB)")


def _check_tolerance(tolerance: str, factor: float, floor: float) -> None:
    if tolerance not in TOLERANCES:
        raise ValueError(f"unknown failure tolerance {tolerance!r}; choose one of "
                         f"{', '.join(TOLERANCES)}")
    if not (math.isfinite(factor) and factor > 0):
        raise ValueError(f"the failure factor must be a positive number, got {factor!r}")
    if not (math.isfinite(floor) and floor >= 0):
        raise ValueError(f"the failure floor must be a number >= 0, got {floor!r}")


def _own_benign(out: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    angle_axis = has_angle_axis(out)
    benign = np.full(len(out), np.nan)
    group_cols = ["scenario", "method", "width", "height"]
    for _, sub in out.groupby(group_cols, sort=False):
        m0 = sub["magnification"].min()
        s0 = sub["spacing"].min()
        at = sub[np.isclose(sub["magnification"], m0)
                 & (sub["spacing"].isna() if math.isnan(s0) else np.isclose(sub["spacing"], s0))]
        if angle_axis:
            a0 = at["off_axis_deg"].min()
            base = at.loc[np.isclose(at["off_axis_deg"], a0), FAILURE_METRIC].median()
            values = np.full(len(sub), base)
        else:
            per_view = at.groupby("view")[FAILURE_METRIC].median()
            values = sub["view"].map(per_view).to_numpy(dtype=float)
        benign[out.index.get_indexer(sub.index)] = values
    return benign, out["method"].to_numpy(dtype=object)


def _best_method(out: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    best = np.full(len(out), np.nan)
    who = np.full(len(out), None, dtype=object)
    err = out[FAILURE_METRIC].to_numpy(dtype=float)
    methods = out["method"].to_numpy(dtype=object)
    spacing = out["spacing"].to_numpy(dtype=float)
    pos = {ix: i for i, ix in enumerate(out.index)}
    for _, sub in out.groupby(["scenario", "view", "magnification", "width", "height"],
                              sort=False):
        idx = np.array([pos[ix] for ix in sub.index])
        sp = spacing[idx]
        for i in idx:
            pool = idx if math.isnan(spacing[i]) else \
                idx[np.isnan(sp) | np.isclose(sp, spacing[i])]
            j = pool[np.nanargmin(err[pool])]
            best[i], who[i] = err[j], methods[j]
    return best, who


def failure_cases(cases: pd.DataFrame, factor: float = FAILURE_FACTOR, *,
                  tolerance: str = DEFAULT_TOLERANCE,
                  floor: float = FAILURE_FLOOR) -> pd.DataFrame:
    """Every case of :func:`stability_cases` with its baseline error, ``ratio`` and ``fails``.

    ``baseline_rmse`` is the RMSE the tolerance compares with (``best-method``: the smallest
    among the methods at the case's condition, ``baseline_method`` the method that has it;
    ``own-benign``: the method's own at its benign condition, see the module docstring).
    ``ratio`` is the case's RMSE over the baseline; ``fails`` is ``ratio > factor`` and RMSE
    above ``floor``. A case whose baseline did not finish, or is zero, gets NaN and fails
    nothing.
    """
    _check_tolerance(tolerance, factor, floor)
    out = cases.copy()
    if not len(out):
        return out.assign(baseline_rmse=[], baseline_method=[], ratio=[], fails=[])
    baseline, who = (_best_method if tolerance == "best-method" else _own_benign)(out)
    out["baseline_rmse"] = baseline
    out["baseline_method"] = who
    err = out[FAILURE_METRIC].to_numpy(dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = err / baseline
    ratio[~np.isfinite(ratio)] = np.nan
    out["ratio"] = ratio
    out["fails"] = (np.nan_to_num(ratio, nan=0.0) > factor) & (err > floor)
    out.attrs.update(tolerance=tolerance, factor=factor, floor=floor)
    return out


def _onset(sub: pd.DataFrame, axis: str) -> float | None:
    """The smallest value of ``axis`` at which at least half of the cases (the other views,
    the other axes at their benign values) fail, or None."""
    if sub[axis].nunique() < 2:
        return None
    share = sub.groupby(axis)["fails"].mean()
    failing = share.index[(share >= 0.5).to_numpy()]
    return float(min(failing)) if len(failing) else None


def failure_regions(failures: pd.DataFrame, factor: float | None = None) -> pd.DataFrame:
    """One row per (scenario, method): where it fails, per axis, and the paper's claim.

    ``failures`` is :func:`failure_cases`' result (its ``fails`` column decides; ``factor`` is
    accepted for older callers and ignored). ``fails_from_off_axis_deg``,
    ``fails_from_magnification``, ``fails_from_spacing``: the smallest value along that axis
    where at least half of the cases (over the views) fail with the other two axes at their
    smallest values (NaN: it never does, or the axis did not vary); ``failing`` and
    ``cases``: how many cases fail of how many; ``worst_ratio``, where it is and (best-method
    tolerance) against which method; ``paper_claim``: :data:`PAPER_CLAIMS` of the method's
    family.
    """
    rows = []
    if not len(failures):
        return pd.DataFrame(rows)
    angle_axis = has_angle_axis(failures)
    for (scen, method), sub in failures.groupby(["scenario", "method"], sort=False):
        m0, s0, a0 = sub["magnification"].min(), sub["spacing"].min(), sub["off_axis_deg"].min()
        at_m = np.isclose(sub["magnification"], m0)
        at_s = sub["spacing"].isna() if math.isnan(s0) else np.isclose(sub["spacing"], s0)
        at_a = np.isclose(sub["off_axis_deg"], a0) if angle_axis else np.ones(len(sub), bool)
        onsets = {}
        for axis, mask in (("off_axis_deg", at_m & at_s), ("magnification", at_a & at_s),
                           ("spacing", at_a & at_m)):
            onsets[axis] = None if (axis == "off_axis_deg" and not angle_axis) else \
                _onset(sub[mask], axis)
        worst = sub.loc[sub["ratio"].idxmax()] if sub["ratio"].notna().any() else None
        rows.append({
            "scenario": scen, "method": method, "family": sub["family"].iloc[0],
            "min_rmse": float(sub[FAILURE_METRIC].min()),
            "fails_from_off_axis_deg": onsets["off_axis_deg"],
            "fails_from_magnification": onsets["magnification"],
            "fails_from_spacing": onsets["spacing"],
            "failing": int(sub["fails"].sum()), "cases": len(sub),
            "worst_ratio": None if worst is None else float(worst["ratio"]),
            "worst_at": None if worst is None else
            (f"{worst['off_axis_deg']:.1f} deg, m={worst['magnification']:g}"
             + ("" if math.isnan(worst["spacing"]) else f", s={worst['spacing']:g}")),
            "worst_against": None if worst is None else worst["baseline_method"],
            "paper_claim": PAPER_CLAIMS.get(sub["family"].iloc[0], "(no claim for this family)"),
        })
    return pd.DataFrame(rows)


# -- command line -------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    """``python -m vrbench.stability``: sweep tables, and a run's temporal metric and regions."""
    p = argparse.ArgumentParser(prog="python -m vrbench.stability", description=__doc__
                                .split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("sampling-tables", help="print [[renderers]] tables varying each "
                       "installed renderer's declared sampling parameter")
    t.add_argument("--spacings", type=float, nargs="+", required=True,
                   help="sampling distances in voxels")
    r = sub.add_parser("temporal", help="print the temporal metric of a run's animations")
    r.add_argument("run_dir")
    f = sub.add_parser("regions", help="print where each method of a run fails")
    f.add_argument("run_dir")
    f.add_argument("--factor", type=float, default=FAILURE_FACTOR,
                   help=f"failure tolerance: RMSE over the baseline RMSE (default "
                   f"{FAILURE_FACTOR:g})")
    f.add_argument("--tolerance", choices=TOLERANCES, default=DEFAULT_TOLERANCE,
                   help="the baseline: the best method at the same condition, or the method's "
                   f"own most benign condition (default {DEFAULT_TOLERANCE})")
    f.add_argument("--floor", type=float, default=FAILURE_FLOOR,
                   help=f"an RMSE at or below this never fails (default {FAILURE_FLOOR:g})")
    f.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = p.parse_args(argv)
    if args.command == "sampling-tables":
        if any(not (math.isfinite(s) and s > 0) for s in args.spacings):
            p.error("--spacings must be positive numbers of voxels")
        sys.stdout.write(sampling_renderer_tables(args.spacings))
        return 0
    from vrbench.results import ResultsError, read_results

    try:
        df = read_results(args.run_dir)
    except ResultsError as exc:
        p.error(str(exc))
    pd.set_option("display.width", 200)
    pd.set_option("display.max_columns", 30)
    if args.command == "temporal":
        summary, _ = temporal_metrics(args.run_dir, df)
        print(summary.drop(columns=["params"]).to_string(index=False) if len(summary)
              else "no animation (views named frame-NNN) in this run")
        return 0
    try:
        failures = failure_cases(stability_cases(df), args.factor, tolerance=args.tolerance,
                                 floor=args.floor)
    except ValueError as exc:
        p.error(str(exc))
    regions = failure_regions(failures)
    if not len(regions):
        print("no finished case with an RMSE in this run")
        return 0
    print(f"Tolerance: {tolerance_text(args.tolerance, args.factor, args.floor)}.")
    if args.markdown:
        from vrbench.report import to_markdown

        print(to_markdown(regions.drop(columns=["paper_claim"])))
    else:
        print(regions.drop(columns=["paper_claim"]).to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
