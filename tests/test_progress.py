"""Progress of a run: one plain line per finished group when stderr is not a terminal (a log,
CI, a batch job), a rich bar when it is."""

from __future__ import annotations

import io
import re
from dataclasses import dataclass, field
from types import SimpleNamespace

import pytest
from rich.console import Console
from test_runner import write_sweep

from vrbench.progress import RunProgress, format_duration, group_label
from vrbench.runner import run_sweep


@dataclass
class FakeGroup:
    renderer: str
    params: dict
    scenario: SimpleNamespace = field(default_factory=lambda: SimpleNamespace(name="s"))
    unavailable: str | None = None
    unsupported: tuple = ()


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_plain_lines_count_cases_and_estimate_the_time_left():
    a = FakeGroup("raycast", {"step": 1.0, "seed": 0})
    b = FakeGroup("raycast", {"step": 0.5, "seed": 0})
    absent = FakeGroup("vtk", {}, unavailable="pip install vtk")
    clock, out = Clock(), io.StringIO()
    progress = RunProgress([(a, [1, 2]), (absent, [1, 2]), (b, [1, 2])], bar=False,
                           stream=out, clock=clock)
    with progress:
        progress.group_started(a)
        clock.now += 10
        rows = [{"status": "ok"}, {"status": "failed"}]
        for r in rows:
            progress.case_done(r)
        progress.group_done(a, rows)
        skipped = [{"status": "skipped"}] * 2
        for r in skipped:
            progress.case_done(r)
        progress.group_done(absent, skipped)
    lines = out.getvalue().splitlines()
    assert len(lines) == 2
    # only the parameter that differs between the renderer's groups is named
    assert lines[0] == ("vrbench run: [1/3 groups] raycast step=1.0 s: 2 case(s), 1 failed, "
                        "10.0 s; 2/6 cases done, elapsed 0:00:10, about 0:00:10 left")
    # 10 s for 2 cases that ran; 2 left to run (the skipped ones take no time)
    assert lines[1].startswith("vrbench run: [2/3 groups] vtk s: 2 case(s), 0 failed")
    assert lines[1].endswith("4/6 cases done, elapsed 0:00:10, about 0:00:10 left")


def test_time_left_is_unknown_until_a_case_ran_and_nothing_when_done():
    g = FakeGroup("r", {})
    progress = RunProgress([(g, [1])], bar=False, stream=io.StringIO(), clock=Clock())
    assert progress.time_left_text() == "time left unknown (no case has run yet)"
    progress.case_done({"status": "ok"})
    assert progress.time_left_text() == "nothing left to run"
    assert format_duration(3725.9) == "1:02:05"
    assert group_label(FakeGroup("r", {"k": "v", "n": 2})) == "r k=v n=2 s"


def test_a_terminal_gets_the_bar_and_no_plain_lines():
    g = FakeGroup("r", {})
    out, screen = io.StringIO(), io.StringIO()
    console = Console(file=screen, force_terminal=True, width=100)
    with RunProgress([(g, [1])], console=console, stream=out) as progress:
        assert progress.bar_shown
        progress.case_done({"status": "ok"})
        progress.group_done(g, [{"status": "ok"}])
    assert out.getvalue() == "" and "1/1" in screen.getvalue()


@pytest.mark.parametrize("isolation", [True, False])
def test_a_run_into_a_log_prints_one_line_per_group(tmp_path, capsys, isolation):
    sweep = write_sweep(tmp_path, renderers='[[renderers]]\nname = "raycast"\n'
                        'params = { step = [1.0, 0.5] }', sizes=(16,), repeats=1)
    console = Console(file=io.StringIO(), force_terminal=False)  # not a terminal
    run_sweep(sweep, tmp_path / "run", reference_dir=tmp_path / "refs", console=console,
              isolation=isolation)
    lines = [x for x in capsys.readouterr().err.splitlines() if x.startswith("vrbench run: [")]
    assert len(lines) == 2, lines
    pattern = (r"vrbench run: \[(\d)/2 groups\] raycast step=(1\.0|0\.5) test/shell: 2 case\(s\),"
               r" 0 failed, [\d.]+ s; (\d)/4 cases done, elapsed \d:\d\d:\d\d, (about "
               r"\d:\d\d:\d\d left|nothing left to run)")
    matches = [re.fullmatch(pattern, line) for line in lines]
    assert all(matches), lines
    assert [m.group(3) for m in matches] == ["2", "4"]
    assert lines[-1].endswith("nothing left to run")
