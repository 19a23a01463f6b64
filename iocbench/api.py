"""The public Python API of iocbench: generate demonstrations, fit a method, score and plot an estimate, run a
study, read its results and write its report. Every function takes names where a user would type them
(``"sys1"``, ``"theta_m1"``, ``"ttd-ioc"``, ``"path/to/file.py:Class"``, a file path) or the objects themselves.

Units: time in seconds; states and inputs in the system's units (``iocbench systems`` lists them); errors are
the paper's validation error e_v (eq. (9)), the RMS state/input deviation of the forward solution with the
estimated weights from each demo's endpoints, in those units. Shapes: a ``Demonstrations`` has x (D, N+1, n),
u (D, N, m), t (D, N+1) and, for synthetic data, the true theta (D, N, q); an estimate's ``theta(t)`` returns
(len(t), q), one column per ``system.weight_names``.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "generate_demos",
    "fit",
    "score",
    "load_estimate",
    "save_estimate",
    "run_study",
    "study_results",
    "build_report",
    "plot_fit",
]


def _system(system, params: dict | None = None):
    from iocbench.plugins import get_system

    return get_system(system, **(params or {}))


def _demos(data, system=None):
    from iocbench.core.data import Demonstrations
    from iocbench.core.demofiles import load_demos

    if data is None or isinstance(data, Demonstrations):
        return data
    return load_demos(data, system)


def _estimate(estimate, allow_path_plugins: bool = False):
    if isinstance(estimate, (str, Path)):
        return load_estimate(estimate, allow_path_plugins=allow_path_plugins)
    return estimate


def _estimate_system(est, system=None, allow_path_plugins: bool = False):
    from iocbench.estimate import system_from_description

    if system is not None:
        return _system(system)
    return system_from_description(est.system_, allow_path_plugins=allow_path_plugins)


def generate_demos(system, profile="constant", Ts: float = 0.1, N: int = 60, count: int = 10, seed=0,
                   noise: float = 0.0, out=None, **system_params):  # fmt: skip
    """Synthetic demonstrations (Bellman segments) of an optimal controller.

    ``system``: a registered name (``"sys1"``), ``"file.py:Class"``, a class or an instance; ``profile``: the
    true time-varying weight, a registered name (``"theta_m1"``) or a callable of t [s]; ``Ts`` the sampling
    time [s]; ``N`` steps per demo; ``count`` demos; ``seed`` any int; ``noise`` the std of Gaussian
    observation noise on every state and input (their units). ``out``: also write them to a .npz/.csv file.
    Returns a ``Demonstrations`` with x (count, N+1, n), u (count, N, m), t (count, N+1) [s] and the true
    theta (count, N, q).
    """
    from iocbench.core.demofiles import save_demos
    from iocbench.core.generate import generate_demos as _generate
    from iocbench.plugins import get_profile

    sysobj = _system(system, system_params)
    demos = _generate(sysobj, get_profile(profile) if isinstance(profile, str) else profile, Ts, N, count, seed,
                      noise=noise)  # fmt: skip
    if out is not None:
        save_demos(demos, out)
    return demos


def fit(method, system, train, val=None, normalize: str | None = None, out=None, **params):
    """Fit an IOC method on training demonstrations; returns the fitted method (an estimate).

    ``method``: a registered name (``"ttd-ioc"``, ``"spioc"``, ...; ``iocbench methods`` lists them) or
    ``"file.py:Class"``; ``params`` its hyperparameters (e.g. ``E=2``). ``train`` / ``val``: Demonstrations
    or .npz/.csv paths (``val`` is used for model selection, e.g. TTD-IOC's beta line search).
    ``normalize``: ``"WEIGHT=VALUE"``, the weight fixed to set the scale (default: the first constant weight
    at its true value). ``out``: also write the estimate JSON. The result has ``theta(t)`` -> (len(t), q),
    ``weight_names_`` and ``diagnostics_`` (status, iterations, objective, wall_s = fit time [s]).
    Raises RuntimeError when the method's solver fails and ValueError when it cannot fit this problem.
    """
    from iocbench.core.problem import Normalization, Problem
    from iocbench.estimate import check_finite, save
    from iocbench.plugins import method_class

    sysobj = _system(system)
    est = method_class(method)(**params)
    problem = Problem.build(sysobj, _demos(train, sysobj), _demos(val, sysobj),
                            Normalization.parse(normalize) if normalize else None)  # fmt: skip
    skip, reason = est.skip(problem)
    if skip:
        raise ValueError(f"method {est.name!r} skips this problem: {reason}")
    est.fit(problem)
    check_finite(est)
    if out is not None:
        save(est, out)
    return est


def score(estimate, data, system=None, allow_path_plugins: bool = False) -> dict:
    """Errors of an estimate on demonstrations.

    ``estimate``: a fitted method or an estimate .json path; ``data``: Demonstrations or a .npz/.csv path;
    ``system``: needed only when the estimate's system was defined in a file that is no longer importable.
    ``allow_path_plugins``: import the ``file.py:Class`` method or system an estimate file names (its code
    runs; without it such an estimate is refused before anything is imported).
    Returns {"error": e_v on ``data`` (state/input units; inf if a forward solve failed), "failed": number of
    failed forward solves, "weight_error": {"max", "rms"} of ``|Theta_hat - Theta|`` relative to ``max |Theta|``
    (None when the data carry no true weights), "fit_s": fit time [s] of the estimate}.
    """
    from iocbench.core.metrics import validation_report, weight_error

    est = _estimate(estimate, allow_path_plugins)
    sysobj = _estimate_system(est, system, allow_path_plugins)
    if tuple(est.weight_names_) != tuple(sysobj.weight_names):
        raise ValueError(
            f"estimate weights {list(est.weight_names_)} do not match system {sysobj.name!r}: "
            f"{list(sysobj.weight_names)}"
        )
    demos = _demos(data, sysobj)
    rep = validation_report(sysobj, demos, est.theta)
    werr = None
    if demos.theta is not None:
        t = demos.t[:, :-1].reshape(-1)
        werr = weight_error(est.theta(t), demos.theta.reshape(t.size, -1))
    return {
        "error": rep["error"],
        "failed": rep["failed"],
        "weight_error": werr,
        "fit_s": (getattr(est, "diagnostics_", None) or {}).get("wall_s"),
    }


def load_estimate(path, allow_path_plugins: bool = False):
    """Read an estimate JSON (written by ``iocbench fit`` or :func:`save_estimate`); returns the fitted
    method: ``theta(t)`` -> (len(t), q) for any times t [s]. Runs no code from the file; a method defined in
    a ``file.py`` the estimate names is imported only with ``allow_path_plugins=True``."""
    from iocbench.estimate import load

    return load(path, allow_path_plugins=allow_path_plugins)


def save_estimate(estimate, path) -> Path:
    """Write a fitted method as estimate JSON (atomically; strict JSON); returns the path."""
    from iocbench.estimate import save

    return save(estimate, path)


def study_results(study, results=None, all_rows: bool = False):
    """The stored results of a study as one pandas DataFrame, one row per (cell, evaluation).

    ``study``: a shipped study name (``iocbench studies``) or a .toml path; ``results``: the results root
    (default ``results/runs`` or $IOCBENCH_RESULTS). Columns include system, profile, Ts [s], N, D_train,
    noise, seed, method, method_label, param_* (hyperparameters), status, val_error, test_error,
    eval_error (e_v, state/input units), weight_error_max, fit_wall_s [s] and the estimate JSON.
    """
    from iocbench.study import load_study
    from iocbench.study import study_results as _results

    return _results(load_study(study), results, all_rows=all_rows)


def run_study(study, results=None, workers: int | None = 0, cell_timeout: float | None = None,
              retry_failed: bool = False, force: bool = False, progress: bool = False) -> dict:  # fmt: skip
    """Run the cells of a study that have no stored result (resumes); returns the run summary.

    ``study``: a shipped study name (``iocbench studies``) or a .toml path (path plugins it names are
    imported: their code runs); ``results``: the results root (default ``results/runs`` or
    $IOCBENCH_RESULTS); ``workers``: local worker processes (0 = serial in this process, the default
    here; None = all cores); ``cell_timeout``: seconds before a cell's process is killed (needs
    workers; None: the study's ``cell_timeout`` key, default ``iocbench.study.spec.DEFAULT_CELL_TIMEOUT``).
    Returns {"total": cells, "run": cells run now, "counts": {status: cells}, "store": path}.

    >>> import tempfile
    >>> root = tempfile.mkdtemp()
    >>> summary = run_study("tiny", results=root)
    >>> summary["total"], summary["counts"]["ok"]
    (8, 8)
    >>> run_study("tiny", results=root)["run"]  # everything stored: nothing runs again
    0
    """
    from iocbench.study.cellspec import RunOptions
    from iocbench.study.runner import run_study as _run
    from iocbench.study.spec import load_study

    options = RunOptions(
        workers=workers,
        cell_timeout=cell_timeout,
        retry_failed=retry_failed,
        force=force,
        root=results,
        progress=progress,
    )
    return _run(load_study(study), options)


def build_report(studies=None, results=None, out="reports/output/report.html", profile: str = "quick",
                 progress=None, cache: bool = True) -> Path:  # fmt: skip
    """Write the HTML report from stored results (runs nothing); returns its path.

    ``studies``: shipped study names or .toml paths: their leaderboards (ranks, wins/ties/losses,
    Friedman test, performance profiles), figures and result tables, no paper claims; None: the paper
    reproduction of ``profile`` ("quick" or "full") with its claims. ``results``: the results root;
    ``out``: the .html file (figures go to ``figures/`` beside it); ``progress``: a stream told about
    every figure (e.g. sys.stderr); ``cache``: reuse figures and tables whose rows and code are unchanged.

    >>> import tempfile
    >>> root = tempfile.mkdtemp()
    >>> _ = run_study("tiny", results=root)
    >>> path = build_report(studies=["tiny"], results=root, out=f"{root}/tiny.html")
    >>> path.name, "Leaderboard" in path.read_text()
    ('tiny.html', True)
    """
    out = Path(out)
    if studies is None:
        from iocbench.report.reproduce import build

        return build(profile, out, results, progress=progress, cache=cache)
    from iocbench.report.studyreport import build_studies
    from iocbench.study.spec import load_study

    if isinstance(studies, (str, Path)):
        studies = [studies]
    return build_studies([load_study(s) for s in studies], out, results, progress=progress, cache=cache)


def plot_fit(estimate, data, demo: int = 0, out=None, system=None, allow_path_plugins: bool = False):
    """A matplotlib Figure of one fit: Theta_hat(t) per weight (units from the system; dashed: the truth when
    the data carry it) and demo ``demo``'s recorded states and inputs against those the estimate predicts
    (forward solve with Theta_hat from the demo's endpoints). ``out``: also save it (.png, .svg or .pdf).
    ``allow_path_plugins`` as in :func:`score`."""
    from iocbench.report.fitplot import fit_figure

    est = _estimate(estimate, allow_path_plugins)
    sysobj = _estimate_system(est, system, allow_path_plugins)
    fig = fit_figure(est, sysobj, _demos(data, sysobj), demo)
    if out is not None:
        fig.savefig(out, bbox_inches="tight", dpi=150)
    return fig
