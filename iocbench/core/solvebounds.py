"""Bounds every forward solve runs under, so that no solver call can run for ever.

- Ipopt: ``max_iter`` and ``max_wall_time`` (:data:`MAX_WALL_TIME` [s]) in every option set built by
  :func:`iocbench.core.ocp.ipopt_options`; a NaN or Inf in a function value is Ipopt's own
  ``Invalid_Number_Detected`` (or a rejected trial step), a failed solve with that status.
- fatrop (1.1.8) has an iteration limit (``max_iter``) but no wall-time option, and its inertia
  correction (inside one iteration) has no upper limit: on a KKT matrix no finite regularisation makes
  acceptable it never returns (a start whose dynamics overflow: a zero or subnormal mass or length
  gives a defect of 1e55 or NaN; a nearly dependent end constraint). :func:`start_screen` refuses an
  overflowing start before fatrop sees it, and every fatrop call runs under
  :func:`iocbench.core.bounded_call.call_bounded` with :data:`FATROP_WALL_TIME`: a call that has not
  returned by then is abandoned, the solve is a failed one with a status, and ``solver="auto"`` falls
  back to Ipopt, which is bounded.
- An iterative fit (bilevel's Levenberg-Marquardt searches over its starts and prox values,
  single-level's prox sequence of Ipopt solves) is bounded by its iteration limits and by
  :data:`FIT_WALL_TIME`: past it the search stops at the best point so far with
  :data:`FIT_BUDGET_STATUS` (each of single-level's Ipopt calls gets at most that wall time too).
- A process stuck in C anyway (a plugin system fatrop cannot leave) is ended by SIGTERM / SIGINT within
  seconds (:mod:`iocbench.core.sigwatch`) and a study cell by its time limit
  (``iocbench.study.spec.DEFAULT_CELL_TIMEOUT``).

Pure functions.
"""

from __future__ import annotations

import numpy as np

#: wall-clock limit of one Ipopt call [s]; a forward solve of the benchmark takes well under a second
MAX_WALL_TIME = 600.0
#: wall-clock limit of one fatrop call [s]; a forward solve of the benchmark takes milliseconds (N = 50)
FATROP_WALL_TIME = 10.0
#: wall-clock budget of one method's fit [s] (module docstring); a fit of the benchmark takes seconds
FIT_WALL_TIME = 180.0
#: the status of a search stopped by :data:`FIT_WALL_TIME`
FIT_BUDGET_STATUS = "stopped: the fit's wall-time budget is used up; returned the best point so far"
#: once a solver has returned, its limit is min(FATROP_WALL_TIME, max(FATROP_MIN_WALL_TIME, this factor
#: times the slowest call it returned from)): a call that never returns then costs about a second
FATROP_TYPICAL_FACTOR = 100.0
FATROP_MIN_WALL_TIME = 1.0
#: a start point whose dynamics defect or Jacobian exceeds this magnitude is refused (fatrop hung at a
#: Jacobian entry of 1e8: a quadrotor of mass 1e-9 kg; it can hang on milder ones too, hence the
#: process-level bounds of the module docstring)
MAX_START_MAGNITUDE = 1e6


def start_screen(defect: np.ndarray, jacobian: np.ndarray) -> str | None:
    """None when the start point is one a solver can step from; else the reason, a status fragment.

    defect: x_{k+1} - f(x_k, u_k) at stages of the start (any shape); jacobian: the stage Jacobians of f
    there (fatrop checks its first stage: two CasADi calls, negligible beside the solve).
    """
    for label, arr in (("dynamics", np.asarray(defect, float)), ("dynamics Jacobian", np.asarray(jacobian, float))):
        peak = float(np.abs(arr).max(initial=0.0))  # NaN propagates through max
        if not peak <= MAX_START_MAGNITUDE:
            if not np.isfinite(peak):
                return f"the {label} at the start point is not finite"
            return f"the {label} at the start point reaches {peak:.1e} (limit {MAX_START_MAGNITUDE:.0e})"
    return None
