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

import os
import shutil
import sys
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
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
    adopt_image_folders,
    check_renderer_names,
    plan_sweep,
)
from vrbench.reference_cache import ReferenceCache, print_rejected, volume_identity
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
    reference renderer and its tolerance, the report's baseline and renderers, and each
    renderer's code digest (:func:`vrbench.stale.renderer_code`, judged on resume)."""
    from vrbench.stale import renderer_code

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
                      "cache": cache.stats(),
                      **({"off": plan.reference_off} if plan.reference_off else {})},
        "report": {"baseline": plan.baseline, "renderers": sweep_renderers},
        "machine": machine_info(),
        "packages": package_versions(list(CORE_PACKAGES) + distribution_packages(
            _plugin_distributions(registry, [*sweep_renderers, plan.reference_renderer]))),
        "numba": numba_info(),
        "renderer_code": renderer_code(registry, sweep_renderers),
        "git": git_commit(),
        "n_cases_planned": plan.n_cases,
        "command": sys.argv,
    })
    m.setdefault("started", _now())
    return m


def run_sweep(sweep_file, out, *, quick: bool = False, resume: bool = False,
              overwrite: bool = False, retry_failed: bool = False,
              rerun_changed: bool = False, renderers: Sequence[str] | None = None,
              selection: Selection | None = None,
              data_dir=None, reference_dir=None, registry=None, progress: bool | None = None,
              console=None, on_case: Callable[[dict[str, Any]], None] | None = None,
              isolation: bool = True, case_timeout: float | None = None,
              group_timeout: float | None = None, executor: str = "local",
              scheduler: str | None = None, workers: int | None = None,
              threads_per_worker: int | None = None, reference: bool = True) -> RunResult:
    """Run a sweep into the run directory ``out``.

    Parameters
    ----------
    sweep_file : path
        The sweep TOML file.
    out : path
        Run directory: ``results.parquet``, ``manifest.json`` and ``images/`` go here. It is
        locked for the run (:class:`vrbench.rundir.RunLock`).
    quick : bool
        Smoke run: first view, first magnification, smallest image size, one repeat.
    resume : bool
        Finish an interrupted run in ``out``: finished cases are kept, not redone. Refused
        when ``out`` has no manifest or was run with a different identity
        (:func:`vrbench.rundir.run_identity`).
    overwrite : bool
        Start afresh in an ``out`` that already holds results (they are deleted).
    retry_failed : bool
        With ``resume``: run the ``failed`` cases again too.
    rerun_changed : bool
        With ``resume``: drop the rows whose renderer's resolved parameters (defaults
        included) or distribution version changed since they ran, and run their cases again
        (:mod:`vrbench.stale`). Without it such a resume is refused, naming the changes.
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
        None (default): a rich progress bar when stderr is a terminal, else one plain line
        per finished group on stderr (:mod:`vrbench.progress`); True: the bar; False:
        nothing.
    console : rich.console.Console, optional
        Where progress goes.
    on_case : callable, optional
        Called with each finished row (tests use it to interrupt a run).
    isolation : bool
        Run each group in a worker process under time limits (:mod:`vrbench.workers`);
        False runs everything in this process, without time limits (for debugging).
    case_timeout, group_timeout : float, optional
        Time limits in seconds (default: the sweep's ``case_timeout_s`` and
        ``group_timeout_s``, else :data:`vrbench.workers.DEFAULT_CASE_TIMEOUT_S` and none).
    executor : str
        ``"local"`` (this machine: worker processes, or in process without ``isolation``) or
        ``"dask"`` (:mod:`vrbench.dask_executor`: a Dask cluster).
    scheduler : str, optional
        With ``executor="dask"``: the address of a running scheduler (``tcp://HOST:PORT``).
    workers, threads_per_worker : int, optional
        With ``executor="dask"`` and no ``scheduler``: a local cluster of ``workers``
        processes (default: one per core), each rendering with ``threads_per_worker``
        threads (default 1).
    reference : bool
        False: a timing-only run (``--no-reference``): no reference images, no error metrics
        (as for a sweep with ``reference = false``).

    Returns
    -------
    RunResult

    Raises
    ------
    RunError
        Before any work: unknown renderers, invalid parameters, an existing run in ``out``
        without ``resume``/``overwrite``, a resume whose identity differs, ``out`` locked
        by another run, or a Dask cluster that cannot be reached (within seconds). During
        the run: the Dask scheduler lost (the finished groups are saved).
    KeyboardInterrupt
        After saving the finished cases and marking the manifest ``interrupted``.
    """
    from vrbench.datasets import load_volume
    from vrbench.plugins import default_renderer_registry
    from vrbench.rundir import RunDirectoryBusy, RunLock
    from vrbench.sweep import load_sweep

    sweep_file = Path(sweep_file)
    out = Path(out)
    if retry_failed and not resume:
        raise RunError("--retry-failed goes with --resume (it re-runs the failed cases of an "
                       "existing run); add --resume")
    if rerun_changed and not resume:
        raise RunError("--rerun-changed goes with --resume (it re-runs the cases of an "
                       "existing run whose renderer changed); add --resume")
    if out.exists() and not out.is_dir():
        raise RunError(f"--out {out} is a file, not a directory; choose a directory")
    registry = registry if registry is not None else default_renderer_registry()
    data_dir = default_data_dir(data_dir)
    sweep = load_sweep(sweep_file)
    plan = plan_sweep(sweep, sweep_file, registry=registry, quick=quick, renderers=renderers,
                      selection=selection, reference=reference)
    limits = _time_limits(sweep, case_timeout, group_timeout)
    if executor not in ("local", "dask"):
        raise RunError(f"unknown executor {executor!r}; choose local or dask")
    if executor != "dask" and (scheduler or workers or threads_per_worker):
        raise RunError("--scheduler, --workers and --threads-per-worker go with "
                       "--executor dask")

    dask = None
    if executor == "dask":  # before the run directory is touched: a bad address writes nothing
        from vrbench.dask_executor import DaskExecutor, DaskSetupError

        dask = DaskExecutor(scheduler=scheduler, workers=workers,
                            threads_per_worker=threads_per_worker, data_dir=data_dir)
        try:
            dask.start()
        except DaskSetupError as exc:
            dask.close()
            raise RunError(str(exc)) from None
    lock = RunLock(out)
    try:
        lock.acquire()
    except RunDirectoryBusy as exc:
        if dask is not None:
            dask.close()
        raise RunError(str(exc)) from None
    except OSError as exc:
        if dask is not None:
            dask.close()
        raise RunError(f"--out {out}: cannot create or lock the run directory ({exc})") from None
    try:
        return _run_locked(plan, sweep_file, out, quick=quick, resume=resume,
                           overwrite=overwrite, retry_failed=retry_failed,
                           rerun_changed=rerun_changed, renderers=renderers,
                           selection=selection, data_dir=data_dir, reference_dir=reference_dir,
                           registry=registry, progress=progress, console=console,
                           on_case=on_case, isolation=isolation, limits=limits,
                           load_volume=load_volume, dask=dask)
    finally:
        try:
            if dask is not None:
                dask.close()
        finally:
            lock.release()


def _time_limits(sweep, case_timeout, group_timeout):
    from vrbench.workers import DEFAULT_CASE_TIMEOUT_S, TimeLimits

    def check(value, what):
        if value is None:
            return None
        value = float(value)
        if not (value > 0 and value < float("inf")):
            raise RunError(f"{what} must be a positive number of seconds, not {value}")
        return value

    case_s = check(case_timeout, "--case-timeout")
    if case_s is None:
        case_s = getattr(sweep, "case_timeout_s", None) or DEFAULT_CASE_TIMEOUT_S
    group_s = check(group_timeout, "--group-timeout")
    if group_s is None:
        group_s = getattr(sweep, "group_timeout_s", None)
    return TimeLimits(case_s, group_s)


def _check_resumable(out: Path, previous: dict[str, Any], identity: dict[str, Any],
                     plan: Plan, sweep_file: Path) -> None:
    """Raise :class:`RunError` unless ``out`` holds a run of the same identity."""
    from vrbench.rundir import identity_changes

    if not previous:
        raise RunError(f"{out}: nothing to resume (no {MANIFEST_FILE}); a directory without a "
                       "manifest is never appended to. Run without --resume (with --overwrite "
                       "to replace what is there), or choose another --out")
    if "identity" in previous:
        changes = identity_changes(previous["identity"], identity)
        if changes:
            raise RunError(
                f"{out} was run from a different sweep or selection than {sweep_file} now "
                f"gives; what changed: {'; '.join(changes)}. Resume with the same sweep, "
                "scenarios, renderers and options, or choose another --out")
    elif previous.get("sweep_hash") not in (None, plan.sweep_hash):
        raise RunError(
            f"{out} was run from a different sweep (hash {previous.get('sweep_hash')[:12]}, "
            f"sweep file {previous.get('sweep_file')}); {sweep_file} now hashes to "
            f"{plan.sweep_hash[:12]}. Resume with the same sweep, or choose another --out.")
    if "quick" in previous and bool(previous["quick"]) != bool(plan.quick):
        raise RunError(f"{out} was run {'with' if previous['quick'] else 'without'} --quick; "
                       f"resume it the same way")


def _run_locked(plan: Plan, sweep_file: Path, out: Path, *, quick, resume, overwrite,
                retry_failed, rerun_changed, renderers, selection, data_dir, reference_dir,
                registry, progress,
                console, on_case, isolation, limits, load_volume, dask=None) -> RunResult:
    """:func:`run_sweep` once ``out`` is locked."""
    import time

    from vrbench.rundir import identity_hash, run_identity
    from vrbench.workers import GroupResult, GroupTask, IsolatedExecutor

    results_path, manifest_path = out / RESULTS_FILE, out / MANIFEST_FILE
    identity = run_identity(plan, renderers=renderers, selection=selection)
    previous: dict[str, Any] = {}
    done_rows = pd.DataFrame()
    if resume:
        previous = read_manifest(out)
        _check_resumable(out, previous, identity, plan, sweep_file)
        if previous.get("status") == "running":  # we hold the lock: its writer is gone
            previous.setdefault("killed", []).append(previous.get("resumed", [None])[-1]
                                                     or previous.get("started"))
        if results_path.exists():
            try:
                done_rows = read_results(results_path)
            except ResultsError as exc:
                raise RunError(str(exc)) from None
            done_rows = _drop_stale(done_rows, plan, previous, registry, out, rerun_changed)
            adopt_image_folders(plan.groups, done_rows)  # keep each group's image folder
        previous.setdefault("resumed", []).append(_now())
    elif results_path.exists() or manifest_path.exists():
        if not overwrite:
            raise RunError(f"{out} already holds a run; pass --resume to finish it, "
                           "--overwrite to start it again, or choose another --out")
        for p in (results_path, manifest_path):
            p.unlink(missing_ok=True)
        shutil.rmtree(out / IMAGES_DIR, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)

    # cases that ran are done (failed ones too, unless retried); skipped and unsupported ones
    # are planned again, since an install or a plugin update may have changed them
    planned = {_done_key(g, c) for g in plan.groups for c in g.cases}
    keep = (CaseStatus.OK.value,) if retry_failed else RAN_STATUSES
    all_rows = [r for r in (done_rows.to_dict("records") if len(done_rows) else [])
                if r.get("status") in keep or case_key(r) not in planned]
    done = {case_key(r) for r in all_rows if r.get("status") in keep}
    cache = ReferenceCache(reference_dir)
    manifest = build_manifest(plan, renderers=renderers, cache=cache, registry=registry,
                              previous=previous, selection=selection)
    manifest.pop("error", None)
    manifest["identity"] = identity
    manifest["identity_hash"] = identity_hash(identity)
    manifest["isolation"] = ({"mode": "worker processes", "start_method": "forkserver",
                              **limits.describe()} if isolation else
                             {"mode": "in process", "case_s": None, "group_s": None})
    if dask is not None and isolation:
        manifest["isolation"]["mode"] = ("worker processes on every Dask worker that may "
                                         "start them (see executor.workers[].mode)")
    manifest["executor"] = {"kind": "local", "hosts": [machine_info()["hostname"]],
                            "shared_hosts": {}} if dask is None else dask.describe()
    manifest["status"] = "running"
    write_manifest(manifest_path, manifest)
    refs = RunReferences(plan, registry, cache, out)
    result = RunResult(out, pd.DataFrame(), manifest)
    counts = GroupResult()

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

    work = [(g, [c for c in g.cases if _done_key(g, c) not in done]) for g in plan.groups]
    work = [(g, todo) for g, todo in work if todo]
    pending_total = sum(len(todo) for _, todo in work)
    result.already_done = plan.n_cases - pending_total

    from vrbench.progress import RunProgress
    from vrbench.workers import timing_site

    bar = RunProgress(work, bar=None if progress in (None, False) else progress is True,
                      console=console)
    quiet = progress is False
    slim_plan = replace(plan, groups=[])
    entry_points = getattr(registry, "_given", None)
    shutil.rmtree(out / WORK_DIR, ignore_errors=True)  # a killed run's volume files
    executor = (IsolatedExecutor(limits, work_dir=out / WORK_DIR)
                if isolation and dask is None else None)
    saved = {"rows": len(all_rows), "at": time.monotonic()}
    site = timing_site()
    taken = set(done)

    def save(force: bool = False) -> None:
        if len(all_rows) == saved["rows"] and results_path.exists():
            return
        if force or time.monotonic() - saved["at"] > 2.0:
            write_results(results_path, results_frame(all_rows))
            saved.update(rows=len(all_rows), at=time.monotonic())

    def take(row: dict[str, Any]) -> None:
        key = case_key(row)
        if key in taken:  # a task that ran twice on a cluster: its first rows count
            return
        taken.add(key)
        for column, value in site.items():  # rows made in this process were timed here
            row.setdefault(column, value)
        all_rows.append(row)
        result.record(row)
        if not quiet:
            bar.case_done(row)
        if on_case:
            on_case(row)
        save()

    def group_done(group: Group, rows: list[dict[str, Any]], seconds=None) -> None:
        if not quiet:
            bar.group_done(group, rows, seconds)
        save(force=True)

    def run_here(group: Group, todo: list[Case]) -> None:
        """One group by the in-process or isolated executor."""
        if not quiet:
            bar.group_started(group)
        rows: list[dict[str, Any]] = []

        def keep(row):
            rows.append(row)
            take(row)

        in_worker = executor is not None and not group.unavailable and not group.unsupported
        if in_worker:
            volume, vol_id, vol_error = volume_for(group)
            in_worker = vol_error is None
        if in_worker:
            job = GroupTask(group, todo, slim_plan, entry_points,
                            executor.volume_handle(volume, vol_id), vol_id, str(out),
                            str(cache.root), dict(os.environ))
            group_counts = executor.run(
                job, on_row=keep,
                failed_row=lambda case, error, g=group: _failed_row(g, case, plan, error))
            for entry in group_counts.cache_rejected:  # the worker stays quiet
                print_rejected(entry)
            counts.add(group_counts)
        else:  # in process: --no-isolation, or nothing of the renderer's to run
            measure_group(group, todo, plan, registry, volume_for, refs, out,
                          lambda: None, keep)
        done.update(_done_key(group, c) for c in todo)
        group_done(group, rows)

    try:
        with bar if not quiet else _nothing():
            if dask is None:
                for group, todo in work:
                    run_here(group, todo)
            else:
                # what needs no worker (not installed or unsupported here, a volume the
                # client cannot load) is recorded here; the rest goes to the cluster
                remote = []
                for group, todo in work:
                    if group.unavailable or group.unsupported or volume_for(group)[2]:
                        run_here(group, todo)
                    else:
                        remote.append((group, todo))

                def remote_rows(group, rows, seconds=None):
                    for row in rows:
                        take(row)
                    done.update(_done_key(group, c) for c in todo_of[id(group)])
                    group_done(group, rows, seconds)

                todo_of = {id(g): todo for g, todo in remote}
                manifest["executor"] = dask.describe()
                write_manifest(manifest_path, manifest)
                dask_stats = dask.run(
                    remote, plan=slim_plan, entry_points=entry_points, cache=cache, out=out,
                    volume_for=volume_for, limits=limits, isolation=isolation,
                    on_rows=remote_rows)
                counts.references_rendered += dask_stats["references_rendered"]
                counts.cache_rejected.extend(dask_stats["cache_rejected"])
                for entry in dask_stats["cache_rejected"]:
                    print_rejected(entry)
                manifest["executor"] = dict(dask.describe(), tasks=_task_summary(dask_stats))
        manifest["status"] = "complete"
    except KeyboardInterrupt:
        manifest["status"] = "interrupted"
        raise
    except BaseException as exc:
        manifest["status"] = "failed"
        manifest["error"] = error_text(exc)
        raise
    finally:
        if executor is not None:
            executor.close()
        try:
            save(force=True)
        finally:
            stats = cache.stats()
            stats["hits"] += counts.cache_hits
            stats["misses"] += counts.cache_misses
            stats["rejected"] = stats.get("rejected", []) + counts.cache_rejected
            manifest["finished"] = _now()
            manifest["numba"] = numba_info()
            manifest["reference"]["cache"] = stats
            manifest["reference"]["rendered"] = refs.rendered + counts.references_rendered
            write_manifest(manifest_path, manifest)
    if not results_path.exists():
        write_results(results_path, results_frame(all_rows))
    result.results = read_results(results_path)
    result.references_rendered = refs.rendered + counts.references_rendered
    result.manifest = manifest
    return result


class _nothing:
    """A context manager that does nothing (progress=False)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None


def _task_summary(stats: dict[str, Any]) -> dict[str, Any]:
    """Counts and mean seconds per kind of Dask task, for the manifest."""
    out: dict[str, Any] = {k: stats[k] for k in ("group_tasks", "reference_tasks",
                                                  "reference_failures")}
    for kind in ("group", "reference"):
        times = [t for k, t in stats["task_seconds"] if k == kind]
        out[f"{kind}_seconds_total"] = round(sum(times), 3)
        out[f"{kind}_seconds_mean"] = round(sum(times) / len(times), 4) if times else None
    return out


#: Scratch folder of a run directory (the volumes handed to workers); removed at the end.
WORK_DIR = ".work"


def _failed_row(group: Group, case: Case, plan: Plan, error: str) -> dict[str, Any]:
    """The row of a case its worker could not finish (timed out, or the worker died)."""
    from vrbench.measuring import base_row

    row = base_row(group, case, plan)
    row.update(status=CaseStatus.FAILED.value, error=error)
    return row


def _drop_stale(rows: pd.DataFrame, plan: Plan, previous: dict[str, Any], registry, out: Path,
                rerun_changed: bool) -> pd.DataFrame:
    """``rows`` without those whose renderer changed since they ran (:mod:`vrbench.stale`);
    refused, naming the changes, when any of them ran and ``rerun_changed`` is off."""
    from vrbench.stale import find_stale_rows

    stale = find_stale_rows(rows, plan, previous, registry)
    if stale.ran and not rerun_changed:
        raise RunError(
            f"{out}: {stale.ran} finished case(s) ran with a renderer configuration the sweep "
            f"no longer resolves to ({stale.describe()}); resuming would mix the two in one "
            "table. Pass --rerun-changed to drop those rows and run their cases again with the "
            "current renderers, or start a new run (another --out, or --overwrite)")
    if stale and rerun_changed:
        previous.setdefault("rerun_changed", []).append(
            {"at": _now(), "rows_dropped": int(stale.mask.sum()), "changes": stale.changes})
    return rows[~stale.mask]


def _done_key(group: Group, case: Case) -> tuple:
    key = group.key(case)
    return case_key(dict(zip(("scenario", "renderer", "params", "view", "magnification",
                              "width", "height"), key, strict=True)))
