"""nox sessions of iocbench: ``nox -s tests``, ``nox -s bench``, ``nox -s bench-history``,
``nox -s bench-compare``, ``nox -s reproduce``, ``nox -s report``, ``nox -s docs``, ``nox -s lock``.

Every session installs the project with the lock of the development and CI environment
(``constraints.txt``: every package of the extras and their dependencies, pinned), so a session runs the
versions CI runs; ``nox -s lock`` regenerates that file from pyproject.toml with uv's resolver.

Each session runs in its own virtualenv (nox's default venv backend, Python 3.11) with the project
installed in editable mode with its test extras (which bring asv).

- ``bench`` runs the asv suite (benchmarks/) against this checkout in that environment
  (asv.existing.conf.json, stamped with HEAD's hash) and publishes asv's HTML under .asv/html;
  ``nox -s bench -- full`` runs every benchmark with asv's full sampling instead of --quick, and any
  other arguments are passed to ``asv run`` (e.g. ``-- --bench KKTAssembly --show-stderr``).
- ``bench-history -- <range>`` (default HEAD~3..HEAD) times every commit of a git range in quick
  mode, each built and installed in its own virtualenv from the package registry (asv.conf.json);
  benchmarks that fail or skip on an old commit are recorded as such and the run goes on. Further
  arguments go to ``asv run`` (e.g. ``--bench TTDSolvers``). Then prints the key benchmarks' history.
- ``bench-compare -- <base>`` runs ``asv continuous`` between <base> and HEAD (both commits in the
  same run, full sampling, the key benchmarks of iocbench.report.perf.KEY_BENCHMARKS unless ``--bench`` is
  given) and exits non-zero when a time_* result of HEAD is slower than <base>'s by more than
  BENCH_FACTOR (1.5x) or newly fails (``iocbench perf --compare``).

``docs`` builds the documentation site (Sphinx, docs/conf.py) into docs/_build/html with warnings as errors
(``-W --keep-going``), executing the gallery's examples; further arguments go to ``sphinx-build``.

Every session runs BLAS single-threaded unless OPENBLAS_NUM_THREADS/OMP_NUM_THREADS/MKL_NUM_THREADS
are set: on the 2-core machines multi-threaded OpenBLAS made TTD-IOC fits 10-30x slower (thread
oversubscription), and the studies parallelise over cells instead.
"""

import os
import subprocess
import tempfile
import time
import tomllib

import nox

nox.options.sessions = ["tests"]
PYTHON = "3.11"
BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
EXISTING_CONF = "asv.existing.conf.json"
BENCH_FACTOR = 1.5
LOCK = "constraints.txt"
"""The lock: ``pip install -c constraints.txt -e ".[test]"`` installs exactly what CI runs."""
"""bench-compare fails when HEAD's time of a benchmark exceeds the base's by more than this factor."""


def _install(session):
    for var in BLAS_THREADS:
        session.env[var] = os.environ.get(var, "1")
    session.install("-c", LOCK, "-e", ".[test,bench]")


@nox.session(python=PYTHON)
def lock(session):
    """Regenerate constraints.txt: uv's resolver over every extra of pyproject.toml and the build
    requirements (setuptools), for Python 3.11 on every platform (``--universal``)."""
    session.install("-c", LOCK, "uv")
    with open("pyproject.toml", "rb") as f:
        build = tomllib.load(f)["build-system"]["requires"]
    with tempfile.NamedTemporaryFile("w", suffix=".in", delete=False) as req:
        req.write("\n".join(build) + "\n")
    try:
        session.run(
            "uv",
            "pip",
            "compile",
            "pyproject.toml",
            req.name,
            "--all-extras",
            "--universal",
            "--python-version",
            PYTHON,
            "--no-header",
            "--quiet",
            "-o",
            LOCK,
        )
    finally:
        os.unlink(req.name)
    with open(LOCK) as f:
        body = f.read().replace(f"-r {req.name}", "[build-system] requires (pyproject.toml)")
    head = (
        "# The lock of iocbench's development and CI environment, made by `nox -s lock` (uv pip compile\n"
        "# pyproject.toml + the build requirements, every extra, --universal, Python 3.11). Install with\n"
        '#   pip install -c constraints.txt -e ".[test]"\n'
    )
    with open(LOCK, "w") as f:
        f.write(head + body)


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
    asv = ("asv", "--config", EXISTING_CONF)
    session.run(*asv, "machine", "--yes")
    # exit code 2 = some benchmark failed: still publish, then fail via `iocbench perf --strict`
    session.run(*asv, "run", "-E", "existing", "--set-commit-hash", commit, *mode, *args, success_codes=[0, 2])
    session.run(*asv, "publish")
    session.run("iocbench", "perf", "--strict")


@nox.session(name="bench-history", python=PYTHON)
def bench_history(session):
    """asv run --quick <range>: every commit of the range in its own virtualenv (asv.conf.json)."""
    _install(session)
    args = list(session.posargs)
    commits = args.pop(0) if args and not args[0].startswith("-") else "HEAD~3..HEAD"
    session.run("asv", "machine", "--yes")
    # exit code 2 = some benchmark failed on some commit (e.g. an old commit lacks a method): expected
    session.run("asv", "run", "--quick", "--show-stderr", commits, *args, success_codes=[0, 2])
    session.run("iocbench", "perf", "--history")


@nox.session(name="bench-compare", python=PYTHON)
def bench_compare(session):
    """asv continuous <base> HEAD; fails if a time_* benchmark got slower by > BENCH_FACTOR."""
    _install(session)
    args = list(session.posargs)
    if not args or args[0].startswith("-"):
        session.error("usage: nox -s bench-compare -- <base commit> [asv continuous arguments]")
    base = args.pop(0)
    if not any(a.startswith(("--bench", "-b")) for a in args):
        out = session.run("iocbench", "perf", "--key-bench-regex", silent=True)
        regexes = [r for r in out.splitlines() if r.startswith("^")]
        args += [f"--bench={r}" for r in regexes]
    since = time.time()
    session.run("asv", "machine", "--yes")
    # asv's own exit status is not the verdict: it is 2 (and skips its comparison) when any
    # benchmark failed on either commit, and 1 when a track_* value (an error, a ratio) moved;
    # the decision is `iocbench perf --compare` on the time_* results of this run only.
    session.run(
        "asv", "continuous", f"--factor={BENCH_FACTOR}", "--show-stderr", base, "HEAD", *args, success_codes=[0, 1, 2]
    )
    session.run("iocbench", "perf", "--compare", base, "HEAD", f"--factor={BENCH_FACTOR}", f"--since={int(since)}")


@nox.session(python=PYTHON)
def reproduce(session):
    """The quick paper reproduction (``iocbench reproduce``)."""
    _install(session)
    session.run("iocbench", "reproduce", "--profile", "quick", *session.posargs)


DOCS_BUILD = ("sphinx-build", "-W", "--keep-going", "-b", "html", "docs", "docs/_build/html")
"""The documentation build: ``nox -s docs`` and .ci/run run exactly this command."""


@nox.session(python=PYTHON)
def docs(session):
    """The documentation site: sphinx-build -W --keep-going -b html docs docs/_build/html."""
    for var in BLAS_THREADS:
        session.env[var] = os.environ.get(var, "1")
    session.install("-c", LOCK, "-e", ".[docs]")
    session.run(*DOCS_BUILD, *session.posargs)


@nox.session(python=PYTHON)
def report(session):
    """The HTML report from stored results and asv's JSON (``iocbench report``)."""
    _install(session)
    session.run("iocbench", "report", *session.posargs)
