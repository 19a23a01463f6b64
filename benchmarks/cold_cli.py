"""Cold-start time of ``iocbench fit`` against importing its heavy dependencies (a script, not an asv benchmark).

    python benchmarks/cold_cli.py [--runs 7] [--method spioc] [--system sys1]

Writes sys1 demonstrations (10 training, seed 1; 5 validation, seed 2; N = 60, theta_m1) to a temporary
directory, then alternates fresh processes of

    baseline: python -c "import casadi, numpy, scipy.optimize, scipy.linalg"
    fit:      iocbench fit --method METHOD --system SYSTEM --data train.npz --val val.npz --out est.json

(``python -m iocbench.cli``, the same interpreter) and prints the median wall time of each and their
ratio, in two modes: the environment as it is, and with Python's bytecode cache enabled in a temporary
``PYTHONPYCACHEPREFIX`` (an environment with ``PYTHONDONTWRITEBYTECODE=1`` recompiles every iocbench
module in every process, while the dependencies' bytecode was compiled at install time; nothing is
written into the checkout). Each process is a fresh interpreter; the OS file cache and the bytecode
cache are warm after the first run of each command, which is discarded. Also reports the imported
top-level packages of the fit process that a fit should not need (pandas, matplotlib, dask,
distributed, filterpy, pyarrow, scipy.stats).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BASELINE = "import casadi, numpy, scipy.optimize, scipy.linalg"
UNWANTED = ("pandas", "matplotlib", "dask", "distributed", "filterpy", "pyarrow", "scipy.stats")


def _wall(cmd: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def fit_args(method: str, system: str, tmp: Path) -> list[str]:
    return [
        "fit",
        "--method",
        method,
        "--system",
        system,
        "--data",
        str(tmp / "train.npz"),
        "--val",
        str(tmp / "val.npz"),
        "--out",
        str(tmp / "est.json"),
    ]


def unwanted_modules(args: list[str], env: dict) -> list[str]:
    """Unwanted modules present in sys.modules after ``iocbench.cli.main(args)`` in a fresh process."""
    code = (
        "import sys, contextlib, io, iocbench.cli as c\n"
        f"with contextlib.redirect_stdout(io.StringIO()): c.main({args!r})\n"
        f"print(' '.join(sorted(m for m in sys.modules if m in {UNWANTED!r} or m.split('.')[0] in {UNWANTED!r})))"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, env=env, capture_output=True, text=True).stdout
    return out.split()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--method", default="spioc")
    ap.add_argument("--system", default="sys1")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        env = dict(os.environ)
        cli = [sys.executable, "-m", "iocbench.cli"]
        for name, count, seed in (("train", 10, 1), ("val", 5, 2)):
            subprocess.run(
                [*cli, "demos", "--system", a.system, "--profile", "theta_m1", "--count", str(count)]
                + ["--seed", str(seed), "--out", str(tmp / f"{name}.npz")],
                check=True,
                env=env,
                stdout=subprocess.DEVNULL,
            )
        base_cmd = [sys.executable, "-c", BASELINE]
        fit_cmd = [*cli, *fit_args(a.method, a.system, tmp)]
        cached = {k: v for k, v in env.items() if k != "PYTHONDONTWRITEBYTECODE"}
        cached["PYTHONPYCACHEPREFIX"] = str(tmp / "pycache")
        print(f"iocbench {' '.join(fit_args(a.method, a.system, Path('.')))} vs python -c {BASELINE!r}")
        for mode, menv in (("environment as is", env), ("bytecode cached", cached)):
            _wall(base_cmd, menv), _wall(fit_cmd, menv)  # discarded: file and bytecode caches
            base, fit = [], []
            for _ in range(a.runs):
                base.append(_wall(base_cmd, menv))
                fit.append(_wall(fit_cmd, menv))
            mb, mf = statistics.median(base), statistics.median(fit)
            load = os.getloadavg()
            print(
                f"{mode:18s}: baseline {mb * 1e3:.0f} ms, fit {mf * 1e3:.0f} ms (medians of {a.runs}), "
                f"ratio {mf / mb:.2f} (minima: {min(fit) / min(base):.2f}); load {load[0]:.2f} {load[1]:.2f}"
            )
        extra = unwanted_modules(fit_args(a.method, a.system, tmp), env)
    print(f"unwanted modules imported by the fit: {extra or 'none'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
