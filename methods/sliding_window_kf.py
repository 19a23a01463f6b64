"""Sliding-window Kalman filter IOC (paper section "The Intuition of Using a Sliding-window Approach").

Each demonstration is cut into windows of M steps (parameter ``window``; starts every ``stride``
steps, plus one last window ending at step N if the starts do not reach it; ``stride = 1`` slides
step by step, ``stride = None`` means stride = M, disjoint blocks; the default ``"select"`` picks the
overlap o from ``overlap_grid`` on the validation demos, stride = max(1, round(M (1 - o))): o = 1
slides by one step, o = 0.5 shares half a window, o = 0 gives disjoint blocks, the paper's windows;
strides that give the same windows are fitted once).
By Bellman's principle every window is a shortest-path problem with its own endpoints, so the KKT
structure of all windowed sub-demonstrations is built at once, from the local derivatives at the
training points evaluated once per fit and sliced per window (every candidate's windows share those
points: the numbers of ``build_kkt`` on the cut sub-demonstrations). With the weights
held constant inside window w, the projected residual (terminal multiplier nu eliminated, the paper's
time-dependent Lagrangian) is linear, r = H_w theta_f - y_w, theta_f the q-1 free weights (the
normalised one is fixed and moved to y_w). The multipliers of constraints active in the window are
eliminated by projecting onto the orthogonal complement of their Jacobians (their sign is not used).
Each window's rows, stacked over the demonstrations sharing its step indices, are scaled to unit
mean squared column norm and compressed by a QR factorisation to a (q-1)-dim measurement.

A Kalman filter tracks theta_f across windows with the random walk
    theta_{w+1} = theta_w + e_w,  e_w ~ N(0, q_process I)   [weight^2 per window]
    z_w = H_w theta_w + v_w,      v_w ~ N(0, r_meas I)      [relative to the scaled residual]
from the prior N(v 1, p0 I) (v the normalisation value); ``smoother`` applies the RTS smoother
(default True: a choice the paper leaves open; the estimate is offline, every window is known, and
the smoothed random walk tracks a slowly varying weight without the filter's lag; ``None`` selects
filter or smoother on the validation demos), ``nonneg`` clips the estimate at 0. The estimate is
piecewise constant per window. A window of the whole horizon N is one constant weight vector, spIOC's
model: the grid contains it, so on a slowly varying weight the selection can fall back to it.
The filters of every process noise (and the smoother on the same filtered pass) run together in
stacked numpy products (:mod:`iocbench.core.kalman`); filterpy 2.x's KalmanFilter, the reference
implementation, gives the same estimates (``SlidingWindowKF._filter``; the tests compare the two).
The windows of every stride of one length are measured once, from the union of their starts (each
window's measurement depends on its own rows only). Without active constraints a window's projected
rows are those of each demo's whole-horizon gradient at the window's inputs (Bellman's principle:
:meth:`SlidingWindowKF._window_rows`), equal to the cut windows' own to rounding; with active
constraints they are computed on the cut windows (a window whose rows the constraints explain
entirely is left with rounding noise, scaled up, which must not change with the arithmetic).

Selection (like TTD-IOC's beta line search): ``window = None`` selects M from ``window_grid``,
``stride = "select"`` the overlap from ``overlap_grid``, ``q_process = None`` the process noise from
``q_grid`` (and ``smoother = None`` filter or smoother), every combination fitted on the training
demos and scored by the validation error (paper eq. (9)) on ``problem.val``; the smallest wins (ties:
the first in grid order). ``selection_`` records every combination's validation error, or, for a
combination that cannot win, a lower bound of it (``val_error`` None, ``val_error_bound``): the
demos' forward solves of a candidate stop once their partial sum exceeds D times the best error found
(:func:`iocbench.core.selection.select_by_validation`; the candidates one after the other, the
longest windows first, each candidate's demos in decreasing order of the best candidate's errors), so
the choice and the estimate are those of the exhaustive evaluation. The default
grids (70 candidates: 4 windows x 3 overlaps, the whole-horizon window once, x 7 process noises)
reach from the shortest informative window (M m > n) to N and from no process noise (constant
weights across windows) over ten decades, two apart, up to 1e6, where the windows are independent
(the validation error no longer changes from 1e4 on in a probe on sys2; with 100 as the largest
value the choice sat there in 11-14 % of some studies' cells, with 1e4 in 17 %),
so that the choice is rarely at an edge (the
report counts how often it is); a finer grid costs one validation error (forward solves of every
validation demo) per candidate.

Extension: theta(t) holds the estimate of the window whose centre time is nearest to t (inside the
training span this is the window containing t; outside it, the first or last window).
"""

from __future__ import annotations

import weakref

import numpy as np
from filterpy.kalman import KalmanFilter

from iocbench.core.data import Demonstrations, step_times
from iocbench.core.kalman import random_walk_filter, random_walk_smoother
from iocbench.core.kkt import kkt_from_local, local_arrays
from iocbench.core.limits import MAX_WINDOW
from iocbench.core.selection import demo_error as _demo_error
from iocbench.core.selection import select_by_validation
from iocbench.core.windows import window_selection, window_starts
from iocbench.method import Method
from iocbench.params import Param

_LOCAL_CACHE: dict = {}  # SlidingWindowKF._window_kkt: the local derivatives of the last training set


def cut_windows(demos, starts, window: int) -> Demonstrations:
    """Stack the windowed sub-demonstrations, window-major: index w * D + d; N = window."""
    sl = [(d, s) for s in starts for d in range(demos.D)]
    x = np.stack([demos.x[d, s : s + window + 1] for d, s in sl])
    u = np.stack([demos.u[d, s : s + window] for d, s in sl])
    t = np.stack([demos.t[d, s : s + window + 1] for d, s in sl])
    return Demonstrations(
        x,
        u,
        t,
        demos.state_names,
        demos.input_names,
        demos.Ts,
        meta={"windows_of": demos.meta.get("system"), "window": window},
    )


def _range_basis(V: np.ndarray) -> np.ndarray | None:
    """Orthonormal basis (rows, k) of range(V), or None when V has no columns or rank 0."""
    if V.shape[1] == 0:
        return None
    U, s, _ = np.linalg.svd(V, full_matrices=False)
    keep = s > s.max() * max(V.shape) * np.finfo(float).eps
    return U[:, keep] if keep.any() else None


def _window_index(centers: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Index of the window whose centre time is nearest to each t."""
    c = np.asarray(centers, dtype=float)
    return np.searchsorted((c[1:] + c[:-1]) / 2, t, side="left") if c.size > 1 else np.zeros(t.size, int)


def _nearest_window(centers, theta_windows, t) -> np.ndarray:
    t = np.asarray(t, dtype=float).reshape(-1)
    return np.asarray(theta_windows)[_window_index(centers, t)].copy()


def _local_cache(problem) -> dict:
    """_LOCAL_CACHE for ``problem``'s training set: its local derivatives (``"arrays"``, evaluated once
    per training set), refreshed when the training set or the system changes."""
    train, cache = problem.train, _LOCAL_CACHE  # the last training set only (not on the estimator)
    ref = cache.get("train")
    if ref is None or ref() is not train or cache.get("system") is not problem.system:
        cache.clear()
        cache.update(train=weakref.ref(train), system=problem.system, arrays=local_arrays(problem.system, train))
    return cache


def _demo_gradients(problem) -> tuple[np.ndarray, np.ndarray]:
    """Each training demo's unprojected constant-weight gradients over its whole horizon: sum_i J_i^T
    of the q-1 free weights, (D, N m, q-1), and of the normalised weight at its value, (D, N m)
    (:meth:`iocbench.core.kkt.KKTStructure.gradients`; cached with the local derivatives)."""
    cache = _local_cache(problem)
    key = ("gradients", problem.norm_index, float(problem.normalization.value))
    if key not in cache:
        train, q, j0 = problem.train, problem.system.q, problem.norm_index
        full = kkt_from_local(train.t[:, : train.N], *cache["arrays"])
        free = [j for j in range(q) if j != j0]
        basis = np.zeros((train.D, train.N, q, q - 1))
        basis[:, :, free, np.arange(q - 1)] = 1.0
        offset = np.zeros((train.D, train.N, q))
        offset[:, :, j0] = float(problem.normalization.value)
        cache[key] = full.gradients(basis), full.gradients(offset[..., None])[..., 0]
    return cache[key]


def _window_constraints(Gp: list[np.ndarray], Mm: int) -> np.ndarray:
    """One window's projected active-constraint columns over its D demos' rows (D*Mm, a), the blocks
    Gp[d] (Mm, a_d) on the diagonal, the columns that are zero in every row dropped."""
    a = sum(G.shape[1] for G in Gp)
    C, col = np.zeros((len(Gp) * Mm, a)), 0
    for d, G in enumerate(Gp):
        C[d * Mm : (d + 1) * Mm, col : col + G.shape[1]] = G
        col += G.shape[1]
    return C[:, np.any(C != 0, axis=0)]


def _take_windows(every: dict, starts: np.ndarray, stride: int) -> dict:
    """The measurements of the windows starting at ``starts`` (a subset of ``every["starts"]``) from
    :meth:`SlidingWindowKF._window_measurements`, as one candidate's ``prep`` (n_active: their total)."""
    idx = np.searchsorted(every["starts"], starts)
    if idx.size and (idx.max() >= every["starts"].size or np.any(every["starts"][idx] != starts)):
        raise ValueError(f"window starts {starts.tolist()} are not all among {every['starts'].tolist()}")
    return {
        "starts": np.asarray(starts, dtype=int),
        "centers": every["centers"][idx],
        "zs": every["zs"][idx],
        "Hs": every["Hs"][idx],
        "window": every["window"],
        "stride": stride,
        "n_active": int(every["n_active"][idx].sum()),
    }


class SlidingWindowKF(Method):
    """Kalman-filtered constant-per-window weights (the paper's sliding-window baseline)."""

    name = "sliding-window-kf"
    label, color, marker = "sliding-window KF", "tab:red", "D"
    parameters = {
        "window": Param(
            None,
            "int",
            low=1,
            high=MAX_WINDOW,
            optional=True,
            unit="steps",
            doc="fixed window length (null: chosen from window_grid on the validation demos)",
        ),
        "window_grid": Param(
            [3, 10, 30, 60],
            "int_list",
            low=1,
            high=MAX_WINDOW,
            unit="steps",
            doc="window lengths tried (those a problem cannot use are dropped)",
        ),
        "stride": Param(
            "select",
            choices=("select", None),
            other=int,
            unit="steps",
            doc="step between window starts: an integer >= 1, null (= the window: disjoint blocks) or 'select' "
            "(from overlap_grid on the validation demos)",
        ),
        "overlap_grid": Param(
            [1.0, 0.5, 0.0],
            "float_list",
            low=0,
            high=1,
            unit="1",
            doc="overlaps tried with stride='select': 1 a start at every step, 0.5 half a window, 0 disjoint blocks",
        ),
        "q_process": Param(
            None,
            "float",
            low=0,
            optional=True,
            unit="weight^2 per window",
            doc="process noise of the weight random walk (null: chosen from q_grid on the validation demos)",
        ),
        "q_grid": Param(
            [0.0, 1e-4, 1e-2, 1.0, 100.0, 1e4, 1e6],
            "float_list",
            low=0,
            unit="weight^2 per window",
            doc="process noises tried",
        ),
        "r_meas": Param(
            1e-2, "float", low=0, low_open=True, unit="weight^2", doc="variance of one window's weight measurement"
        ),
        "p0": Param(
            100.0, "float", low=0, low_open=True, unit="weight^2", doc="variance of the filter's initial state"
        ),
        "smoother": Param(
            True,
            "bool",
            optional=True,
            doc="RTS smoother (offline estimate) or the causal filter; null: chosen on the validation demos",
        ),
        "nonneg": Param(True, "bool", doc="keep every weight >= 0"),
    }
    extension = (
        "piecewise constant per window: theta(t) holds the estimate of the window whose "
        "centre is nearest to t (the first/last window before/after the training span)"
    )
    invalid_parameters = [{"stride": 0}, {"stride": True}, {"stride": 10**12}]

    def _validate(self, p: dict) -> None:
        """An integer stride (each spec checks its own parameter)."""
        st = p["stride"]
        if isinstance(st, int) and (isinstance(st, bool) or not 1 <= st <= MAX_WINDOW):
            raise ValueError(f"method {self.name!r}: parameter stride={st!r} must be an integer in [1, {MAX_WINDOW}]")

    def _window_problem(self, M: int, problem) -> str:
        """Why a window of M steps cannot be fitted on ``problem`` ("" if it can)."""
        N, sys = problem.train.N, problem.system
        if M > N:
            return f"window={M} is longer than the demonstrations (N={N})"
        if M * sys.m <= sys.n:
            return (
                f"window={M} is too short: {M} steps x {sys.m} inputs do not exceed the "
                f"{sys.n} terminal-constraint directions, so a window carries no information"
            )
        return ""

    def windows(self, problem) -> list[int]:
        """The window lengths to fit: the fixed ``window``, or the usable values of ``window_grid``."""
        if self.params["window"] is not None:
            return [int(self.params["window"])]
        return [int(M) for M in self.params["window_grid"] if not self._window_problem(int(M), problem)]

    def strides(self, M: int) -> list[int]:
        """The strides to fit for a window of M steps (``stride``, or one per value of ``overlap_grid``)."""
        st = self.params["stride"]
        if st is None:
            return [M]
        if st != "select":
            return [int(st)]
        out = []
        for o in self.params["overlap_grid"]:
            k = max(1, int(round(M * (1 - float(o)))))
            out += [k] if k not in out else []
        return out

    def _needs_selection(self) -> bool:
        p = self.params
        return (
            p["window"] is None
            and len(p["window_grid"]) > 1
            or p["q_process"] is None
            and len(p["q_grid"]) > 1
            or p["smoother"] is None
            or p["stride"] == "select"
            and len(p["overlap_grid"]) > 1
        )

    def skip(self, problem):
        if self.params["window"] is not None:
            why = self._window_problem(int(self.params["window"]), problem)
            if why:
                return True, why
        elif not self.windows(problem):
            return True, f"no value of window_grid={self.params['window_grid']} fits N={problem.train.N}"
        if self._needs_selection() and problem.val is None:
            return True, "selecting the window / overlap / process noise / smoother needs validation demonstrations"
        try:
            step_times(problem.train)
        except ValueError as exc:
            return True, str(exc)
        return False, ""

    def fit(self, problem) -> SlidingWindowKF:
        skip, reason = self.skip(problem)
        if skip:
            raise ValueError(f"method {self.name!r}: {reason}")
        p = self.params
        qs = [float(p["q_process"])] if p["q_process"] is not None else [float(q) for q in p["q_grid"]]
        smooth = [bool(p["smoother"])] if p["smoother"] is not None else [False, True]
        select = self._needs_selection()
        fits, table = [], []
        for M in self.windows(problem):
            sets, seen = [], set()
            for stride in self.strides(M):
                starts = tuple(window_starts(problem.train.N, M, stride))
                if starts not in seen:  # the same windows (e.g. one window of the whole horizon) once
                    seen.add(starts)
                    sets.append((stride, np.asarray(starts, dtype=int)))
            every = self._window_measurements(problem, M, np.unique(np.concatenate([s for _, s in sets])))
            for stride, starts in sets:
                prep = _take_windows(every, starts, stride)
                filtered = self._filter_grid(problem, prep, qs, smooth)
                for sm in smooth:
                    for qp in qs:
                        fits.append(filtered[sm, qp])
                        table.append(
                            {"window": M, "stride": stride, "smoother": sm, "q_process": qp, "val_error": None}
                        )
        k, best_e = 0, float("nan")
        if select:
            # longest windows first: the fewest free weights, a good error early that prunes the rest
            order = sorted(range(len(table)), key=lambda c: (-table[c]["window"], c))
            errors = select_by_validation(
                len(fits), problem.val.D, lambda c, d: _demo_error(problem, self._theta_fn(fits[c]), d), order
            )
            for row, (e, bound) in zip(table, errors):
                row["val_error"] = None if e is None or np.isnan(e) else e
                if bound is not None:
                    row["val_error_bound"] = bound
            k = int(np.argmin([np.inf if e is None or not np.isfinite(e) else e for e, _ in errors]))
            best_e = float("nan") if errors[k][0] is None else float(errors[k][0])
        best = fits[k]
        self.window_starts_ = best["starts"]
        self.window_centers_ = best["centers"]
        self.theta_windows_ = best["theta"]
        self.theta_std_ = best["std"]
        self.window_, self.q_process_ = best["window"], best["q_process"]
        self.stride_, self.smoother_ = best["stride"], best["smoother"]
        self.selection_ = table
        self.diagnostics_ = dict(
            iterations=int(self.window_starts_.size),
            n_windows=int(self.window_starts_.size),
            window=self.window_,
            q_process=self.q_process_,
            stride=best["stride"],
            smoother=best["smoother"],
            val_error=None if not select else best_e,
            n_candidates=len(table),
            n_active=best["n_active"],
        )
        return self

    def _measurements(self, problem, M: int, stride: int) -> dict:
        """Per-window compressed measurements (z_w, H_w) of the windows of M steps (module doc)."""
        starts = window_starts(problem.train.N, M, stride)
        return _take_windows(self._window_measurements(problem, M, starts), starts, stride)

    def _window_measurements(self, problem, M: int, starts: np.ndarray) -> dict:
        """The compressed measurements of the windows of M steps starting at ``starts`` (module doc):
        {"starts" (W,), "centers" (W,) [s], "zs" (W, q-1, 1), "Hs" (W, q-1, q-1), "n_active" (W,) the
        active-constraint columns of each window}. Each window's numbers depend on its own rows only,
        so the windows of every stride of one length are computed once, from the union of their starts."""
        train, p = problem.train, problem.system.q - 1
        starts = np.asarray(starts, dtype=int)
        wk = self._window_kkt(problem, starts, M)
        Mm, D, nw = wk.Nm, train.D, starts.size
        if wk.n_active:  # constant_system's own rows, number for number (module doc)
            A, b, _ = wk.constant_system(problem.norm_index, problem.normalization.value)
        else:
            A, b = self._window_rows(problem, wk, starts, M)
        Hw = A.reshape(nw, D * Mm, p)
        yw = b.reshape(nw, D * Mm)
        for w in range(nw):
            Uc = _range_basis(_window_constraints(wk.Gp[w * D : (w + 1) * D], Mm))
            if Uc is not None:  # eliminate the active-constraint multipliers
                Hw[w], yw[w] = Hw[w] - Uc @ (Uc.T @ Hw[w]), yw[w] - Uc @ (Uc.T @ yw[w])
        scale = np.sqrt(np.sum(Hw * Hw, axis=(1, 2)) / p)
        pos = scale > 0
        Hw[pos] /= scale[pos, None, None]
        yw[pos] /= scale[pos, None]
        Qr, R = np.linalg.qr(Hw)  # stacked: the same QR per window
        k = R.shape[1]
        Hs, zs = np.zeros((nw, p, p)), np.zeros((nw, p, 1))
        Hs[:, :k] = R
        for w in range(nw):
            zs[w, :k, 0] = Qr[w].T @ yw[w]
        t_steps = step_times(train)
        centers = np.array([t_steps[s : s + M].mean() for s in starts])
        active = np.array([G.shape[1] for G in wk.Ga], dtype=int).reshape(nw, D).sum(axis=1)
        return {"starts": starts, "centers": centers, "zs": zs, "Hs": Hs, "window": M, "n_active": active}

    def _window_rows(self, problem, wk, starts: np.ndarray, M: int) -> tuple[np.ndarray, np.ndarray]:
        """The windows' projected constant-weight rows, ``wk.constant_system(norm_index, value)``'s A as
        (W*D, M m, q-1) and b as (W*D, M m) (window-major like ``wk``), from each demo's whole-horizon
        gradients (:func:`_demo_gradients`): by Bellman's principle the costs after a window's end e
        reach its inputs only through the adjoint at e, as J_e^T lambda_e (J_e = d x_e / dU_w), which
        is in the range the projection removes, so the projected rows of the window's inputs are the
        window's own. Equal in exact arithmetic; to rounding in floating point (tested against
        ``constant_system``), with one adjoint sweep per demo instead of two per window."""
        GA, Gb = _demo_gradients(problem)
        D, m = problem.train.D, problem.system.m
        dd = np.tile(np.arange(D), starts.size)[:, None]
        rows = np.repeat(starts, D)[:, None] * m + np.arange(M * m)
        return wk.project(GA[dd, rows]), -wk.project(Gb[dd, rows][..., None])[..., 0]

    def _window_kkt(self, problem, starts: np.ndarray, M: int):
        """``build_kkt(system, cut_windows(train, starts, M))`` from the local derivatives at the training
        points, evaluated once per fit (:func:`iocbench.core.kkt.local_arrays`) and sliced per window:
        the windows of every (M, stride) candidate share the same points, so the same numbers."""
        train = problem.train
        cache = _local_cache(problem)
        starts = np.asarray(starts, dtype=int)
        D = train.D
        dd = np.tile(np.arange(D), starts.size)[:, None]  # window-major: row w * D + d, like cut_windows
        steps = np.repeat(starts, D)[:, None] + np.arange(M)

        def cut(a):  # (D, N, ...) -> (W*D, M, ...) in one gather
            return a[dd, steps]

        fx, fu, px, pu, g, gx, gu = (cut(a) for a in cache["arrays"])
        return kkt_from_local(cut(train.t[:, : train.N]), fx, fu, px, pu, g, gx, gu)

    def _filter(self, problem, prep: dict, q_process: float, smoother: bool) -> dict:
        """Kalman filter (and RTS smoother) over the windows' measurements with process noise q_process,
        by filterpy's KalmanFilter: the reference implementation of :meth:`_filter_grid` (the tests
        check that both give the same estimates)."""
        p = problem.system.q - 1
        kf = KalmanFilter(dim_x=p, dim_z=p)
        kf.x = np.full((p, 1), float(problem.normalization.value))
        kf.P = float(self.params["p0"]) * np.eye(p)
        kf.F = np.eye(p)
        kf.Q = float(q_process) * np.eye(p)
        Rs = [float(self.params["r_meas"]) * np.eye(p)] * len(prep["zs"])
        means, covs, _, _ = kf.batch_filter(list(prep["zs"]), Hs=list(prep["Hs"]), Rs=Rs)
        if smoother:
            means, covs, _, _ = kf.rts_smoother(means, covs)
        return self._estimate(problem, prep, means[:, :, 0], covs, q_process, smoother)

    def _filter_grid(self, problem, prep: dict, qs: list[float], smooth: list[bool]) -> dict:
        """:meth:`_filter` for every process noise in ``qs`` and smoother setting in ``smooth`` at once
        (:mod:`iocbench.core.kalman`: the filters advanced together, the smoother run on the same
        filtered pass): {(smoother, q_process): fitted candidate}."""
        p = problem.system.q - 1
        x0 = np.full(p, float(problem.normalization.value))
        fm, fc = random_walk_filter(prep["zs"][:, :, 0], prep["Hs"], x0, self.params["p0"], qs, self.params["r_meas"])
        out = {}
        for sm in smooth:
            means, covs = random_walk_smoother(fm, fc, qs) if sm else (fm, fc)
            for i, qp in enumerate(qs):
                out[sm, qp] = self._estimate(problem, prep, means[i], covs[i], qp, sm)
        return out

    def _estimate(self, problem, prep: dict, est: np.ndarray, covs: np.ndarray, q_process: float, smoother: bool):
        """A fitted candidate from the filtered or smoothed means est (W, q-1) and covariances covs."""
        q, j0, v = problem.system.q, problem.norm_index, problem.normalization.value
        free = [j for j in range(q) if j != j0]
        if self.params["nonneg"]:
            est = np.maximum(est, 0.0)
        theta = np.full((prep["starts"].size, q), float(v))
        theta[:, free] = est
        std = np.sqrt(np.maximum(np.diagonal(covs, axis1=1, axis2=2), 0.0))
        return {**prep, "theta": theta, "std": std, "q_process": float(q_process), "smoother": bool(smoother)}

    @staticmethod
    def _theta_fn(fitted: dict):
        return lambda t: _nearest_window(fitted["centers"], fitted["theta"], t)

    def theta(self, t) -> np.ndarray:
        return _nearest_window(self.window_centers_, self.theta_windows_, t)

    @classmethod
    def linear_basis(cls, model: dict, t, q: int, norm_index: int, value: float, weight_names):
        """The model as a linear basis at the training instants t (D, N): one constant weight vector
        per window that holds at some training instant (names ``weight@wK``); for
        :mod:`iocbench.core.identifiability`."""
        t = np.asarray(t, dtype=float)
        centers = np.asarray(model["window_centers"], dtype=float)
        idx = _window_index(centers, t.ravel()).reshape(t.shape)
        used = np.unique(idx)
        free = [j for j in range(q) if j != norm_index]
        basis = np.zeros((*t.shape, q, used.size * len(free)))
        for c, w in enumerate(used):
            d, k = np.nonzero(idx == w)
            for i, j in enumerate(free):
                basis[d, k, j, c * len(free) + i] = 1.0
        offset = np.zeros((*t.shape, q))
        offset[..., norm_index] = value
        return basis, offset, [f"{weight_names[j]}@w{w}" for w in used for j in free]

    @classmethod
    def selection(cls, model: dict) -> dict | None:
        """The window length chosen on validation data, when more than one was tried."""
        return window_selection(model)

    def get_state(self) -> dict:
        return {
            "window": self.window_,
            "q_process": self.q_process_,
            "stride": self.stride_,
            "smoother": self.smoother_,
            "selection": self.selection_,
            "window_starts": self.window_starts_.tolist(),
            "window_centers": self.window_centers_.tolist(),
            "theta_windows": self.theta_windows_.tolist(),
            "theta_std": self.theta_std_.tolist(),
        }

    def set_state(self, state: dict) -> None:
        self.window_starts_ = np.asarray(state["window_starts"], dtype=int)
        self.window_centers_ = np.asarray(state["window_centers"], dtype=float)
        self.theta_windows_ = np.asarray(state["theta_windows"], dtype=float)
        self.theta_std_ = np.asarray(state["theta_std"], dtype=float)
        self.window_ = state.get("window")
        self.q_process_ = state.get("q_process")
        self.stride_ = state.get("stride")
        self.smoother_ = state.get("smoother")
        self.selection_ = list(state.get("selection", []))
