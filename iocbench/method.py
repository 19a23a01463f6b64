"""The method contract (benchopt-style plugin, scikit-learn estimator conventions).

A method is a class in ``methods/`` (a file, or a package whose ``__init__`` exports it), an entry
point of group ``iocbench.methods``, or ``file.py:ClassName``, subclassing :class:`Method`:

    name        registry name
    parameters  dict of hyperparameter defaults (the grid a study overrides)
    extension   how theta(t) is defined away from the training instants (a sentence)
    label, color, marker   how figures and tables show it (defaults: the name, a palette colour, "o")
    __init__(**hyperparameters)  validation only (``_validate``), no work
    skip(problem) -> (bool, reason)
    fit(problem) -> self; fitted state ends in "_" and ``theta_t_`` (training instants),
        ``theta_`` (Theta_hat there, (len, q)) and ``diagnostics_`` (status, iterations, objective, wall_s)
    theta(t) -> (len(t), q) Theta_hat at any times t [s]
    get_state() / set_state(dict): the model-specific JSON fields (frequencies, A, windows...)
    quantities(model) -> dict: method-specific numbers a claim may need, from a stored model dict

Estimates are written and read by :mod:`iocbench.estimate`; :func:`iocbench.checks.check_method`
checks a class against this contract.
"""

from __future__ import annotations

import time
from typing import Any, ClassVar

import numpy as np

from iocbench.provenance import provenance


class Method:
    name: ClassVar[str] = ""
    parameters: ClassVar[dict[str, Any]] = {}
    extension: ClassVar[str] = "theta(t) is defined for all t"
    #: display label, matplotlib colour and marker (None: derived from the name by the report)
    label: ClassVar[str | None] = None
    color: ClassVar[str | None] = None
    marker: ClassVar[str | None] = None

    def __init__(self, **params: Any):
        unknown = sorted(set(params) - set(self.parameters))
        if unknown:
            raise ValueError(f"method {self.name!r}: unknown parameter(s) {unknown}; known: {sorted(self.parameters)}")
        merged = {**self.parameters, **params}
        self._validate(merged)
        self.params = merged

    # -- to override -------------------------------------------------------------------
    def _validate(self, p: dict) -> None:
        """Raise ValueError naming the parameter and value for invalid hyperparameters."""

    def skip(self, problem) -> tuple[bool, str]:
        return False, ""

    def fit(self, problem) -> Method:
        raise NotImplementedError

    def theta(self, t) -> np.ndarray:
        raise NotImplementedError

    def get_state(self) -> dict:
        """Model-specific fitted fields (JSON-able)."""
        return {}

    def set_state(self, state: dict) -> None:
        """Restore the fitted fields written by :meth:`get_state`."""

    @classmethod
    def quantities(cls, model: dict) -> dict:
        """Method-specific numbers computed from a stored ``get_state()`` dict (default: none).

        Claims ask for them by key (e.g. ``"unused_coefficient_ratios"``) instead of decoding the model.
        """
        return {}

    # -- shared ------------------------------------------------------------------------
    def _finish(self, problem, start: float, **diagnostics) -> Method:
        """Record the common fitted state at the end of ``fit``."""
        self.weight_names_ = tuple(problem.system.weight_names)
        self.system_ = problem.system.describe()
        self.normalization_ = problem.normalization
        self.theta_t_ = np.unique(problem.train.t[:, :-1].ravel())
        self.diagnostics_ = {
            "status": "ok",
            "iterations": None,
            "objective": None,
            **diagnostics,
            "wall_s": time.perf_counter() - start,
        }
        self.theta_ = self.theta(self.theta_t_)
        self.provenance_ = {k.removeprefix("prov_"): v for k, v in provenance().items()}
        return self


def check_bool(p: dict, key: str, method: str) -> None:
    """Raise ValueError unless p[key] is a bool."""
    if not isinstance(p[key], (bool, np.bool_)):
        raise ValueError(f"method {method!r}: parameter {key}={p[key]!r} must be true or false")
