"""Recovery-matrix IOC and its multiphase form.

Jin, Kulić, Mou, Hirche, "Inverse optimal control from incomplete trajectory observations", IJRR 2021;
Jin, Kulić, Lin, Mou, Hirche, "Inverse optimal control for multiphase cost functions", IEEE T-RO 2019.

**Recovery matrix.** On an observed segment of l steps the PMP conditions (costate recursion and
input stationarity) give the recovery-matrix equation H(t, l) [omega; lambda_{t+l}] = 0, H = [H1 H2],
H2 the block of the unknown costate at the segment's end. That costate is the terminal multiplier nu
of the segment's KKT system (a Bellman segment is optimal for its own endpoints), and iocbench.core.kkt
projects it out: the projected recovery matrix is R = (I - Q Q^T) [J^T e_1 ... J^T e_q] (rows
D l m - D n, q columns, ``KKTStructure.linear_system`` with the constant basis), and H has rank
r + n - 1 (the IJRR paper's rank condition, r features, n states) exactly when R has rank q - 1: the
weights are then determined up to scale, which the normalisation (one weight fixed,
iocbench.core.problem.Normalization) removes. Several demonstrations sharing the time grid stack their rows
(each with its own costate).

**Rank test** (the IJRR paper's incremental algorithm and rank index): R's columns are scaled to unit
norm, sigma_1 >= ... >= sigma_q its singular values, kappa = sigma_{q-1} / sigma_q; the data suffice
for one constant weight vector when kappa >= ``gamma`` (sigma_q is the residual of the best weights,
sigma_{q-1} how well the data pin the other directions; with too little data both vanish and kappa
stays near 1). The whole training set is declined (``skip``) when R's numerical rank (singular values
above 1e-10 sigma_1) is below q - 1. The weights of a segment are the recovery-matrix least squares
min ||R omega|| with omega[w] = v (the normalisation) and omega >= 0 (``nonneg``), i.e. spIOC's
problem on the segment (bounded least squares, iocbench.core.lstsq). Multipliers of inequality constraints
active at the data (the papers have none) get lambda >= 0 columns as in spIOC; the rank test projects
them out. Differences from the authors' formulation, chosen for this suite: kappa is computed on the
projected, column-scaled R instead of the raw H with its costate columns (the same rank condition,
a scale-free ratio), and the scale is fixed by one weight instead of sum(omega) = 1 (the suite's
normalisation, the same minimiser up to scale when that weight is nonzero).

**Multiphase** (the T-RO paper): a window moves along the trajectory (starts every ``stride``
steps); at each start its length grows one step at a time from the shortest length with at least q - 1
rows until the rank test passes (the minimal observation length of that window), up to the end of the
trajectory or ``max_window`` steps; a start that has not passed by then is declined (a window across a
phase transition: no constant weight explains both phases). Windows inside one phase recover the same
weights; the recovered weights change where a window crosses a phase transition. Choices the papers
leave open, made here: consecutive accepted windows belong to one phase while their weight vector
stays within ``phase_tol`` (relative 2-norm distance of the weight vectors) of the running mean of
the phase; a phase of a single window (a window across a transition) is dropped unless it is the only
one; the transition between two phases is placed halfway between the end of the last window of the
first and the start of the first window of the second (rounded to a step); the weights of all phases
are then re-fitted jointly on the whole demonstrations, Theta piecewise constant over the phases (one
indicator column per phase and weight in ``linear_system``), which uses every sample and the true
endpoints instead of each window's free costate. ``phase_tol = None`` selects it from ``phase_tol_grid`` on the
validation demos (a threshold the papers leave to the user); the grid's largest value, 1e9, means one
phase (spIOC).

Extension: piecewise constant per phase; before the first / after the last phase its weights are held.
"""

from __future__ import annotations

import numpy as np

from iocbench.core.data import step_times
from iocbench.core.lstsq import bounded_lstsq
from iocbench.core.windows import min_length, rank_index, recovery_matrix, window_kkt
from iocbench.method import Method
from iocbench.params import Param


def phase_weights(kkt, bounds, norm_index: int, value: float, nonneg: bool) -> np.ndarray:
    """Weights (phases, q) constant inside each phase [bounds[k], bounds[k+1]) (steps), fitted jointly on
    the whole demonstrations: Theta_d(t_i) = basis z + offset with one indicator column per phase and
    free weight, the recovery-matrix least squares over all steps (``linear_system``, bounded)."""
    D, N, q = kkt.D, kkt.N, kkt.q
    free = [j for j in range(q) if j != norm_index]
    P = len(bounds) - 1
    basis = np.zeros((D, N, q, P * len(free)))
    for k, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
        basis[:, a:b, free, k * len(free) + np.arange(len(free))] = 1.0
    offset = np.zeros((D, N, q))
    offset[:, :, norm_index] = value
    A, b, C = kkt.linear_system(basis, offset)
    bounded = np.r_[np.full(A.shape[1], bool(nonneg)), np.ones(C.shape[1], bool)]
    sol = bounded_lstsq(np.hstack([A, C]), b, bounded)[0]
    theta = np.full((P, q), float(value))
    theta[:, free] = sol[: A.shape[1]].reshape(P, len(free))
    return theta


def grow_windows(system, kkt, norm_index, value, nonneg, gamma, stride, max_len=None) -> list[dict]:
    """Minimal-length windows (T-RO) of the demos of the KKT structure ``kkt``: for each start s (every
    ``stride`` steps) the shortest l with kappa(s, l) >= gamma, its weights and kappa; ``passed`` False
    when no l up to the end of the trajectory or ``max_len`` steps passes. One :func:`window_kkt` per
    length over the starts still searching."""
    N, D = kkt.N, kkt.D
    todo = list(range(0, N - min_length(system) + 1, stride))
    out = {s: {"start": s, "length": N - s, "passed": False, "kappa": 1.0, "theta": None} for s in todo}
    length = min_length(system)
    while todo and length <= (max_len or N):
        starts = [s for s in todo if s + length <= N]
        if not starts:
            break
        wk = window_kkt(kkt, starts, length)
        R = recovery_matrix(wk)
        C = wk.constraint_matrix()
        A, b = np.delete(R, norm_index, axis=1), -value * R[:, norm_index]  # = constant_system's A, b
        rows = wk.Nm * D
        done = []
        for w, s in enumerate(starts):
            sl = slice(w * rows, (w + 1) * rows)
            Cw = C[sl][:, np.any(C[sl] != 0, axis=0)]
            kappa, _ = rank_index(R[sl], Cw)
            out[s]["kappa"], out[s]["length"] = kappa, length
            if kappa >= gamma:
                bounded = np.r_[np.full(A.shape[1], bool(nonneg)), np.ones(Cw.shape[1], bool)]
                sol, _ = bounded_lstsq(np.hstack([A[sl], Cw]), b[sl], bounded)
                out[s].update(passed=True, theta=np.insert(sol[: A.shape[1]], norm_index, value))
                done.append(s)
        todo = [s for s in todo if s not in done and s + length < N]
        length += 1
    return [out[s] for s in sorted(out)]


def detect_phases(windows: list[dict], tol: float) -> list[dict]:
    """Group consecutive passed windows into phases (module doc): a window joins the current phase while
    |theta_w - mean| <= tol |mean|; single-window phases are dropped unless only one phase exists.
    Returns [{"first": start step, "last_end": end step of its last window, "theta": mean}, ...]."""
    phases: list[dict] = []
    for w in (w for w in windows if w["passed"]):
        th = np.asarray(w["theta"], float)
        cur = phases[-1] if phases else None
        if cur is not None and np.linalg.norm(th - cur["theta"]) <= tol * np.linalg.norm(cur["theta"]):
            cur["count"] += 1
            cur["theta"] = cur["theta"] + (th - cur["theta"]) / cur["count"]
            cur["last_end"] = w["start"] + w["length"]
        else:
            phases.append({"first": w["start"], "last_end": w["start"] + w["length"], "theta": th, "count": 1})
    kept = [p for p in phases if p["count"] > 1]
    return kept or phases[:1]


def phase_bounds(phases: list[dict], N: int) -> list[int]:
    """Step boundaries [0, b_1, ..., N] of the phases: halfway between the end of the last window of one
    phase and the start of the first window of the next, each phase at least one step long."""
    bounds = [0]
    for prev, nxt in zip(phases[:-1], phases[1:]):
        b = int(round((prev["last_end"] + nxt["first"]) / 2))
        bounds.append(min(max(b, bounds[-1] + 1), N - 1))
    bounds.append(N)
    return bounds


class RecoveryMatrix(Method):
    """Jin et al.'s recovery matrix with its rank test; multiphase weights by minimal windows."""

    name = "recovery-matrix"
    label, color, marker = "recovery matrix", "tab:brown", "P"
    parameters = {
        "gamma": Param(
            10.0, "float", low=1.0, low_open=True, unit="1", doc="rank-index threshold: sigma_{q-1}/sigma_q >= gamma"
        ),
        "stride": Param(1, "int", low=1, high=10_000, unit="steps", doc="steps between window starts"),
        "max_window": Param(
            20, "int", low=1, high=10_000, unit="steps", doc="longest window tried from one start before it is declined"
        ),
        "phase_tol": Param(
            None,
            "float",
            low=0,
            optional=True,
            unit="1",
            doc="relative weight change that starts a new phase (null: chosen on validation from phase_tol_grid)",
        ),
        "phase_tol_grid": Param(
            [0.02, 0.05, 0.1, 0.2, 1e9], "float_list", low=0, unit="1", doc="candidates of phase_tol"
        ),
        "multiphase": Param(True, "bool", doc="detect phases (false: one recovery matrix over all steps)"),
        "nonneg": Param(True, "bool", doc="keep every weight >= 0 (the convexity the forward problem needs)"),
    }
    extension = "piecewise constant per phase; the first/last phase's weights are held before/after the training span"

    def _selects(self) -> bool:
        p = self.params
        return bool(p["multiphase"]) and p["phase_tol"] is None and len(p["phase_tol_grid"]) > 1

    def skip(self, problem):
        try:
            step_times(problem.train)
        except ValueError as exc:
            return True, str(exc)
        kappa, rank = rank_index(recovery_matrix(problem.kkt), problem.kkt.constraint_matrix())
        q = problem.system.q
        if rank < q - 1:
            return True, (
                f"too little data: the recovery matrix of {problem.train.D} demos x {problem.train.N} steps has "
                f"rank {rank} < q-1 = {q - 1}, so the weights are not determined"
            )
        if self._selects() and problem.val is None:
            return True, "selecting phase_tol needs validation demonstrations (or set phase_tol)"
        return False, ""

    def fit(self, problem) -> RecoveryMatrix:
        skip, reason = self.skip(problem)
        if skip:
            raise ValueError(f"method {self.name!r}: {reason}")
        p, sys, train = self.params, problem.system, problem.train
        j0, v, nonneg = problem.norm_index, problem.normalization.value, bool(p["nonneg"])
        t_steps = step_times(train)
        N = train.N
        kappa_all, rank_all = rank_index(recovery_matrix(problem.kkt), problem.kkt.constraint_matrix())
        windows = []
        if p["multiphase"]:
            windows = grow_windows(
                sys, problem.kkt, j0, v, nonneg, float(p["gamma"]), int(p["stride"]), int(p["max_window"])
            )
        tols = [p["phase_tol"]] if p["phase_tol"] is not None else list(p["phase_tol_grid"])
        if not p["multiphase"] or not any(w["passed"] for w in windows):
            tols = [None]
        cache: dict = {}
        best, table = None, []
        for tol in tols:
            bounds = [0, N] if tol is None else phase_bounds(detect_phases(windows, float(tol)), N)
            key = tuple(bounds)
            if key not in cache:
                thetas = phase_weights(problem.kkt, bounds, j0, v, nonneg)
                cand = {"bounds": bounds, "theta": np.array(thetas), "t_bounds": self._t_bounds(t_steps, bounds)}
                e = problem.validation_error(self._theta_fn(cand)) if self._selects() else float("nan")
                cache[key] = (cand, e)
            cand, e = cache[key]
            table.append({"phase_tol": tol, "n_phases": len(bounds) - 1, "val_error": None if np.isnan(e) else e})
            if best is None or e < best[1]:
                best = (cand, e, tol)
        cand, e, tol = best
        self.phase_bounds_ = np.asarray(cand["bounds"], int)
        self.phase_t_ = np.asarray(cand["t_bounds"], float)
        self.phase_theta_ = cand["theta"]
        self.phase_tol_ = tol
        self.selection_ = table
        passed = [w for w in windows if w["passed"]]
        self.rank_test_ = {
            "kappa": float(min(kappa_all, 1e300)),
            "rank": rank_all,
            "required_rank": sys.q - 1,
            "gamma": float(p["gamma"]),
            "passed": bool(rank_all >= sys.q - 1),
            "constant_weights_fit": bool(kappa_all >= p["gamma"]),
            "windows": len(windows),
            "windows_passed": len(passed),
            "min_window_steps": int(min((w["length"] for w in passed), default=N)),
            "max_window_steps": int(max((w["length"] for w in passed), default=N)),
        }
        self.diagnostics_ = dict(
            iterations=len(windows),
            n_phases=int(self.phase_theta_.shape[0]),
            phase_tol=tol,
            val_error=None if np.isnan(e) else float(e),
            rank=rank_all,
            rank_index=self.rank_test_["kappa"],
            rank_test_passed=self.rank_test_["passed"],
            windows_passed=len(passed),
            windows_declined=len(windows) - len(passed),
        )
        return self

    @staticmethod
    def _t_bounds(t_steps, bounds) -> list[float]:
        """Times [s] of the inner phase boundaries (the first step of each later phase)."""
        return [float(t_steps[b]) for b in bounds[1:-1]]

    @staticmethod
    def _phase_index(t_bounds, t) -> np.ndarray:
        return np.searchsorted(np.asarray(t_bounds, float), t, side="right")

    def _theta_fn(self, cand: dict):
        return lambda t: cand["theta"][self._phase_index(cand["t_bounds"], np.asarray(t, float).reshape(-1))]

    def theta(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        return self.phase_theta_[self._phase_index(self.phase_t_, t)].copy()

    @classmethod
    def selection(cls, model: dict) -> dict | None:
        grid = [r["phase_tol"] for r in model.get("selection") or []]
        return {"param": "phase_tol", "value": model["phase_tol"], "grid": grid} if len(grid) > 1 else None

    @classmethod
    def linear_basis(cls, model: dict, t, q: int, norm_index: int, value: float, weight_names):
        """The model at the training instants t (D, N): one constant weight vector per phase (names
        ``weight@pK``); for :mod:`iocbench.core.identifiability`."""
        t = np.asarray(t, dtype=float)
        idx = cls._phase_index(model["phase_t"], t)
        P = len(model["phase_theta"])
        free = [j for j in range(q) if j != norm_index]
        basis = np.zeros((*t.shape, q, P * len(free)))
        for k in range(P):
            d, i = np.nonzero(idx == k)
            for c, j in enumerate(free):
                basis[d, i, j, k * len(free) + c] = 1.0
        offset = np.zeros((*t.shape, q))
        offset[..., norm_index] = value
        return basis, offset, [f"{weight_names[j]}@p{k}" for k in range(P) for j in free]

    @classmethod
    def quantities(cls, model: dict) -> dict:
        return {"n_phases": len(model["phase_theta"]), "rank_test": model["rank_test"]}

    def get_state(self) -> dict:
        return {
            "phase_bounds": self.phase_bounds_.tolist(),
            "phase_t": self.phase_t_.tolist(),
            "phase_theta": self.phase_theta_.tolist(),
            "phase_tol": self.phase_tol_,
            "selection": self.selection_,
            "rank_test": self.rank_test_,
        }

    def set_state(self, state: dict) -> None:
        self.phase_bounds_ = np.asarray(state["phase_bounds"], int)
        self.phase_t_ = np.asarray(state["phase_t"], float)
        self.phase_theta_ = np.asarray(state["phase_theta"], float)
        self.phase_tol_ = state.get("phase_tol")
        self.selection_ = list(state.get("selection", []))
        self.rank_test_ = dict(state.get("rank_test", {}))
