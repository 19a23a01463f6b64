"""Provenance of every stored result (study rows and estimate files), computed once per process.

prov_iocbench, prov_git_commit, prov_git_dirty (True/False, None outside a git checkout),
prov_python, prov_casadi, prov_numpy, prov_machine (e.g. x86_64), prov_platform, prov_hostname,
prov_cpus.
"""

from __future__ import annotations

import os
import platform
import socket
import subprocess
import sys
from functools import cache
from pathlib import Path

import iocbench


def _git(*args) -> str | None:
    root = Path(iocbench.__file__).resolve().parent.parent
    try:
        out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


@cache
def provenance() -> dict:
    import casadi
    import numpy

    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no") if commit else None
    return {
        "prov_iocbench": iocbench.__version__,
        "prov_git_commit": commit.strip() if commit else None,
        "prov_git_dirty": (bool(status.strip()) if status is not None else None),
        "prov_python": sys.version.split()[0],
        "prov_casadi": casadi.__version__,
        "prov_numpy": numpy.__version__,
        "prov_machine": platform.machine(),
        "prov_platform": platform.platform(),
        "prov_hostname": socket.gethostname(),
        "prov_cpus": os.cpu_count(),
    }
