"""The typed data between the layers of the study engine: a grid cell and the options of a run.

A :class:`Cell` is what :func:`iocbench.study.cell.run_cell` runs as a pure function: the data
parameters, the method with its parameters and look, the evaluation points, the resolved plugin specs,
the code hashes and the two identities (``cell_id`` of the parameters, ``key`` of parameters and code;
:mod:`iocbench.study.keys`). It is frozen and picklable (it crosses process and Dask boundaries).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: the parameters that identify a cell (the columns a study varies); ``cell_id`` hashes them
IDENTITY = (
    "system",
    "profile",
    "Ts",
    "N",
    "D_train",
    "D_val",
    "D_test",
    "noise",
    "seed",
    "method",
    "method_spec",
    "method_params",
    "evaluate",
    "pairing",
)
#: the identity keys that say how a cell fits and scores, not what its data are: every OTHER identity key
#: (and any a study adds later) defines the demonstrations, see :func:`data_parameters`
NOT_DATA = ("method", "method_spec", "method_params", "evaluate", "pairing", "seed")
#: a study's ``pairing``: "independent" (default; every cell its own draw) or "common" (common random numbers:
#: every cell at one seed shares the draw of each role, whatever its D_*, noise, system, profile, Ts, N)
PAIRINGS = ("independent", "common")


@dataclass(frozen=True)
class Cell:
    """One (system, profile, Ts, N, D_train, D_val, D_test, noise, seed, method, parameters) point.

    Units: ``Ts`` [s]; ``noise`` the standard deviation of the observation noise, in the states' and
    inputs' units; ``evaluate`` the extra (Ts [s], N) points the estimate is re-scored at;
    ``pairing`` one of :data:`PAIRINGS` (how the demonstrations' seeds are derived, :func:`data_parameters`).
    ``system_ref`` / ``profile_ref`` / ``method_ref``: the resolved plugin specs (registry entry
    ``module:Attr`` or an absolute ``path.py:Name``) the cell process loads.
    """

    study: str
    system: str
    profile: str
    Ts: float
    N: int
    D_train: int
    D_val: int
    D_test: int
    noise: float
    seed: int
    method: str
    method_spec: str
    method_label: str
    method_params: Mapping[str, Any]
    evaluate: tuple[tuple[float, int], ...] = ()
    method_color: str | None = None
    method_marker: str | None = None
    pairing: str = "independent"
    system_ref: str = ""
    profile_ref: str = ""
    method_ref: str = ""
    code: Mapping[str, str] = field(default_factory=dict)
    cell_id: str = ""
    key: str = ""
    #: the scenario stages (:mod:`iocbench.scenario.studykeys`); {} = the generator's world
    scenario: Mapping[str, Any] = field(default_factory=dict)

    def identity(self) -> dict[str, Any]:
        """The parameters that identify the cell (:data:`iocbench.study.keys.IDENTITY`), JSON-able."""
        out = {k: getattr(self, k) for k in IDENTITY}
        out["evaluate"] = [list(p) for p in self.evaluate]
        out["method_params"] = dict(self.method_params)
        if self.scenario:  # only then: the cells without a scenario keep their identities
            out["scenario"] = {k: v for k, v in self.scenario.items() if k != "data_path"}
        return out


def data_parameters(cell: Cell) -> dict[str, Any]:
    """The parameters that define a cell's demonstrations: every identity key not in :data:`NOT_DATA`
    (system, profile, Ts, N, D_train, D_val, D_test, noise and whatever a study adds to the identity),
    JSON-able. Under ``pairing = "common"`` none: the draws depend on the seed (and role) only."""
    if cell.pairing == "common":
        return {}
    return {k: v for k, v in cell.identity().items() if k not in NOT_DATA}


@dataclass(frozen=True)
class RunOptions:
    """How a study runs: the ``iocbench run`` / ``reproduce`` options, one bundle through every layer.

    ``workers``: cell processes (0: in this process, None: one per core); ``scheduler``: the address of
    a Dask distributed scheduler instead (not with ``workers``); ``cell_timeout`` [s] per cell (None:
    the largest ``cell_timeout`` key of the studies run, by default ``spec.DEFAULT_CELL_TIMEOUT``);
    ``retry_failed`` reruns failed and timed-out cells; ``force`` reruns every cell; ``root``: the
    results root directory (None: ``results/runs``); ``progress``: show the progress display.
    """

    workers: int | None = None
    scheduler: str | None = None
    cell_timeout: float | None = None
    retry_failed: bool = False
    force: bool = False
    root: str | Path | None = None
    progress: bool = True
