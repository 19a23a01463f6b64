"""Selection of a candidate by its validation error (paper eq. (9)) with only the forward solves that can
change the choice: TTD-IOC's beta line search and the sliding-window KF's grid share it."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from iocbench.core.metrics import validation_report


def demo_error(problem, theta_fn: Callable[[np.ndarray], np.ndarray], d: int) -> float:
    """Validation demo d's term of the validation error (paper eq. (9)) of ``theta_fn`` (t -> (len(t), q)):
    NaN when its forward solve failed."""
    return float(validation_report(problem.system, problem.val.subset([d]), theta_fn)["per_demo"][0])


def select_by_validation(
    n: int, D: int, demo_error: Callable[[int, int], float], factor: float = 1.0
) -> list[tuple[float | None, float | None]]:
    """The validation errors e_c = mean_d demo_error(c, d) of n candidates over D demos, with only the
    forward solves that can change the choice: (e_c, None) for every candidate computed in full, (None,
    bound) for one pruned once its partial sum exceeded D times ``factor`` (>= 1) times the best error
    found (bound = partial sum / D < e_c, and bound > factor times the least error). With factor = 1 the
    first candidate of the smallest error (a NaN error, from a failed solve, never wins; none finite:
    candidate 0) is the exhaustive evaluation's, since a pruned candidate's error exceeds a computed
    one; a factor above 1 + tol keeps every candidate within a relative tolerance tol of the least
    error computed in full (a rule that takes the first of those, or compares errors within tol, is then
    decided as by the exhaustive errors). Demo 0 is solved for every candidate first and the candidates
    completed in the order of that term, so a good bound is found early. demo_error(c, d) -> float
    (>= 0 or NaN)."""
    if not factor >= 1:
        raise ValueError(f"select_by_validation: factor={factor!r} must be a number >= 1")
    first = [demo_error(c, 0) for c in range(n)]
    out: list[tuple[float | None, float | None]] = [(None, None)] * n
    best = np.inf
    order = sorted(range(n), key=lambda c: (not np.isfinite(first[c]), first[c], c))
    for c in order:
        per = [first[c]]
        while len(per) < D and np.isfinite(per[-1]) and not sum(per) > D * best * factor * (1 + 1e-12):
            per.append(demo_error(c, len(per)))
        if len(per) < D and np.isfinite(per[-1]):
            out[c] = (None, float(sum(per) / D))
            continue
        e = float(np.mean(per)) if len(per) == D and np.all(np.isfinite(per)) else float("nan")
        out[c] = (e, None)
        if e < best:
            best = e
    return out
