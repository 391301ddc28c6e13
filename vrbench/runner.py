"""The sweep runner: expand a sweep into cases, render and time them, compare with references.

A *case* is one (renderer, parameter point, scenario, view, magnification, image size). Cases
sharing a (renderer, parameter point, scenario) form a *group*: the group loads the volume (once
per scenario for the whole run), instantiates the renderer, times ``prepare`` (``prepare_s``),
renders one untimed warm-up frame (``compile_s``: numba compiles land here, never in a frame
time), then renders each case ``repeats`` times. Each case is compared with a reference image
from :mod:`vrbench.reference_cache`, made by the sweep's reference renderer on a cache miss.

Results go to ``OUT/results.parquet`` after every group, so an interruption loses at most the
group in flight; :func:`run_sweep` with ``resume=True`` finishes such a run without redoing a
finished case. A case that raises is recorded with its error and the run goes on.
"""

from __future__ import annotations

import fnmatch
import json
import math
import re
import shutil
import statistics
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from vrbench.camera import Camera
from vrbench.config import data_dir as default_data_dir
from vrbench.reference_cache import (
    REFERENCE_CACHE_VERSION,
    ReferenceCache,
    reference_key,
    renderer_version,
    volume_identity,
)
from vrbench.results import (
    COUNTER_PREFIX,
    MANIFEST_FILE,
    RESULTS_FILE,
    RESULTS_SCHEMA_VERSION,
    ResultsError,
    canonical_json,
    case_key,
    empty_row,
    git_commit,
    machine_info,
    numba_info,
    package_versions,
    read_manifest,
    read_results,
    results_frame,
    write_manifest,
    write_results,
)

IMAGES_DIR = "images"


class RunError(RuntimeError):
    """A sweep that cannot be run as asked (unknown renderer, mismatched resume, ...)."""


# -- the plan -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    """One measurement: a camera and image size inside a :class:`Group`."""

    view: str
    direction: tuple[float, float, float]
    magnification: float
    width: int
    height: int


@dataclass
class Group:
    """The cases of one (renderer, parameter point, scenario)."""

    renderer: str
    params: dict[str, Any]          # validated, defaults filled in (JSON-friendly)
    params_json: str
    scenario_file: Path
    scenario: Any                   # vrbench.scenario.Scenario
    cases: list[Case]
    repeats: int

    def key(self, case: Case) -> tuple:
        """The results-table key of ``case``."""
        return (self.scenario.name, self.renderer, self.params_json, case.view,
                float(case.magnification), int(case.width), int(case.height))


@dataclass
class Plan:
    """A sweep expanded into groups, validated before any work starts."""

    sweep: Any
    sweep_file: Path
    sweep_hash: str
    groups: list[Group]
    reference_renderer: str
    reference_params: dict[str, Any]
    quick: bool

    @property
    def n_cases(self) -> int:
        """Number of cases in the plan."""
        return sum(len(g.cases) for g in self.groups)


@dataclass(frozen=True)
class Selection:
    """A subset of a sweep's views, magnifications and image sizes (``vrbench run`` options).

    ``views`` are view names or shell-style patterns (``random-*``); ``sizes`` are image widths
    as the sweep lists them. ``None`` keeps everything.
    """

    views: tuple[str, ...] | None = None
    magnifications: tuple[float, ...] | None = None
    sizes: tuple[int, ...] | None = None

    def describe(self) -> dict[str, Any]:
        """JSON-friendly form, recorded in the run manifest."""
        return {"views": list(self.views) if self.views else None,
                "magnifications": list(self.magnifications) if self.magnifications else None,
                "sizes": list(self.sizes) if self.sizes else None}

    def apply(self, views, mags, sizes, sweep_file):
        """Filter the sweep's lists; raise :class:`RunError` when a filter matches nothing."""
        if self.views:
            kept = [v for v in views if any(fnmatch.fnmatchcase(v.name, pat) for pat in self.views)]
            if not kept:
                raise RunError(f"--views {','.join(self.views)} matches no view of sweep "
                               f"{sweep_file}; its views are {', '.join(v.name for v in views)}")
            views = kept
        if self.magnifications:
            missing = [m for m in self.magnifications if m not in mags]
            if missing:
                raise RunError(f"--magnifications {missing} not in sweep {sweep_file}; its "
                               f"magnifications are {mags}")
            mags = [m for m in mags if m in self.magnifications]
        if self.sizes:
            missing = [n for n in self.sizes if n not in [w for w, _ in sizes]]
            if missing:
                raise RunError(f"--sizes {missing} not in sweep {sweep_file}; its image sizes "
                               f"are {[w for w, _ in sizes]}")
            sizes = [s for s in sizes if s[0] in self.sizes]
        return views, mags, sizes


def _size_pair(size) -> tuple[int, int]:
    if isinstance(size, int | np.integer):
        return int(size), int(size)
    w, h = size
    return int(w), int(h)


def check_renderer_names(names: Sequence[str], registry, *, what: str = "the sweep") -> None:
    """Raise :class:`RunError` naming unknown renderers and the installed ones."""
    known = registry.names()
    unknown = [n for n in names if n not in known]
    if unknown:
        raise RunError(
            f"unknown renderer{'s' if len(unknown) > 1 else ''} "
            f"{', '.join(repr(n) for n in unknown)} in {what}. Available renderers: "
            f"{', '.join(known) if known else '(none installed)'}. "
            "Run `vrbench plugins` to see their status.")


def _params_json_dict(params_model) -> dict[str, Any]:
    return json.loads(canonical_json(params_model.model_dump(mode="json")))


def plan_sweep(sweep, sweep_file, *, registry, quick: bool = False,
               renderers: Sequence[str] | None = None, selection: Selection | None = None) -> Plan:
    """Expand a sweep into groups and cases, rejecting anything wrong before work starts.

    Parameters
    ----------
    sweep : vrbench.sweep.Sweep
        The loaded sweep.
    sweep_file : path
        Where it was loaded from (for messages; scenario paths come from
        ``sweep.scenario_paths()``).
    registry : vrbench.plugins.RendererRegistry
        Where renderers are looked up.
    quick : bool
        First view, first magnification, smallest image size, one repeat.
    renderers : sequence of str, optional
        Run only these of the sweep's renderers.
    selection : Selection, optional
        Run only some of the sweep's views, magnifications and image sizes.

    Raises
    ------
    RunError
        An unknown renderer (sweep, reference or ``renderers``), a renderer outside the sweep,
        parameters a renderer rejects, or a selection that matches nothing in the sweep.
    vrbench.scenario.ScenarioError
        A scenario file that does not validate.
    """
    from vrbench.plugins import PluginError
    from vrbench.scenario import load_scenario
    from vrbench.sweep import sweep_hash

    sweep_file = Path(sweep_file)
    sweep_names = [r.name for r in sweep.renderers]
    check_renderer_names(sweep_names, registry, what=f"sweep {sweep_file}")
    check_renderer_names([sweep.reference.renderer], registry,
                         what=f"the reference of sweep {sweep_file}")
    selected = sweep_names
    if renderers:
        check_renderer_names(renderers, registry, what="--renderers")
        outside = [n for n in renderers if n not in sweep_names]
        if outside:
            raise RunError(f"--renderers names {', '.join(map(repr, outside))}, which sweep "
                           f"{sweep_file} does not list; its renderers are "
                           f"{', '.join(sweep_names)} (add a [[renderers]] entry to the sweep)")
        selected = [n for n in sweep_names if n in renderers]

    ref_params: dict[str, Any] = dict(sweep.reference.params or {})
    try:
        ref_cls = registry.get(sweep.reference.renderer)
        ref_params = _params_json_dict(ref_cls.make_params(ref_params))
    except PluginError:
        pass  # recorded per case as a reference error
    except Exception as exc:
        raise RunError(f"sweep {sweep_file}: reference parameters {ref_params} are not valid "
                       f"for {sweep.reference.renderer!r}: {exc}") from None

    views = list(sweep.views)
    mags = list(sweep.magnifications)
    sizes = [_size_pair(s) for s in sweep.image_sizes]
    repeats = int(sweep.repeats)
    if selection is not None:
        views, mags, sizes = selection.apply(views, mags, sizes, sweep_file)
    if quick:
        views, mags = views[:1], mags[:1]
        sizes = [min(sizes, key=lambda s: s[0] * s[1])]
        repeats = 1
    cases = [Case(v.name, tuple(float(x) for x in v.direction), float(m), w, h)
             for v in views for m in mags for (w, h) in sizes]

    scenarios = [(path, load_scenario(path)) for path in sweep.scenario_paths()]

    groups = []
    for spec in sweep.renderers:
        if spec.name not in selected:
            continue
        points = spec.param_grid()
        try:
            cls = registry.get(spec.name)
        except PluginError:
            cls = None  # a broken plugin: its cases are recorded with the load error
        for point in points:
            if cls is not None:
                try:
                    params = _params_json_dict(cls.make_params(point))
                except Exception as exc:
                    raise RunError(f"sweep {sweep_file}: parameters {point} are not valid for "
                                   f"renderer {spec.name!r}: {exc}") from None
            else:
                params = json.loads(canonical_json(point))
            for path, scen in scenarios:
                groups.append(Group(spec.name, params, canonical_json(params), path, scen,
                                    list(cases), repeats))
    # one volume at a time: order groups by scenario (stable within a scenario)
    order = {p: i for i, (p, _) in enumerate(scenarios)}
    groups.sort(key=lambda g: order[g.scenario_file])
    return Plan(sweep, sweep_file, sweep_hash(sweep), groups, sweep.reference.renderer,
                ref_params, quick)


# -- rendering helpers (shared with `vrbench render`) -------------------------------------------
def make_camera(scenario, volume, direction, magnification: float) -> Camera:
    """The camera of a view of ``volume`` under the scenario's projection and up vector."""
    cam = scenario.camera
    return Camera.looking_at_volume(direction, volume.shape, volume.spacing,
                                    magnification=magnification, projection=cam.projection,
                                    fov_deg=cam.fov_deg, up=cam.up)


def check_image(image, width: int, height: int, renderer: str) -> np.ndarray:
    """Validate a renderer's image: float32 ``(height, width, 4)`` and finite."""
    arr = np.asarray(image)
    if arr.shape != (height, width, 4):
        raise ValueError(f"renderer {renderer!r} returned an image of shape {arr.shape}; "
                         f"expected {(height, width, 4)} (height, width, RGBA)")
    if arr.dtype != np.float32:
        arr = arr.astype(np.float32)
    if not np.isfinite(arr).all():
        raise ValueError(f"renderer {renderer!r} returned NaN or infinite pixels")
    return arr


@dataclass
class TimedFrames:
    """The frames of one case: the last output and the wall time of each render."""

    image: np.ndarray
    counters: dict[str, float]
    times: list[float]

    @property
    def median(self) -> float:
        """Median frame time (seconds)."""
        return float(statistics.median(self.times))


def render_timed(renderer, prepared, camera, width: int, height: int, repeats: int,
                 name: str = "") -> TimedFrames:
    """Render ``repeats`` frames, timing each with :func:`time.perf_counter`."""
    times = []
    out = None
    for _ in range(max(1, int(repeats))):
        t0 = time.perf_counter()
        out = renderer.render(prepared, camera, width, height)
        times.append(time.perf_counter() - t0)
    image = check_image(out.image, width, height, name or type(renderer).__name__)
    counters = {str(k): float(v) for k, v in dict(out.counters or {}).items()}
    return TimedFrames(image, counters, times)


def error_text(exc: BaseException) -> str:
    """``"Type: message"`` of an exception (one line)."""
    msg = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


def slug(text: str, limit: int = 60) -> str:
    """A file-name-safe version of ``text``."""
    s = re.sub(r"[^A-Za-z0-9._=-]+", "_", str(text)).strip("_") or "x"
    return s[:limit]


def params_slug(params: dict[str, Any]) -> str:
    """``k=v_k=v`` of a parameter point, or a short hash when that gets long."""
    import hashlib

    text = "_".join(f"{k}={v}" for k, v in sorted(params.items()))
    if not text:
        return "default"
    if len(text) > 80:
        return hashlib.sha256(canonical_json(params).encode()).hexdigest()[:12]
    return slug(text)


def case_image_stem(scenario_name: str, renderer: str, params: dict[str, Any], case: Case) -> Path:
    """``images/<scenario>/<renderer>-<params>/<view>_m<mag>_<W>x<H>`` (no suffix)."""
    return (Path(IMAGES_DIR) / slug(scenario_name) / f"{slug(renderer)}-{params_slug(params)}"
            / f"{slug(case.view)}_m{case.magnification:g}_{case.width}x{case.height}")


# -- references ---------------------------------------------------------------------------------
class _References:
    """Reference images of one run: cache look-ups, rendering on a miss, preview files."""

    def __init__(self, plan: Plan, registry, cache: ReferenceCache, out: Path):
        self.plan, self.registry, self.cache, self.out = plan, registry, cache, out
        self._prepared: dict[Path, tuple[Any, Any]] = {}
        self.rendered = 0

    def get(self, group: Group, volume, vol_id, case: Case, camera) -> tuple[np.ndarray, str]:
        name, params = self.plan.reference_renderer, self.plan.reference_params
        cls = self.registry.get(name)
        key = reference_key(scenario=group.scenario, volume_id=vol_id, camera=camera.describe(),
                            width=case.width, height=case.height, renderer=name, params=params,
                            renderer_version=renderer_version(cls))
        hit = self.cache.get(key)
        if hit is not None:
            return hit[0], key
        reason = cls.unavailable_reason()
        if reason is not None:
            raise RuntimeError(f"reference renderer {name!r} is unavailable: {reason}")
        if group.scenario_file not in self._prepared:
            self._prepared.clear()  # one scenario's preparation at a time
            ref = cls()
            self._prepared[group.scenario_file] = (
                ref, ref.prepare(volume, group.scenario, cls.make_params(params)))
        ref, prepared = self._prepared[group.scenario_file]
        t0 = time.perf_counter()
        image = check_image(ref.render(prepared, camera, case.width, case.height).image,
                            case.width, case.height, name)
        seconds = time.perf_counter() - t0
        self.rendered += 1
        info = {"scenario": group.scenario.name, "renderer": name, "params": params,
                "view": case.view, "magnification": case.magnification,
                "width": case.width, "height": case.height, "render_s": seconds,
                "camera": camera.describe(), "cache_version": REFERENCE_CACHE_VERSION}
        self.cache.put(key, image, info)
        self._write_preview(group, case, image, info, camera)
        return image, key

    def _write_preview(self, group, case, image, info, camera) -> None:
        from vrbench.imageio import write_exr, write_png

        stem = self.out / case_image_stem(group.scenario.name, self.plan.reference_renderer,
                                          self.plan.reference_params, case)
        stem = stem.parent.with_name("_reference-" + stem.parent.name) / stem.name
        stem.parent.mkdir(parents=True, exist_ok=True)
        meta = dict(info, view_matrix=camera.view_matrix().ravel().tolist(),
                    reference=True)
        write_exr(stem.with_suffix(".exr"), image, meta)
        write_png(stem.with_suffix(".png"), image, group.scenario.background)


# -- the run ------------------------------------------------------------------------------------
@dataclass
class RunResult:
    """What :func:`run_sweep` produced."""

    out: Path
    results: pd.DataFrame
    manifest: dict[str, Any]
    new_cases: int = 0
    skipped_cases: int = 0
    references_rendered: int = 0
    errors: list[str] = field(default_factory=list)


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _reference_tolerance() -> Any:
    try:
        from vrbench_renderers.reference import REFERENCE_TOLERANCE
    except Exception:  # the reference plugin may be absent or broken
        return None
    return REFERENCE_TOLERANCE


def build_manifest(plan: Plan, *, renderers: Sequence[str] | None, cache: ReferenceCache,
                   previous: dict[str, Any] | None = None,
                   selection: Selection | None = None) -> dict[str, Any]:
    """The run manifest: machine, versions, git commit, sweep hash, schema version, tolerance."""
    m = dict(previous or {})
    m.update({
        "results_schema_version": RESULTS_SCHEMA_VERSION,
        "sweep_name": getattr(plan.sweep, "name", None),
        "sweep_file": str(getattr(plan.sweep, "source", None) or plan.sweep_file),
        "sweep_hash": plan.sweep_hash,
        "quick": plan.quick,
        "renderers": list(renderers) if renderers else None,
        "selection": selection.describe() if selection else None,
        "reference": {"renderer": plan.reference_renderer, "params": plan.reference_params,
                      "tolerance": _reference_tolerance(), "cache": cache.stats()},
        "machine": machine_info(),
        "packages": package_versions(),
        "numba": numba_info(),
        "git": git_commit(),
        "n_cases_planned": plan.n_cases,
        "command": sys.argv,
    })
    m.setdefault("started", _now())
    return m


def run_sweep(sweep_file, out, *, quick: bool = False, resume: bool = False,
              overwrite: bool = False, renderers: Sequence[str] | None = None,
              selection: Selection | None = None,
              data_dir=None, reference_dir=None, registry=None, progress: bool | None = None,
              console=None, on_case: Callable[[dict[str, Any]], None] | None = None) -> RunResult:
    """Run a sweep into the run directory ``out``.

    Parameters
    ----------
    sweep_file : path
        The sweep TOML file.
    out : path
        Run directory: ``results.parquet``, ``manifest.json`` and ``images/`` go here.
    quick : bool
        Smoke run: first view, first magnification, smallest image size, one repeat.
    resume : bool
        Finish an interrupted run in ``out``: finished cases are kept, not redone.
    overwrite : bool
        Start afresh in an ``out`` that already holds results (they are deleted).
    renderers : sequence of str, optional
        Only these of the sweep's renderers.
    selection : Selection, optional
        Only some of the sweep's views, magnifications and image sizes.
    data_dir : path, optional
        Dataset folder (default :func:`vrbench.config.data_dir`).
    reference_dir : path, optional
        Reference cache folder (default ``cache_dir()/references``).
    registry : vrbench.plugins.RendererRegistry, optional
        Renderer registry (default: the installed plugins).
    progress : bool, optional
        Show a rich progress bar (default: when stderr is a terminal).
    console : rich.console.Console, optional
        Where progress goes.
    on_case : callable, optional
        Called with each finished row (tests use it to interrupt a run).

    Returns
    -------
    RunResult

    Raises
    ------
    RunError
        Before any work: unknown renderers, invalid parameters, an existing run in ``out``
        without ``resume``/``overwrite``, or a resume whose sweep differs.
    """
    from vrbench.datasets import load_volume
    from vrbench.plugins import default_renderer_registry
    from vrbench.sweep import load_sweep

    sweep_file = Path(sweep_file)
    out = Path(out)
    registry = registry if registry is not None else default_renderer_registry()
    data_dir = default_data_dir(data_dir)
    sweep = load_sweep(sweep_file)
    plan = plan_sweep(sweep, sweep_file, registry=registry, quick=quick, renderers=renderers,
                      selection=selection)

    results_path, manifest_path = out / RESULTS_FILE, out / MANIFEST_FILE
    previous: dict[str, Any] = {}
    done_rows = pd.DataFrame()
    if resume:
        previous = read_manifest(out)
        if not previous and not results_path.exists():
            raise RunError(f"{out}: nothing to resume (no {MANIFEST_FILE}); run without --resume")
        if previous.get("sweep_hash") not in (None, plan.sweep_hash):
            raise RunError(
                f"{out} was run from a different sweep (hash {previous.get('sweep_hash')[:12]}, "
                f"sweep file {previous.get('sweep_file')}); {sweep_file} now hashes to "
                f"{plan.sweep_hash[:12]}. Resume with the same sweep, or choose another --out.")
        if "quick" in previous and bool(previous["quick"]) != bool(quick):
            raise RunError(f"{out} was run {'with' if previous['quick'] else 'without'} --quick; "
                           f"resume it the same way")
        if results_path.exists():
            try:
                done_rows = read_results(results_path)
            except ResultsError as exc:
                raise RunError(str(exc)) from None
        previous.setdefault("resumed", []).append(_now())
    elif results_path.exists() or manifest_path.exists():
        if not overwrite:
            raise RunError(f"{out} already holds a run; pass --resume to finish it, "
                           "--overwrite to start it again, or choose another --out")
        for p in (results_path, manifest_path):
            p.unlink(missing_ok=True)
        shutil.rmtree(out / IMAGES_DIR, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)

    done = {case_key(r) for r in done_rows.to_dict("records")} if len(done_rows) else set()
    all_rows = done_rows.to_dict("records") if len(done_rows) else []
    cache = ReferenceCache(reference_dir)
    manifest = build_manifest(plan, renderers=renderers, cache=cache, previous=previous,
                              selection=selection)
    manifest["status"] = "running"
    write_manifest(manifest_path, manifest)
    refs = _References(plan, registry, cache, out)
    result = RunResult(out, pd.DataFrame(), manifest)

    volumes: dict[Path, tuple[Any, Any, BaseException | None]] = {}

    def volume_for(group: Group):
        if group.scenario_file not in volumes:
            volumes.clear()  # keep one volume in memory
            try:
                vol = load_volume(group.scenario.data, data_dir=data_dir)
                volumes[group.scenario_file] = (vol, volume_identity(vol), None)
            except Exception as exc:
                volumes[group.scenario_file] = (None, None, exc)
        return volumes[group.scenario_file]

    pending_total = sum(1 for g in plan.groups for c in g.cases if _done_key(g, c) not in done)
    result.skipped_cases = plan.n_cases - pending_total

    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    console = console or Console(stderr=True)
    show = console.is_terminal if progress is None else progress
    bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TimeElapsedColumn(), console=console, disable=not show, transient=False)
    try:
        with bar:
            task = bar.add_task("cases", total=pending_total)
            for group in plan.groups:
                todo = [c for c in group.cases if _done_key(group, c) not in done]
                if not todo:
                    continue
                bar.update(task, description=f"{group.renderer} {group.scenario.name}")
                rows = _run_group(group, todo, plan, registry, volume_for, refs, out,
                                  lambda: bar.advance(task), on_case)
                all_rows.extend(rows)
                result.new_cases += len(rows)
                result.errors.extend(r["error"] for r in rows if r.get("error"))
                done.update(_done_key(group, c) for c in todo)
                write_results(results_path, results_frame(all_rows))
        manifest["status"] = "complete"
    except BaseException:
        manifest["status"] = "interrupted"
        raise
    finally:
        manifest["finished"] = _now()
        manifest["numba"] = numba_info()
        manifest["reference"]["cache"] = cache.stats()
        manifest["reference"]["rendered"] = refs.rendered
        write_manifest(manifest_path, manifest)
    if not results_path.exists():
        write_results(results_path, results_frame(all_rows))
    result.results = read_results(results_path)
    result.references_rendered = refs.rendered
    result.manifest = manifest
    return result


def _done_key(group: Group, case: Case) -> tuple:
    key = group.key(case)
    return case_key(dict(zip(("scenario", "renderer", "params", "view", "magnification",
                              "width", "height"), key, strict=True)))


def _base_row(group: Group, case: Case, plan: Plan, out: Path) -> dict[str, Any]:
    row = empty_row()
    data = group.scenario.data
    row.update(scenario=group.scenario.name, scenario_file=str(group.scenario_file),
               dataset=data.dataset or Path(data.file).name, renderer=group.renderer,
               params=group.params_json, view=case.view,
               view_direction=json.dumps(list(case.direction)),
               magnification=float(case.magnification), width=case.width, height=case.height,
               repeats=group.repeats, reference_renderer=plan.reference_renderer,
               reference_params=canonical_json(plan.reference_params))
    return row


def _run_group(group: Group, todo: list[Case], plan: Plan, registry, volume_for, refs,
               out: Path, advance, on_case) -> list[dict[str, Any]]:
    """Run the pending cases of one group; never raises for a failing renderer or volume."""
    rows: list[dict[str, Any]] = []

    def fail_all(message: str, **extra) -> list[dict[str, Any]]:
        for case in todo:
            row = _base_row(group, case, plan, out)
            row.update(extra, error=message)
            rows.append(row)
            advance()
            if on_case:
                on_case(row)
        return rows

    try:
        cls = registry.get(group.renderer)
    except Exception as exc:
        return fail_all(error_text(exc))
    reason = cls.unavailable_reason()
    if reason is not None:
        return fail_all(f"RendererUnavailable: {' '.join(str(reason).split())}")
    volume, vol_id, vol_error = volume_for(group)
    if vol_error is not None:
        return fail_all(f"volume: {error_text(vol_error)}")

    try:
        renderer = cls()
        params = cls.make_params(group.params)
        t0 = time.perf_counter()
        prepared = renderer.prepare(volume, group.scenario, params)
        prepare_s = time.perf_counter() - t0
    except Exception as exc:
        return fail_all(f"prepare: {error_text(exc)}")
    first = min(todo, key=lambda c: c.width * c.height)
    try:
        cam = make_camera(group.scenario, volume, first.direction, first.magnification)
        t0 = time.perf_counter()
        renderer.render(prepared, cam, first.width, first.height)
        compile_s = time.perf_counter() - t0
    except Exception as exc:
        return fail_all(f"warm-up render: {error_text(exc)}", prepare_s=prepare_s)

    from vrbench.imageio import write_exr, write_png
    from vrbench.metrics import compare_images

    for case in todo:
        row = _base_row(group, case, plan, out)
        row.update(prepare_s=prepare_s, compile_s=compile_s)
        try:
            camera = make_camera(group.scenario, volume, case.direction, case.magnification)
            frames = render_timed(renderer, prepared, camera, case.width, case.height,
                                  group.repeats, group.renderer)
            row.update(time_median_s=frames.median, time_min_s=min(frames.times),
                       time_max_s=max(frames.times),
                       time_spread_s=max(frames.times) - min(frames.times),
                       repeats=len(frames.times))
            row.update({COUNTER_PREFIX + slug(k): v for k, v in frames.counters.items()})
            try:
                ref_image, key = refs.get(group, volume, vol_id, case, camera)
                row["reference_key"] = key
                metrics = compare_images(frames.image, ref_image,
                                         background=group.scenario.background, data_range=1.0)
                for k, v in metrics.items():
                    row[k] = v
            except Exception as exc:
                row["reference_error"] = error_text(exc)
            stem = case_image_stem(group.scenario.name, group.renderer, group.params, case)
            (out / stem).parent.mkdir(parents=True, exist_ok=True)
            meta = {"scenario": group.scenario.name, "scenario_file": str(group.scenario_file),
                    "renderer": group.renderer, "params": group.params, "view": case.view,
                    "view_direction": list(case.direction),
                    "magnification": case.magnification, "width": case.width,
                    "height": case.height, "camera": camera.describe(),
                    "view_matrix": camera.view_matrix().ravel().tolist(),
                    "time_median_s": row["time_median_s"], "time_min_s": row["time_min_s"],
                    "prepare_s": prepare_s, "compile_s": compile_s,
                    "repeats": row["repeats"], "counters": frames.counters,
                    "reference_key": row["reference_key"], "sweep_hash": plan.sweep_hash}
            meta = {k: _finite(v) for k, v in meta.items()}
            write_exr(out / stem.with_suffix(".exr"), frames.image, meta)
            write_png(out / stem.with_suffix(".png"), frames.image, group.scenario.background)
            row["image"] = stem.with_suffix(".exr").as_posix()
        except Exception as exc:
            row["error"] = error_text(exc)
            row["traceback"] = "".join(traceback.format_exception(exc, limit=-3))
        rows.append(row)
        advance()
        if on_case:
            on_case(row)
    return rows


def _finite(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
