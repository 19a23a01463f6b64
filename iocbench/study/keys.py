"""Identities of a cell: derived seeds, the parameter id and the content key.

- ``cell_id``: sha256 of the cell's parameters (what the grid point *is*), stable across code edits.
- ``key``: sha256 of the parameters, the seed, the source of every project module the cell's code can
  import (the static import closure of the cell runner, the method, the system and the profile:
  :mod:`iocbench.study.modules`) and the versions of the numerical packages. A result is reused only when
  all of these match, so editing any file a cell imports, or upgrading numpy, reruns that cell.
- ``derive_seed(*parts)``: a 63-bit seed from a hash of ``parts``; demonstrations use the data
  parameters only (every parameter that defines the cell's data, the seed and the role:
  :func:`iocbench.study.cell.demo_seed`), so every method of a study sees the same data, no two data
  points share a draw (unless the study asks for ``pairing = "common"``) and nothing depends on run order.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from functools import cache

from iocbench import plugins
from iocbench.study import modules
from iocbench.study.cellspec import Cell

#: the module that runs a cell; its closure holds the shared machinery every cell uses
RUNNER = "iocbench.study.cell"


def _sha(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def derive_seed(*parts) -> int:
    """Deterministic 63-bit seed from JSON-able ``parts``."""
    return int(_sha(list(parts))[:16], 16) >> 1


def _where(kind: str, spec: str) -> str:
    return plugins.index(kind).get(spec, spec)


def used_methods(params: dict, cls=None) -> tuple[str, ...]:
    """Registered methods a cell's method runs through the plugin registry, which no import statement
    shows: those its parameters name (e.g. ``init="ttd-ioc"``) and those the method class declares for
    these parameters (``cls.uses_methods(params)``, e.g. bilevel's ``init="auto"`` fits spIOC and TTD-IOC)."""
    registered = plugins.index("method")
    named = {v for v in params.values() if isinstance(v, str) and v in registered}
    declared = set(cls.uses_methods(params)) if cls is not None else set()
    return tuple(sorted(named | declared))


@cache
def code_hashes(method: str, system: str, profile: str, uses: tuple[str, ...] = ()) -> dict:
    """{"runner", "method", "system", "profile", "versions"} hashes for resolved plugin specs (plus
    "uses": the closure of the registered methods in ``uses``, see :func:`used_methods`).

    Each plugin hash covers its module's import closure minus the runner's (so a shared-module edit
    shows once, in ``runner``, and every cell's key changes with it).
    """
    runner = modules.closure(RUNNER)
    out = {"runner": modules.digest(runner)}
    for kind, spec in (("method", method), ("system", system), ("profile", profile)):
        out[kind] = modules.digest(modules.spec_closure(_where(kind, spec)) - runner)
    if uses:
        files = frozenset().union(*(modules.spec_closure(_where("method", m)) for m in uses))
        out["uses"] = modules.digest(files - runner)
    out["versions"] = _sha(modules.package_versions())[:16]
    return out


def cell_id(cell: Cell) -> str:
    """sha256 of the cell's identifying parameters (:meth:`Cell.identity`), 20 hex digits."""
    return _sha(cell.identity())[:20]


def content_key(cell: Cell, code: Mapping[str, str]) -> str:
    """sha256 of the identifying parameters and ``code`` (the hashes of :func:`code_hashes`), 24 hex digits."""
    return _sha({"params": cell.identity(), "code": dict(code)})[:24]
