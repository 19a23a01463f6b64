"""Demonstrations and their truth error, generated once per cell process.

The methods of a study share their data: every cell with the same (system, profile, Ts, N, count, seed,
noise) gets the same demonstrations (the seeds derive from the data parameters, not the method), and a
cell process runs many cells. Generation is deterministic, so reusing a set gives the rows a fresh one
would. Callers get a copy: a method may modify the arrays it is given.
"""

from __future__ import annotations

import copy
from functools import lru_cache

from iocbench import plugins
from iocbench.core.generate import generate_demo_pair
from iocbench.core.metrics import validation_report

#: demonstration sets kept per process (a quick study needs ~20, each a few hundred kB at most)
CACHE_SIZE = 64


@lru_cache(maxsize=CACHE_SIZE)
def _pair(system_ref: str, profile_ref: str, Ts: float, N: int, count: int, seed: int, noise: float):
    system, profile = plugins.get_system(system_ref), plugins.get_profile(profile_ref)
    return generate_demo_pair(system, profile, Ts, N, count, seed, noise)


def demo_pair(system_ref: str, profile_ref: str, Ts: float, N: int, count: int, seed: int, noise: float):
    """(noise-free, observed) demonstrations (:func:`iocbench.core.generate.generate_demo_pair` of the
    registered or path system and profile), a copy of this process's set."""
    return copy.deepcopy(_pair(system_ref, profile_ref, float(Ts), int(N), int(count), int(seed), float(noise)))


@lru_cache(maxsize=CACHE_SIZE)
def truth_error(system_ref: str, profile_ref: str, Ts: float, N: int, count: int, seed: int) -> float:
    """Paper eq. (9) of the TRUE weights on the noise-free demonstrations of that set (the precision of
    the error itself)."""
    system, profile = plugins.get_system(system_ref), plugins.get_profile(profile_ref)
    clean = _pair(system_ref, profile_ref, float(Ts), int(N), int(count), int(seed), 0.0)[0]
    return validation_report(system, clean, lambda t: system.true_theta(profile, t))["error"]
