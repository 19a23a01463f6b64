"""Provenance of every stored result (study rows and estimate files), computed once per process.

prov_iocbench, prov_git_commit, prov_git_dirty (True/False, None outside a git checkout),
prov_python, prov_casadi, prov_numpy, prov_scipy, prov_pandas, prov_machine (e.g. x86_64), prov_platform, prov_hostname,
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
from typing import Any

from iocbench._version import __version__


def _git(*args: str) -> str | None:
    root = Path(__file__).resolve().parent.parent
    try:
        out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


def git_state(status: str | None) -> tuple[str | None, bool | None]:
    """(commit, dirty) from ``git status --porcelain=v2 --branch`` output (one process for both): the
    ``# branch.oid`` header and whether any tracked file changed; (None, None) without a commit."""
    if status is None:
        return None, None
    lines = status.splitlines()
    oid = next((ln.split()[2] for ln in lines if ln.startswith("# branch.oid ")), None)
    if oid is None or oid == "(initial)":
        return None, None
    return oid, any(ln and not ln.startswith("#") for ln in lines)


@cache
def provenance() -> dict[str, Any]:
    from importlib.metadata import version

    import casadi
    import numpy

    commit, dirty = git_state(_git("status", "--porcelain=v2", "--branch", "--untracked-files=no"))
    return {
        "prov_iocbench": __version__,
        "prov_git_commit": commit,
        "prov_git_dirty": dirty,
        "prov_python": sys.version.split()[0],
        "prov_casadi": casadi.__version__,  # type: ignore[attr-defined]  # CasADi ships no type hints
        "prov_numpy": numpy.__version__,
        "prov_scipy": version("scipy"),  # from the metadata: a fit imports neither scipy's nor pandas' modules
        "prov_pandas": version("pandas"),
        "prov_machine": platform.machine(),
        "prov_platform": platform.platform(),
        "prov_hostname": socket.gethostname(),
        "prov_cpus": os.cpu_count(),
    }
