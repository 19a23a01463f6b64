"""Windowed IOC with averaging of overlapping windows.

Westermann, Lin, Kulić, "Inverse optimal control with time-varying objectives: application to human
jumping movement analysis", Scientific Reports 2020; Lin, Bonnet, Panchea, Ramdani, Venture, Kulić,
"Human motion segmentation using cost weights recovered from inverse optimal control", IEEE-RAS
Humanoids 2016 (cost weights recovered on windows of the motion).

Each demonstration is cut into windows of M steps (``window``) whose starts are max(1, round(M (1 -
overlap))) steps apart (``overlap`` in [0, 1): the share of a window's steps shared with the next;
the last window ends at step N; the windows' KKT structures are slices of the training structure,
``window_kkt`` in methods/recovery_matrix.py). By Bellman's principle every window is optimal for its
own endpoints, so each window's constant weights come from its own KKT conditions (the papers'
residual IOC per window): the recovery-matrix / spIOC least squares of iocbench.core.kkt
(``constant_system``, terminal multiplier projected out) with the normalised weight fixed and
theta >= 0 (``nonneg``), solved exactly (iocbench.core.lstsq), stacking the demonstrations that share the
window's steps. A window whose recovery
matrix has rank below q - 1 (Jin et al.'s rank test, methods/recovery_matrix.py) does not determine
its weights and is left out. Averaging (the papers' rule for overlapping windows): the weight at step
i is the plain mean of the weights of every accepted window containing i; a step no accepted window
covers copies the nearest covered step.

Choices the papers leave open, made here: the window length and the overlap are selected on the
validation demos (``window = None`` from ``window_grid``, ``overlap = None`` from ``overlap_grid``;
every combination is fitted on the training demos and the smallest validation error, paper eq. (9),
wins; ties: the first in grid order; a combination giving the same windows as an earlier one is not
fitted again); equal weights in the average. The default grid includes 60 steps: with N = 60 that is
one window, spIOC's constant weights, so the selection can fall back on them.

Extension: linear interpolation between the training instants; the first/last values are held
before/after them.
"""

from __future__ import annotations

import numpy as np

from iocbench.core.data import step_times
from iocbench.core.lstsq import bounded_lstsq
from iocbench.core.windows import (
    fill_unidentified,
    min_length,
    rank_index,
    recovery_matrix,
    window_kkt,
    window_selection,
    window_starts,
)
from iocbench.method import Method
from iocbench.params import Param


def stride_of(window: int, overlap: float) -> int:
    """Steps between window starts for a window of ``window`` steps sharing ``overlap`` of its steps."""
    return max(1, int(round(window * (1.0 - overlap))))


def window_weights(kkt, starts, window: int, norm_index: int, value: float, nonneg: bool):
    """(theta (W, q), accepted (W,) bool): each window's constant weights (the demos of the KKT structure
    ``kkt`` stacked) and whether its recovery matrix reaches rank q - 1."""
    wk = window_kkt(kkt, starts, window)
    A, b, C = wk.constant_system(norm_index, value)
    R = recovery_matrix(wk)
    rows = wk.Nm * kkt.D
    q = kkt.q
    theta = np.full((len(starts), q), float(value))
    ok = np.zeros(len(starts), bool)
    free = [j for j in range(q) if j != norm_index]
    for w in range(len(starts)):
        sl = slice(w * rows, (w + 1) * rows)
        Cw = C[sl][:, np.any(C[sl] != 0, axis=0)]
        ok[w] = rank_index(R[sl], Cw)[1] >= q - 1
        bounded = np.r_[np.full(A.shape[1], bool(nonneg)), np.ones(Cw.shape[1], bool)]
        theta[w, free] = bounded_lstsq(np.hstack([A[sl], Cw]), b[sl], bounded)[0][: A.shape[1]]
    return theta, ok


def average_windows(theta_w: np.ndarray, ok: np.ndarray, starts, window: int, N: int) -> np.ndarray:
    """Per-step weights (N, q): the mean over accepted windows containing each step (nearest covered
    step where none does)."""
    q = theta_w.shape[1]
    total, count = np.zeros((N, q)), np.zeros(N)
    for w, s in enumerate(starts):
        if ok[w]:
            total[s : s + window] += theta_w[w]
            count[s : s + window] += 1
    covered = count > 0
    theta = total / np.maximum(count, 1)[:, None]
    return fill_unidentified(theta, np.repeat(covered[:, None], q, axis=1))


class WindowedIOC(Method):
    """Constant weights per window, overlapping windows averaged (Westermann et al. 2020)."""

    name = "windowed-ioc"
    label, color, marker = "windowed IOC", "tab:pink", "X"
    parameters = {
        "window": Param(
            None, "int", low=1, high=10_000, optional=True, unit="steps", doc="window length (null: selected)"
        ),
        "window_grid": Param(
            [6, 10, 20, 30, 60], "int_list", low=1, high=10_000, unit="steps", doc="candidates of window"
        ),
        "overlap": Param(
            None,
            "float",
            low=0,
            high=1,
            high_open=True,
            optional=True,
            unit="1",
            doc="share of a window's steps shared with the next window",
        ),
        "overlap_grid": Param([0.0, 0.5, 0.8], "float_list", low=0, unit="1", doc="candidates of overlap (each < 1)"),
        "nonneg": Param(True, "bool", doc="keep every weight >= 0 (the convexity the forward problem needs)"),
    }
    invalid_parameters = [{"overlap_grid": [0.5, 1.0]}]
    extension = "linear interpolation between the training instants; the first/last values are held before/after them"

    def _validate(self, p: dict) -> None:
        if any(float(o) >= 1 for o in p["overlap_grid"]):
            raise ValueError(f"{self.name}: parameter overlap_grid={p['overlap_grid']!r} must have every entry < 1")

    def _candidates(self, problem) -> list[tuple[int, float]]:
        p, sys, N = self.params, problem.system, problem.train.N
        Ms = [p["window"]] if p["window"] is not None else p["window_grid"]
        Os = [p["overlap"]] if p["overlap"] is not None else p["overlap_grid"]
        Ms = [int(M) for M in Ms if min_length(sys) <= int(M) <= N]
        return [(M, float(o)) for M in Ms for o in Os]

    def skip(self, problem):
        try:
            step_times(problem.train)
        except ValueError as exc:
            return True, str(exc)
        cands = self._candidates(problem)
        if not cands:
            return True, (
                f"no window length fits: the windows must have between {min_length(problem.system)} steps "
                f"(q-1 rows after the terminal costate) and N={problem.train.N}"
            )
        if len(cands) > 1 and problem.val is None:
            return True, "selecting the window length / overlap needs validation demonstrations"
        return False, ""

    def fit(self, problem) -> WindowedIOC:
        skip, reason = self.skip(problem)
        if skip:
            raise ValueError(f"method {self.name!r}: {reason}")
        sys, train = problem.system, problem.train
        j0, v, nonneg = problem.norm_index, problem.normalization.value, bool(self.params["nonneg"])
        t_steps = step_times(train)
        cands = self._candidates(problem)
        best, table, seen = None, [], set()
        for M, o in cands:
            starts = window_starts(train.N, M, stride_of(M, o))
            if (M, tuple(starts)) in seen:
                continue
            seen.add((M, tuple(starts)))
            theta_w, ok = window_weights(problem.kkt, starts, M, j0, v, nonneg)
            theta = average_windows(theta_w, ok, starts, M, train.N) if ok.any() else None
            e = float("inf") if theta is None else float("nan")
            if theta is not None and len(cands) > 1:
                e = problem.validation_error(lambda t, th=theta: self._interp(t_steps, th, t))
            table.append(
                {
                    "window": M,
                    "overlap": o,
                    "accepted": int(ok.sum()),
                    "windows": int(ok.size),
                    "val_error": None if not np.isfinite(e) else e,
                }
            )
            if theta is not None and (best is None or e < best[0]):
                best = (e, M, o, theta, starts, ok)
        if best is None:
            raise ValueError(f"method {self.name!r}: no window reaches rank q-1 = {sys.q - 1} (too little data)")
        e, M, o, theta, starts, ok = best
        n_ok, n_w = int(ok.sum()), int(ok.size)
        self.t_steps_, self.theta_steps_ = t_steps, theta
        self.starts_, self.accepted_ = np.asarray(starts, int), np.asarray(ok, bool)
        self.window_, self.overlap_, self.selection_ = M, o, table
        self.diagnostics_ = dict(
            iterations=len(table),
            window=M,
            overlap=o,
            stride=stride_of(M, o),
            windows=n_w,
            windows_declined=n_w - n_ok,
            val_error=None if not np.isfinite(e) else e,
        )
        return self

    @staticmethod
    def _interp(t_steps, theta, t) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        return np.stack([np.interp(t, t_steps, theta[:, j]) for j in range(theta.shape[1])], axis=1)

    def theta(self, t) -> np.ndarray:
        return self._interp(self.t_steps_, self.theta_steps_, t)

    @classmethod
    def linear_basis(cls, model: dict, t, q: int, norm_index: int, value: float, weight_names):
        """The model at the training instants t (D, N): the per-step weights are means of the accepted
        windows' constant weights, so one coefficient per accepted window and free weight (names
        ``weight@wK``), each step loading 1/count on the windows covering it (or its nearest covered
        step); for :mod:`iocbench.core.identifiability`."""
        t = np.asarray(t, dtype=float)
        t_steps = np.asarray(model["t_steps"], float)
        N, M = t_steps.size, int(model["window"])
        wins = [s for s, ok in zip(model["starts"], model["accepted"]) if ok]
        cover = np.zeros((N, len(wins)))
        for w, s in enumerate(wins):
            cover[s : s + M, w] = 1.0
        count = cover.sum(axis=1)
        known = np.flatnonzero(count > 0)
        nearest = known[np.abs(np.arange(N)[:, None] - known[None, :]).argmin(axis=1)]
        load = cover[nearest] / count[nearest][:, None]  # (N, windows)
        step = np.abs(t[..., None] - t_steps).argmin(axis=-1)  # (D, N) step index of each instant
        free = [j for j in range(q) if j != norm_index]
        basis = np.zeros((*t.shape, q, len(wins) * len(free)))
        for c, j in enumerate(free):
            basis[..., j, c :: len(free)] = load[step]
        offset = np.zeros((*t.shape, q))
        offset[..., norm_index] = value
        return basis, offset, [f"{weight_names[j]}@w{w}" for w in range(len(wins)) for j in free]

    @classmethod
    def selection(cls, model: dict) -> dict | None:
        return window_selection(model)

    def get_state(self) -> dict:
        return {
            "window": self.window_,
            "overlap": self.overlap_,
            "selection": self.selection_,
            "t_steps": self.t_steps_.tolist(),
            "theta_steps": self.theta_steps_.tolist(),
            "starts": self.starts_.tolist(),
            "accepted": self.accepted_.tolist(),
        }

    def set_state(self, state: dict) -> None:
        self.window_, self.overlap_ = state.get("window"), state.get("overlap")
        self.selection_ = list(state.get("selection", []))
        self.t_steps_ = np.asarray(state["t_steps"], float)
        self.theta_steps_ = np.asarray(state["theta_steps"], float)
        self.starts_ = np.asarray(state.get("starts", []), int)
        self.accepted_ = np.asarray(state.get("accepted", []), bool)
