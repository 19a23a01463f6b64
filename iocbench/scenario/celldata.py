"""One cell's data through the scenario stages (the cell runner's entry point for a scenario).

:func:`draw` returns a :class:`CellData`: for each role (train, val, test) the (true, observed)
demonstrations, the truth error of the test set (paper eq. (9) of the true weights under the
NOMINAL model: with a mismatch, the error the model itself leaves), and the row columns a scenario
changes after the fit (:meth:`CellData.columns`). Generated data: demonstrator on the (mismatched)
plant, then the observation. Recorded data: the file's split; the true set is the observed one.
Seeds are the cell's demonstration seeds of each role; the observation draws from a stream derived
from that seed, independent of the generator's.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from iocbench.core.data import Demonstrations
from iocbench.core.metrics import validation_report, weight_error
from iocbench.scenario import capabilities, demonstrator, mismatch, observation, recorded

ROLES = ("train", "val", "test")
#: spawn key of the observation's stream (the generator uses 0 and 1, the actuation noise 2)
OBSERVATION_STREAM = 7


@dataclass
class CellData:
    pairs: dict[str, tuple[Demonstrations, Demonstrations]]
    truth_error: float
    truth: np.ndarray | None = None  # recorded: the file's true weights of the test demos (D, N, q)
    recorded: bool = False
    #: the observation's own noise stds ((n,), (m,)), None when the generator's noise is the observed one
    noise_std: tuple[np.ndarray, np.ndarray] | None = None

    def columns(self, theta_fn: Callable[[np.ndarray], np.ndarray], error_floor: float) -> dict:
        """Row columns that replace the generated-data ones: for recorded data the weight errors
        against the file's truth (n/a without it), the truth error and the noise floor (unknown); for an
        observation with its own noise the noise floor sqrt(sum of the observed channels' variances),
        averaged over the test samples that have any observed channel."""
        if not self.recorded:
            if self.noise_std is None:
                return {}
            mx, mu = capabilities.masks(self.pairs["test"][1])  # the channels observed at each sample k < N
            var = mx[:, :-1] @ self.noise_std[0] ** 2 + mu @ self.noise_std[1] ** 2  # (D, N)
            seen = mx[:, :-1].any(axis=2) | mu.any(axis=2)
            return {"noise_floor": float(np.sqrt(var[seen].mean())) if seen.any() else math.nan}
        out: dict[str, Any] = {"test_error_truth": math.nan, "noise_floor": math.nan, "error_floor": error_floor}
        nan = dict.fromkeys(("weight_error_max", "weight_error_rms", "weight_error_varying", "weight_error_const"))
        if self.truth is None:
            out.update({k: math.nan for k in nan})
            out["score_reason"] = "weight metrics n/a: the data file has no true weights"
            return out
        test = self.pairs["test"][1]
        t = test.t[:, :-1].reshape(-1)
        true = self.truth.reshape(-1, self.truth.shape[2])
        w = weight_error(theta_fn(t), true)
        out.update(weight_error_max=w["max"], weight_error_rms=w["rms"], weight_error_varying=math.nan)
        out["weight_error_const"] = math.nan
        return out


def scenario_column(scenario: dict) -> str:
    """The ``scenario`` row column: the cell's scenario as sorted JSON ("" without one)."""
    shown = {k: v for k, v in scenario.items() if k not in ("data_path", "data_sha256")}
    return json.dumps(shown, sort_keys=True) if shown else ""


def draw(cell: Any, system: Any, profile: Any, seeds: dict[str, int], demo_pair: Callable) -> CellData:
    """The cell's data (module docstring). ``demo_pair(Ts, N, count, seed, noise)``: the cell's cached
    generator of the nominal optimal demonstrations (used when nothing but the observation changes)."""
    sc = cell.scenario
    sizes = {role: int(getattr(cell, f"D_{role}")) for role in ROLES}
    if "data" in sc:
        demos = recorded.check(sc["data_path"], system, "data", cell.Ts, cell.N, sum(sizes.values()))
        parts = recorded.split(demos, sizes, seeds["train"])
        truth = parts["test"].theta
        return CellData({r: (d, d) for r, d in parts.items()}, math.nan, truth, recorded=True)
    spec = demonstrator.check(sc.get("demonstrator", {}), system, "demonstrator")
    plant = mismatch.plant(system, sc.get("mismatch", {}))
    obs = observation.check(sc["observation"], system, "observation", cell.N) if "observation" in sc else None
    pairs = {}
    for role in ROLES:
        if spec["kind"] == "optimal" and plant is system:
            pair = demo_pair(cell.Ts, cell.N, sizes[role], seeds[role], cell.noise)
        else:
            pair = demonstrator.generate(plant, profile, cell.Ts, cell.N, sizes[role], seeds[role], cell.noise, spec)
        if obs is not None:
            rng = np.random.default_rng(np.random.SeedSequence(seeds[role], spawn_key=(OBSERVATION_STREAM,)))
            pair = (pair[0], observation.observe(pair[0], pair[1], obs, system, rng))
        pairs[role] = pair
    truth = validation_report(system, pairs["test"][0], lambda t: system.true_theta(profile, t))["error"]
    std = observation.channel_std(obs, system.state_names, system.input_names) if obs and "noise" in obs else None
    return CellData(pairs, truth, noise_std=std)
