"""Identities of a cell: derived seeds, the parameter id and the content key.

- ``cell_id``: sha256 of the cell's parameters (what the grid point *is*), stable across code edits.
- ``key``: sha256 of the parameters, the seed and the source hashes of the method, system and profile
  code and of the core package (``CORE_FILES``): a result is reused only when all of these match.
- ``derive_seed(*parts)``: a 63-bit seed from a hash of ``parts``; demonstrations use the data
  parameters only (system, profile, Ts, N, seed, role), so every method of a study sees the same data
  and nothing depends on run order.
"""

from __future__ import annotations

import hashlib
import inspect
import json
from functools import cache
from pathlib import Path

import iocbench

# The code every cell's numbers depend on (relative to the iocbench package directory).
CORE_FILES = (
    "system.py",
    "data.py",
    "discretize.py",
    "ocp.py",
    "generate.py",
    "kkt.py",
    "metrics.py",
    "method.py",
    "plugins.py",
    "study/cell.py",
    "study/keys.py",
)

# The parameters that identify a cell (the columns a study varies).
IDENTITY = (
    "system",
    "profile",
    "Ts",
    "N",
    "E",
    "D_train",
    "D_val",
    "D_test",
    "noise",
    "seed",
    "method",
    "method_spec",
    "method_params",
    "evaluate",
)


def _sha(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def derive_seed(*parts) -> int:
    """Deterministic 63-bit seed from JSON-able ``parts``."""
    return int(_sha(list(parts))[:16], 16) >> 1


@cache
def core_hash() -> str:
    root = Path(iocbench.__file__).parent
    h = hashlib.sha256()
    for rel in CORE_FILES:
        path = root / rel
        h.update(rel.encode())
        h.update(path.read_bytes() if path.is_file() else b"<missing>")
    return h.hexdigest()[:16]


def file_hash(obj) -> str:
    """sha256 (16 hex) of the file defining a class or function (``None``: the profiles module)."""
    if obj is None:
        from iocbench.systems import profiles

        obj = profiles
    try:
        data = Path(inspect.getsourcefile(obj)).read_bytes()
    except (TypeError, OSError):
        data = repr(obj).encode()
    return hashlib.sha256(data).hexdigest()[:16]


def cell_id(cell: dict) -> str:
    return _sha({k: cell.get(k) for k in IDENTITY})[:20]


def content_key(cell: dict, code: dict) -> str:
    """``code``: {"method", "system", "profile", "core"} source hashes."""
    return _sha({"params": {k: cell.get(k) for k in IDENTITY}, "code": code})[:24]
