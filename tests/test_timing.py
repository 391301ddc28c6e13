"""The timing protocol (vrbench.timing): prepare, one warm-up render = compile_s, repeats."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from vrbench import timing

REPO = Path(__file__).resolve().parents[1]


class Clocked:
    """A fake renderer whose calls take known times on a fake clock, and are logged."""

    def __init__(self, clock, prepare_s=0.5, first_s=3.0, frame_s=(0.2, 0.1, 0.4)):
        self.clock, self.calls = clock, []
        self.prepare_s, self.first_s, self.frame_s = prepare_s, first_s, list(frame_s)

    def prepare(self, volume, scenario, params):
        self.calls.append("prepare")
        self.clock.now += self.prepare_s
        return "state"

    def render(self, prepared, camera, width, height):
        assert prepared == "state"
        n = sum(c == "render" for c in self.calls)
        self.calls.append("render")
        self.clock.now += self.first_s if n == 0 else self.frame_s[(n - 1) % len(self.frame_s)]
        return f"frame {n}"


class Clock:
    now = 100.0

    def __call__(self):
        return self.now


@pytest.fixture
def clock(monkeypatch):
    c = Clock()
    monkeypatch.setattr(timing.time, "perf_counter", c)
    return c


def test_measure_follows_the_protocol(clock):
    r = Clocked(clock)
    m = timing.measure(r, None, None, None, "camera", 8, 8, repeats=3)
    assert r.calls == ["prepare", "render", "render", "render", "render"]
    assert m.prepare_s == pytest.approx(0.5)
    assert m.compile_s == pytest.approx(3.0)  # the first render after prepare, nothing else
    assert m.frames.times == pytest.approx((0.2, 0.1, 0.4))
    assert m.frames.median == pytest.approx(0.2) and m.frames.min == pytest.approx(0.1)
    assert m.frames.spread == pytest.approx(0.3) and m.output == "frame 3"
    cols = m.frames.columns()
    assert cols["repeats"] == 3 and cols["time_max_s"] == pytest.approx(0.4)


def test_at_least_one_timed_frame(clock):
    r = Clocked(clock)
    out, frames = timing.time_frames(r, "state", None, 8, 8, repeats=0)
    assert frames.repeats == 1 and out == "frame 0"
    with pytest.raises(ValueError, match="at least one"):
        timing.FrameTimes(())


def _calls_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            names.add(f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", ""))
    return names


@pytest.mark.parametrize("path", [
    "vrbench/measuring.py", "vrbench/commands/render.py", "benchmarks/_bench_support.py",
    "benchmarks/test_renderers.py"])
def test_every_timer_uses_the_protocol_module(path):
    """No second copy of the protocol: these time through vrbench.timing, not perf_counter."""
    text = (REPO / path).read_text()
    assert "perf_counter" not in text, f"{path} times renders itself"
    assert "vrbench.timing" in text or "from vrbench import timing" in text
    assert {"time_prepare", "warm_up", "time_frames", "measure"} & _calls_of(REPO / path)
