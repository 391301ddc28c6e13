"""Run directories: a lock, an identity checked on resume, and a manifest that always ends
(issue 11, "Run directories without a lock or identity"), and the issue's ``kill -9`` test."""

from __future__ import annotations

import json
import random
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from misbehaving import install, registry, vrbench, write_sweep

from vrbench.cli import main as cli_main
from vrbench.results import CASE_KEY, read_results
from vrbench.rundir import RunLock
from vrbench.runner import RunError, run_sweep


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    from vrbench.plugins import default_renderer_registry

    folder = install(tmp_path / "site")
    monkeypatch.syspath_prepend(str(folder))
    # the process-wide registry is made once: let the in-process CLI calls see the plugin
    default_renderer_registry.cache_clear()
    yield folder
    default_renderer_registry.cache_clear()


def go(tmp_path, plugin, sweep, out=None, **kw):
    kw.setdefault("isolation", False)  # what is tested here is the same either way
    return run_sweep(sweep, out or tmp_path / "run", reference_dir=tmp_path / "refs",
                     registry=registry(plugin), progress=False, **kw)


def manifest(out):
    return json.loads((out / "manifest.json").read_text())


def keys(df):
    return sorted(tuple(r) for r in df[list(CASE_KEY)].itertuples(index=False))


def test_a_second_writer_is_refused_naming_the_running_ones_pid(tmp_path, plugin, capsys):
    sweep = write_sweep(tmp_path, ["slow"], scenarios=("shell", "blobs"), views=3)
    out = tmp_path / "run"
    first = vrbench(["run", sweep, "--out", out, "--reference-cache", tmp_path / "refs"],
                    plugin_dir=plugin, cache=tmp_path / "cache",
                    env={"VRBENCH_TEST_SLOW_S": "0.3"})  # 12 cases: several seconds
    deadline = time.monotonic() + 60
    while not (out / "manifest.json").exists():
        assert first.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    # before: both exited 0 and the second one's results were lost (last writer wins)
    with pytest.raises(RunError, match=f"in use by another vrbench run \\(pid {first.pid}\\)"):
        go(tmp_path, plugin, sweep, out, overwrite=True)
    assert cli_main(["run", str(sweep), "--out", str(out), "--resume"]) == 2
    assert f"pid {first.pid}" in capsys.readouterr().err
    assert first.wait(timeout=120) == 0
    assert manifest(out)["status"] == "complete"
    assert len(read_results(out)) == 12


def test_two_resumes_cannot_run_at_once(tmp_path, plugin):
    sweep = write_sweep(tmp_path, ["zero"])
    out = tmp_path / "run"
    go(tmp_path, plugin, sweep, out)
    holder = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(f"""
            import sys, time
            from vrbench.rundir import RunLock
            RunLock({str(out)!r}).acquire()
            print("locked", flush=True)
            time.sleep(60)
            """)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        # before: two concurrent --resume runs did the same cases twice
        with pytest.raises(RunError, match=f"pid {holder.pid}"):
            go(tmp_path, plugin, sweep, out, resume=True)
    finally:
        holder.kill()
        holder.wait()
    assert go(tmp_path, plugin, sweep, out, resume=True).new_cases == 0  # lock freed by death
    with RunLock(out):  # and the run released its own
        pass


def test_resume_refuses_an_edited_scenario_and_says_what_changed(tmp_path, plugin):
    sweep = write_sweep(tmp_path, ["zero"])
    out = tmp_path / "run"
    go(tmp_path, plugin, sweep, out)
    before = read_results(out)
    scen = tmp_path / "shell.toml"
    scen.write_text(scen.read_text().replace("[1.0, 0.3]", "[1.0, 0.9]"))
    # before: the sweep hash ignored scenario contents, and one table mixed both scenes
    with pytest.raises(RunError, match=r"scenarios\.shell\.toml\.classification\.opacity"):
        go(tmp_path, plugin, sweep, out, resume=True)
    assert keys(read_results(out)) == keys(before)


def test_resume_refuses_another_renderer_selection(tmp_path, plugin):
    sweep = write_sweep(tmp_path, ["zero", "slow"])
    out = tmp_path / "run"
    go(tmp_path, plugin, sweep, out, renderers=["zero"])
    with pytest.raises(RunError, match=r"renderers"):
        go(tmp_path, plugin, sweep, out, renderers=["slow"], resume=True)


def test_a_directory_without_a_manifest_is_never_appended_to(tmp_path, plugin):
    sweep = write_sweep(tmp_path, ["zero"])
    out = tmp_path / "run"
    go(tmp_path, plugin, sweep, out)
    before = read_results(out)
    (out / "manifest.json").unlink()
    (tmp_path / "other").mkdir()
    other = write_sweep(tmp_path / "other", ["slow"])
    # before: --resume of a different sweep appended to the old table
    with pytest.raises(RunError, match="no manifest.json"):
        go(tmp_path, plugin, other, out, resume=True)
    assert keys(read_results(out)) == keys(before)


def test_manifest_ends_failed_on_an_unexpected_error(tmp_path, plugin):
    sweep = write_sweep(tmp_path, ["zero"])
    out = tmp_path / "run"

    def explode(row):
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError):
        go(tmp_path, plugin, sweep, out, on_case=explode)
    m = manifest(out)
    assert m["status"] == "failed" and m["error"] == "RuntimeError: disk on fire"
    assert len(read_results(out)) == 1  # the row finished before the error is kept
    res = go(tmp_path, plugin, sweep, out, resume=True)
    assert manifest(out)["status"] == "complete" and res.new_cases == 3


def test_retry_failed_reruns_failed_cases_on_resume(tmp_path, plugin):
    sweep = write_sweep(tmp_path, ["flaky"])
    out = tmp_path / "run"
    res = go(tmp_path, plugin, sweep, out, isolation=True)
    assert (res.results["status"] == "failed").sum() == 2  # the two 24 px cases
    (plugin / "flaky_fixed").write_text("")  # the peer is installed now
    # before: --resume never retried failed cases
    assert go(tmp_path, plugin, sweep, out, resume=True, isolation=True).new_cases == 0
    res = go(tmp_path, plugin, sweep, out, resume=True, retry_failed=True, isolation=True)
    assert res.new_cases == 2
    df = read_results(out)
    assert len(df) == 4 and (df["status"] == "ok").all()
    with pytest.raises(RunError, match="--retry-failed goes with --resume"):
        go(tmp_path, plugin, sweep, out, retry_failed=True)


DRIVER = """
import sys
from pathlib import Path

sys.path[:0] = [{plugin!r}, {tests!r}]

if __name__ == "__main__":
    from misbehaving import registry
    from vrbench.runner import run_sweep

    out = Path(sys.argv[1])
    run_sweep({sweep!r}, out, resume=(out / "manifest.json").exists(), isolation=False,
              registry=registry(Path({plugin!r})), reference_dir={refs!r}, progress=False)
"""


@pytest.mark.slow
def test_kill_9_at_random_moments_then_resume_loses_and_duplicates_nothing(tmp_path, plugin):
    # in process (the run directory is what is tested; isolation only slows each start)
    sweep = write_sweep(tmp_path, ["slow", "zero"], scenarios=("shell", "blobs"), views=3)
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER.format(plugin=str(plugin), tests=str(Path(__file__).parent),
                                    sweep=str(sweep), refs=str(tmp_path / "refs")))
    first = tmp_path / "uninterrupted"
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, str(driver), first])
    while not (first / "manifest.json").exists() and proc.poll() is None:
        time.sleep(0.02)
    startup = time.monotonic() - t0  # imports; the run's work starts with its manifest
    assert proc.wait(timeout=120) == 0
    work = time.monotonic() - t0 - startup
    expected = keys(read_results(first))
    assert len(expected) == 24
    out = tmp_path / "run"
    rng = random.Random(11)
    stale_running = partial = 0
    for _ in range(20):
        proc = subprocess.Popen([sys.executable, str(driver), out])
        if rng.random() < 0.2:  # now and then during start-up
            time.sleep(rng.uniform(0, startup))
        else:  # mostly while it works: wait for its manifest, then a random part of a run
            started = out / "manifest.json"
            mtime = started.stat().st_mtime_ns if started.exists() else None
            deadline = time.monotonic() + 120
            while proc.poll() is None and time.monotonic() < deadline and (
                    not started.exists() or started.stat().st_mtime_ns == mtime):
                time.sleep(0.02)
            time.sleep(rng.uniform(0, work))
        proc.kill()  # SIGKILL: no handler, no finally
        proc.wait()
        if (out / "manifest.json").exists() and manifest(out)["status"] == "running":
            stale_running += 1
        if (out / "results.parquet").exists() and len(read_results(out)) < len(expected):
            partial += 1
    assert stale_running and partial  # kills landed mid-run, after some cases were saved
    subprocess.run([sys.executable, str(driver), out], check=True, timeout=120)
    df = read_results(out)
    assert keys(df) == expected  # nothing lost, nothing duplicated
    assert (df["status"] == "ok").all()
    m = manifest(out)
    assert m["status"] == "complete" and m.get("killed")  # the stale "running" was recognised
