"""What scoring costs: a whole study cell (iocbench.study.cell.run_cell) with the metric plugins
(scale-free weight error, regret, transfer error) against the same cell without them, and the metrics
alone on a fitted estimate.

The cell is :data:`benchmarks.bench_study.QUICK_CELL` (sys1 / sys2, theta_m1, Ts = 0.1 s, N = 60,
10/5/5 demos, noise-free): the quick profile's cell size. ``metrics = "none"`` replaces the metric
step by nothing (the rows keep their declared, empty metric columns): the cell as it ran before the
metrics. The regret reuses the test error's forward solutions; the transfer error solves its own
tasks (2 horizons x 1 demo by default), so its share is what the comparison shows. Forward solvers
and the transfer tasks are built in setup by running the cell once.
"""

from pathlib import Path

from .bench_study import QUICK_CELL

METHODS = ("spioc", "ttd-ioc")


def quick_cell(method: str, system_name: str):
    """The cell of :data:`QUICK_CELL` for one method and system (E = 2 only for a method that has E);
    NotImplementedError if the metric plugins or the method are not available."""
    try:
        from iocbench import plugins
        from iocbench.study.spec import parse_study

        cls = plugins.method_class(method)
        plugins.metrics()
    except (ImportError, ValueError, AttributeError) as exc:
        raise NotImplementedError(f"scored cell for {method!r} not available: {exc}") from None
    data = {k: v for k, v in QUICK_CELL.items() if k != "E" or "E" in cls.parameters}
    study = parse_study({**data, "systems": [system_name], "methods": [method]}, Path(__file__).resolve())
    (cell,) = study.cells()
    return cell


class CellScoring:
    params = (list(METHODS), ["sys1", "sys2"], ["all", "none"])
    param_names = ["method", "system", "metrics"]
    timeout = 900
    number = 1
    repeat = (1, 3, 60.0)
    warmup_time = 0

    def setup(self, method, system_name, metrics):
        from iocbench.study import cell as cell_module

        self.module = cell_module
        self.cell = quick_cell(method, system_name)
        self.real = cell_module.evaluate_metrics
        if metrics == "none":
            cell_module.evaluate_metrics = lambda *args, **kwargs: {}
        self.rows = cell_module.run_cell(self.cell)

    def teardown(self, method, system_name, metrics):
        self.module.evaluate_metrics = self.real

    def time_run_cell(self, method, system_name, metrics):
        self.module.run_cell(self.cell)

    def peakmem_run_cell(self, method, system_name, metrics):
        self.module.run_cell(self.cell)


class Metrics:
    """Each metric plugin alone on a fitted spIOC estimate of the quick cell."""

    params = (["weight_error_scale_free", "regret", "transfer_error"], ["sys1", "sys2"])
    param_names = ["metric", "system"]
    timeout = 600
    number = 1
    repeat = (1, 5, 30.0)
    warmup_time = 0

    def setup(self, metric, system_name):
        from iocbench import plugins
        from iocbench.core.metrics import validation_report
        from iocbench.core.problem import Problem
        from iocbench.metric import ScoringCell, ScoringDemos
        from iocbench.study.cell import demo_seed
        from iocbench.study.democache import demo_pair

        cell = quick_cell("spioc", system_name)
        system, profile = plugins.get_system(cell.system_ref), plugins.get_profile(cell.profile_ref)
        pairs = {
            r: demo_pair(
                cell.system_ref,
                cell.profile_ref,
                cell.Ts,
                cell.N,
                getattr(cell, f"D_{r}"),
                demo_seed(cell, r),
                cell.noise,
            )  # fmt: skip
            for r in ("train", "val", "test")
        }
        train, val, test = (pairs[r][1] for r in ("train", "val", "test"))
        self.estimate = plugins.method_class("spioc")().fit(Problem.build(system, train, val))
        rep = validation_report(system, pairs["test"][0], self.estimate.theta)
        self.cell = ScoringCell(cell, system, profile, {}, demo_seed(cell, "transfer"))
        self.demos = ScoringDemos(train, val, test, pairs["test"][0], rep)
        self.metric = plugins.metrics()[metric]()
        self.metric.evaluate(self.cell, self.estimate, self.demos)

    def time_evaluate(self, metric, system_name):
        self.metric.evaluate(self.cell, self.estimate, self.demos)
