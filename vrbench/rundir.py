"""A run directory's lock and identity.

:class:`RunLock` makes one ``vrbench run`` the only writer of a run directory: an exclusive
``fcntl`` lock on ``OUT/.lock``, held for the whole run, with the holder's pid written in the
file so that a refused second writer can name it. The operating system releases the lock when
its holder dies, however it dies, so a manifest still saying ``running`` while nobody holds the
lock belongs to a run that was killed.

:func:`run_identity` is what a run directory's rows were measured under: the resolved sweep
(every field, defaults filled in), the resolved contents of every scenario it names, the
renderer and view/size selection, ``--quick`` and the reference renderer with its parameters.
``--resume`` continues only a run of the same identity (:func:`identity_changes` says what
differs otherwise), so one table never mixes rows of two different sweeps.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
from pathlib import Path
from typing import Any

from vrbench.results import canonical_json

LOCK_FILE = ".lock"


class RunDirectoryBusy(RuntimeError):
    """Another process holds the run directory's lock."""


class RunLock:
    """An exclusive lock on a run directory (``OUT/.lock``), released by :meth:`release`."""

    def __init__(self, out: str | os.PathLike):
        self.path = Path(out) / LOCK_FILE
        self._fd: int | None = None

    def acquire(self) -> RunLock:
        """Take the lock or raise :class:`RunDirectoryBusy` naming the holder's pid."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "unknown"
            finally:
                os.close(fd)
            raise RunDirectoryBusy(
                f"{self.path.parent} is in use by another vrbench run (pid {holder}); wait for "
                "it to finish (or stop it), or choose another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        """Release the lock (the file stays; its pid is stale once unlocked)."""
        fd, self._fd = self._fd, None
        if fd is not None:
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def run_identity(plan, *, renderers=None, selection=None) -> dict[str, Any]:
    """The identity of a run of ``plan`` (JSON-friendly): what its rows depend on.

    Scenario contents are resolved (defaults filled in), so editing a scenario file changes
    the identity and moving one without editing it does not.
    """
    from vrbench.sweep import NOT_MEASURED_FIELDS

    sweep = plan.sweep
    # scenarios by the name the sweep gives them (its text), not their absolute path
    written = {str(p): str(text) for text, p in zip(sweep.scenarios, sweep.scenario_paths(),
                                                     strict=True)}
    scenarios = {text: None for text in written.values()}
    for group in plan.groups:
        name = written.get(str(group.scenario_file), str(group.scenario_file))
        if scenarios.get(name) is None:
            scenarios[name] = group.scenario.model_dump(mode="json")
    return {
        "sweep": sweep.model_dump(mode="json", exclude=set(NOT_MEASURED_FIELDS)),
        "scenarios": scenarios,
        "renderers": sorted(renderers) if renderers else None,
        "selection": selection.describe() if selection is not None else None,
        "quick": bool(plan.quick),
        "reference": {"renderer": plan.reference_renderer, "params": plan.reference_params},
    }


def identity_hash(identity: dict[str, Any]) -> str:
    """sha256 of the identity's canonical JSON."""
    return hashlib.sha256(canonical_json(identity).encode()).hexdigest()


def identity_changes(old: Any, new: Any, path: str = "", limit: int = 8) -> list[str]:
    """The paths where two identities differ, e.g. ``scenarios.shell.toml.classification``."""
    out: list[str] = []

    def walk(a, b, where):
        if len(out) >= limit:
            return
        if isinstance(a, dict) and isinstance(b, dict):
            for key in sorted(set(a) | set(b), key=str):
                here = f"{where}.{key}" if where else str(key)
                if key not in a:
                    out.append(f"{here} (added)")
                elif key not in b:
                    out.append(f"{here} (removed)")
                else:
                    walk(a[key], b[key], here)
        elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
            for i, (x, y) in enumerate(zip(a, b, strict=True)):
                walk(x, y, f"{where}[{i}]")
        elif canonical_json(a) != canonical_json(b):
            out.append(f"{where or 'everything'}: {_short(a)} -> {_short(b)}")

    walk(old, new, path)
    return out


def _short(value: Any, n: int = 60) -> str:
    text = canonical_json(value)
    return text if len(text) <= n else text[: n - 3] + "..."
