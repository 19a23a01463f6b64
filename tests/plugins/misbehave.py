"""Misbehaving test methods: one raises, one hangs, one kills its own process (SIGKILL), one skips."""

import os
import signal
import time

import numpy as np

from iocbench.method import Method


class _Base(Method):
    parameters = {}

    def theta(self, t):
        return np.ones((np.asarray(t).size, 3))


class Raises(_Base):
    name = "test_raises"

    def fit(self, problem):
        raise RuntimeError("this method always raises")


class Hangs(_Base):
    name = "test_hangs"

    def fit(self, problem):
        time.sleep(10_000)


class SelfKill(_Base):
    name = "test_selfkill"

    def fit(self, problem):
        os.kill(os.getpid(), signal.SIGKILL)


class Skips(_Base):
    name = "test_skips"

    def skip(self, problem):
        return True, f"not for N={problem.train.N}"


class AbandonsACall(_Base):
    """Leaves a bounded call running (as a fatrop call past its wall time): the cell is ok, and its
    worker process ends after it."""

    name = "test_abandons_a_call"

    def fit(self, problem):
        import threading

        from iocbench.core.bounded_call import call_bounded

        ok, _ = call_bounded(threading.Event().wait, 0.05)
        assert not ok
        return self
