"""A cell worker that abandoned a solver call (a fatrop call past its wall time, still running on its
thread) ends after that cell: it sends (RETIRE, rows), its parent closes it and starts a fresh one."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from iocbench.core import bounded_call
from iocbench.study import isolate


class _Conn:
    """A worker's end of the pipes: ``inbox`` is what it receives, ``sent`` what it sends."""

    def __init__(self, inbox):
        self.inbox, self.sent = list(inbox), []

    def recv(self):
        if not self.inbox:
            raise EOFError
        return self.inbox.pop(0)

    def send(self, obj):
        self.sent.append(obj)


@pytest.fixture
def release():
    """An event the abandoned calls of a test wait on; set at its end so their threads finish."""
    ev = threading.Event()
    yield ev
    ev.set()
    for w in list(bounded_call.ABANDONED):
        w.thread.join(60)


def _abandoning_cell(release):
    def execute(cell):
        ok, _ = bounded_call.call_bounded(lambda: release.wait(120), 0.01)
        return [{"cell": cell, "status": "ok" if ok else "abandoned"}]

    return execute


def test_a_cell_that_abandons_a_call_ends_the_worker_after_its_rows(monkeypatch, release):
    monkeypatch.setattr(isolate, "execute_cell", _abandoning_cell(release))
    conn = _Conn(["c1", "c2", None])
    assert isolate.worker_main(conn) == isolate.RETIRE
    assert conn.sent == ["started", (isolate.RETIRE, [{"cell": "c1", "status": "abandoned"}])]
    assert conn.inbox == ["c2", None]  # the next cell is left for a fresh worker
    assert bounded_call.abandoned_running() >= 1


def test_a_worker_whose_cells_abandon_nothing_serves_every_cell(monkeypatch):
    monkeypatch.setattr(isolate, "execute_cell", lambda cell: [{"cell": cell}])
    monkeypatch.setattr(isolate, "abandoned_running", lambda: 0)
    conn = _Conn(["c1", "c2", None])
    assert isolate.worker_main(conn) is None
    assert conn.sent == ["started", [{"cell": "c1"}], "started", [{"cell": "c2"}]]


def test_abandoned_running_counts_only_live_abandoned_calls(release):
    before = bounded_call.abandoned_running()
    ok, _ = bounded_call.call_bounded(lambda: release.wait(120), 0.01)
    assert not ok
    assert bounded_call.abandoned_running() == before + 1
    release.set()
    bounded_call.ABANDONED[-1].thread.join(60)
    assert bounded_call.abandoned_running() == before


class _Pipe:
    """The parent's end: the worker's messages in order."""

    def __init__(self, msgs):
        self.msgs = list(msgs)
        self.r = None

    def poll(self, timeout=0.0):
        return bool(self.msgs)

    def recv(self):
        return self.msgs.pop(0)

    def send(self, obj):
        raise BrokenPipeError

    def close(self):
        pass


def _worker_with(msgs):
    w = isolate.Worker.__new__(isolate.Worker)
    w.proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    w.conn, w.cell, w.deadline, w.retiring, w.timeout = _Pipe(msgs), "c1", None, False, None
    w.started, w.t0 = None, time.perf_counter()
    return w


def test_the_parent_takes_the_rows_of_a_retiring_worker_and_closes_it():
    rows = [{"status": "ok"}]
    w = _worker_with(["started", (isolate.RETIRE, rows)])
    assert w.poll() == rows
    assert w.retiring and not w.alive  # killed: the local backend does not reuse it, Dask starts a new one


def test_the_parent_keeps_a_worker_that_does_not_retire():
    rows = [{"status": "ok"}]
    w = _worker_with(["started", rows])
    try:
        assert w.poll() == rows
        assert w.alive and not w.retiring
    finally:
        w.proc.kill()
        w.proc.wait()


SCRIPT = """
import os, pickle, sys, threading
from iocbench.core import bounded_call
from iocbench.study import isolate, worker

def execute(cell):  # a call that never returns, abandoned after 0.05 s (as a hung fatrop call)
    bounded_call.call_bounded(lambda: threading.Event().wait(), 0.05)
    return [{"cell": cell}]

isolate.execute_cell = execute
worker.main([sys.argv[1], sys.argv[2]])
print("not reached: the worker exits in main")
"""


def test_the_worker_process_exits_after_the_cell_though_the_abandoned_call_never_returns(tmp_path):
    from multiprocessing.connection import Connection

    p2c_r, p2c_w = os.pipe()
    c2p_r, c2p_w = os.pipe()
    to_child, from_child = Connection(p2c_w, readable=False), Connection(c2p_r, writable=False)
    from iocbench.study.parentdeath import PARENT_ENV

    proc = subprocess.Popen(
        [sys.executable, "-c", SCRIPT, str(p2c_r), str(c2p_w)],
        pass_fds=(p2c_r, c2p_w),
        env={**os.environ, PARENT_ENV: str(os.getpid())},
        stdout=subprocess.PIPE,
        text=True,
    )
    os.close(p2c_r)
    os.close(c2p_w)
    to_child.send("c1")
    to_child.send("c2")
    try:
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0
    assert "not reached" not in out
    msgs = []
    while from_child.poll():
        try:
            msgs.append(from_child.recv())
        except EOFError:
            break
    assert msgs == ["started", (isolate.RETIRE, [{"cell": "c1"}])]  # c2 never started
    assert pickle.dumps(msgs)  # plain data, as the parent reads it


PLUGINS = Path(__file__).parent / "plugins"
STUDY = f"""
name = "retire"
systems = ["spring1"]
profiles = ["nonlin1"]
Ts = 0.1
N = 20
D_train = 2
D_val = 2
D_test = 2
seeds = 1
[[methods]]
name = "{PLUGINS / "misbehave.py"}:AbandonsACall"
[[methods]]
name = "{PLUGINS / "lsq.py"}:ConstantLSQ"
ridge = [0.0, 0.1]
"""


def test_the_local_backend_runs_the_cells_after_an_abandoning_one_in_a_fresh_worker(tmp_path):
    from iocbench.study.cellspec import RunOptions
    from iocbench.study.runner import run_study
    from iocbench.study.spec import load_study
    from iocbench.study.store import study_results

    path = tmp_path / "retire.toml"
    path.write_text(STUDY)
    study = load_study(path)
    out = run_study(study, RunOptions(workers=1, root=tmp_path / "runs", progress=False))
    assert out["counts"] == {"ok": 3}
    rows = study_results(study, tmp_path / "runs").sort_values("started_at")
    abandons = rows["method_spec"].str.endswith(":AbandonsACall")
    assert list(abandons) == [True, False, False]  # the cells run in the study's order on one worker
    first, after = rows["prov_pid"][abandons].iloc[0], set(rows["prov_pid"][~abandons])
    assert first not in after  # the abandoning cell's worker ended after it ...
    assert len(after) == 1  # ... and the fresh one, abandoning nothing, served both later cells


def test_the_dask_task_replaces_a_worker_that_retired(monkeypatch):
    made = []

    class Fake:
        def __init__(self):
            self.alive, self.n = True, len(made)
            made.append(self)

        def submit(self, cell, timeout):
            self.cell = cell

        def run_submitted(self):
            self.alive = self.cell != "abandons"  # as Worker.poll after (RETIRE, rows): closed
            return [{"cell": self.cell, "worker": self.n}]

    monkeypatch.setattr(isolate, "Worker", Fake)
    monkeypatch.setattr(isolate, "_LOCAL", threading.local())
    got = [isolate.run_isolated(c)[0]["worker"] for c in ("a", "abandons", "b", "c")]
    assert got == [0, 0, 1, 1]
