"""Running a group of cases in a worker process, with time limits.

:func:`run_group_task` is the unit of work: one :class:`GroupTask` (the pending cases of one
(renderer, parameter point, scenario) and everything needed to measure them) in, a
:class:`GroupResult` (its result rows) out. It runs anywhere the task can be unpickled: in this
process (``--no-isolation``), in a worker process of :class:`IsolatedExecutor`, or in another
executor.

:class:`IsolatedExecutor` runs each group in a fresh worker process that lives for the group
(so ``compile_s`` is the group's warm-up, as in process) and watches it:

- a case that runs past its time limit, or a group past its group limit, is ended by killing
  the worker; the case is recorded ``failed`` with the reason;
- a worker that dies (a segfault, ``os._exit``, an exception that escaped) fails the case it
  was running with the exit code or signal;
- the cases after the failed one go to a new worker, so one bad case costs only itself;
- a ``KeyboardInterrupt`` in this process kills the worker at once (even inside a numba kernel,
  which does not see signals) and propagates; the rows finished so far are kept.

The volume reaches the worker as a read-only memory-mapped ``.npy`` file written once per
scenario (:meth:`IsolatedExecutor.volume_file`), never pickled.

Workers are started with the ``forkserver`` method: the server is a fresh single-threaded
process that imports numpy, numba and vrbench once, and each worker is a fork of it. A plain
``fork`` of the run process would copy a process that may hold other threads (rich's progress
refresh thread, numba's thread pool after an in-process render) and their locks, which is
unsafe; ``spawn`` would pay an interpreter start and the imports for every group. numba's
on-disk cache (``cache=True`` kernels) is shared by every worker, as it is by separate runs.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import signal
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: Per-case time limit (seconds) when neither the sweep nor ``--case-timeout`` sets one.
#: A case is ``repeats`` frames plus, on a cache miss, one reference render; the limit is
#: there to catch a case that never ends, so it is generous rather than tight.
DEFAULT_CASE_TIMEOUT_S = 600.0

#: Modules the forkserver imports once, so that each worker starts with them loaded (the
#: metrics' and image writers' libraries included: a worker would otherwise import them in its
#: first case, inside that case's time limit). One that fails to import is skipped.
PRELOAD_MODULES = ["numpy", "numba", "scipy.ndimage", "skimage.metrics", "flip_evaluator",
                   "OpenImageIO", "vrbench.measuring", "vrbench.metrics", "vrbench.imageio",
                   "vrbench.references", "vrbench.plugins", "vrbench.workers"]


@dataclass
class TimeLimits:
    """Time limits of a group's work, in seconds.

    ``case_s`` bounds each step: a group's set-up (``prepare`` and the warm-up render, with its
    compilation) and each case after it. ``group_s`` bounds the whole group (None: no bound
    beyond the per-step one).
    """

    case_s: float = DEFAULT_CASE_TIMEOUT_S
    group_s: float | None = None

    def describe(self) -> dict[str, Any]:
        """JSON-friendly form, recorded in the run manifest."""
        return {"case_s": self.case_s, "group_s": self.group_s}


@dataclass
class VolumeHandle:
    """A volume as a worker receives it: a ``.npy`` file and the :class:`Volume` fields."""

    path: str
    fields: dict[str, Any]
    identity: dict[str, Any]

    def open(self):
        """The :class:`vrbench.volume.Volume`, its data a read-only memory map of the file.

        The run process validated the volume when it loaded it, so the checks of
        ``Volume.__post_init__`` (a pass over every voxel) are not repeated here.
        """
        from vrbench.volume import Volume

        data = np.asarray(np.load(self.path, mmap_mode="r"))
        vol = object.__new__(Volume)
        for name, value in dict(self.fields, data=data).items():
            object.__setattr__(vol, name, value)
        return vol


@dataclass
class GroupTask:
    """Everything needed to measure the pending cases of one group, picklable.

    ``plan`` carries the reference renderer, its parameters and the sweep hash (its ``groups``
    are left out); ``entry_points`` are the registry's explicit entry points (None: the
    installed plugins).
    """

    group: Any
    todo: list
    plan: Any
    entry_points: list | None
    volume: VolumeHandle | Any          # a VolumeHandle, or the Volume itself in process
    volume_id: dict[str, Any] | None
    out: str
    reference_dir: str | None
    #: The run process's environment when the task was made; a worker adopts it (a forkserver
    #: keeps the environment it started with). None: leave the worker's own.
    environ: dict[str, str] | None = None


@dataclass
class GroupResult:
    """What :func:`run_group_task` produced: result rows and reference-cache counts."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    references_rendered: int = 0
    cache_hits: int = 0
    cache_misses: int = 0
    #: cache entries refused on read (damaged or recording a failure), as ReferenceCache says
    cache_rejected: list[str] = field(default_factory=list)

    def add(self, other: GroupResult) -> None:
        """Add the counts of ``other`` (its rows are the caller's to keep)."""
        self.references_rendered += other.references_rendered
        self.cache_hits += other.cache_hits
        self.cache_misses += other.cache_misses
        self.cache_rejected.extend(other.cache_rejected)


def run_group_task(task: GroupTask, *, registry=None, references=None,
                   on_start: Callable[[int], None] | None = None,
                   on_row: Callable[[dict[str, Any]], None] | None = None) -> GroupResult:
    """Measure the cases of ``task``: a group in, its rows out; never raises for a case.

    ``registry`` and ``references`` (a :class:`vrbench.references.RunReferences`) are reused
    when given (in process), else built from the task. ``on_start(i)`` is called before case
    ``task.todo[i]`` (after the group's set-up), ``on_row(row)`` after each row.
    """
    from vrbench.measuring import measure_group
    from vrbench.reference_cache import ReferenceCache
    from vrbench.references import RunReferences

    if registry is None:
        from vrbench.plugins import RendererRegistry

        registry = RendererRegistry(task.entry_points)
    volume = task.volume.open() if isinstance(task.volume, VolumeHandle) else task.volume
    own_refs = references is None
    if own_refs:
        references = RunReferences(task.plan, registry,
                                   ReferenceCache(task.reference_dir, report=False),
                                   Path(task.out))
    before = (references.rendered, references.cache.hits, references.cache.misses,
              len(references.cache.rejected))

    def volume_for(_group):
        return volume, task.volume_id, None

    site = timing_site()

    def stamped(row):
        row.update(site)
        if on_row:
            on_row(row)

    rows = measure_group(task.group, task.todo, task.plan, registry, volume_for, references,
                         Path(task.out), lambda: None, stamped, on_start=on_start)
    return GroupResult(rows, references.rendered - before[0],
                       references.cache.hits - before[1], references.cache.misses - before[2],
                       list(references.cache.rejected[before[3]:]))


#: Row columns saying where a case was timed (:func:`timing_site`).
SITE_COLUMNS = ("worker_host", "worker_cpu", "worker_threads")


def timing_site() -> dict[str, Any]:
    """Where this process times cases: ``worker_host`` (host name), ``worker_cpu`` (CPU
    model) and ``worker_threads`` (numba's thread count here)."""
    import platform

    from vrbench.results import cpu_model

    try:
        import numba

        threads = int(numba.get_num_threads())
    except ImportError:
        threads = None
    return {"worker_host": platform.node(), "worker_cpu": cpu_model(), "worker_threads": threads}


# -- the worker process -------------------------------------------------------------------------
def _exit_when_parent_goes(conn) -> None:
    """Block on the pipe; when the run process is gone (EOF), end this worker at once."""
    try:
        while True:
            conn.recv()
    except (EOFError, OSError):
        os._exit(70)


def _worker_main(conn, task: GroupTask) -> None:
    """Worker process body: run the task, streaming events to the run process."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the run process decides when to stop
    if task.environ is not None:
        os.environ.clear()
        os.environ.update(task.environ)
    lock = threading.Lock()

    def send(*message) -> None:
        with lock:
            conn.send(message)

    threading.Thread(target=_exit_when_parent_goes, args=(conn,), daemon=True).start()
    try:
        result = run_group_task(task, on_start=lambda i: send("start", i),
                                on_row=lambda row: send("row", row))
        send("end", dataclasses.replace(result, rows=[]))
    except BaseException as exc:  # noqa: BLE001 - reported to the run process, then exit
        from vrbench.measuring import error_text

        try:
            send("crash", error_text(exc))
        finally:
            os._exit(71)
    conn.close()


def describe_exit(exitcode: int | None) -> str:
    """A worker's end in words: ``killed by signal SIGSEGV`` or ``exited with code 3``."""
    if exitcode is None:
        return "did not exit"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = str(-exitcode)
        return f"killed by signal {name}"
    return f"exited with code {exitcode}"


class IsolatedExecutor:
    """Runs each group's cases in worker processes under :class:`TimeLimits`.

    Use as a context manager; it owns a scratch folder (``work_dir``, default a temporary
    folder) for the volumes' ``.npy`` files and removes what it wrote (and the folder, when
    empty) on exit.
    """

    def __init__(self, limits: TimeLimits, *, work_dir: str | os.PathLike | None = None,
                 poll_s: float = 0.2):
        self.limits = limits
        self.poll_s = poll_s
        self.work_dir = Path(work_dir) if work_dir is not None else Path(
            tempfile.mkdtemp(prefix="vrbench-work-"))
        self._volume_files: dict[str, Path] = {}
        self._ctx = multiprocessing.get_context("forkserver")
        self._ctx.set_forkserver_preload(PRELOAD_MODULES)
        self._proc = None

    def __enter__(self) -> IsolatedExecutor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Kill a worker still running and remove the volume files."""
        self._kill()
        for path in self._volume_files.values():
            path.unlink(missing_ok=True)
        self._volume_files.clear()
        try:
            self.work_dir.rmdir()  # when empty
        except OSError:
            pass

    def volume_handle(self, volume, identity: dict[str, Any]) -> VolumeHandle:
        """``volume`` as a read-only ``.npy`` file (one volume's file kept at a time)."""
        key = str(identity.get("sha256") or id(volume))
        if key not in self._volume_files:
            for path in self._volume_files.values():
                path.unlink(missing_ok=True)
            self._volume_files.clear()
            self.work_dir.mkdir(parents=True, exist_ok=True)
            path = self.work_dir / f"volume-{os.getpid()}-{len(key)}-{key[:16]}.npy"
            tmp = path.with_suffix(".tmp.npy")
            np.save(tmp, volume.data)
            os.replace(tmp, path)
            self._volume_files[key] = path
        fields = {f.name: getattr(volume, f.name) for f in dataclasses.fields(volume)
                  if f.name != "data"}
        return VolumeHandle(str(self._volume_files[key]), fields, identity)

    def _kill(self) -> None:
        proc, self._proc = self._proc, None
        if proc is None or proc.pid is None:  # never started
            return
        if proc.is_alive():
            proc.kill()
        proc.join(5)

    def run(self, task: GroupTask, *, failed_row: Callable[[Any, str], dict[str, Any]],
            on_row: Callable[[dict[str, Any]], None] | None = None) -> GroupResult:
        """Measure ``task``'s cases in workers; every case ends as a row (ok or failed).

        ``failed_row(case, error)`` makes the row of a case the worker could not finish.
        Raises only ``KeyboardInterrupt`` (after killing the worker); rows finished before it
        were passed to ``on_row``.
        """
        total = GroupResult()
        remaining = list(task.todo)
        group_deadline = (time.monotonic() + self.limits.group_s
                          if self.limits.group_s is not None else None)

        def emit(row):
            total.rows.append(row)
            if on_row:
                on_row(row)

        while remaining:
            sub = dataclasses.replace(task, todo=remaining)
            done, current, outcome, reason = self._run_one(sub, emit, group_deadline, total)
            remaining = remaining[done:]
            if outcome == "end" or not remaining:
                break
            if current is None:
                # set-up failed: prepare or the warm-up never finished; no case can run
                for case in remaining:
                    emit(failed_row(case, f"prepare or warm-up render: {reason}"))
                break
            emit(failed_row(remaining[0], reason))
            remaining = remaining[1:]
            if outcome == "group-timeout":
                for case in remaining:
                    emit(failed_row(case, reason))
                break
        return total

    def _run_one(self, task, emit, group_deadline, total):
        """One worker over ``task.todo``: ``(rows done, index in flight or None, outcome,
        reason)``; outcome is ``end``, ``timeout``, ``group-timeout`` or ``died``."""
        parent, child = self._ctx.Pipe(duplex=True)
        proc = self._ctx.Process(target=_worker_main, args=(child, task), daemon=True,
                                 name=f"vrbench-worker {task.group.renderer}")
        self._proc = proc
        try:
            proc.start()
            child.close()
            done, current = 0, None
            step_start = time.monotonic()
            case_s = self.limits.case_s
            while True:
                now = time.monotonic()
                if current is None and done:
                    current = done  # between cases: the next one is in flight
                if now - step_start > case_s:
                    what = "the case" if current is not None else "the group's set-up"
                    return done, current, "timeout", (
                        f"TimeoutError: {what} ran past the time limit of {case_s:g} s "
                        "(--case-timeout, sweep case_timeout_s); its worker was killed")
                if group_deadline is not None and now > group_deadline:
                    return done, done, "group-timeout", (
                        f"TimeoutError: the group ran past its time limit of "
                        f"{self.limits.group_s:g} s (--group-timeout, sweep group_timeout_s)")
                wait = case_s - (now - step_start)
                if group_deadline is not None:
                    wait = min(wait, group_deadline - now)
                if not parent.poll(max(0.0, min(self.poll_s, wait))):
                    if not proc.is_alive():
                        proc.join(1)
                        if parent.poll(0):
                            continue  # the last messages arrived as it exited
                        return done, current, "died", (
                            f"WorkerDied: the worker process {describe_exit(proc.exitcode)}")
                    continue
                try:
                    kind, payload = parent.recv()
                except (EOFError, OSError):
                    proc.join(5)
                    return done, current, "died", (
                        f"WorkerDied: the worker process {describe_exit(proc.exitcode)}")
                if kind == "start":
                    current, step_start = payload, time.monotonic()
                elif kind == "row":
                    emit(payload)
                    done += 1
                    current, step_start = None, time.monotonic()
                elif kind == "end":
                    total.add(payload)
                    proc.join(5)
                    return done, None, "end", ""
                elif kind == "crash":
                    proc.join(5)
                    return done, current, "died", f"WorkerDied: {payload}"
        finally:
            self._kill()
            parent.close()
