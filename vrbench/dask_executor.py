"""Running a sweep's groups on a Dask cluster (``vrbench run --executor dask``).

The unit of work is the one of the other executors: a (renderer, parameter point, scenario)
group, measured by :func:`vrbench.workers.run_group_task` (prepare once, warm up once, then
its cases). On a worker that may start processes (a Dask worker that is not daemonic) the
group runs in an :class:`vrbench.workers.IsolatedExecutor` worker process, with the run's
time limits, exactly as on one machine; otherwise in the Dask worker's own process, without
time limits.

References are their own tasks: the client looks every reference image a scenario's cases need
up in its reference cache, and submits one task per missing image; a group's task depends on
the references of its cases, which Dask hands to it. So no reference is computed twice in a
run, and the reference cache lives on the client alone.

The client alone writes the run directory. A worker measures into a scratch folder of its own
and sends the rows, the images' files and the reference images back; the client writes them
as tasks finish, and the runner checkpoints the results table after every group, so
``--resume`` works as in any run after the client, a worker or the scheduler dies. A worker
lost in the middle of a task has that task run again on another worker by the scheduler (its
rows come back once, from the run that finished).

A worker loads the volumes itself, from its own ``VRBENCH_DATA`` when that is set, else from
the client's data directory; the volume's identity (its data's sha256 among it) must match
the client's, or the group's cases fail saying so. A renderer the worker cannot load, or
that reports itself not installed there, gives ``skipped`` rows with the install hint and the
worker's host name.
"""

from __future__ import annotations

import dataclasses
import logging
import multiprocessing
import os
import shutil
import socket
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vrbench.planning import RunError

#: Seconds the client waits for a scheduler before giving up (``--scheduler``).
CONNECT_TIMEOUT_S = 5.0
#: Seconds a local cluster's workers may take to start.
LOCAL_START_TIMEOUT_S = 120.0

DASK_HINT = ("the Dask executor needs dask.distributed: pip install 'vrbench[dask]' (on the "
             "client and on every worker)")


class DaskSetupError(RunError):
    """The cluster cannot be used (no dask, unreachable scheduler, no workers, the scheduler
    lost during the run)."""


# -- what travels to the workers -----------------------------------------------------------------
@dataclass
class VolumeSource:
    """How a worker gets a scenario's volume: the scenario's ``data`` spec, the client's data
    directory and the identity the client found (``vrbench.reference_cache.volume_identity``)."""

    spec: Any
    client_data_dir: str
    identity: dict[str, Any]


@dataclass
class ReferenceTask:
    """One reference image to render: the case of ``group`` (its scenario) under ``plan``."""

    group: Any
    case: Any
    plan: Any
    entry_points: list | None
    volume: VolumeSource
    key: str


@dataclass
class ReferenceResult:
    """A rendered reference (``image``, its cache ``info`` and ``key_inputs``, the preview
    ``files``), or ``error`` (then the group renders or fails it itself)."""

    key: str
    image: Any = None
    info: dict[str, Any] | None = None
    key_inputs: dict[str, Any] | None = None
    files: list[tuple[str, bytes]] = field(default_factory=list)
    error: str | None = None
    worker: dict[str, Any] | None = None
    seconds: float = 0.0


@dataclass
class DaskGroupTask:
    """A group for a worker: the :class:`vrbench.workers.GroupTask` fields and the volume's
    source (the task's ``volume`` is filled in on the worker)."""

    task: Any                      # a GroupTask whose volume is None
    volume: VolumeSource
    limits: Any                    # vrbench.workers.TimeLimits
    isolation: bool


@dataclass
class DaskGroupResult:
    """What a worker sends back for a group: the :class:`vrbench.workers.GroupResult`, the
    files it wrote (paths relative to the run directory, bytes) and where it ran."""

    result: Any
    files: list[tuple[str, bytes]]
    worker: dict[str, Any]
    mode: str                      # "worker processes" or "in the Dask worker"
    seconds: float = 0.0


# -- the worker side ---------------------------------------------------------------------------
_STATE: dict[str, Any] = {}


def worker_site() -> dict[str, Any]:
    """This worker process: host, CPU, numba threads, pid, data directory, whether it may start
    processes, and the renderer plugins it has."""
    from vrbench.config import DATA_DIR_ENV
    from vrbench.workers import timing_site

    names: list[str] = []
    try:
        from vrbench.plugins import default_renderer_registry

        names = list(default_renderer_registry().names())
    except Exception:  # noqa: BLE001 - reported as no plugins
        pass
    site = timing_site()
    return {"host": site["worker_host"], "cpu": site["worker_cpu"],
            "threads": site["worker_threads"], "pid": os.getpid(),
            "cpu_count": os.cpu_count(), "data_dir": os.environ.get(DATA_DIR_ENV),
            "can_isolate": not multiprocessing.current_process().daemon,
            "renderers": names}


def _scratch(kind: str) -> Path:
    root = _STATE.get("scratch")
    if root is None or not Path(root).is_dir():
        root = Path(tempfile.mkdtemp(prefix="vrbench-dask-"))
        _STATE["scratch"] = root
    return Path(tempfile.mkdtemp(prefix=f"{kind}-", dir=root))


def _registry(entry_points):
    key = ("registry", repr(entry_points))
    if _STATE.get("registry_key") != key:
        from vrbench.plugins import RendererRegistry, default_renderer_registry

        _STATE["registry"] = (RendererRegistry(entry_points) if entry_points is not None
                              else default_renderer_registry())
        _STATE["registry_key"] = key
    return _STATE["registry"]


def worker_data_dir(source: VolumeSource) -> tuple[str, str]:
    """The data directory this worker uses for ``source`` and where that choice came from."""
    from vrbench.config import DATA_DIR_ENV

    own = os.environ.get(DATA_DIR_ENV)
    if own:
        return own, f"{DATA_DIR_ENV} on the worker"
    return source.client_data_dir, "the client's data directory"


def load_worker_volume(source: VolumeSource):
    """``(volume, identity)`` of ``source`` on this worker (the last one is kept in memory).

    Raises ``RuntimeError`` naming the worker, the data directory it looked in and what to
    do, when the volume cannot be loaded or differs from the client's.
    """
    from vrbench.measuring import error_text
    from vrbench.reference_cache import volume_identity

    wanted = source.identity.get("data_sha256")
    cached = _STATE.get("volume")
    if cached is not None and cached[1].get("data_sha256") == wanted and wanted:
        return cached
    from vrbench.datasets import load_volume

    data_dir, origin = worker_data_dir(source)
    host = socket.gethostname()
    try:
        volume = load_volume(source.spec, data_dir=data_dir)
    except Exception as exc:  # noqa: BLE001 - made into the cases' error
        raise RuntimeError(
            f"worker {host} cannot load the volume from its data directory {data_dir} "
            f"({origin}): {error_text(exc)}. Give the worker the datasets: set VRBENCH_DATA "
            "in its environment to a folder holding them (e.g. `vrbench datasets fetch NAME` "
            "there), or mount the client's data directory at the same path") from None
    identity = volume_identity(volume)
    if wanted and identity.get("data_sha256") != wanted:
        raise RuntimeError(
            f"worker {host}'s copy of the volume (data directory {data_dir}, {origin}) differs "
            f"from the client's (data sha256 {str(identity.get('data_sha256'))[:12]} against "
            f"{wanted[:12]}); give every machine the same dataset files")
    _STATE["volume"] = (volume, identity)
    return volume, identity


def _collect_files(root: Path) -> list[tuple[str, bytes]]:
    return [(p.relative_to(root).as_posix(), p.read_bytes())
            for p in sorted(root.rglob("*")) if p.is_file()]


def run_reference_task(task: ReferenceTask) -> ReferenceResult:
    """Render one reference image on this worker; never raises (the error is returned)."""
    from vrbench.measuring import error_text, make_camera
    from vrbench.reference_cache import ReferenceCache
    from vrbench.references import RunReferences

    started = time.perf_counter()
    site = worker_site_brief()
    scratch = _scratch("reference")
    try:
        volume, vol_id = load_worker_volume(task.volume)
        registry = _registry(task.entry_points)
        refs = _STATE.get("references")
        if refs is None or refs.plan.reference_params != task.plan.reference_params \
                or refs.plan.reference_renderer != task.plan.reference_renderer \
                or refs.registry is not registry:
            refs = RunReferences(task.plan, registry, None, scratch)
            _STATE["references"] = refs  # keeps the prepared reference renderer
        refs.cache = ReferenceCache(scratch / "cache", report=False)
        refs.out = scratch / "out"
        camera = make_camera(task.group.scenario, volume, task.case.direction,
                             task.case.magnification)
        image, key = refs.get(task.group, volume, vol_id, task.case, camera)
        if key != task.key:
            # the worker's reference renderer (or its sources) differs from the client's
            return ReferenceResult(task.key, error=(
                f"worker {site['host']} computed reference key {key[:12]}, the client "
                f"{task.key[:12]}: its vrbench or reference renderer differs from the "
                "client's"), worker=site, seconds=time.perf_counter() - started)
        import json

        info_path = next((scratch / "cache").rglob(f"{key}.json"))
        info = json.loads(info_path.read_text())
        key_inputs = info.pop("key_inputs", None)
        files = _collect_files(refs.out) if refs.out.is_dir() else []
        return ReferenceResult(key, image, info, key_inputs, files, worker=site,
                               seconds=time.perf_counter() - started)
    except Exception as exc:  # noqa: BLE001 - the group retries it and records the error
        return ReferenceResult(task.key, error=error_text(exc), worker=site,
                               seconds=time.perf_counter() - started)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def worker_site_brief() -> dict[str, Any]:
    """Host, CPU, threads and pid of this worker process."""
    from vrbench.workers import timing_site

    site = timing_site()
    return {"host": site["worker_host"], "cpu": site["worker_cpu"],
            "threads": site["worker_threads"], "pid": os.getpid()}


def _worker_unavailable(group, registry) -> str | None:
    """Why the renderer of ``group`` cannot run on this worker (its hint), else None."""
    from vrbench.planning import renderer_unavailable
    from vrbench.plugins import PluginError

    host = socket.gethostname()
    if group.renderer not in registry.names():
        return (f"renderer {group.renderer!r} is not installed on worker {host}: install its "
                "plugin there (the same `pip install` as on the client), then restart the "
                "worker")
    try:
        cls = registry.get(group.renderer)
    except PluginError:
        if not _module_present(registry, group.renderer):
            return (f"renderer {group.renderer!r}'s module is not installed on worker "
                    f"{host}: install its plugin there (the same `pip install` as on the "
                    "client), then restart the worker")
        return None  # broken, not absent: its cases fail with the load error, as in process
    reason = renderer_unavailable(cls)
    return None if reason is None else f"{reason} (on worker {host})"


def _module_present(registry, name: str) -> bool:
    """Whether the module of plugin ``name``'s entry point can be found here."""
    import importlib.util

    try:
        module = registry.record(name).value.partition(":")[0].strip()
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False
    except Exception:  # noqa: BLE001 - a collision or odd value: not "absent"
        return True


def run_dask_group_task(task: DaskGroupTask, *references: ReferenceResult) -> DaskGroupResult:
    """Measure a group on this worker; its rows, images and counts go back to the client.

    ``references`` are the group's reference images, rendered by reference tasks; a reference
    that failed there is rendered (or fails) here as it would in process.
    """
    from vrbench.reference_cache import ReferenceCache
    from vrbench.runner import _failed_row
    from vrbench.workers import GroupResult, IsolatedExecutor, run_group_task

    started = time.perf_counter()
    site = worker_site_brief()
    scratch = _scratch("group")
    out, ref_dir = scratch / "out", scratch / "references"
    job = task.task
    group = job.group
    try:
        registry = _registry(job.entry_points)
        reason = _worker_unavailable(group, registry)
        if reason is not None:
            group = dataclasses.replace(group, unavailable=reason)
        volume = vol_id = None
        volume_error = None
        if reason is None:
            try:
                volume, vol_id = load_worker_volume(task.volume)
            except RuntimeError as exc:
                volume_error = str(exc)
        cache = ReferenceCache(ref_dir, report=False)
        for ref in references:
            if ref is not None and ref.error is None and ref.image is not None:
                cache.put(ref.key, ref.image, ref.info, key_inputs=ref.key_inputs)
        job = dataclasses.replace(job, group=group, out=str(out), reference_dir=str(ref_dir),
                                  environ=None)
        isolate = task.isolation and not multiprocessing.current_process().daemon
        if volume_error is not None:
            rows = []
            for case in job.todo:
                rows.append(_failed_row(group, case, job.plan, f"volume: {volume_error}"))
            result, mode = GroupResult(rows), "none"
        elif isolate and reason is None:
            executor = _STATE.get("isolated")
            if executor is None or executor.limits != task.limits:
                executor = IsolatedExecutor(task.limits, work_dir=Path(_scratch("volumes")))
                _STATE["isolated"] = executor
            job = dataclasses.replace(job, volume=executor.volume_handle(volume, vol_id),
                                      volume_id=vol_id)
            result = executor.run(job, failed_row=lambda case, error: _failed_row(
                group, case, job.plan, error))
            mode = "worker processes"
        else:
            job = dataclasses.replace(job, volume=volume, volume_id=vol_id)
            result = run_group_task(job, registry=registry)
            mode = "in the Dask worker"
        from vrbench.workers import timing_site

        here = timing_site()
        for row in result.rows:
            for k, v in here.items():
                row.setdefault(k, v)  # rows the executor made (a timeout) say where, too
        files = _collect_files(out) if out.is_dir() else []
        return DaskGroupResult(result, files, site, mode, time.perf_counter() - started)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


# -- the client side ---------------------------------------------------------------------------
def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise DaskSetupError(DASK_HINT) from None
    return distributed


class DaskExecutor:
    """A Dask client for a run: a :class:`distributed.LocalCluster` of ``workers`` processes,
    or the cluster whose scheduler is at ``scheduler``.

    Each worker of a local cluster runs one task at a time (timings of two groups measured at
    once in one process would disturb each other) and its renderers use
    ``threads_per_worker`` threads (``NUMBA_NUM_THREADS``, ``OMP_NUM_THREADS``).
    """

    def __init__(self, *, scheduler: str | None = None, workers: int | None = None,
                 threads_per_worker: int | None = None, data_dir=None,
                 connect_timeout: float = CONNECT_TIMEOUT_S):
        self.scheduler = scheduler
        self.n_workers = workers
        self.threads_per_worker = threads_per_worker
        self.data_dir = str(data_dir) if data_dir is not None else None
        self.connect_timeout = connect_timeout
        self.cluster = None
        self.client = None
        self.workers_seen: dict[str, dict[str, Any]] = {}

    def __enter__(self) -> DaskExecutor:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def start(self) -> None:
        """Connect to the scheduler, or start the local cluster; raise
        :class:`DaskSetupError` (unreachable scheduler, no workers) within seconds."""
        distributed = _import_distributed()
        import dask

        if self.scheduler and self.n_workers:
            raise DaskSetupError("--scheduler and --workers exclude each other: --workers N "
                                 "starts a local cluster, --scheduler uses a running one")
        if self.scheduler:
            address = self.scheduler
            if "://" not in address:
                address = f"tcp://{address}"
            try:
                with dask.config.set({"distributed.comm.timeouts.connect":
                                      f"{self.connect_timeout}s"}):
                    self.client = distributed.Client(address, timeout=self.connect_timeout,
                                                     set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise DaskSetupError(
                    f"cannot reach the Dask scheduler at {self.scheduler} within "
                    f"{self.connect_timeout:g} s ({type(exc).__name__}: "
                    f"{' '.join(str(exc).split())[:200]}). Check the address and that "
                    "`dask scheduler` runs there, or use --workers N for a local cluster "
                    "instead") from None
            if not self.client.scheduler_info().get("workers"):
                try:
                    self.client.wait_for_workers(1, timeout=self.connect_timeout * 6)
                except (TimeoutError, OSError):
                    self.close()
                    raise DaskSetupError(
                        f"the Dask scheduler at {self.scheduler} has no workers; start some "
                        f"with `dask worker {self.scheduler}` on machines where vrbench and "
                        "the renderer plugins are installed") from None
        else:
            n = int(self.n_workers or os.cpu_count() or 1)
            threads = int(self.threads_per_worker or 1)
            if n < 1 or threads < 1:
                raise DaskSetupError("--workers and --threads-per-worker must be at least 1")
            env = {"NUMBA_NUM_THREADS": str(threads), "OMP_NUM_THREADS": str(threads)}
            if self.data_dir:
                env["VRBENCH_DATA"] = self.data_dir
            # non-daemonic workers may start the isolated worker processes (time limits)
            with dask.config.set({"distributed.worker.daemon": False}):
                self.cluster = distributed.LocalCluster(
                    n_workers=n, threads_per_worker=1, processes=True,
                    dashboard_address=None, env=env,
                    silence_logs=logging.CRITICAL)
            self.client = distributed.Client(self.cluster, set_as_default=False)
            self.client.wait_for_workers(n, timeout=LOCAL_START_TIMEOUT_S)
        self.refresh_workers()

    def close(self) -> None:
        """Close the client (and the local cluster, when this executor started it)."""
        client, self.client = self.client, None
        cluster, self.cluster = self.cluster, None
        for thing in (client, cluster):
            if thing is not None:
                try:
                    thing.close()
                except Exception:  # noqa: BLE001 - closing after a failure is best effort
                    pass

    def refresh_workers(self) -> dict[str, dict[str, Any]]:
        """Ask every current worker where it runs (:func:`worker_site`); remembered in
        :attr:`workers_seen` by address."""
        try:
            sites = self.client.run(worker_site)
        except Exception:  # noqa: BLE001 - a worker leaving as we ask
            sites = {}
        info = self.client.scheduler_info().get("workers", {})
        for address, site in sites.items():
            entry = dict(site, address=address, nthreads=info.get(address, {}).get("nthreads"))
            self.workers_seen[address] = entry
        return sites

    def describe(self) -> dict[str, Any]:
        """The manifest's ``executor`` entry: the cluster, its workers, and the hosts whose
        cores several workers shared."""
        by_host: dict[str, list[str]] = {}
        for address, w in self.workers_seen.items():
            by_host.setdefault(w.get("host") or "?", []).append(address)
        shared = {h: a for h, a in by_host.items() if len(a) > 1}
        out = {"kind": "dask", "scheduler": self.scheduler or (
            self.cluster.scheduler_address if self.cluster else None),
            "local_cluster": self.cluster is not None,
            "workers": sorted(self.workers_seen.values(), key=lambda w: w["address"]),
            "hosts": sorted(by_host), "shared_hosts": shared}
        if shared:
            out["shared_note"] = (
                "several workers ran at once on " + ", ".join(sorted(shared)) + ": their "
                "frame times shared those cores and are not comparable with a quiet "
                "machine's; compare rows of one host only")
        return out

    # -- running ----------------------------------------------------------------------------
    def run(self, work: list[tuple[Any, list]], *, plan, entry_points, cache, out: Path,
            volume_for: Callable, limits, isolation: bool,
            on_rows: Callable[[Any, list[dict[str, Any]], float | None], None],
            on_submit: Callable[[Any], None] | None = None,
            on_reference: Callable[[ReferenceResult], None] | None = None) -> dict[str, Any]:
        """Run the groups of ``work`` (``(group, todo)``) on the cluster.

        ``volume_for(group)`` is the runner's ``(volume, identity, error)``; ``cache`` the
        client's :class:`vrbench.reference_cache.ReferenceCache`. Each group's rows are passed
        to ``on_rows(group, rows, seconds)`` (the task's time on its worker, None when it did
        not finish) as its task finishes, after its files were written under
        ``out``; a group whose task could not finish (its workers kept dying) gets ``failed``
        rows. Returns counts for the manifest (references rendered, cache hits and misses,
        per-task times).
        """
        from distributed import as_completed

        from vrbench.measuring import error_text, make_camera
        from vrbench.reference_cache import key_of_inputs, reference_key_inputs, renderer_version
        from vrbench.runner import _failed_row
        from vrbench.workers import GroupTask

        client = self.client
        stats = {"references_rendered": 0, "reference_tasks": 0, "group_tasks": 0,
                 "cache_hits": 0, "cache_misses": 0, "cache_rejected": [],
                 "task_seconds": [], "reference_failures": 0}
        ref_cls = None
        if plan.reference_off is None:  # a timing-only run has no reference tasks
            try:
                from vrbench.plugins import RendererRegistry, default_renderer_registry

                registry = (RendererRegistry(entry_points) if entry_points is not None
                            else default_renderer_registry())
                ref_cls = registry.get(plan.reference_renderer)
                ref_version = renderer_version(ref_cls)
            except Exception:  # noqa: BLE001 - each group then renders or fails the reference
                ref_cls = None
        ref_futures: dict[str, Any] = {}
        ref_images: dict[str, Any] = {}
        futures = {}
        priority = len(work) + 1
        for group, todo in work:
            volume, vol_id, vol_error = volume_for(group)
            source = VolumeSource(group.scenario.data, self.data_dir or "", vol_id or {})
            deps = []
            if ref_cls is not None:
                for case in todo:
                    try:
                        camera = make_camera(group.scenario, volume, case.direction,
                                             case.magnification)
                        inputs = reference_key_inputs(
                            scenario=group.scenario, volume_id=vol_id,
                            camera=camera.describe(), width=case.width, height=case.height,
                            renderer=plan.reference_renderer, params=plan.reference_params,
                            renderer_version=ref_version)
                    except Exception:  # noqa: BLE001 - the group meets the same error
                        continue
                    key = key_of_inputs(inputs)
                    if key in ref_futures:
                        deps.append(ref_futures[key])
                        continue
                    hit = cache.get(key, shape=(case.height, case.width, 4))
                    if hit is not None:
                        ref_images[key] = client.scatter(
                            ReferenceResult(key, hit[0], hit[1], inputs), hash=False)
                        ref_futures[key] = ref_images[key]
                        stats["cache_hits"] += 1
                    else:
                        stats["cache_misses"] += 1
                        stats["reference_tasks"] += 1
                        ref_futures[key] = client.submit(
                            run_reference_task,
                            ReferenceTask(group, case, plan, entry_points, source, key),
                            key=f"vrbench-reference-{key[:16]}", pure=False,
                            priority=priority + 1)
                        futures[ref_futures[key]] = ("reference", key)
                    deps.append(ref_futures[key])
            job = GroupTask(group, todo, plan, entry_points, None, vol_id, str(out), None, None)
            fut = client.submit(run_dask_group_task,
                                DaskGroupTask(job, source, limits, isolation), *deps,
                                key=f"vrbench-group-{len(futures)}-{group.renderer}",
                                pure=False, priority=priority)
            priority -= 1
            stats["group_tasks"] += 1
            futures[fut] = ("group", (group, todo))
            if on_submit:
                on_submit(group)

        for fut in as_completed(list(futures), loop=client.loop):
            seconds = None
            kind, what = futures.pop(fut)
            try:
                value = fut.result()
                error = None
            except Exception as exc:  # noqa: BLE001 - KilledWorker, a lost scheduler, a bug
                value, error = None, exc
            if kind == "reference":
                if value is None:
                    continue  # the group task fails with the same error, or renders it
                if value.error is not None:
                    stats["reference_failures"] += 1
                    continue
                cache.put(value.key, value.image, value.info, key_inputs=value.key_inputs)
                _write_files(out, value.files)
                stats["references_rendered"] += 1
                stats["task_seconds"].append(("reference", value.seconds))
                self._remember(value.worker)
                if on_reference:
                    on_reference(value)
                fut.release()
                continue
            group, todo = what
            if value is None:
                if _scheduler_lost(client, error):
                    raise DaskSetupError(
                        f"lost the Dask scheduler ({error_text(error)}); the finished groups "
                        "are saved: finish the run with --resume once the cluster is back")
                rows = [dict(_failed_row(group, case, plan, f"WorkerDied: the Dask task of "
                                         f"this group did not finish: {error_text(error)}"),
                             worker_host=None, worker_cpu=None, worker_threads=None)
                        for case in todo]
            else:
                _write_files(out, value.files)
                rows = value.result.rows
                stats["references_rendered"] += value.result.references_rendered
                stats["cache_rejected"].extend(value.result.cache_rejected)
                stats["task_seconds"].append(("group", value.seconds))
                self._remember(value.worker, mode=value.mode)
                seconds = value.seconds
            on_rows(group, rows, seconds)
        self.refresh_workers()
        return stats

    def _remember(self, site: dict[str, Any] | None, mode: str | None = None) -> None:
        """Note a worker process that sent a result (a restarted one has a new pid)."""
        if not site:
            return
        for w in self.workers_seen.values():
            if w.get("pid") == site.get("pid") and w.get("host") == site.get("host"):
                if mode:
                    w["mode"] = mode
                return
        address = f"{site.get('host')}:pid{site.get('pid')}"
        self.workers_seen.setdefault(address, dict(site, address=address, mode=mode))


def _write_files(out: Path, files: list[tuple[str, bytes]]) -> None:
    """Write a worker's files under ``out`` (atomically, each)."""
    for rel, data in files:
        path = out / rel
        if ".." in Path(rel).parts or Path(rel).is_absolute():
            raise RuntimeError(f"a worker sent a file outside the run directory: {rel}")
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_bytes(data)
        os.replace(tmp, path)


def _scheduler_lost(client, error) -> bool:
    from concurrent.futures import CancelledError

    status = getattr(client, "status", "running")
    return isinstance(error, CancelledError) or status not in ("running", "connecting")
