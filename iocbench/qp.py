"""Dense convex QP solvers (CasADi ``conic``) shared by the methods that need one (TTD-IOC's inner
solve with a lasso or Theta >= 0, trajectory matching's constrained steps), built once per size.

qpOASES, as shipped in CasADi's wheels, prints its licence banner whenever a solver is built, even with
``printLevel="none"`` (casadi/casadi#1983: only a build flag removes it). CasADi routes C++ output
through Python's ``sys.stdout``, so swapping that object while a solver is built drops it
(:func:`silenced_stdout`; not thread-safe: use around single calls only).
"""

from __future__ import annotations

import io
from contextlib import redirect_stdout

import casadi as ca


class _Sink(io.TextIOBase):
    """A text stream that discards everything."""

    def write(self, s: str) -> int:
        return len(s)


def silenced_stdout():
    """Context manager: ``sys.stdout`` writes are discarded inside the block."""
    return redirect_stdout(_Sink())


QP_SOLVERS = ("qpoases", "proxqp", "highs", "osqp")
_QP_CACHE: dict = {}


def qp_solver(name: str, n: int, m: int) -> ca.Function:
    """Dense conic solver for n variables and m linear constraints, cached per (name, n, m)."""
    key = (name, n, m)
    if key not in _QP_CACHE:
        opts = {"error_on_fail": False}
        if name == "qpoases":
            opts.update(
                {
                    "printLevel": "none",
                    "hessian_type": "semidef",
                    "sparse": False,
                    "enableRegularisation": True,
                    "terminationTolerance": 1e-12,
                    "nWSR": 100000,
                }
            )
        elif name == "proxqp":
            opts.update({"proxqp": {"eps_abs": 1e-11, "eps_rel": 0.0, "max_iter": 100000, "verbose": False}})
        elif name == "highs":
            opts.update(
                {
                    "highs": {
                        "output_flag": False,
                        "primal_feasibility_tolerance": 1e-10,
                        "dual_feasibility_tolerance": 1e-10,
                    }
                }
            )
        elif name == "osqp":
            opts.update(
                {"osqp": {"verbose": False, "eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 200000, "polish": True}}
            )
        else:
            raise ValueError(f"qp_solver={name!r}: choose one of {QP_SOLVERS}")
        sp = {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)}
        with silenced_stdout():  # qpOASES prints its licence banner here
            _QP_CACHE[key] = ca.conic("ttd_qp", name, sp, opts)
    return _QP_CACHE[key]
