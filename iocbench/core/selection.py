"""Selection of a candidate by its validation error (paper eq. (9)) with only the forward solves that can
change the choice: TTD-IOC's beta line search and the sliding-window KF's grid share it."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from iocbench.core.metrics import validation_report


def demo_error(problem, theta_fn: Callable[[np.ndarray], np.ndarray], d: int) -> float:
    """Validation demo d's term of the validation error (paper eq. (9)) of ``theta_fn`` (t -> (len(t), q)):
    NaN when its forward solve failed."""
    return float(validation_report(problem.system, problem.val.subset([d]), theta_fn)["per_demo"][0])


def select_by_validation(
    n: int,
    D: int,
    demo_error: Callable[[int, int], float],
    order: Sequence[int] | None = None,
    factor: float = 1.0,
) -> list[tuple[float | None, float | None]]:
    """The validation errors e_c = mean_d demo_error(c, d) of n candidates over D demos, with only the
    forward solves that can change the choice: (e_c, None) for every candidate computed in full, (None,
    bound) for one pruned once its partial sum exceeded D times ``factor`` (>= 1) times the best error
    found (bound = partial sum / D < e_c, and bound > factor times the least error). With factor = 1 the
    first candidate of the smallest error (a NaN error, from a failed solve, never wins; none finite:
    candidate 0) is the exhaustive evaluation's, since a pruned candidate's error exceeds a computed
    one, and e_c is summed in demo order, as the exhaustive evaluation sums it; a factor above 1 + tol
    keeps every candidate within a relative tolerance tol of the least error computed in full (a rule
    that takes the first of those, or compares errors within tol, is then decided as by the exhaustive
    errors).

    The candidates are evaluated one after the other in ``order`` (a permutation of 0..n-1, default
    in index order), all of one candidate's demos in a row (a linear-quadratic forward solve reuses
    its factorisation for every demo of the same weights); a candidate's demos in decreasing order of
    the best candidate's per-demo errors so far (ties, and before any candidate is complete: by
    index), so the partial sum of a candidate that cannot win passes the bound after few solves. The
    order changes only which candidates are pruned and their bounds. demo_error(c, d) -> float (>= 0
    or NaN)."""
    if not factor >= 1:
        raise ValueError(f"select_by_validation: factor={factor!r} must be a number >= 1")
    seq = list(range(n)) if order is None else [int(c) for c in order]
    if sorted(seq) != list(range(n)):
        raise ValueError(f"select_by_validation: order={seq!r} is not a permutation of 0..{n - 1}")
    out: list[tuple[float | None, float | None]] = [(None, None)] * n
    best, demos = np.inf, list(range(D))
    for c in seq:
        errs: dict[int, float] = {}
        while len(errs) < D and not sum(errs.values()) > D * best * factor * (1 + 1e-12):
            d = demos[len(errs)]
            errs[d] = float(demo_error(c, d))
            if not np.isfinite(errs[d]):
                break
        if len(errs) < D and all(np.isfinite(list(errs.values()))):
            out[c] = (None, float(sum(errs.values()) / D))
            continue
        per = [errs.get(d, np.nan) for d in range(D)]
        e = float(np.mean(per)) if np.all(np.isfinite(per)) else float("nan")
        out[c] = (e, None)
        if e < best:
            best, demos = e, sorted(range(D), key=lambda d: (-per[d], d))
    return out
