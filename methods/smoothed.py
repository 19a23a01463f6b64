"""Smoothing front end for the residual methods: any method that needs the full state and the inputs,
fitted on demonstrations whose hidden states and inputs are first reconstructed with the dynamics.

The front end is the batch fixed-interval smoother of :mod:`iocbench.core.smoothing` (Bell, "The
iterated Kalman smoother as a Gauss-Newton method", SIAM J. Optimization 1994; hidden inputs as a
random walk, Lourens et al., Mechanical Systems and Signal Processing 2012; the walk weight by
Morozov's discrepancy principle unless ``input_walk`` fixes it). The wrapped method (``method``, with
``method_params``) then runs unchanged on the reconstructed training (and validation) demonstrations,
as if they were observed: the reconstruction's own error is not propagated into its standard errors.

Chosen in a study file as its own method entry, e.g.::

    [[methods]]
    name = "smoothed"
    label = "smoothed spIOC"
    method = "spioc"

    [[methods]]
    name = "smoothed"
    label = "smoothed TTD-IOC"
    method = "ttd-ioc"
    method_params = {beta_i = 0.0, beta_f = 0.1, beta_s = 0.025}

Needs neither the full state, nor the inputs, nor every sample (a missing segment has no measurement
term; the dynamics carry the estimate through it). On fully observed data it is the wrapped method
itself (the smoother returns the data unchanged).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from iocbench.core.problem import Problem
from iocbench.core.smoothing import filled, fully_observed, masks, reconstruct
from iocbench.method import Method
from iocbench.params import Param


def _cls(name: str) -> type[Method]:
    from iocbench.plugins import method_class

    return method_class(name)


class Smoothed(Method):
    """A residual method (``method``, e.g. spIOC or TTD-IOC) on partly observed demonstrations: their
    hidden states and inputs are first reconstructed with the dynamics by the batch smoother of
    ``iocbench.core.smoothing``. In a study: ``name = "smoothed"``, ``method = "spioc"``."""

    name = "smoothed"
    label, color, marker = "smoothed", "tab:olive", "P"
    needs_full_state = False
    needs_inputs = False
    needs_uniform_grid = False
    parameters = {
        "method": Param("spioc", "str", doc="the wrapped method (a registered method name)"),
        "method_params": Param({}, "dict", doc="hyperparameters of the wrapped method"),
        "input_walk": Param(
            None,
            "any",
            doc="weight of the hidden inputs' random walk (None: the discrepancy principle chooses it)",
        ),
    }
    invalid_parameters = [{"method": "smoothed"}, {"method_params": {"no_such_hyperparameter": 1}}, {"input_walk": -1}]
    extension = "that of the wrapped method"

    def _validate(self, p: dict) -> None:
        if p["method"] == "smoothed":
            raise ValueError("method 'smoothed': parameter 'method': value 'smoothed': cannot wrap itself")
        try:
            cls = _cls(p["method"])
        except (KeyError, LookupError, ValueError) as exc:
            raise ValueError(f"method 'smoothed': parameter 'method': value {p['method']!r}: {exc}") from None
        try:
            cls(**dict(p["method_params"]))
        except ValueError as exc:
            why = f"is rejected by {p['method']}: {exc}"
            raise ValueError(
                f"method 'smoothed': parameter 'method_params': value {p['method_params']!r}: {why}"
            ) from None
        w = p["input_walk"]
        if w is not None and (isinstance(w, bool) or not isinstance(w, (int, float)) or not w > 0):
            raise ValueError(f"method 'smoothed': parameter 'input_walk': value {w!r}: must be None or a number > 0")

    def _inner(self) -> Method:
        return _cls(self.params["method"])(**dict(self.params["method_params"]))

    def _smoothed(self, problem: Problem) -> Problem:
        """The problem on the reconstructed demonstrations (done in ``fit``, so its time is the fit's)."""
        walk = self.params["input_walk"]
        train = reconstruct(problem.system, problem.train, walk)
        val = None if problem.val is None else reconstruct(problem.system, problem.val, walk)
        return Problem.build(problem.system, train, val)

    def skip(self, problem: Problem) -> tuple[bool, str]:
        """The wrapped method's skip on a cheap stand-in of the smoothed data: the hidden entries
        interpolated in t (:func:`iocbench.core.smoothing.filled`); ``fit`` checks again on the
        smoothed data and raises ValueError with the wrapped method's reason if it skips there."""

        def stand_in(demos):
            if demos is None or fully_observed(demos):
                return demos
            mx, mu = masks(demos)
            x, u = filled(demos.t, demos.x, mx), filled(demos.t[:, :-1], demos.u, mu)
            meta = {k: v for k, v in demos.meta.items() if k not in ("mask_x", "mask_u")}
            return dataclasses.replace(demos, x=x, u=u, meta=meta)

        return self._inner().skip(Problem.build(problem.system, stand_in(problem.train), stand_in(problem.val)))

    def fit(self, problem: Problem) -> Smoothed:
        smoothed = self._smoothed(problem)
        inner = self._inner()
        skip, why = inner.skip(smoothed)
        if skip:
            raise ValueError(f"smoothed: {self.params['method']} skips on the smoothed demonstrations: {why}")
        inner.fit(smoothed)
        self.inner_ = inner
        unc = getattr(inner, "uncertainty_", None)
        if unc is not None:
            self.uncertainty_ = unc
        info = smoothed.train.meta.get("smoothing")
        self.diagnostics_ = {
            **{k: v for k, v in dict(inner.diagnostics_).items() if k != "wall_s"},
            "smoothing": None if info is None else {k: info[k] for k in ("input_walk", "state_std", "input_std")},
        }
        return self

    def theta(self, t) -> np.ndarray:
        return self.inner_.theta(t)

    def get_state(self) -> dict:
        return {"method": self.params["method"], "inner": self.inner_.get_state()}

    def set_state(self, state: dict) -> None:
        inner = _cls(state["method"])(**dict(self.params["method_params"]))
        inner.set_state(state["inner"])
        self.inner_ = inner

    @classmethod
    def uses_methods(cls, params: dict) -> tuple[str, ...]:
        name = str(params.get("method", "spioc"))
        inner = _cls(name)
        return (name, *inner.uses_methods(dict(params.get("method_params") or {})))

    @classmethod
    def selection(cls, model: dict):
        return _cls(model["method"]).selection(model["inner"]) if "method" in model else None

    @classmethod
    def quantities(cls, model: dict) -> dict:
        return _cls(model["method"]).quantities(model["inner"]) if "method" in model else {}

    @classmethod
    def linear_basis(cls, model: dict, t, q, norm_index, value, weight_names):
        if "method" not in model:
            return None
        return _cls(model["method"]).linear_basis(model["inner"], t, q, norm_index, value, weight_names)
