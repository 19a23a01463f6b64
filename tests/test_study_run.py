"""The study runner on the local backend: serial == 2 workers, rerun from scratch identical, SIGKILL + resume,
misbehaving methods isolated (raise -> failed, hang -> timeout, self-SIGKILL -> failed)."""

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from iocbench import plugins
from iocbench.study.cellspec import RunOptions
from iocbench.study.runner import run_study
from iocbench.study.spec import load_study
from iocbench.study.store import Store, comparable, study_results

PLUGINS = Path(__file__).parent / "plugins"

TINY = plugins.load_object(f"{PLUGINS / 'tiny_studies.py'}:TINY")
MISBEHAVE = plugins.load_object(f"{PLUGINS / 'tiny_studies.py'}:MISBEHAVE")


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    path = tmp_path_factory.mktemp("tiny") / "tiny.toml"
    path.write_text(TINY)
    return load_study(path)


@pytest.fixture(scope="module")
def reference(tiny, tmp_path_factory):
    root = tmp_path_factory.mktemp("serial")
    out = run_study(tiny, RunOptions(workers=0, root=root, progress=False))
    assert out["counts"] == {"ok": 12}
    return comparable(study_results(tiny, root))


def test_tiny_study_shape(reference):
    assert reference["key"].nunique() == 12 and len(reference) == 24
    assert (reference["status"] == "ok").all()


@pytest.fixture(scope="module")
def local_run(tiny, tmp_path_factory):
    root = tmp_path_factory.mktemp("local")
    out = run_study(tiny, RunOptions(workers=2, root=root, progress=False))
    assert out["counts"] == {"ok": 12}
    return study_results(tiny, root)


@pytest.mark.slow
def test_two_local_workers_equal_serial(local_run, reference):
    assert set(local_run["prov_backend"]) == {"local"} and local_run["prov_pid"].nunique() == 2
    pd.testing.assert_frame_equal(comparable(local_run), reference, check_exact=True)


@pytest.mark.slow
def test_second_run_from_scratch_identical_metrics(tiny, local_run, tmp_path):
    run_study(tiny, RunOptions(workers=2, root=tmp_path, progress=False))
    again = study_results(tiny, tmp_path)
    metrics = [
        "key",
        "seed_train",
        "val_error",
        "test_error",
        "weight_error_max",
        "weight_error_rms",
        "eval_error",
        "estimate",
    ]
    assert again["finished_at"].iloc[0] != local_run["finished_at"].iloc[0]  # really ran again
    pd.testing.assert_frame_equal(again[metrics], local_run[metrics], check_exact=True)


def _cli(study_path, root, *extra, env=None, log=None):
    return subprocess.Popen(
        [sys.executable, "-m", "iocbench.cli", "run", str(study_path), "--results", str(root), *extra],
        env=env,
        stdout=log or subprocess.DEVNULL,
        stderr=log or subprocess.DEVNULL,
    )


@pytest.mark.slow
def test_sigkill_midway_then_resume(tiny, reference, tmp_path):
    root, markers = tmp_path / "runs", tmp_path / "markers"
    env = {**os.environ, "IOCBENCH_TEST_MARKERS": str(markers)}
    store = Store(tiny.name, root)
    with open(tmp_path / "run1.log", "w") as log:
        proc = _cli(tiny.path, root, "--workers", "2", env=env, log=log)
        deadline = time.monotonic() + 120
        while len(store.cell_files()) < 4 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    before = store.cell_files()
    assert 4 <= len(before) < 12, (tmp_path / "run1.log").read_text()
    for p in before:  # every visible file is complete
        assert set(pd.read_parquet(p)["status"]) == {"ok"}
    finished = {p.stem for p in before}
    time.sleep(0.5)  # orphaned workers finish their cell and exit
    with open(tmp_path / "run2.log", "w") as log:
        assert _cli(tiny.path, root, "--workers", "2", env=env, log=log).wait(timeout=120) == 0
    assert "already stored" in (tmp_path / "run2.log").read_text()
    df = study_results(tiny, root)
    pd.testing.assert_frame_equal(comparable(df), reference, check_exact=True)
    # executions per cell, from the marker each fit writes
    runs = pd.Series([json.loads(p.read_text())["seed"] for p in markers.glob("*.json")]).value_counts()
    seed_of = df.drop_duplicates("key").set_index("key")["seed_train"].astype(str)
    assert all(runs.get(seed_of[k], 0) == 1 for k in finished), runs  # finished cells ran once
    assert all(runs.get(s, 0) >= 1 for s in seed_of)
    assert runs.sum() <= 12 + 4  # at most the cells in flight twice: 2 running, 2 finished but not yet stored
    assert not list(store.cells_dir.glob("*.parquet.tmp"))


@pytest.mark.slow
def test_misbehaving_methods_are_isolated(tmp_path):
    path = tmp_path / "misbehave.toml"
    path.write_text(MISBEHAVE)
    study = load_study(path)
    out = run_study(study, RunOptions(workers=2, cell_timeout=2.0, root=tmp_path / "runs", progress=False))
    assert out["counts"] == {"ok": 2, "failed": 2, "timeout": 1}
    df = study_results(study, tmp_path / "runs").set_index("method")
    assert len(df) == 5
    assert df.loc["test_raises", "status"] == "failed"
    assert "RuntimeError: this method always raises" in df.loc["test_raises", "reason"]
    assert "Traceback" in df.loc["test_raises", "traceback"]
    assert df.loc["test_hangs", "status"] == "timeout" and "killed" in df.loc["test_hangs", "reason"]
    assert df.loc["test_selfkill", "status"] == "failed" and "SIGKILL" in df.loc["test_selfkill", "reason"]
    assert (df.loc["test_lsq", "status"] == "ok").all()


def test_serial_warns_that_timeouts_are_not_enforced(tiny, tmp_path, capsys):
    import io

    stream = io.StringIO()
    (tmp_path / "t.toml").write_text(TINY.replace("seeds = 3", "seeds = 1").replace("sleep = 0.15", "sleep = 0.0"))
    run_study(load_study(tmp_path / "t.toml"), RunOptions(workers=0, cell_timeout=5, root=tmp_path), stream=stream)
    assert "cannot be enforced" in stream.getvalue() and "ok 4" in stream.getvalue()


def test_several_studies_run_as_one_stream_without_waiting_for_each_other(tmp_path):
    """run_studies hands the next study's cells to a worker as soon as it is free: a study that ends
    with a long cell does not hold back the next one, a killed worker is replaced, each study gets its
    own summary, and no cell process outlives the run."""
    from iocbench.study.runner import run_studies

    slow = tmp_path / "slow.toml"  # 2 cells; the second sleeps 1.5 s
    text = TINY.replace('name = "tiny-test"', 'name = "slow-end"').replace("seeds = 3", "seeds = 1")
    text = text.replace('profiles = ["nonlin1", "constant"]', 'profiles = ["nonlin1"]')
    text = text.replace('"Ts, N" = [[0.1, 20], [0.05, 30]]', "Ts = 0.1\nN = 20").replace("evaluate = {N = [40]}", "")
    slow.write_text(text.replace("sleep = 0.15", "sleep = [0.0, 1.5]"))
    misbehave = tmp_path / "misbehave.toml"
    misbehave.write_text(MISBEHAVE)
    studies = [load_study(slow), load_study(misbehave)]
    stream = io.StringIO()
    opts = RunOptions(workers=2, progress=True, cell_timeout=3.0, root=tmp_path / "runs")
    runs = run_studies(studies, opts, stream=stream)
    assert [r["counts"] for r in runs] == [{"ok": 2}, {"ok": 2, "failed": 2, "timeout": 1}]
    assert [r["store"].name for r in runs] == ["slow-end", "misbehave"]
    slow_rows = study_results(studies[0], tmp_path / "runs")
    others = study_results(studies[1], tmp_path / "runs")
    long_end = pd.to_datetime(slow_rows["finished_at"]).max()
    assert (pd.to_datetime(others["started_at"]) < long_end).any()  # the later studies did not wait for it
    text = stream.getvalue()
    for name in ("slow-end", "misbehave"):
        assert f"{name}: " in text and f"results in {tmp_path / 'runs' / name}" in text  # one summary each
    assert "2 studies (local)" in text
    ran = pd.concat([slow_rows, others])
    pids = set(ran.loc[ran["status"] == "ok", "prov_pid"].astype(int))  # failure rows carry the runner's pid
    assert len(pids) >= 2 and os.getpid() not in pids
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(pid) for pid in pids):
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in pids)  # every cell process has exited


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_the_reproduction_runs_all_its_studies_in_one_set_of_cell_processes(tmp_path, monkeypatch):
    from iocbench.report import reproduce

    studies = []
    for role in ("first", "second"):
        path = tmp_path / f"{role}.toml"
        path.write_text(TINY.replace('name = "tiny-test"', f'name = "tiny-{role}"') + f'\n[report]\nrole = "{role}"\n')
        studies.append(load_study(path))
    monkeypatch.setattr(reproduce, "report_studies", lambda profile: studies)
    runs = reproduce.run_all("quick", RunOptions(workers=2, root=tmp_path / "runs", progress=False))
    assert sorted(runs) == ["first", "second"] and all(r["counts"] == {"ok": 12} for r in runs.values())
    pids = [set(study_results(s, tmp_path / "runs")["prov_pid"]) for s in studies]
    assert len(pids[0]) == 2 and pids[0] == pids[1]  # the second study ran in the first one's processes


def test_a_finished_study_can_be_compacted_while_the_run_goes_on(tmp_path, monkeypatch):
    """A several-study run releases a study's store lock once its last cell is stored: compaction of
    that study is possible while the next one runs (and refused for the one running)."""
    from iocbench.study.runner import run_studies

    paths = []
    for name in ("first", "second"):
        path = tmp_path / f"{name}.toml"
        path.write_text(TINY.replace('name = "tiny-test"', f'name = "tiny-{name}"').replace("seeds = 3", "seeds = 1"))
        paths.append(path)
    studies = [load_study(p) for p in paths]
    root = tmp_path / "runs"
    seen = []
    write = Store.write

    def spying_write(self, key, rows):  # before each of the second study's cells is stored
        if self.dir.name == "tiny-second":
            free = [Store(s.name, root).store_lock(exclusive=True, wait=False) for s in studies]
            seen.append([lock is not None for lock in free])
            for lock in free:
                if lock is not None:
                    lock.release()
        return write(self, key, rows)

    monkeypatch.setattr(Store, "write", spying_write)
    runs = run_studies(studies, RunOptions(workers=0, root=root, progress=False))
    assert [r["counts"] for r in runs] == [{"ok": 4}, {"ok": 4}]
    assert seen == [[True, False]] * 4  # the first study's store is free, the running one's is not
    monkeypatch.setattr(Store, "write", write)
    assert Store("tiny-second", root).store_lock(exclusive=True, wait=False) is not None  # all free at the end
