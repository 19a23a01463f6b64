"""A new method file is all it takes: dropped into a folder of the methods package, a throwaway method
is discovered, passes the contract, gets its validation choice and model identifiability into the study
rows through the contract's hooks (with stored field names no upper layer knows), is benchmarked by the
generic asv benchmarks, tracked in the performance history and styled in the report, with no other edit."""

import inspect
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from iocbench import plugins

ROOT = Path(__file__).resolve().parent.parent
NAME = "zz-throwaway"

SOURCE = textwrap.dedent(
    '''
    """A throwaway constant-weight method (ridge-regularised spIOC least squares, ridge chosen on
    validation data) whose stored fields have names no other code knows."""

    import time

    import numpy as np

    from iocbench.core.lstsq import bounded_lstsq
    from iocbench.method import Method
    from iocbench.params import Param


    class Throwaway(Method):
        name = "zz-throwaway"
        parameters = {"ridges": Param([0.0, 1e-3, 1e-1], "float_list", low=0, doc="ridge weights tried")}
        extension = "constant weights"

        def fit(self, problem):
            start = time.perf_counter()
            kkt, q, j0, v = problem.kkt, problem.system.q, problem.norm_index, problem.normalization.value
            A, b, C = kkt.constant_system(j0, v)
            M = np.hstack([A, C])
            path = []
            for ridge in self.params["ridges"]:
                Mr = np.vstack([M, np.sqrt(ridge) * np.eye(M.shape[1])])
                sol, _ = bounded_lstsq(Mr, np.r_[b, np.zeros(M.shape[1])], np.ones(M.shape[1], bool))
                theta = np.insert(sol[: q - 1], j0, v)
                self.zz_theta_ = theta
                err = problem.validation_error(self.theta) if problem.val is not None else 0.0
                path.append({"zz_ridge": float(ridge), "zz_err": float(err), "zz_theta": theta.tolist()})
            best = min(path, key=lambda r: r["zz_err"])
            self.zz_theta_, self.zz_path_, self.zz_pick_ = np.array(best["zz_theta"]), path, best["zz_ridge"]
            return self._finish(problem, start)

        def theta(self, t):
            return np.tile(self.zz_theta_, (np.asarray(t).size, 1))

        def get_state(self):
            return {"zz_weights": self.zz_theta_.tolist(), "zz_path": self.zz_path_, "zz_pick": self.zz_pick_}

        def set_state(self, state):
            self.zz_theta_ = np.asarray(state["zz_weights"], float)
            self.zz_path_, self.zz_pick_ = state["zz_path"], state["zz_pick"]

        @classmethod
        def selection(cls, model):
            grid = [r["zz_ridge"] for r in model["zz_path"]]
            return {"param": "ridges", "value": model["zz_pick"], "grid": grid}

        @classmethod
        def linear_basis(cls, model, t, q, norm_index, value, weight_names):
            D, N = t.shape
            free = [j for j in range(q) if j != norm_index]
            basis = np.zeros((D, N, q, q - 1))
            for i, j in enumerate(free):
                basis[:, :, j, i] = 1.0
            offset = np.zeros((D, N, q))
            offset[:, :, norm_index] = value
            return basis, offset, [f"{weight_names[j]}:zz" for j in free]
    '''
)


@pytest.fixture(scope="module")
def throwaway(tmp_path_factory):
    """zz_throwaway.py dropped into a folder of the ``iocbench.methods`` package: a private one added to
    the package's path, which discovery scans like methods/ (a file added to the checkout's methods/
    would show in every other test running meanwhile)."""
    import iocbench.methods

    folder = tmp_path_factory.mktemp("methods")
    (folder / "zz_throwaway.py").write_text(SOURCE)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(iocbench.methods, "__path__", [*iocbench.methods.__path__, str(folder)])
        plugins.refresh()
        try:
            yield plugins.method_class(NAME)
        finally:
            plugins.refresh()
            sys.modules.pop("iocbench.methods.zz_throwaway", None)


def test_discovered_and_passes_the_contract(throwaway):
    from iocbench.checks import check_method

    assert NAME in plugins.methods()
    check_method(throwaway)


def test_study_rows_get_its_selection_and_identifiability_through_the_hooks(throwaway, tmp_path):
    from iocbench.study.cell import run_cell
    from iocbench.study.spec import load_study

    study = tmp_path / "s.toml"
    study.write_text(
        'name = "zz"\nsystems = ["spring1"]\nprofiles = ["constant"]\nTs = 0.1\nN = 20\n'
        f'D_train = 3\nD_val = 2\nD_test = 2\nnoise = 0.01\nseeds = 1\nmethods = ["{NAME}"]\n'
    )
    (cell,) = load_study(study).cells()
    row = run_cell(cell)[0]
    assert row["status"] == "ok"
    assert row["sel_param"] == "ridges" and row["sel_grid"] == "[0.0, 0.001, 0.1]"
    assert row["sel_value"] in {"0.0", "0.001", "0.1"}
    free = plugins.get_system("spring1").q - 1
    assert row["ident_model_p"] == free and row["ident_model_rank"] == free  # one coefficient per free weight


def test_benchmarked_by_asv_and_tracked_in_the_performance_history(throwaway):
    folder = str(Path(inspect.getfile(throwaway)).parent)  # the same package folders in the new process
    code = f"import iocbench.methods as m; m.__path__.append({folder!r}); "
    code += "import benchmarks, json; print(json.dumps(benchmarks.METHODS))"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert NAME in out.stdout

    from iocbench.report import perf

    case = f"bench_fit.FitMethods.time_fit('{NAME}', 'sys1', 60, 10)"
    assert any(__import__("re").search(r, case) for r in perf.key_bench_regex())
    row = {
        "benchmark": "bench_fit.FitMethods.time_fit",
        "type": "time",
        "params": {"method": NAME, "system": "sys1", "N": 60, "D": 10},
        "status": "ok",
    }
    from iocbench.report.perf.history import key_table

    labels = [e["label"] for e in key_table(pd.DataFrame([row]))]
    assert f"{NAME} fit (sys1, N=60, D=10)" in labels


def test_styled_in_every_report_figure(throwaway):
    from iocbench.report.style import method_styles

    rows = pd.DataFrame({"method": [NAME, "spioc", "ttd-ioc"], "test_error": np.ones(3)})
    styles = method_styles(rows)
    assert styles[NAME].label == NAME
    assert styles[NAME].color not in {styles["spioc"].color, styles["ttd-ioc"].color}
