"""Fault suite: killed runners leave no worker process, concurrent runners compute every cell once, a
full disk leaves no partial or temporary file, non-finite fits fail cleanly, read-only commands run
no plugin code, Ctrl-C / SIGTERM / a closed pipe end without a traceback, outputs follow the umask."""

import errno
import json
import os
import re
import signal
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pandas as pd
import psutil
import pytest
from process_tree import stop_trees

from iocbench import atomic, plugins
from iocbench.cli import main
from iocbench.study.cellspec import RunOptions
from iocbench.study.store import CellLock, Store

PLUGINS = Path(__file__).parent / "plugins"
TINY = plugins.load_object(f"{PLUGINS / 'tiny_studies.py'}:TINY")
FAULTY = PLUGINS / "faulty.py"


def _study(tmp_path, name="faults", sleep=0.4, text=None) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(text or TINY.replace('name = "tiny-test"', f'name = "{name}"').replace("0.15", str(sleep)))
    return path


def _default_sigint() -> None:
    """In the child: SIGINT as a terminal's Ctrl-C finds it. A shell starts background jobs with SIGINT
    ignored and children inherit that (a nohup'ed CI run), which would make the Ctrl-C case untestable."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _cli(*args, env=None, **kwargs):
    kwargs.setdefault("preexec_fn", _default_sigint)
    return subprocess.Popen(
        [sys.executable, "-m", "iocbench.cli", *map(str, args)],
        env={**os.environ, **(env or {})},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,
    )


def _until(pred, what, limit=90.0):
    """Poll ``pred`` until it is truthy (a bound on waiting, not a timing assertion)."""
    end = time.monotonic() + limit
    while time.monotonic() < end:
        value = pred()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"never happened: {what}")


def _workers_of(pid: int) -> list[psutil.Process]:
    try:
        kids = psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []
    out = []
    for k in kids:
        try:
            if "iocbench.study.worker" in " ".join(k.cmdline()):
                out.append(k)
        except (psutil.NoSuchProcess, psutil.ZombieProcess):
            pass
    return out


def _survivors(procs, wait=10.0) -> list:
    """The processes still running (zombies count as gone) after up to ``wait`` seconds."""
    end = time.monotonic() + wait
    alive = list(procs)
    while alive and time.monotonic() < end:
        still = []
        for p in alive:
            try:
                if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                    still.append(p)
            except psutil.NoSuchProcess:
                pass
        alive = still
        if alive:
            time.sleep(0.1)
    return alive


def _err_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.strip()]


# ---- killed runners leave no orphan ---------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("how", ["SIGKILL", "SIGTERM", "SIGINT"])
def test_killed_runner_leaves_no_worker(tmp_path, how):
    study = _study(tmp_path, sleep=2.0)
    proc = _cli("run", study, "--workers", "2", "--results", tmp_path / "runs", "--quiet", start_new_session=True)
    workers = _until(lambda: len(_workers_of(proc.pid)) == 2 and _workers_of(proc.pid), "two workers started")
    if how == "SIGINT":  # Ctrl-C in a terminal: the whole foreground process group gets SIGINT
        os.killpg(proc.pid, signal.SIGINT)
    else:
        os.kill(proc.pid, getattr(signal, how))
    _, err = proc.communicate(timeout=60)
    assert _survivors(workers) == [], f"orphaned worker processes after {how}"
    if how == "SIGKILL":
        assert proc.returncode == -signal.SIGKILL
        return
    assert "Traceback" not in err, err
    lines = _err_lines(err)
    assert len(lines) == 1, err
    if how == "SIGINT":
        assert proc.returncode == 130 and "interrupted" in lines[0]
    else:
        assert proc.returncode == 143 and "terminated" in lines[0]


@pytest.mark.slow
def test_killed_dask_side_process_leaves_no_thread_worker(tmp_path):
    """A Dask worker runs each cell on a worker thread's own cell process (run_isolated); SIGKILL of
    the process holding those threads kills the cell processes too."""
    study = tmp_path / "hang.toml"
    study.write_text(
        TINY.replace('name = "tiny-test"', 'name = "hang"').replace(
            f'name = "{PLUGINS / "lsq.py"}:ConstantLSQ"\nsleep = 0.15', f'name = "{PLUGINS / "misbehave.py"}:Hangs"'
        )
    )
    script = textwrap.dedent(
        f"""
        import threading, time
        from iocbench.study.isolate import run_isolated
        from iocbench.study.spec import load_study
        cells = load_study({str(study)!r}).cells()[:2]
        for c in cells:
            threading.Thread(target=run_isolated, args=(c, None), daemon=True).start()
        time.sleep(600)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", script])
    try:
        workers = _until(lambda: len(_workers_of(proc.pid)) == 2 and _workers_of(proc.pid), "two thread workers")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(30)
        assert _survivors(workers) == []
    finally:
        if proc.poll() is None:
            proc.kill()


def test_lock_of_a_killed_process_is_free(tmp_path):
    """A claim dies with its holder: flock is released by the kernel, so there is no stale claim."""
    store = Store("s", tmp_path)
    code = (
        "import sys, time; from iocbench.study.store import Store; "
        f"lock = Store('s', {str(tmp_path)!r}).lock('abc'); print('held' if lock else 'busy', flush=True); "
        "time.sleep(600)"
    )
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert store.lock("abc") is None  # held by the other process
        holder.kill()
        holder.wait(30)
        lock = store.lock("abc")
        assert lock is not None
        assert CellLock.acquire(store.cells_dir / ".abc.lock") is None  # and now we hold it
        lock.release()
        assert not (store.cells_dir / ".abc.lock").exists()
    finally:
        if holder.poll() is None:
            holder.kill()


# ---- concurrent runners ---------------------------------------------------------------------------
@pytest.mark.slow
def test_two_runners_share_the_work_and_compute_each_cell_once(tmp_path):
    study = _study(tmp_path, sleep=0.6)
    root, markers = tmp_path / "runs", tmp_path / "markers"
    env = {"IOCBENCH_TEST_MARKERS": str(markers)}
    first = _cli("run", study, "--workers", "1", "--results", root, env=env)
    _until(lambda: list((root / "faults" / "cells").glob("*.parquet")), "the first runner stored a cell")
    second = _cli("run", study, "--workers", "1", "--results", root, env=env)
    errs = [p.communicate(timeout=300)[1] for p in (first, second)]
    assert [first.returncode, second.returncode] == [0, 0], errs
    fits = [json.loads(p.read_text()) for p in markers.glob("*.json")]
    cells = {(f["seed"], json.dumps(f["params"], sort_keys=True)) for f in fits}
    assert len(fits) == 12 and len(cells) == 12  # every cell computed exactly once
    done = [int(re.search(r"\(ok (\d+),", e).group(1)) for e in errs]
    assert sum(done) == 12 and min(done) >= 1, errs  # both runners computed cells
    assert main(["results", str(study), "--results", str(root)]) == 0


# ---- a full disk ------------------------------------------------------------------------------------
def _enospc_after(monkeypatch, n_ok: int):
    """Make iocbench.atomic's fsync fail with ENOSPC after ``n_ok`` successful calls."""
    real, calls = os.fsync, {"n": 0}

    def fsync(fd):
        if not stat.S_ISREG(os.fstat(fd).st_mode):  # directory fsyncs are best effort anyway
            return real(fd)
        calls["n"] += 1
        if calls["n"] > n_ok:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd)

    monkeypatch.setattr(atomic.os, "fsync", fsync)


def _listing(root: Path) -> dict:
    return {str(p.relative_to(root)): p.read_bytes() if p.is_file() else None for p in sorted(root.rglob("*"))}


@pytest.fixture()
def data(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["demos", "--system", "spring1", "--N", "12", "--count", "3", "--out", "d.npz"]) == 0
    assert main(["demos", "--system", "spring1", "--N", "12", "--count", "2", "--seed", "1", "--out", "v.npz"]) == 0
    assert main(["fit", "--method", "spioc", "--system", "spring1", "--data", "d.npz", "--out", "old.json"]) == 0
    return tmp_path


def test_cell_stored_by_another_runner_while_planning_is_not_recomputed(tmp_path, monkeypatch):
    """The race the concurrent runners hit: another runner stores a cell after this one read the
    statuses but before it claims the cell. The claim must see it (stamps predate the statuses)."""
    import shutil

    from iocbench.study.runner import run_study
    from iocbench.study.spec import load_study

    study = load_study(_study(tmp_path, "race", sleep=0.0))
    other, mine = tmp_path / "other", tmp_path / "mine"
    assert run_study(study, RunOptions(workers=0, root=other, progress=False))["counts"] == {"ok": 12}
    real = Store.statuses

    def statuses_then_the_other_runner_stores(self):
        out = real(self)
        if self.dir.parent == mine and not self.cells_dir.exists():
            shutil.copytree(other / "race" / "cells", self.cells_dir)  # the other runner finishes
        return out

    monkeypatch.setattr(Store, "statuses", statuses_then_the_other_runner_stores)
    out = run_study(study, RunOptions(workers=0, root=mine, progress=False))
    assert out["run"] == 12 and out["counts"] == {"elsewhere": 12}  # planned, but none computed twice


def test_full_disk_fit_keeps_old_estimate(data, monkeypatch, capsys):
    capsys.readouterr()
    before = _listing(data)
    _enospc_after(monkeypatch, 0)
    argv = ["fit", "--method", "spioc", "--system", "spring1", "--data", "d.npz", "--out", "old.json"]
    assert main(argv) == 1
    lines = _err_lines(capsys.readouterr().err)
    assert len(lines) == 1 and "old.json" in lines[0] and "No space left" in lines[0]
    assert _listing(data) == before  # old estimate untouched, no temporary file


def test_full_disk_demos_and_results_csv_leave_nothing(data, monkeypatch, capsys):
    root = data / "runs"
    assert main(["run", "tiny", "--workers", "0", "--results", str(root), "--quiet"]) == 0
    capsys.readouterr()
    before = _listing(data)
    _enospc_after(monkeypatch, 0)
    assert main(["demos", "--system", "spring1", "--N", "12", "--count", "2", "--out", "new.npz"]) == 1
    assert main(["results", "tiny", "--results", str(root), "--csv", "t.csv"]) == 1
    assert main(["results", "tiny", "--results", str(root), "--compact"]) == 1
    lines = _err_lines(capsys.readouterr().err)
    assert len(lines) == 3 and all("No space left" in line for line in lines), lines
    assert "new.npz" in lines[0] and "t.csv" in lines[1] and "table.parquet" in lines[2]
    assert _listing(data) == before  # no csv, no table, cell files kept, no *.tmp


def test_full_disk_during_run_stores_whole_cells_and_resumes(tmp_path, monkeypatch, capsys):
    study, root = _study(tmp_path, sleep=0.0), tmp_path / "runs"
    _enospc_after(monkeypatch, 3)
    assert main(["run", str(study), "--workers", "1", "--results", str(root), "--quiet"]) == 1
    lines = _err_lines(capsys.readouterr().err)
    assert len(lines) == 1 and "No space left" in lines[0] and ".parquet" in lines[0]
    cells = root / "faults" / "cells"
    assert len(list(cells.glob("*.parquet"))) == 3 and not list(cells.glob(".*"))  # no tmp, no lock left
    assert all(len(pd.read_parquet(p)) == 2 for p in cells.glob("*.parquet"))
    assert _survivors(_workers_of(os.getpid()), wait=5) == []
    monkeypatch.undo()
    assert main(["run", str(study), "--workers", "0", "--results", str(root), "--quiet"]) == 0
    assert len(list(cells.glob("*.parquet"))) == 12


@pytest.mark.slow
def test_full_disk_report_leaves_no_partial_report(tmp_path, monkeypatch, capsys):
    from iocbench.report import figures

    calls = {"n": 0}
    real = figures.save

    def save(fig, stem):
        calls["n"] += 1
        if calls["n"] > 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fig, stem)

    monkeypatch.setattr(figures, "save", save)
    monkeypatch.setenv("IOCBENCH_CACHE_DIR", "")  # every figure drawn: none comes from an earlier build's cache
    out = tmp_path / "site" / "report.html"
    out.parent.mkdir()
    assert main(["report", "--results", str(tmp_path / "none"), "--out", str(out)]) == 1
    lines = [line for line in _err_lines(capsys.readouterr().err) if "error" in line]
    assert len(lines) == 1 and "report.html" in lines[0] and "No space left" in lines[0]
    assert list(out.parent.iterdir()) == []  # no report, no figures/, no staging dir
    monkeypatch.undo()
    assert main(["report", "--results", str(tmp_path / "none"), "--out", str(out)]) == 0
    assert out.is_file() and any((out.parent / "figures").iterdir())
    assert sorted(p.name for p in out.parent.iterdir()) == ["figures", "report.html"]


@pytest.fixture()
def tiny_tmpfs(tmp_path):
    """A 96 KiB tmpfs (a real full disk); needs root to mount."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=96k", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_really_full_disk_run_and_fit(tiny_tmpfs, data, capsys):
    study = _study(data, sleep=0.0)
    code = main(["run", str(study), "--workers", "0", "--results", str(tiny_tmpfs), "--quiet"])
    err = capsys.readouterr().err
    assert code == 1 and len(_err_lines(err)) == 1 and "No space left" in err, err
    cells = tiny_tmpfs / "faults" / "cells"
    stored = list(cells.glob("*.parquet"))
    assert 0 < len(stored) < 12 and not list(cells.glob(".*"))
    assert all(len(pd.read_parquet(p)) == 2 for p in stored)  # every stored cell is whole
    filler = tiny_tmpfs / "filler"
    with open(filler, "wb", buffering=0) as fh:  # fill what is left
        try:
            while True:
                fh.write(b"\0" * 1024)
        except OSError:
            pass
    argv = ["fit", "--method", "spioc", "--system", "spring1", "--data", "d.npz", "--out", str(tiny_tmpfs / "e.json")]
    assert main(argv) == 1
    assert "No space left" in capsys.readouterr().err
    assert sorted(p.name for p in tiny_tmpfs.iterdir()) == ["faults", "filler"]  # no estimate, no temp file


# ---- non-finite fits --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "cls,why",
    [("NaNTheta", "non-finite Theta_hat"), ("InfObjective", "non-finite objective"), ("RaisesValueError", "aligned")],
)
def test_non_finite_or_raising_fit_is_a_failed_fit(data, capsys, cls, why):
    capsys.readouterr()
    before = _listing(data)
    argv = ["fit", "--method", f"{FAULTY}:{cls}", "--system", "spring1", "--data", "d.npz", "--out", "old.json"]
    assert main(argv) == 1
    lines = _err_lines(capsys.readouterr().err)
    assert len(lines) == 1 and why in lines[0] and "test_" in lines[0]  # names the method
    assert _listing(data) == before


def test_score_of_an_estimate_non_finite_elsewhere_fails(data, capsys):
    argv = ["fit", "--method", f"{FAULTY}:NaNAway", "--system", "spring1", "--data", "d.npz", "--out", "away.json"]
    assert main(argv) == 0
    assert main(["demos", "--system", "spring1", "--Ts", "0.05", "--N", "12", "--count", "2", "--out", "o.npz"]) == 0
    capsys.readouterr()
    assert main(["score", "--estimate", "away.json", "--data", "o.npz", "--allow-path-plugins"]) == 1
    lines = _err_lines(capsys.readouterr().err)
    assert len(lines) == 1 and "test_nan_away" in lines[0] and "non-finite" in lines[0]


def test_non_finite_fit_in_a_study_is_a_failed_row(tmp_path):
    from iocbench.study.runner import run_study
    from iocbench.study.spec import load_study
    from iocbench.study.store import study_results

    text = TINY.replace('name = "tiny-test"', 'name = "nan"').split("[[methods]]")[0]
    text += f'[[methods]]\nname = "{FAULTY}:NaNTheta"\n[[methods]]\nname = "{FAULTY}:InfObjective"\n'
    study = load_study(_study(tmp_path, "nan", text=text))
    out = run_study(study, RunOptions(workers=0, root=tmp_path / "runs", progress=False))
    assert out["counts"] == {"failed": 24}
    df = study_results(study, tmp_path / "runs")
    reasons = set(df.drop_duplicates("key")["reason"])
    assert any("non-finite Theta_hat" in r for r in reasons) and any("non-finite objective" in r for r in reasons)
    assert df["status"].eq("failed").all()


def _one_seed(text: str) -> str:
    """The tiny study without its methods, one seed."""
    return text.split("[[methods]]")[0].replace("seeds = 3", "seeds = 1")


# ---- compacting a grid mixing strings and numbers ------------------------------------------------
def test_compact_mixed_type_grid(tmp_path, capsys):
    text = _one_seed(TINY.replace('name = "tiny-test"', 'name = "mixed"'))
    text += f'[[methods]]\nname = "{FAULTY}:AnyTag"\ntag = [1, "auto", 2.5]\n'
    study = _study(tmp_path, "mixed", text=text)
    root = tmp_path / "runs"
    assert main(["run", str(study), "--workers", "0", "--results", str(root), "--quiet"]) == 0
    assert main(["results", str(study), "--results", str(root), "--import-plugins", "--compact"]) == 0
    table = pd.read_parquet(root / "mixed" / "table.parquet")
    assert set(table["param_tag"]) == {"1", "auto", "2.5"}
    assert not list((root / "mixed" / "cells").glob("*"))
    assert main(["results", str(study), "--results", str(root), "--import-plugins"]) == 0
    assert "mixed: 12 of 12 cells stored" in capsys.readouterr().out


# ---- read-only commands run no plugin code -----------------------------------------------------
@pytest.mark.slow
def test_results_never_imports_path_plugins(tmp_path):
    text = _one_seed(TINY.replace('name = "tiny-test"', 'name = "marked"'))
    study = _study(tmp_path, "marked", text=text + f'[[methods]]\nname = "{FAULTY}:AnyTag"\n')
    marker, root = tmp_path / "imported", tmp_path / "runs"
    env = {"IOCBENCH_TEST_IMPORT_MARKER": str(marker)}

    def cli(*args):
        p = _cli(*args, env=env)
        return p.communicate(timeout=300)[1], p.returncode

    err, code = cli("run", study, "--workers", "0", "--results", root, "--quiet")
    assert code == 0 and marker.is_file(), err  # running imports it (that is what a plugin is for)
    marker.unlink()
    err, code = cli("results", study, "--results", root, "--csv", tmp_path / "t.csv")
    assert code == 0 and not marker.exists(), err
    assert "not imported" in err and len(pd.read_csv(tmp_path / "t.csv")) == 8
    err, code = cli("run", study, "--dry-run", "--results", root)
    assert code == 0 and marker.is_file()  # --dry-run imports it, as its help says


# ---- a closed pipe; the umask ---------------------------------------------------------------------
def test_closed_pipe_is_quiet(tmp_path):
    err = tmp_path / "err.txt"
    cmd = f"{sys.executable} -m iocbench.cli methods 2>{err} | true; echo ${{PIPESTATUS[0]}}"
    status = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True).stdout.strip()
    assert status in ("0", "141") and err.read_text() == ""  # 0 if it wrote before `true` left


@pytest.mark.parametrize("mask,mode", [(0o022, 0o644), (0o027, 0o640)])
def test_outputs_follow_the_umask(data, monkeypatch, capsys, mask, mode):
    old = os.umask(mask)
    try:
        root = data / "runs"
        assert main(["fit", "--method", "spioc", "--system", "spring1", "--data", "d.npz", "--out", "e.json"]) == 0
        assert main(["demos", "--system", "spring1", "--N", "12", "--count", "2", "--out", "n.csv"]) == 0
        assert main(["convert", "d.npz", "c.npz"]) == 0
        assert main(["run", "tiny", "--workers", "0", "--results", str(root), "--quiet"]) == 0
        assert main(["results", "tiny", "--results", str(root), "--csv", "t.csv", "--compact"]) == 0
        os.mkdir("rep")
        assert main(["report", "--results", str(root), "--out", "rep/r.html"]) == 0
    finally:
        os.umask(old)
    files = [data / n for n in ("e.json", "n.csv", "c.npz", "t.csv", "rep/r.html")]
    files += [root / "tiny" / "table.parquet", *(data / "rep" / "figures").iterdir()]
    assert {oct(f.stat().st_mode & 0o777) for f in files} == {oct(mode)}


def test_parent_gone_check():
    from iocbench.study.parentdeath import parent_gone

    assert not parent_gone(os.getppid()) and not parent_gone(None)
    assert parent_gone(os.getppid() + 1)


@pytest.mark.slow
def test_killed_dask_worker_leaves_no_cell_process(tmp_path):
    """A real Dask worker (2 threads, with its nanny) running two hanging cells: SIGKILL of the Dask
    worker process kills both cell processes it started (one per worker thread)."""
    from distributed import Client

    study = tmp_path / "hang.toml"
    study.write_text(
        TINY.replace('name = "tiny-test"', 'name = "hang"').replace(
            f'name = "{PLUGINS / "lsq.py"}:ConstantLSQ"\nsleep = 0.15', f'name = "{PLUGINS / "misbehave.py"}:Hangs"'
        )
    )
    sched_file, procs = tmp_path / "scheduler.json", []

    def dask(*args):
        log = open(tmp_path / f"dask{len(procs)}.log", "w")
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=log, stderr=log, cwd=tmp_path))

    dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file))
    client = runner = None
    try:
        _until(lambda: sched_file.is_file() and sched_file.read_text().strip(), "the scheduler started")
        address = json.loads(sched_file.read_text())["address"]
        dask("worker", address, "--nthreads", "2", "--no-dashboard", "--local-directory", str(tmp_path / "w"))
        client = Client(address, timeout="30s")
        client.wait_for_workers(1, timeout=60)
        (worker_pid,) = client.run(os.getpid).values()
        runner = _cli("run", study, "--scheduler", address, "--results", tmp_path / "runs", "--quiet")
        cells = _until(lambda: len(_workers_of(worker_pid)) == 2 and _workers_of(worker_pid), "two cell processes")
        os.kill(worker_pid, signal.SIGKILL)
        assert _survivors(cells) == [], "cell processes outlived their Dask worker"
    finally:
        if runner is not None:
            runner.kill()
            runner.wait(30)
        if client is not None:
            client.close()
        stop_trees(procs)


# ---- a store that recovers: unreadable files moved aside, compaction never beside a run ------------------
SMALL = f"""
name = "small"
systems = ["spring1"]
profiles = ["constant"]
Ts = 0.1
N = 12
D_train = 2
D_val = 1
D_test = 1
seeds = 3
[[methods]]
name = "{PLUGINS / "lsq.py"}:ConstantLSQ"
"""


def _small(tmp_path):
    from iocbench.study import run_study
    from iocbench.study.spec import load_study

    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    study = load_study(path)
    root = tmp_path / "runs"
    return path, study, lambda **kw: run_study(study, RunOptions(workers=0, root=root, progress=False, **kw))


@pytest.mark.parametrize("damage", ["truncated", "not-parquet", "empty"])
def test_unreadable_cell_is_moved_aside_reported_and_recomputed(tmp_path, capsys, damage):
    path, study, run = _small(tmp_path)
    assert run()["run"] == 3
    store = Store("small", tmp_path / "runs")
    victim = store.cell_files()[1]
    data = victim.read_bytes()
    victim.write_bytes({"truncated": data[: len(data) // 2], "not-parquet": b"junk" * 10, "empty": b""}[damage])
    capsys.readouterr()
    assert main(["results", str(path), "--results", str(tmp_path / "runs"), "--import-plugins"]) == 0
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(victim) in lines[0] and "moved to" in lines[0] and "recomputed" in lines[0], err
    assert not victim.exists() and len(list(store.aside_dir.iterdir())) == 1
    assert store.load()["key"].nunique() == 2  # the other cells are shown
    summary = run()
    assert summary["run"] == 1 and victim.exists()  # the next run recomputes exactly that cell
    assert store.load()["key"].nunique() == 3


def test_unreadable_compacted_table_is_moved_aside_and_its_cells_recomputed(tmp_path):
    _, study, run = _small(tmp_path)
    run()
    store = Store("small", tmp_path / "runs")
    store.compact()
    store.table_path.write_bytes(store.table_path.read_bytes()[:100])
    with pytest.warns(UserWarning, match="table.parquet: unreadable stored result .*moved to"):
        assert store.load().empty
    assert not store.table_path.exists()
    assert run()["run"] == 3 and store.load()["key"].nunique() == 3


def test_compaction_is_refused_while_a_run_holds_the_store(tmp_path, capsys):
    path, study, run = _small(tmp_path)
    run()
    store = Store("small", tmp_path / "runs")
    with store.store_lock(exclusive=False):  # what a runner holds for its whole run
        with pytest.raises(ValueError, match="a run is using this store"):
            store.compact()
        assert main(["results", str(path), "--results", str(tmp_path / "runs"), "--compact", "--import-plugins"]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and "a run is using this store" in err and str(store.dir) in err
    assert store.compact() == store.table_path and not store.cell_files()


@pytest.mark.slow
def test_compaction_racing_forced_runs_loses_no_result(tmp_path):
    """20 rounds: a forced run (every cell rewritten) while another thread compacts as often as it can;
    after each round the store holds every cell with the rows that round wrote."""
    import threading

    _, study, run = _small(tmp_path)
    store = Store("small", tmp_path / "runs")
    written: dict = {}
    real_write = Store.write

    def recording_write(self, key, rows):
        written[key] = [dict(r) for r in rows]
        return real_write(self, key, rows)

    Store.write = recording_write
    compacted, refused = [0], [0]
    try:
        for _ in range(20):
            done = threading.Event()

            def compactor(done=done):
                while not done.is_set():
                    try:
                        Store("small", tmp_path / "runs").compact()
                        compacted[0] += 1
                    except ValueError:
                        refused[0] += 1

            t = threading.Thread(target=compactor)
            t.start()
            try:
                run(force=True)
            finally:
                done.set()
                t.join()
            df = store.load().set_index("key")
            assert set(df.index) == set(written)
            for key, rows in written.items():
                assert df.loc[[key], "fit_wall_s"].tolist() == [r["fit_wall_s"] for r in rows], key
    finally:
        Store.write = real_write
    assert compacted[0] > 0 and refused[0] > 0  # they did race


def test_a_method_calling_sys_exit_is_a_failed_cell(tmp_path):
    from iocbench.study import run_study
    from iocbench.study.spec import load_study
    from iocbench.study.store import study_results

    (tmp_path / "exits.py").write_text(
        "import sys\nfrom iocbench.method import Method\n\n\nclass Exits(Method):\n    name = 'exits'\n\n"
        "    def fit(self, problem):\n        sys.exit(0)\n\n    def theta(self, t):\n        return None\n"
    )
    path = tmp_path / "exits.toml"
    path.write_text(
        SMALL.replace('name = "small"', 'name = "exits"').replace(
            f"{PLUGINS / 'lsq.py'}:ConstantLSQ", f"{tmp_path / 'exits.py'}:Exits"
        )
    )
    study = load_study(path)
    summary = run_study(study, RunOptions(workers=0, root=tmp_path / "runs", progress=False))
    df = study_results(study, tmp_path / "runs")
    assert summary["counts"] == {"failed": 3} and set(df["status"]) == {"failed"}
    assert df["reason"].str.contains(r"sys.exit\(0\)").all()
