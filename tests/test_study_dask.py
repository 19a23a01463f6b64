"""The study runner on Dask: a real scheduler and two workers started as separate processes on
127.0.0.1 (``python -m dask scheduler`` / ``python -m dask worker``, with nannies as users run them).
Same table as serial; isolation holds inside Dask tasks; killing a worker mid-run still completes."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
from process_tree import stop_trees

from iocbench import plugins
from iocbench.study.cellspec import RunOptions
from iocbench.study.runner import run_study
from iocbench.study.spec import load_study
from iocbench.study.store import Store, comparable, study_results

pytestmark = pytest.mark.slow  # separate processes / real solves: the full-suite run covers them

PLUGINS = Path(__file__).parent / "plugins"
TINY = plugins.load_object(f"{PLUGINS / 'tiny_studies.py'}:TINY")
MISBEHAVE = plugins.load_object(f"{PLUGINS / 'tiny_studies.py'}:MISBEHAVE")


def _wait(pred, timeout, what):
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            raise TimeoutError(what)
        time.sleep(0.05)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    from distributed import Client

    d = tmp_path_factory.mktemp("dask")
    procs, logs = [], []

    def start(args, name):
        log = open(d / f"{name}.log", "w")
        logs.append(log)
        procs.append(
            subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=log, stderr=subprocess.STDOUT, cwd=d)
        )

    sched_file = d / "scheduler.json"
    start(
        ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)],
        "scheduler",
    )
    try:
        _wait(sched_file.is_file, 60, "dask scheduler did not start")
        time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        for i in range(2):
            start(
                [
                    "worker",
                    address,
                    "--nworkers",
                    "1",
                    "--nthreads",
                    "1",
                    "--no-dashboard",
                    "--name",
                    f"w{i}",
                    "--local-directory",
                    str(d / f"w{i}"),
                ],
                f"worker{i}",
            )
        client = Client(address, timeout="30s")
        client.wait_for_workers(2, timeout=60)
        yield address, client
        client.close()
    finally:
        stop_trees(procs)
        for log in logs:
            log.close()


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    path = tmp_path_factory.mktemp("tiny") / "tiny.toml"
    path.write_text(TINY)
    return load_study(path)


@pytest.fixture(scope="module")
def reference(tiny, tmp_path_factory):
    root = tmp_path_factory.mktemp("serial")
    assert run_study(tiny, RunOptions(workers=0, root=root, progress=False))["counts"] == {"ok": 12}
    return comparable(study_results(tiny, root))


def test_dask_table_equals_serial(cluster, tiny, reference, tmp_path):
    """Same table as serial, and the closed client leaves no thread behind (a reproduction then forks
    its figure processes: a fork beside live threads can inherit a held lock)."""
    address, _ = cluster
    before = {t.ident for t in threading.enumerate()}
    out = run_study(tiny, RunOptions(scheduler=address, root=tmp_path, progress=False))
    assert out["counts"] == {"ok": 12}
    assert [t.name for t in threading.enumerate() if t.ident not in before] == []
    df = study_results(tiny, tmp_path)
    assert set(df["prov_backend"]) == {"dask"}
    pd.testing.assert_frame_equal(comparable(df), reference, check_exact=True)


def test_dask_isolation_and_timeout_with_a_second_study_in_the_same_run(cluster, tiny, reference, tmp_path):
    """Two studies as one stream on Dask (a reproduction's --scheduler run): the misbehaving cells stay
    isolated and the second study's table equals the serial one."""
    from iocbench.study.runner import run_studies

    address, _ = cluster
    path = tmp_path / "misbehave.toml"
    path.write_text(MISBEHAVE)
    study = load_study(path)
    opts = RunOptions(scheduler=address, cell_timeout=4.0, root=tmp_path / "runs", progress=False)
    out, second = run_studies([study, tiny], opts)
    assert out["counts"] == {"ok": 2, "failed": 2, "timeout": 1} and second["counts"] == {"ok": 12}
    pd.testing.assert_frame_equal(comparable(study_results(tiny, tmp_path / "runs")), reference, check_exact=True)
    df = study_results(study, tmp_path / "runs").set_index("method")
    assert df.loc["test_raises", "status"] == "failed" and "always raises" in df.loc["test_raises", "reason"]
    assert df.loc["test_hangs", "status"] == "timeout"
    assert df.loc["test_selfkill", "status"] == "failed" and "SIGKILL" in df.loc["test_selfkill", "reason"]
    assert (df.loc["test_lsq", "status"] == "ok").all()


def test_killing_a_dask_worker_midrun_completes(cluster, tiny, reference, tmp_path):
    address, client = cluster
    root = tmp_path / "runs"
    store = Store(tiny.name, root)
    with open(tmp_path / "run.log", "w") as log:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "iocbench.cli",
                "run",
                str(tiny.path),
                "--scheduler",
                address,
                "--results",
                str(root),
            ],
            stdout=log,
            stderr=log,
        )
        _wait(lambda: len(store.cell_files()) >= 2 or proc.poll() is not None, 120, "no cell finished")
        busy = [w for w, keys in client.processing().items() if keys]
        assert busy, (tmp_path / "run.log").read_text()
        pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
        os.kill(pid, signal.SIGKILL)
        killed_at = len(store.cell_files())
        assert proc.wait(timeout=180) == 0, (tmp_path / "run.log").read_text()
    assert killed_at < 12
    df = study_results(tiny, root)
    pd.testing.assert_frame_equal(comparable(df), reference, check_exact=True)
    client.wait_for_workers(2, timeout=60)  # the nanny restarted it
