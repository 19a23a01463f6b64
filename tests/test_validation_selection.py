"""Selection by validation error with pruned forward solves (iocbench/core/selection.py), as TTD-IOC's beta
line search uses it (factor 2 with the tie rule ``select_beta``, methods/ttd_ioc/method.py).

- on random error tables the tie rule over the pruned errors picks what it picks over every demo's
  errors, a pruned candidate's bound exceeds factor times the least error and lies below its own error,
  and pruning saves demo solves;
- a candidate that would lose is pruned after its first demo, one that stays within the factor is
  computed in full; a factor below 1 is refused;
- a TTD-IOC fit records a pruned beta's bound and solves fewer validation demos than the exhaustive
  evaluation, with the same choice.
"""

import numpy as np
import pytest

import iocbench.core.selection as selection
from iocbench.core.selection import select_by_validation
from iocbench.methods.ttd_ioc.method import PRUNE_FACTOR, select_beta
from iocbench.plugins import method_class


def _run(err, factor):
    calls = []
    n, D = err.shape
    out = select_by_validation(n, D, lambda c, d: calls.append((c, d)) or err[c, d], factor=factor)
    return out, calls


def test_tie_rule_over_pruned_errors_is_the_exhaustive_choice():
    rng = np.random.default_rng(1)
    solved = exhaustive = 0
    for _ in range(300):
        n, D = int(rng.integers(1, 8)), int(rng.integers(1, 6))
        err = rng.exponential(1.0, (n, D)) * rng.choice([1.0, 1.0005, 3.0, 100.0], (n, 1))  # near-ties too
        err[rng.random((n, D)) < 0.05] = np.nan
        out, calls = _run(err, PRUNE_FACTOR)
        full = [float(np.mean(err[c])) for c in range(n)]
        assert select_beta([e for e, _ in out], 1e-3)[0] == select_beta(full, 1e-3)[0]
        assert len(set(calls)) == len(calls) <= n * D
        finite = [e for e in full if np.isfinite(e)]
        for c, (e, bound) in enumerate(out):
            if e is not None:
                assert e == full[c] or (np.isnan(e) and np.isnan(full[c]))
            if bound is not None:
                assert bound > PRUNE_FACTOR * min(finite) and (bound <= full[c] * (1 + 1e-12) or np.isnan(full[c]))
        solved, exhaustive = solved + len(calls), exhaustive + n * D
    assert solved < 0.85 * exhaustive  # candidates in index order, each completed before the next


def test_a_losing_candidate_stops_after_its_first_demo_and_a_close_one_is_computed():
    err = np.array([[1.0, 1.0, 1.0, 1.0], [9.0, 9.0, 9.0, 9.0], [1.5, 1.5, 1.5, 1.5]])
    out, calls = _run(err, 2.0)
    assert out[0] == (1.0, None) and out[2] == (1.5, None)  # within twice the best: every demo solved
    assert out[1] == (None, 9.0 / 4)  # 9 > 2 * 4 * 1 after demo 0: no further solve
    assert sorted(c for c, _ in calls).count(1) == 1 and len(calls) == 9
    out, calls = _run(err, 1.0)
    assert out[2] == (None, 1.5 * 3 / 4) and len(calls) == 8  # factor 1: the close one stops after 3 demos
    with pytest.raises(ValueError, match="factor=0.5"):
        select_by_validation(3, 4, lambda c, d: 1.0, factor=0.5)


def test_ttd_beta_search_prunes_the_validation_of_betas_that_cannot_win(acceptance_problem, monkeypatch):
    calls = []
    real = selection.demo_error

    def counting(problem, theta_fn, d):
        calls.append(d)
        return real(problem, theta_fn, d)

    monkeypatch.setattr("iocbench.methods.ttd_ioc.method.demo_error", counting)
    est = method_class("ttd-ioc")(beta_f=0.02, beta_s=0.01).fit(acceptance_problem)
    D = acceptance_problem.val.D
    assert len(calls) < 3 * D
    chosen, *others = est.per_beta_
    assert est.beta_ == 0.0 and chosen["val_error"] is not None and "val_error_bound" not in chosen
    assert all(e["val_error"] is None and e["val_error_bound"] > PRUNE_FACTOR * chosen["val_error"] for e in others)
    exhaustive = [acceptance_problem.validation_error(lambda t, e=e: _theta(e, t)) for e in est.per_beta_]
    assert select_beta(exhaustive, 1e-3)[0] == 0 and exhaustive[0] == chosen["val_error"]
    assert all(e["val_error_bound"] <= x for e, x in zip(others, exhaustive[1:]))


def _theta(entry, t):
    from iocbench.core import trig

    return trig.omega(np.asarray(entry["frequencies"]), np.asarray(t)) @ np.asarray(entry["A"])
