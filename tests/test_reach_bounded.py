"""The reachable end directions (iocbench.core.reach) and the wall-clock bound on a C call
(iocbench.core.bounded_call)."""

import threading
import time

import numpy as np
import pytest

from iocbench.core import bounded_call
from iocbench.core.reach import reachability_matrix, reachable_directions, unreachable_coordinates


def _uncontrollable(N=20):
    """x = (a, b, c): a, b a double integrator driven by u, c decays on its own (no input reaches it)."""
    A = np.array([[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.9]])
    B = np.array([[0.005], [0.1], [0.0]])
    return np.repeat(A[None], N, 0), np.repeat(B[None], N, 0)


def test_reachability_matrix_is_the_end_sensitivity_to_the_inputs():
    A, B = _uncontrollable(5)
    R = reachability_matrix(A, B)
    x = np.zeros(3)
    u = np.arange(5.0)
    for k in range(5):
        x = A[k] @ x + B[k] @ u[k : k + 1]
    np.testing.assert_allclose(R @ u, x, atol=1e-12)


def test_reachable_directions_find_the_known_unreachable_one():
    V, s = reachable_directions(*_uncontrollable())
    assert V.shape == (3, 2)  # rank 2: the third state is out of reach
    assert np.abs(V[2]).max() < 1e-12 and s[2] < 1e-12 < s[1]
    A, B = _uncontrollable()
    B[:, 2, 0] = 0.05  # now an input drives it
    assert reachable_directions(A, B)[0].shape == (3, 3)
    B[:, 2, 0] = 1e-9  # weakly: below the stated tolerance relative to max ||B_k||
    assert reachable_directions(A, B, rtol=1e-3)[0].shape == (3, 2)
    assert reachable_directions(A, B, rtol=1e-12)[0].shape == (3, 3)
    B[0, 0, 0] = np.nan
    assert reachable_directions(A, B)[0].shape == (3, 0)  # non-finite Jacobians reach nothing
    assert unreachable_coordinates(A, B) == (0, 1, 2)


def test_unreachable_coordinates_pick_the_coordinate_along_the_unreachable_direction():
    A, B = _uncontrollable()
    assert unreachable_coordinates(A, B) == (2,)
    B[:, 2, 0] = 0.05
    assert unreachable_coordinates(A, B) == ()
    # the unreachable state mixed into the others by a rotation: still the coordinate it lies along most
    c, s = np.cos(0.3), np.sin(0.3)
    T = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    A, B = _uncontrollable()
    At, Bt = T @ A @ T.T, T @ B  # x' = T x: the unreachable direction is T e_2 = (0, -s, c)
    assert unreachable_coordinates(At, Bt) == (2,)
    assert reachable_directions(At, Bt)[0].shape == (3, 2)


def test_call_bounded_returns_raises_and_abandons_a_call_that_does_not_return():
    assert bounded_call.call_bounded(lambda: 42, 5.0) == (True, 42)
    with pytest.raises(ZeroDivisionError):
        bounded_call.call_bounded(lambda: 1 / 0, 5.0)
    release = threading.Event()
    kept = object()
    start = time.monotonic()
    done, value = bounded_call.call_bounded(lambda: release.wait(60), 0.2, keep=kept)
    assert (done, value) == (False, None) and time.monotonic() - start < 5
    assert bounded_call.ABANDONED[-1].keep is kept
    assert bounded_call.call_bounded(lambda: "next", 5.0) == (True, "next")  # a new worker
    release.set()
    with pytest.raises(ValueError, match="wall_time=0 must be > 0 seconds"):
        bounded_call.call_bounded(lambda: 1, 0)


def test_callers_on_two_threads_do_not_queue_behind_each_other():
    """Each caller thread has its own worker: two calls that each wait for the other both finish (on
    one shared worker the first would wait for the second, queued behind it, until its bound)."""
    both = threading.Barrier(2)
    results = []

    def caller():
        results.append(bounded_call.call_bounded(lambda: both.wait(10) >= 0, 20.0))

    threads = [threading.Thread(target=caller) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert results == [(True, True), (True, True)]
