"""Progress of a run, for a person at a terminal or for a log.

:class:`RunProgress` is told about every finished case (:meth:`RunProgress.case_done`) and
every finished group (:meth:`RunProgress.group_done`), whichever executor ran them and in
whatever order they finish. On a terminal it draws a rich progress bar; otherwise (a log file,
CI, a batch job) it prints one plain line per finished group, for example::

    vrbench run: [3/12 groups] raycast step=0.5 test/shell: 4 case(s), 0 failed, 1.2 s;
    12/48 cases done, elapsed 0:00:09, about 0:00:27 left

(on one line). The time left is the elapsed wall time per case that ran (``ok`` or
``failed``) times the cases still to run; cases that are ``skipped`` or ``unsupported`` take
no time and are not counted in it. Until a case has run it is printed as ``time left unknown``.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Iterable
from typing import Any, TextIO

from vrbench.results import RAN_STATUSES


def format_duration(seconds: float) -> str:
    """``H:MM:SS`` of a duration in seconds (rounded down)."""
    seconds = max(0, int(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def varying_params(groups) -> dict[str, list[str]]:
    """Per renderer, the parameters whose values differ between its groups (sorted)."""
    seen: dict[str, dict[str, set[str]]] = {}
    for g in groups:
        values = seen.setdefault(g.renderer, {})
        for k, v in (g.params or {}).items():
            values.setdefault(k, set()).add(json.dumps(v, sort_keys=True))
    return {r: sorted(k for k, vs in values.items() if len(vs) > 1)
            for r, values in seen.items()}


def group_label(group, shown: list[str] | None = None) -> str:
    """``renderer key=value ... scenario``: a group in words, with the parameters ``shown``
    (default: all of them)."""
    params = group.params or {}
    keys = sorted(params) if shown is None else [k for k in shown if k in params]
    text = " ".join(f"{k}={params[k] if isinstance(params[k], str) else json.dumps(params[k])}"
                    for k in keys)
    return " ".join(p for p in (group.renderer, text, group.scenario.name) if p)


class RunProgress:
    """A run's progress bar (a terminal) or one plain line per finished group (otherwise).

    Parameters
    ----------
    work : iterable of (group, todo)
        The groups of the run and their pending cases.
    bar : bool, optional
        Draw the rich bar; default when ``console`` (stderr) is a terminal. False prints plain
        lines.
    console : rich.console.Console, optional
        Where the bar goes (default stderr).
    stream : file, optional
        Where plain lines go (default stderr).
    clock : callable
        Seconds, monotonic (tests pass a fake clock).
    """

    def __init__(self, work: Iterable[tuple[Any, list]], *, bar: bool | None = None,
                 console=None, stream: TextIO | None = None, clock=time.monotonic):
        from rich.console import Console

        work = list(work)
        self._shown = varying_params(g for g, _ in work)
        self.groups_total = len(work)
        self.cases_total = sum(len(todo) for _, todo in work)
        # cases that will take time: not those known up front to be skipped or unsupported
        self._runnable = {id(g): len(todo) for g, todo in work
                          if g.unavailable is None and not g.unsupported}
        self._runnable_left = sum(self._runnable.values())
        self.console = console or Console(stderr=True)
        self.bar_shown = self.console.is_terminal if bar is None else bar
        self.stream = stream
        self.clock = clock
        self.groups_done = 0
        self.cases_done = 0
        self.cases_ran = 0
        self.failed = 0
        self._started = clock()
        self._group_started: dict[int, float] = {}
        self._bar = None
        self._task = None

    def __enter__(self) -> RunProgress:
        self._started = self.clock()
        if self.bar_shown:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                                 MofNCompleteColumn(), TimeElapsedColumn(),
                                 TimeRemainingColumn(), console=self.console, transient=False)
            self._bar.__enter__()
            self._task = self._bar.add_task("cases", total=self.cases_total)
        return self

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)
            self._bar = None

    # -- events ---------------------------------------------------------------------------
    def group_started(self, group) -> None:
        """``group`` begins (in process) or was handed to a worker."""
        self._group_started.setdefault(id(group), self.clock())
        if self._bar is not None:
            self._bar.update(self._task, description=f"{group.renderer} {group.scenario.name}")

    def case_done(self, row: dict[str, Any]) -> None:
        """One row was recorded."""
        self.cases_done += 1
        if row.get("status") in RAN_STATUSES:
            self.cases_ran += 1
            self._runnable_left = max(0, self._runnable_left - 1)
        if row.get("status") == "failed":
            self.failed += 1
        if self._bar is not None:
            self._bar.advance(self._task)

    def group_done(self, group, rows: list[dict[str, Any]],
                   seconds: float | None = None) -> None:
        """Every pending case of ``group`` has its row (``rows``); prints the plain line.

        ``seconds`` is the group's own time (a worker's task time); default: since
        :meth:`group_started`, when that was called.
        """
        self.groups_done += 1
        ran = sum(1 for r in rows if r.get("status") in RAN_STATUSES)
        # cases planned to run that did not (skipped on a worker without the plugin)
        self._runnable_left = max(0, self._runnable_left - (self._runnable.pop(id(group), 0)
                                                            - ran))
        if self._bar is not None:
            return
        now = self.clock()
        began = self._group_started.pop(id(group), None)
        if seconds is not None:
            began = now - seconds
        failed = sum(1 for r in rows if r.get("status") == "failed")
        label = group_label(group, self._shown.get(group.renderer, []))
        line = (f"vrbench run: [{self.groups_done}/{self.groups_total} groups] "
                f"{label}: {len(rows)} case(s), {failed} failed"
                + (f", {now - began:.1f} s" if began is not None else "")
                + f"; {self.cases_done}/{self.cases_total} cases done, elapsed "
                f"{format_duration(now - self._started)}, {self.time_left_text(now)}")
        print(line, file=self.stream or sys.stderr, flush=True)

    def time_left_text(self, now: float | None = None) -> str:
        """``about H:MM:SS left``, ``nothing left to run`` or ``time left unknown (...)``."""
        if self._runnable_left == 0:
            return "nothing left to run"
        if self.cases_ran == 0:
            return "time left unknown (no case has run yet)"
        now = self.clock() if now is None else now
        per_case = (now - self._started) / self.cases_ran
        return f"about {format_duration(per_case * self._runnable_left)} left"
