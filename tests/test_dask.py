"""The Dask executor on loopback: same rows, images and errors as on one machine; a worker
killed mid-run and a client killed and resumed leave no missing or duplicate rows; clear
errors for an unreachable scheduler, a worker without a plugin or without the datasets.

The sweeps are of the quick sweep's kind (procedural scenes, several renderers and parameter
points, views and sizes, errors, skipped and unsupported cases) but tiny (16^3 volumes, 16-24
pixel images, raycast as the reference, as in test_runner): the quick sweep itself takes
minutes on a loaded 2-core machine, once in process and once on the cluster.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from importlib.metadata import EntryPoint

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from test_runner import BOOM_MODULE, SCENARIO, STATUS_MODULE, write_sweep  # noqa: E402

from vrbench.imageio import read_exr  # noqa: E402
from vrbench.plugins import RendererRegistry, discover_entry_points  # noqa: E402
from vrbench.results import CASE_KEY, read_results  # noqa: E402
from vrbench.runner import RunError, Selection, run_sweep  # noqa: E402

SLOW_MODULE = '''
import time
import numpy as np
from vrbench.renderer import Renderer, RendererTraits, RenderOutput

class SlowRenderer(Renderer):
    """An empty image after a pause: a group lasts long enough to kill its worker."""
    name = "slow"
    traits = RendererTraits(algorithm="test", classification="post", kernel="none",
                            acceleration="none", precision="float32")

    def prepare(self, volume, scenario, params):
        return None

    def render(self, prepared, camera, width, height):
        time.sleep(0.4)
        return RenderOutput(np.zeros((height, width, 4), np.float32), {})
'''

PLUGINS = {"vrbench_test_boom": BOOM_MODULE, "vrbench_test_status": STATUS_MODULE,
           "vrbench_test_slow": SLOW_MODULE}
ENTRY_POINTS = [("boom", "vrbench_test_boom:BoomRenderer"),
                ("ortho", "vrbench_test_status:OrthoRenderer"),
                ("absent", "vrbench_test_status:AbsentRenderer"),
                ("slow", "vrbench_test_slow:SlowRenderer")]


def registry_with(*extra):
    return RendererRegistry(list(discover_entry_points()) + [
        EntryPoint(n, v, "vrbench.renderers") for n, v in [*ENTRY_POINTS, *extra]])


@pytest.fixture(scope="module")
def plugin_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("plugins")
    for name, text in PLUGINS.items():
        (folder / f"{name}.py").write_text(text)
    sys.path.insert(0, str(folder))
    yield folder
    sys.path.remove(str(folder))


def start_cluster(n, env=None):
    import dask

    with dask.config.set({"distributed.worker.daemon": False}):
        return distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=50,
                                        env=dict(env or {}))


@pytest.fixture(scope="module")
def cluster(plugin_dir):
    """Two worker processes that can import the test plugins."""
    env = {"PYTHONPATH": os.pathsep.join([str(plugin_dir), *sys.path[1:]]),
           "NUMBA_NUM_THREADS": "1"}
    with start_cluster(2, env) as c, distributed.Client(c, set_as_default=False) as client:
        client.wait_for_workers(2, timeout=120)
        yield c, client


def same(x, y) -> bool:
    missing = [v is None or (isinstance(v, float) and v != v) for v in (x, y)]
    return all(missing) or (not any(missing) and x == y)


def keyed(df):
    return {tuple(r[c] for c in CASE_KEY): r for r in df.to_dict("records")}


def test_dask_gives_the_rows_images_and_errors_of_the_local_executor(tmp_path, cluster):
    c, _ = cluster
    renderers = "\n\n".join([
        '[[renderers]]\nname = "raycast"\nparams = { step = [1.0, 0.5] }',
        '[[renderers]]\nname = "boom"', '[[renderers]]\nname = "ortho"',
        '[[renderers]]\nname = "absent"'])
    sweep = write_sweep(tmp_path, renderers=renderers, repeats=1,
                        scenarios=("shell.toml", "persp.toml", "missing.toml"))
    registry = registry_with()
    local = run_sweep(sweep, tmp_path / "local", reference_dir=tmp_path / "refs-local",
                      registry=registry, progress=False)
    remote = run_sweep(sweep, tmp_path / "dask", reference_dir=tmp_path / "refs-dask",
                       registry=registry, progress=False, executor="dask",
                       scheduler=c.scheduler_address)
    a, b = keyed(local.results), keyed(remote.results)
    assert len(local.results) == 5 * 3 * 2 * 2 == len(a)
    assert set(a) == set(b) and len(remote.results) == len(b)
    statuses = {}
    for key, row in a.items():
        other = b[key]
        statuses[row["status"]] = statuses.get(row["status"], 0) + 1
        for column in ("status", "error", "reason", "reference_key", "reference_error"):
            assert same(row[column], other[column]), (key, column, row[column], other[column])
        if row["status"] == "ok":
            img_a, _ = read_exr(tmp_path / "local" / row["image"])
            img_b, _ = read_exr(tmp_path / "dask" / other["image"])
            assert np.array_equal(img_a, img_b), key
            assert row["rmse"] == other["rmse"] and row["flip"] == other["flip"]
        assert other["worker_host"] and other["worker_cpu"]
    # every status of the run occurs, the errors included
    assert set(statuses) == {"ok", "failed", "skipped", "unsupported"}, statuses
    # references: their own tasks, each rendered once, the same number as in process
    tasks = remote.manifest["executor"]["tasks"]
    refs_needed = len({r["reference_key"] for r in b.values()
                       if isinstance(r["reference_key"], str)})
    assert tasks["reference_tasks"] == refs_needed == remote.references_rendered
    assert local.references_rendered == remote.references_rendered
    workers = remote.manifest["executor"]["workers"]
    assert len(workers) >= 2 and all(w["host"] and w["cpu"] for w in workers)
    assert remote.manifest["executor"]["shared_hosts"]  # two workers on this machine
    assert remote.manifest["executor"]["shared_note"].startswith("several workers")
    # a second Dask run finds every reference in the cache: no reference task at all
    again = run_sweep(sweep, tmp_path / "dask2", reference_dir=tmp_path / "refs-dask",
                      registry=registry, progress=False, executor="dask",
                      scheduler=c.scheduler_address, renderers=["raycast"])
    assert again.manifest["executor"]["tasks"]["reference_tasks"] == 0
    assert again.references_rendered == 0


def test_a_worker_killed_mid_run_leaves_no_missing_or_duplicate_rows(tmp_path, cluster):
    c, client = cluster
    renderers = '[[renderers]]\nname = "slow"\n\n[[renderers]]\nname = "boom"'
    sweep = write_sweep(tmp_path, renderers=renderers, repeats=1,
                        scenarios=("shell.toml", "blobs.toml"))
    killed = []

    def kill_a_busy_worker(row):
        if killed:
            return
        busy = [w for w, tasks in client.processing().items()
                if any("vrbench-group" in str(t) for t in tasks)]
        if busy:
            pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    res = run_sweep(sweep, tmp_path / "run", reference_dir=tmp_path / "refs",
                    registry=registry_with(), progress=False, executor="dask",
                    scheduler=c.scheduler_address, on_case=kill_a_busy_worker)
    assert killed, "no worker was busy when the first rows came back"
    df = read_results(tmp_path / "run")
    assert len(df) == 2 * 2 * 2 * 2 == res.new_cases
    assert len(df.drop_duplicates(list(CASE_KEY))) == len(df)
    # the killed worker's group ran again elsewhere: nothing failed for it
    assert set(df.loc[df["renderer"] == "slow", "status"]) == {"ok"}
    assert (df.loc[df["renderer"] == "boom", "width"] == 24).sum() == 4
    client.wait_for_workers(2, timeout=120)  # the nanny restarted it, for the next tests


def test_the_client_killed_then_resumed_completes_the_run(tmp_path, cluster, capsys):
    c, _ = cluster
    sweep = write_sweep(tmp_path, renderers='[[renderers]]\nname = "raycast"\n'
                        'params = { step = [1.0, 0.75, 0.5, 0.4] }', repeats=1,
                        scenarios=("shell.toml", "blobs.toml"))
    out = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    # the client starts its own local cluster (--workers), and all of it dies with it
    proc = subprocess.Popen(
        [sys.executable, "-m", "vrbench.cli", "run", str(sweep), "--out", str(out),
         "--reference-cache", str(tmp_path / "refs"), "--executor", "dask",
         "--workers", "2"], env=env, stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 240
        rows = 0
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / "results.parquet").is_file():
                try:
                    rows = len(read_results(out))
                except Exception:  # noqa: BLE001 - caught mid-write
                    rows = 0
                if rows:
                    break
            time.sleep(0.2)
        assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
        try:  # its cluster's processes, orphaned: they are of its session
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    partial = read_results(out)
    assert 0 < len(partial) < 2 * 4 * 2 * 2
    assert json.loads((out / "manifest.json").read_text())["status"] == "running"
    capsys.readouterr()
    res = run_sweep(sweep, out, resume=True, reference_dir=tmp_path / "refs",
                    selection=Selection(),  # what the command line passes
                    executor="dask", scheduler=c.scheduler_address)
    assert res.already_done == len(partial) and res.manifest["status"] == "complete"
    # stderr is no terminal here: one progress line per group the resumed run finished
    lines = [x for x in capsys.readouterr().err.splitlines() if x.startswith("vrbench run: [")]
    group = ["renderer", "params", "scenario"]
    done_before = partial.groupby(group).size()
    groups_left = 8 - int((done_before == 4).sum())  # 8 groups of 4 cases
    assert len(lines) == groups_left and lines[-1].endswith("nothing left to run"), lines
    assert res.manifest["killed"]  # the killed client's run is recorded
    df = read_results(out)
    assert len(df) == 2 * 4 * 2 * 2 and len(df.drop_duplicates(list(CASE_KEY))) == len(df)
    assert set(df["status"]) == {"ok"}


def test_an_unreachable_scheduler_is_a_clear_error_within_seconds(tmp_path, capsys):
    from vrbench.cli import main

    sweep = write_sweep(tmp_path)
    started = time.monotonic()
    with pytest.raises(RunError, match="cannot reach the Dask scheduler at tcp://127.0.0.1:9"):
        run_sweep(sweep, tmp_path / "run", progress=False, executor="dask",
                  scheduler="tcp://127.0.0.1:9")
    assert time.monotonic() - started < 15
    assert not (tmp_path / "run").exists()  # nothing written
    assert main(["run", str(sweep), "--out", str(tmp_path / "run"), "--executor", "dask",
                 "--scheduler", "127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert "cannot reach the Dask scheduler" in err and "--workers N" in err
    assert main(["run", str(sweep), "--out", str(tmp_path / "run"), "--workers", "2"]) == 2
    assert "go with --executor dask" in capsys.readouterr().err


def test_a_worker_without_the_plugin_skips_and_without_the_data_fails_clearly(
        tmp_path, plugin_dir, monkeypatch, shared_data):
    # a plugin only the client can import: written after the worker started
    late = tmp_path / "late"
    late.mkdir()
    (late / "vrbench_test_late.py").write_text(
        SLOW_MODULE.replace('"slow"', '"late"').replace("time.sleep(0.4)", "pass"))
    (tmp_path / "fuel.toml").write_text(SCENARIO.format(name="fuel", data='dataset = "fuel"'))
    sweep = write_sweep(tmp_path, renderers='[[renderers]]\nname = "raycast"\n\n'
                        '[[renderers]]\nname = "late"', scenarios=("shell.toml", "fuel.toml"),
                        sizes=(16,), repeats=1)
    env = {"VRBENCH_DATA": str(tmp_path / "no-datasets-here"), "NUMBA_NUM_THREADS": "1"}
    with start_cluster(1, env) as c:
        monkeypatch.syspath_prepend(str(late))
        res = run_sweep(sweep, tmp_path / "run", reference_dir=tmp_path / "refs",
                        registry=registry_with(("late", "vrbench_test_late:SlowRenderer")),
                        progress=False, executor="dask", scheduler=c.scheduler_address)
    df = res.results
    late_rows = df[df["renderer"] == "late"]
    assert set(late_rows["status"]) == {"skipped"}
    assert late_rows["reason"].str.contains("not installed on worker").all()
    assert late_rows["reason"].str.contains("install its plugin there").all()
    fuel = df[(df["renderer"] == "raycast") & (df["scenario"] == "test/fuel")]
    assert set(fuel["status"]) == {"failed"}
    assert fuel["error"].str.contains("cannot load the volume from its data directory").all()
    assert fuel["error"].str.contains("no-datasets-here").all()
    assert fuel["error"].str.contains("VRBENCH_DATA on the worker").all()
    shell = df[(df["renderer"] == "raycast") & (df["scenario"] == "test/shell")]
    assert set(shell["status"]) == {"ok"}


def test_report_ratios_pair_rows_of_one_host_and_flag_shared_cores(tmp_path):
    from vrbench.report import build_report
    from vrbench.results import results_frame, write_manifest, write_results

    rows = []
    for host, slow in (("a", 1.0), ("b", 3.0)):
        for renderer, t in (("raycast", 1.0), ("peer", 2.0)):
            rows.append(dict(scenario="s", renderer=renderer, params="{}", view="v",
                             magnification=1.0, width=16, height=16, status="ok",
                             time_median_s=t * slow, worker_host=host))
    write_results(tmp_path / "results.parquet", results_frame(rows))
    write_manifest(tmp_path / "manifest.json", {
        "report": {"baseline": "raycast", "renderers": ["raycast", "peer"]},
        "executor": {"kind": "dask", "shared_hosts": {"b": ["tcp://1", "tcp://2"]}}})
    report = build_report(tmp_path)
    ratios = report.ratios
    assert list(ratios["worker_host"]) == ["a", "b"]
    assert list(ratios.iloc[:, -1]) == [0.5, 0.5]  # not 1/6 or 3/2 from mixing hosts
    assert any("sharing one machine's cores" in n and "b" in n for n in report.notes)
