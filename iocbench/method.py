"""The method contract (benchopt-style plugin, scikit-learn estimator conventions).

A method is a class in ``methods/`` (a file, or a package whose ``__init__`` exports it), an entry
point of group ``iocbench.methods``, or ``file.py:ClassName``, subclassing :class:`Method`:

    name        registry name
    parameters  dict of hyperparameters (the grid a study overrides): each value a
        :class:`iocbench.params.Param` (default, kind, range or choices, unit, description) or a
        plain default; the class then holds the defaults in ``parameters`` and the specs in
        ``parameter_specs``, and the constructor checks every value against its spec
    extension   how theta(t) is defined away from the training instants (a sentence)
    label, color, marker   how figures and tables show it (defaults: the name, a palette colour, "o")
    invalid_parameters  optional list of settings the constructor must reject (relations between
        parameters; the specs' own rejections are derived by the contract checks)
    __init__(**hyperparameters)  validation only (specs, then ``_validate`` for relations), no work
    get_params() / set_params(**p) / clone(est)   scikit-learn style
    skip(problem) -> (bool, reason)
    fit(problem) -> self; fitted state ends in "_". The base class times ``fit`` and finishes the
        estimate itself after it returns: ``theta_t_`` (training instants), ``theta_`` (Theta_hat there,
        (len, q)), ``weight_names_``, ``system_``, ``normalization_``, ``provenance_`` and
        ``diagnostics_`` (status "ok", iterations, objective, then whatever the plugin's ``fit`` put in
        ``self.diagnostics_``, then wall_s [s], the time of the whole ``fit``). A plugin writes ``fit``,
        ``theta``, ``get_state`` and ``set_state``, nothing else
    theta(t) -> (len(t), q) Theta_hat at any times t [s]
    get_state() / set_state(dict): the model-specific JSON fields (frequencies, A, windows...)
    quantities(model) -> dict: method-specific numbers a claim may need, from a stored model dict
    selection(model) -> dict | None: the hyperparameter chosen on validation data, its grid
    linear_basis(model, t, q, norm_index, value, weight_names) -> (basis, offset, names) | None:
        the method's weight model linearised at the estimate (identifiability of the model)

Estimates are written and read by :mod:`iocbench.estimate`; :func:`iocbench.checks.check_method`
checks a class against this contract.
"""

from __future__ import annotations

import copy
import functools
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar, Self

import numpy as np

from iocbench.params import Param, split
from iocbench.provenance import provenance

if TYPE_CHECKING:
    from iocbench.core.problem import Problem

#: a method's model linearised at the estimate: basis (D, N, q, p), offset (D, N, q), the p names
LinearBasis = tuple[np.ndarray, np.ndarray, list[str]]


class Method:
    name: ClassVar[str] = ""
    parameters: ClassVar[dict[str, Any]] = {}
    parameter_specs: ClassVar[dict[str, Param]] = {}
    invalid_parameters: ClassVar[list[dict[str, Any]]] = []
    extension: ClassVar[str] = "theta(t) is defined for all t"
    #: capabilities (iocbench.scenario.capabilities): what the method needs of the observed data
    needs_full_state: ClassVar[bool] = True
    needs_inputs: ClassVar[bool] = True
    needs_uniform_grid: ClassVar[bool] = True
    #: display label, matplotlib colour and marker (None: derived from the name by the report)
    label: ClassVar[str | None] = None
    color: ClassVar[str | None] = None
    marker: ClassVar[str | None] = None

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "parameters" in cls.__dict__:
            cls.parameters, cls.parameter_specs = split(cls.__dict__["parameters"])
        fit = cls.__dict__.get("fit")
        if callable(fit) and not getattr(fit, "_timed", False):
            cls.fit = _timed(fit)  # type: ignore[method-assign]

    def __init__(self, **params: Any) -> None:
        unknown = sorted(set(params) - set(self.parameters))
        if unknown:
            raise ValueError(f"method {self.name!r}: unknown parameter(s) {unknown}; known: {sorted(self.parameters)}")
        merged = {**copy.deepcopy(self.parameters), **params}
        for key, spec in self.parameter_specs.items():
            spec.check(self.name, key, merged[key])
        self._validate(merged)
        self.params = merged

    # -- scikit-learn conventions ------------------------------------------------------
    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The hyperparameters (a copy)."""
        return copy.deepcopy(self.params) if deep else dict(self.params)

    def set_params(self, **params: Any) -> Self:
        """Change hyperparameters (validated as in the constructor); fitted state is kept as is."""
        merged = {**self.params, **params}
        type(self).__init__(self, **merged)
        return self

    # -- to override -------------------------------------------------------------------
    def _validate(self, p: dict[str, Any]) -> None:
        """Relations between hyperparameters (each one alone is checked by its spec): raise ValueError
        naming the parameters and their values."""

    def skip(self, problem: Problem) -> tuple[bool, str]:
        return False, ""

    def fit(self, problem: Problem) -> Self:
        raise NotImplementedError

    def theta(self, t: Any) -> np.ndarray:
        raise NotImplementedError

    def get_state(self) -> dict[str, Any]:
        """Model-specific fitted fields (JSON-able)."""
        return {}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore the fitted fields written by :meth:`get_state`."""

    @classmethod
    def quantities(cls, model: dict[str, Any]) -> dict[str, Any]:
        """Method-specific numbers computed from a stored ``get_state()`` dict (default: none).

        Claims ask for them by key (e.g. ``"unused_coefficient_ratios"``) instead of decoding the model.
        """
        return {}

    @classmethod
    def uses_methods(cls, params: dict[str, Any]) -> tuple[str, ...]:
        """Registered methods this method fits inside its own ``fit`` for these parameters, beyond any a
        parameter names (their code then belongs to the cell's key): default none."""
        return ()

    @classmethod
    def selection(cls, model: dict[str, Any]) -> dict[str, Any] | None:
        """The hyperparameter this method chose on validation data, from a stored model dict:
        ``{"param": name, "value": chosen, "grid": [candidates]}``, or None (nothing chosen)."""
        return None

    @classmethod
    def linear_basis(
        cls,
        model: dict[str, Any],
        t: np.ndarray,
        q: int,
        norm_index: int,
        value: float,
        weight_names: tuple[str, ...] | list[str],
    ) -> LinearBasis | None:
        """The weight model linearised at the estimate: (basis (D, N, q, p), offset (D, N, q), p names)
        for Theta_d(t_i) = basis z + offset, or None (only constant weights are diagnosed)."""
        return None

    # -- shared ------------------------------------------------------------------------
    def _finish(self, problem: Problem, start: float, **diagnostics: Any) -> Self:
        """Record the common fitted state at the end of ``fit`` (done by the base class after every
        ``fit``; a plugin that still calls it gets the same result)."""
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


#: the instance attribute that marks a fit under way (a subclass's ``fit`` calling ``super().fit``
#: is finished once, by the outermost call)
_FITTING = "_iocbench_fitting"


def _timed(fit: Callable[..., Any]) -> Callable[..., Any]:
    """``fit`` timed and finished by :meth:`Method._finish` with the diagnostics the plugin left in
    ``self.diagnostics_`` (a stale one from an earlier fit is removed first)."""

    @functools.wraps(fit)
    def timed_fit(self: Method, problem: Problem, *args: Any, **kwargs: Any) -> Any:
        if self.__dict__.get(_FITTING):
            return fit(self, problem, *args, **kwargs)
        self.__dict__.pop("diagnostics_", None)
        self.__dict__[_FITTING] = True
        start = time.perf_counter()
        try:
            out = fit(self, problem, *args, **kwargs)
        finally:
            del self.__dict__[_FITTING]
        if out is not self:  # a contract violation check_method names ("fit must return self")
            return out
        diag = self.__dict__.get("diagnostics_")
        return self._finish(problem, start, **(dict(diag) if isinstance(diag, dict) else {}))

    timed_fit._timed = True  # type: ignore[attr-defined]
    return timed_fit


def clone(est: Method) -> Method:
    """A new unfitted method of the same class with a copy of ``est``'s hyperparameters."""
    return type(est)(**est.get_params(deep=True))


def check_bool(p: dict[str, Any], key: str, method: str) -> None:
    """Raise ValueError unless p[key] is a bool."""
    if not isinstance(p[key], (bool, np.bool_)):
        raise ValueError(f"method {method!r}: parameter {key}={p[key]!r} must be true or false")
