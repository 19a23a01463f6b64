"""The base Method times ``fit`` and finishes the estimate: a plugin writes fit, theta, get_state and
set_state only."""

from __future__ import annotations

import numpy as np
import pytest

from iocbench import plugins
from iocbench.checks import check_method, tiny_problem
from iocbench.method import Method


class Wrapper(Method):
    """Fits spIOC inside its own fit; no timing, no _finish."""

    name = "wrapper-test"

    def fit(self, problem):
        inner = plugins.method_class("spioc")().fit(problem)
        self.theta_const_ = inner.theta_const_
        self.diagnostics_ = {"objective": inner.diagnostics_["objective"], "inner": "spioc"}
        return self

    def theta(self, t):
        return np.tile(self.theta_const_, (np.asarray(t, float).reshape(-1).size, 1))

    def get_state(self):
        return {"theta_const": self.theta_const_.tolist()}

    def set_state(self, state):
        self.theta_const_ = np.asarray(state["theta_const"], float)


class Sub(Wrapper):
    """A subclass whose fit calls super().fit: finished once, by the outer call."""

    name = "wrapper-sub-test"

    def fit(self, problem):
        super().fit(problem)
        self.extra_ = 1
        return self


def test_a_wrapper_without_timing_or_finish_passes_check_method():
    check_method(Wrapper)
    check_method(Sub)


def test_the_base_class_finishes_with_the_plugins_diagnostics():
    est = Wrapper().fit(tiny_problem())
    assert est.diagnostics_["inner"] == "spioc"
    assert est.diagnostics_["status"] == "ok" and est.diagnostics_["iterations"] is None
    assert est.diagnostics_["wall_s"] > 0
    assert np.array_equal(est.theta(est.theta_t_), est.theta_)
    assert est.weight_names_ and est.provenance_


def test_a_refit_drops_the_previous_fits_diagnostics():
    est = Wrapper().fit(tiny_problem())
    est.diagnostics_["stale"] = True
    est.fit(tiny_problem())
    assert "stale" not in est.diagnostics_


class NotSelf(Wrapper):
    name = "wrapper-notself-test"

    def fit(self, problem):
        super().fit(problem)
        return None


def test_a_fit_that_does_not_return_self_still_fails_the_contract():
    with pytest.raises(AssertionError, match="fit must return self"):
        check_method(NotSelf)


@pytest.mark.parametrize("name", ["spioc", "per-step-kkt"])
def test_shipped_methods_have_no_timing_frame(name):
    import inspect

    src = inspect.getsource(inspect.getmodule(plugins.method_class(name)))
    assert "_finish(" not in src and "perf_counter" not in src
