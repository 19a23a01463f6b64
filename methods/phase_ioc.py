"""The ``phase-ioc`` method: weights that switch once between two phases, followed under observation noise.

The suite's own method (after the multiphase idea of Jin, Kulić, Lin, Mou, Hirche, "Inverse optimal
control for multiphase cost functions", IEEE T-RO 2019: a constant weight vector per phase, phases
separated by switch times; their recovery-matrix detection of the switch is replaced here by a
trajectory-matching one, which the observation noise does not bias). The model, with the normalised
weight fixed:

    Theta(t) = theta_a  for t < tau,   theta_b  for t >= tau     (theta_a, theta_b (q,), tau [s])

1. Detection: for every switch step s = 2 .. N-2 (tau = t_s on the common time grid) the two-phase
   KKT least squares of spIOC (``kkt.linear_system`` with one column per phase and free weight,
   theta >= 0) gives a residual; the step with the smallest one is the first candidate s0 (cheap,
   but under noise the residual methods' errors in variables bias its weights and move s0 by a few
   steps).
2. Refit: at a candidate s the weights are refitted by trajectory matching (bilevel's objective and
   Levenberg-Marquardt, ``methods/bilevel``: forward solves from the recorded endpoints, recorded
   states and inputs matched in least squares, theta >= 0 by bounds), started from spIOC's constant
   estimate in both phases at the first candidate, from the previous refit afterwards.
3. Switch time: a descent over s on the refitted trajectory-matching cost, from s0 one step at a
   time in the direction that lowers it, at most ``window`` steps (the cost has one minimum near the
   true switch in the measured cases; each refit is warm-started).

Choices stated: two phases (one switch) always; the switch is a training instant; endpoints fixed to
the recorded ones (bilevel's ``endpoints="fixed"``); every free weight switches (the method is not told
which weight varies). Extension: the phase of t (theta_a before tau, theta_b after), for all t.
"""

from __future__ import annotations

import numpy as np

from iocbench.core.data import step_times
from iocbench.core.lstsq import bounded_lstsq
from iocbench.method import Method
from iocbench.methods.bilevel.lm import levenberg_marquardt
from iocbench.methods.bilevel.objective import TrajectoryObjective
from iocbench.methods.spioc import SpIOC
from iocbench.params import Param


class PhaseModel:
    """Two phases of constant weights split at tau [s]: p = [theta_a free (q-1), theta_b free (q-1)].

    The weight-model interface bilevel's TrajectoryObjective uses (``size``, ``value``, ``theta``,
    ``jacobian``); shapes t (T,) -> theta (T, q), jacobian (T, q, P)."""

    kind = "phase"

    def __init__(self, q: int, norm_index: int, value: float, tau: float) -> None:
        self.q, self.norm_index, self.value, self.tau = q, norm_index, float(value), float(tau)
        self.free = [j for j in range(q) if j != norm_index]
        self.size = 2 * (q - 1)

    def theta(self, p, t) -> np.ndarray:
        t = np.asarray(t, float).reshape(-1)
        p = np.asarray(p, float)
        th = np.full((t.size, self.q), self.value)
        late = t >= self.tau
        th[:, self.free] = np.where(late[:, None], p[None, self.q - 1 :], p[None, : self.q - 1])
        return th

    def jacobian(self, p, t) -> np.ndarray:
        t = np.asarray(t, float).reshape(-1)
        J = np.zeros((t.size, self.q, self.size))
        late = t >= self.tau
        for c, j in enumerate(self.free):
            J[~late, j, c] = 1.0
            J[late, j, self.q - 1 + c] = 1.0
        return J


class PhaseIOC(Method):
    """Two-phase weights: switch detected by the KKT residual, refitted by trajectory matching (module
    docstring; the suite's own method)."""

    name = "phase-ioc"
    label, color, marker = "phase IOC", "tab:cyan", "h"
    parameters = {
        "window": Param(12, "int", low=0, doc="most steps the switch-time descent moves from the detected one"),
        "max_iter": Param(30, "int", low=1, doc="Levenberg-Marquardt iterations per refit"),
        "tol": Param(1e-8, "float", low=0, high=1, low_open=True, high_open=True, unit="1", doc="LM tolerance"),
    }
    extension = "the phase of t: theta_a before the switch time, theta_b from it on, for all t"

    def skip(self, problem):
        try:
            t = step_times(problem.train)
        except ValueError as exc:
            return True, str(exc)
        if t.size < 6:
            return True, f"two phases need N >= 6 steps, got {t.size}"
        return False, ""

    def _model(self, problem, t_steps, s: int) -> PhaseModel:
        return PhaseModel(problem.system.q, problem.norm_index, problem.normalization.value, t_steps[s])

    def _detect(self, problem, t_steps) -> int:
        """s0: the switch step whose two-phase KKT least squares has the smallest residual."""
        kkt, q, j0, v = problem.kkt, problem.system.q, problem.norm_index, problem.normalization.value
        D, N = kkt.D, kkt.N
        t = problem.train.t[:, :-1]
        best, s0 = np.inf, N // 2
        for s in range(2, N - 1):
            m = self._model(problem, t_steps, s)
            basis = np.stack([m.jacobian(None, t[d]) for d in range(D)])
            offset = np.zeros((D, N, q))
            offset[:, :, j0] = v
            A, b, C = kkt.linear_system(basis, offset)
            _, obj = bounded_lstsq(np.hstack([A, C]), b, np.ones(A.shape[1] + C.shape[1], bool))
            if obj < best:
                best, s0 = obj, s
        return s0

    def _refit(self, problem, t_steps, s: int, p0: np.ndarray) -> tuple[float, np.ndarray, str, int]:
        """(trajectory-matching cost, p, status, iterations) of the two-phase model split at step s."""
        model = self._model(problem, t_steps, s)
        T = np.unique(problem.train.t[:, :-1]).size
        obj = TrajectoryObjective(problem.system, problem.train, model, False, 1.0, 0.0, np.zeros((T, model.q)))
        lo, hi = np.zeros(model.size), np.full(model.size, np.inf)
        res = levenberg_marquardt(
            obj.evaluate, obj.linearize, p0, lo, hi, None, int(self.params["max_iter"]), float(self.params["tol"])
        )
        return float(res.cost), np.asarray(res.x, float), res.status, int(res.iterations)

    def fit(self, problem) -> PhaseIOC:
        t_steps = step_times(problem.train)
        N = t_steps.size
        s0 = self._detect(problem, t_steps)
        const = np.delete(SpIOC().fit(problem).theta_const_, problem.norm_index)
        const = np.maximum(const, 1e-3 * problem.normalization.value)
        tried: dict[int, tuple[float, np.ndarray, str, int]] = {
            s0: self._refit(problem, t_steps, s0, np.r_[const, const])
        }
        s = s0
        for direction in (1, -1):
            while abs(s + direction - s0) <= int(self.params["window"]) and 2 <= s + direction <= N - 2:
                nxt = s + direction
                if nxt not in tried:
                    tried[nxt] = self._refit(problem, t_steps, nxt, tried[s][1])
                if not tried[nxt][0] < tried[s][0]:
                    break
                s = nxt
            if s != s0:
                break  # the first direction descended; the other cannot (the cost rose there from s0)
        best = min(tried, key=lambda k: tried[k][0])
        cost, p, status, iters = tried[best]
        self.switch_step_ = int(best)
        self.switch_time_ = float(t_steps[best])
        self.detected_step_ = int(s0)
        self.p_ = p
        self.norm_ = (problem.norm_index, float(problem.normalization.value))
        self.q_ = problem.system.q
        self.diagnostics_ = dict(
            status="ok" if np.isfinite(cost) else "failed",
            iterations=iters,
            objective=cost if np.isfinite(cost) else None,
            refits=len(tried),
            detected_switch_time=float(t_steps[s0]),
            lm_status=status,
        )
        return self

    def theta(self, t) -> np.ndarray:
        return PhaseModel(self.q_, self.norm_[0], self.norm_[1], self.switch_time_).theta(self.p_, t)

    def get_state(self) -> dict:
        return {
            "switch_time": self.switch_time_,
            "switch_step": self.switch_step_,
            "detected_step": self.detected_step_,
            "p": self.p_.tolist(),
            "q": self.q_,
            "norm_index": self.norm_[0],
            "value": self.norm_[1],
        }

    def set_state(self, state: dict) -> None:
        self.switch_time_ = float(state["switch_time"])
        self.switch_step_ = int(state["switch_step"])
        self.detected_step_ = int(state["detected_step"])
        self.p_ = np.asarray(state["p"], float)
        self.q_ = int(state["q"])
        self.norm_ = (int(state["norm_index"]), float(state["value"]))
