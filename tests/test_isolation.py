"""Cases run in worker processes under time limits (issue 11, "No isolation, no time limit").

Each test reproduces one failure of the issue with a renderer of :mod:`misbehaving` that
misbehaves on its 24-pixel case: the case is recorded ``failed`` with the reason, the other
cases of its group and of the run finish, and the run ends ``complete``.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import time

import pytest
from misbehaving import install, registry, vrbench, write_sweep

from vrbench.results import read_results
from vrbench.runner import run_sweep


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    folder = install(tmp_path / "site")
    monkeypatch.syspath_prepend(str(folder))
    return folder


def run(tmp_path, plugin, renderers, **kw):
    sweep = write_sweep(tmp_path, renderers)
    kw.setdefault("case_timeout", 20)
    return run_sweep(sweep, tmp_path / "run", reference_dir=tmp_path / "refs",
                     registry=registry(plugin), progress=False, **kw)


def by_case(df, renderer):
    part = df[df["renderer"] == renderer]
    return {(r.view, int(r.width)): (r.status, r.error if isinstance(r.error, str) else None)
            for r in part.itertuples()}


def status(out):
    return json.loads((out / "manifest.json").read_text())["status"]


def test_a_hanging_case_times_out_and_its_group_finished_cases_are_kept(tmp_path, plugin):
    t0 = time.monotonic()
    res = run(tmp_path, plugin, ["hang", "zero"], case_timeout=4)
    cases = by_case(res.results, "hang")
    # before: the run hung for ever and lost the group's finished cases
    assert time.monotonic() - t0 < 60
    for view in ("v0", "v1"):
        assert cases[(view, 16)] == ("ok", None)
        assert cases[(view, 24)][0] == "failed"
        assert "time limit of 4 s" in cases[(view, 24)][1]
    assert set(by_case(res.results, "zero").values()) == {("ok", None)}
    assert status(res.out) == "complete"


@pytest.mark.parametrize("isolation", [True, False], ids=["isolated", "in-process"])
def test_system_exit_in_a_renderer_fails_its_case_only(tmp_path, plugin, isolation):
    res = run(tmp_path, plugin, ["exit", "zero"], isolation=isolation)
    cases = by_case(res.results, "exit")
    # before: SystemExit(3) ended the run with no message
    assert cases[("v0", 16)] == ("ok", None)
    assert cases[("v0", 24)] == ("failed", "SystemExit: 3")
    assert set(by_case(res.results, "zero").values()) == {("ok", None)}
    assert status(res.out) == "complete"


def test_a_segfault_fails_its_case_the_worker_is_replaced_and_resume_goes_on(tmp_path, plugin):
    res = run(tmp_path, plugin, ["segv", "zero"])
    cases = by_case(res.results, "segv")
    # before: the segfault killed the run, and --resume crashed at the same case again
    for view in ("v0", "v1"):  # v1 ran in a new worker after v0's 24 px case killed one
        assert cases[(view, 16)] == ("ok", None)
        assert cases[(view, 24)] == (
            "failed", "WorkerDied: the worker process killed by signal SIGSEGV")
    assert set(by_case(res.results, "zero").values()) == {("ok", None)}
    assert status(res.out) == "complete"
    again = run(tmp_path, plugin, ["segv", "zero"], resume=True)
    assert again.new_cases == 0 and len(read_results(again.out)) == len(res.results)


def test_ctrl_c_inside_a_numba_kernel_stops_the_run_within_seconds(tmp_path, plugin):
    sweep = write_sweep(tmp_path, ["zero", "kernel"])
    out = tmp_path / "run"
    proc = vrbench(["run", sweep, "--out", out, "--reference-cache", tmp_path / "refs"],
                   plugin_dir=plugin, cache=tmp_path / "cache")
    marker = plugin / "kernel_pid"
    worker = None
    try:
        deadline = time.monotonic() + 120
        while not marker.exists():
            assert proc.poll() is None and time.monotonic() < deadline, "never reached kernel"
            time.sleep(0.1)
        time.sleep(0.5)  # well inside the kernel now
        worker = int(marker.read_text())
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)  # before: ignored until the kernel returned (minutes)
        rc = proc.wait(timeout=30)
        assert time.monotonic() - t0 < 10
        assert rc == 130
        assert status(out) == "interrupted"
        assert (read_results(out)["renderer"] == "zero").sum() == 4  # finished cases kept
        for _ in range(50):  # the worker was killed, not left spinning
            if not os.path.exists(f"/proc/{worker}") or \
                    "zombie" in open(f"/proc/{worker}/status").read():
                break
            time.sleep(0.1)
        else:
            pytest.fail(f"worker {worker} still runs")
    finally:  # never leave a spinning process behind, whatever failed
        proc.kill()
        proc.wait()
        if worker is not None and worker != proc.pid:
            with contextlib.suppress(ProcessLookupError):
                os.kill(worker, signal.SIGKILL)


def test_group_time_limit_fails_the_rest_of_the_group(tmp_path, plugin):
    res = run(tmp_path, plugin, ["hang"], case_timeout=30, group_timeout=3)
    cases = by_case(res.results, "hang")
    assert cases[("v0", 16)] == ("ok", None)
    assert cases[("v0", 24)][0] == "failed" and "group ran past" in cases[("v0", 24)][1]
    assert cases[("v1", 16)][0] == "failed" and "group ran past" in cases[("v1", 16)][1]
    assert status(res.out) == "complete"
