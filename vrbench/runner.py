"""The sweep runner: plan a sweep, measure its cases, compare them with references, save.

One concept per module: :mod:`vrbench.planning` expands a sweep into groups and cases (and
finds the ``skipped`` and ``unsupported`` ones), :mod:`vrbench.measuring` renders and times a
group under the protocol of :mod:`vrbench.timing`, :mod:`vrbench.references` supplies the
reference images, :mod:`vrbench.case_images` writes the images and :mod:`vrbench.results` the
table and manifest. This module runs them in order: :func:`run_sweep`.

Results go to ``OUT/results.parquet`` after every group, so an interruption loses at most the
group in flight; :func:`run_sweep` with ``resume=True`` finishes such a run without redoing a
case that ran (``ok`` or ``failed``); ``skipped`` and ``unsupported`` cases are planned again,
since an install or a plugin update may have changed them. A case that raises is recorded as
``failed`` with its error and the run goes on.
"""

from __future__ import annotations

import shutil
import sys
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd

from vrbench.case_images import IMAGES_DIR, case_image_stem, params_slug, slug
from vrbench.config import data_dir as default_data_dir
from vrbench.measuring import check_image, error_text, make_camera, measure_group
from vrbench.planning import (
    Case,
    Group,
    Plan,
    RunError,
    Selection,
    check_renderer_names,
    plan_sweep,
)
from vrbench.reference_cache import ReferenceCache, volume_identity
from vrbench.references import RunReferences
from vrbench.results import (
    CORE_PACKAGES,
    MANIFEST_FILE,
    RAN_STATUSES,
    RESULTS_FILE,
    RESULTS_SCHEMA_VERSION,
    CaseStatus,
    ResultsError,
    case_key,
    distribution_packages,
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

__all__ = [
    "IMAGES_DIR", "Case", "Group", "Plan", "RunError", "RunResult", "Selection",
    "build_manifest", "case_image_stem", "check_image", "check_renderer_names", "error_text",
    "make_camera", "params_slug", "plan_sweep", "reference_tolerance", "run_sweep", "slug",
]


@dataclass
class RunResult:
    """What :func:`run_sweep` produced.

    ``new_cases`` counts the rows this call wrote (any status), ``already_done`` the planned
    cases a resumed run found done (``skipped_cases`` is its old name; they are not the
    ``skipped`` status, see :attr:`status_counts`). ``errors`` are the ``failed`` rows'
    errors; ``not_run`` maps ``(renderer, status)`` of the ``skipped`` and ``unsupported`` rows
    to their reasons (one entry per distinct reason), for a summary that names each once.
    """

    out: Path
    results: pd.DataFrame
    manifest: dict[str, Any]
    new_cases: int = 0
    already_done: int = 0
    references_rendered: int = 0
    errors: list[str] = field(default_factory=list)
    status_counts: Counter = field(default_factory=Counter)
    not_run: dict[tuple[str, str], dict[str, int]] = field(default_factory=dict)

    @property
    def skipped_cases(self) -> int:
        """Old name of :attr:`already_done`."""
        return self.already_done

    @property
    def failed(self) -> int:
        """Cases of this call that failed."""
        return self.status_counts.get(CaseStatus.FAILED.value, 0)

    def record(self, row: dict[str, Any]) -> None:
        """Count one new row."""
        status = row.get("status") or CaseStatus.FAILED.value
        self.new_cases += 1
        self.status_counts[status] += 1
        if status == CaseStatus.FAILED.value and row.get("error"):
            self.errors.append(row["error"])
        if status in (CaseStatus.SKIPPED.value, CaseStatus.UNSUPPORTED.value):
            reasons = self.not_run.setdefault((row["renderer"], status), {})
            reason = row.get("reason") or ""
            reasons[reason] = reasons.get(reason, 0) + 1


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def reference_tolerance(registry, name: str) -> float | None:
    """The ``reference_tolerance`` the renderer ``name`` declares (None when it declares none,
    is not marked as a reference, or cannot be loaded)."""
    try:
        cls = registry.get(name)
    except Exception:  # absent or broken: the cases record the reference error
        return None
    traits = getattr(cls, "traits", None)
    if not getattr(traits, "reference", False):
        return None
    tol = getattr(cls, "reference_tolerance", None)
    return float(tol) if tol is not None else None


def _plugin_distributions(registry, names) -> list[str]:
    """The distributions that provide the renderers ``names`` (unknown ones are left out)."""
    out = []
    for name in dict.fromkeys(names):
        try:
            out.append(registry.record(name).distribution)
        except Exception:  # unknown or colliding: the plan reports it
            continue
    return list(dict.fromkeys(out))


def build_manifest(plan: Plan, *, renderers: Sequence[str] | None, cache: ReferenceCache,
                   registry=None, previous: dict[str, Any] | None = None,
                   selection: Selection | None = None) -> dict[str, Any]:
    """The run manifest: machine, versions, git commit, sweep hash, schema version, the
    reference renderer and its tolerance, and the report's baseline and renderers."""
    if registry is None:
        from vrbench.plugins import default_renderer_registry

        registry = default_renderer_registry()
    m = dict(previous or {})
    sweep_renderers = list(dict.fromkeys(r.name for r in getattr(plan.sweep, "renderers", [])))
    m.update({
        "results_schema_version": RESULTS_SCHEMA_VERSION,
        "sweep_name": getattr(plan.sweep, "name", None),
        "sweep_file": str(getattr(plan.sweep, "source", None) or plan.sweep_file),
        "sweep_hash": plan.sweep_hash,
        "quick": plan.quick,
        "renderers": list(renderers) if renderers else None,
        "selection": selection.describe() if selection else None,
        "reference": {"renderer": plan.reference_renderer, "params": plan.reference_params,
                      "tolerance": reference_tolerance(registry, plan.reference_renderer),
                      "cache": cache.stats()},
        "report": {"baseline": plan.baseline, "renderers": sweep_renderers},
        "machine": machine_info(),
        "packages": package_versions(list(CORE_PACKAGES) + distribution_packages(
            _plugin_distributions(registry, [*sweep_renderers, plan.reference_renderer]))),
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

    # cases that ran are done; skipped and unsupported ones are planned again
    planned = {_done_key(g, c) for g in plan.groups for c in g.cases}
    all_rows = [r for r in (done_rows.to_dict("records") if len(done_rows) else [])
                if r.get("status") in RAN_STATUSES or case_key(r) not in planned]
    done = {case_key(r) for r in all_rows if r.get("status") in RAN_STATUSES}
    cache = ReferenceCache(reference_dir)
    manifest = build_manifest(plan, renderers=renderers, cache=cache, registry=registry,
                              previous=previous, selection=selection)
    manifest["status"] = "running"
    write_manifest(manifest_path, manifest)
    refs = RunReferences(plan, registry, cache, out)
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
    result.already_done = plan.n_cases - pending_total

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
                rows = measure_group(group, todo, plan, registry, volume_for, refs, out,
                                     lambda: bar.advance(task), on_case)
                all_rows.extend(rows)
                for row in rows:
                    result.record(row)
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
