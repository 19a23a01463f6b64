"""One whole study cell (iocbench.study.cell.run_cell): generate train/val/test demos, build the
KKT structure, fit, score validation, test and weight errors (the study protocol).

The cell comes from an inline quick study (so the benchmark does not move when shipped study files
change): sys1/sys2, theta_m1, Ts = 0.1 s, N = 60, 10/5/5 demos, seed 0, noise-free, each method's
defaults (E = 2 for TTD-IOC). The forward solvers are built in setup by running the cell once.
"""

from pathlib import Path

from . import METHODS

QUICK_CELL = {
    "name": "asv-quick-cell",
    "Ts": 0.1,
    "N": 60,
    "E": 2,
    "D_train": 10,
    "D_val": 5,
    "D_test": 5,
    "noise": 0.0,
    "seeds": [0],
    "profiles": ["theta_m1"],
}


def quick_cell(method: str, system_name: str) -> dict:
    """The cell dict of :data:`QUICK_CELL` for one method and system; NotImplementedError if the
    study runner or the method is not available."""
    try:
        from iocbench import plugins
        from iocbench.study.spec import parse_study

        plugins.method_class(method)
    except (ImportError, ValueError) as exc:
        raise NotImplementedError(f"study cell for {method!r} not available: {exc}") from None
    study = parse_study({**QUICK_CELL, "systems": [system_name], "methods": [method]}, Path(__file__).resolve())
    cells = study.cells()
    if len(cells) != 1:
        raise RuntimeError(f"the quick cell expanded to {len(cells)} cells, expected 1")
    return cells[0]


class StudyCell:
    params = (list(METHODS), ["sys1", "sys2"])
    param_names = ["method", "system"]
    timeout = 900
    number = 1
    repeat = (1, 3, 60.0)
    warmup_time = 0

    def setup(self, method, system_name):
        from iocbench.study.cell import run_cell

        self.cell = quick_cell(method, system_name)
        self._run = run_cell
        self.rows = run_cell(self.cell)

    def time_run_cell(self, method, system_name):
        self._run(self.cell)

    def track_test_error(self, method, system_name):
        """The cell's test error (the paper's e_v on its held-out test demos)."""
        row = self.rows[0]
        if row["status"] != "ok":
            raise NotImplementedError(f"cell {row['status']}: {row['reason']}")
        return row["test_error"]

    track_test_error.unit = "state/input RMSE"
