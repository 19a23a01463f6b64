"""nox sessions of iocbench: ``nox -s tests``, ``nox -s bench``, ``nox -s reproduce``, ``nox -s report``.

Each session runs in its own virtualenv (nox's default venv backend, Python 3.11) with the project
installed in editable mode with its test extras. ``bench`` runs the asv suite (asv.conf.json,
benchmarks/) against the current checkout in that environment and publishes asv's HTML under
.asv/html; ``nox -s bench -- full`` runs every benchmark with asv's full sampling instead of --quick,
and any other arguments are passed to ``asv run`` (e.g. ``-- --bench KKTAssembly --show-stderr``
to see why a benchmark failed).

Every session runs BLAS single-threaded unless OPENBLAS_NUM_THREADS/OMP_NUM_THREADS/MKL_NUM_THREADS
are set: on the 2-core machines multi-threaded OpenBLAS made TTD-IOC fits 10-30x slower (thread
oversubscription), and the studies parallelise over cells instead.
"""

import os
import subprocess

import nox

nox.options.sessions = ["tests"]
PYTHON = "3.11"
BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _install(session):
    for var in BLAS_THREADS:
        session.env[var] = os.environ.get(var, "1")
    session.install("-e", ".[test]")


@nox.session(python=PYTHON)
def tests(session):
    """The pytest suite (pytest-benchmark micro-benchmarks disabled by pyproject's addopts)."""
    _install(session)
    session.run("python", "-m", "pytest", *session.posargs)


@nox.session(python=PYTHON)
def bench(session):
    """asv against HEAD in this environment: asv machine --yes; asv run -E existing; asv publish."""
    _install(session)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], check=True, capture_output=True, text=True).stdout.strip()
    args = list(session.posargs)
    mode = [] if "full" in args else ["--quick"]
    args = [a for a in args if a != "full"]
    session.run("asv", "machine", "--yes")
    # exit code 2 = some benchmark failed: still publish, then fail via `iocbench perf --strict`
    session.run("asv", "run", "-E", "existing", "--set-commit-hash", commit, *mode, *args, success_codes=[0, 2])
    session.run("asv", "publish")
    session.run("iocbench", "perf", "--strict")


@nox.session(python=PYTHON)
def reproduce(session):
    """The quick paper reproduction (``iocbench reproduce``, implemented with issue 5)."""
    _install(session)
    session.run("iocbench", "reproduce", "--profile", "quick", *session.posargs)


@nox.session(python=PYTHON)
def report(session):
    """The HTML report from stored results and asv's JSON (``iocbench report``, issue 5)."""
    _install(session)
    session.run("iocbench", "report", *session.posargs)
