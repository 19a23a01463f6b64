"""The part of the end state x_N that the inputs reach, from the linearisation along a trajectory.

Along X (N+1, n), U (N, m) with stage Jacobians A_k = df/dx, B_k = df/du at (x_k, u_k), a change of
the inputs moves the end by

    d x_N = R d U,   R = [Phi_{N,1} B_0, Phi_{N,2} B_1, ..., B_{N-1}]  (n, N m),
    Phi_{N,k} = A_{N-1} ... A_k

(the reachability matrix of the linearised system). With R = V S W^T (SVD, singular values s_1 >= ...
>= s_n), the end directions the inputs reach are the left singular vectors V_i with
s_i > ``rtol`` * b, b = max_k ||B_k||_2 (what one step of the inputs moves the state; R's largest
singular value would grow with unstable modes). The others, e.g. the norm of a quaternion that the
dynamics keep or change only at second order, are out of reach: a terminal constraint along them
makes the constraint Jacobian (nearly) rank-deficient, which an interior-point method with a Riccati
recursion cannot regularise (iocbench.core.bounded_call). Pure functions.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

#: default relative singular-value threshold of :func:`reachable_directions`
REACH_RTOL = 1e-3


def reachability_matrix(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """R (n, N m) of the module docstring from A (N, n, n) and B (N, n, m); column block k is Phi_{N,k+1} B_k."""
    N, n, m = B.shape
    R = np.empty((n, N * m))
    Phi = np.eye(n)
    for k in range(N - 1, -1, -1):
        R[:, k * m : (k + 1) * m] = Phi @ B[k]
        Phi = Phi @ A[k]
    return R


def reachable_directions(A: np.ndarray, B: np.ndarray, rtol: float = REACH_RTOL) -> tuple[np.ndarray, np.ndarray]:
    """(V_r (n, r) orthonormal reachable end directions, s (n,) singular values of R / max_k ||B_k||).

    A (N, n, n), B (N, n, m) the stage Jacobians; r = #{s_i > rtol}. Non-finite Jacobians reach
    nothing: (n, 0) and s = 0.
    """
    N, n, m = B.shape
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        return np.zeros((n, 0)), np.zeros(n)
    scale = float(np.linalg.norm(B, ord=2, axis=(1, 2)).max(initial=0.0))
    R = reachability_matrix(A, B)
    if not (scale > 0 and np.all(np.isfinite(R))):
        return np.zeros((n, 0)), np.zeros(n)
    V, s, _ = np.linalg.svd(R, full_matrices=R.shape[1] < n)  # V (n, n) either way
    rel = np.zeros(n)
    rel[: s.size] = s / scale
    return V[:, rel > rtol], rel


def unreachable_coordinates(A: np.ndarray, B: np.ndarray, rtol: float = REACH_RTOL) -> tuple[int, ...]:
    """The n - r coordinates of x_N that carry the unreachable end directions most (QR with column
    pivoting of their basis), sorted; () when every direction is reached. Holding the other r
    coordinates is a well-conditioned end constraint when each unreachable direction lies mostly
    along its coordinate (a quaternion norm: along the largest component), even where the direction
    found along a start is a little off the one at the solution (a constraint along a rotated basis
    V_r^T would keep that small component and stay nearly dependent). A (N, n, n), B (N, n, m);
    non-finite Jacobians: every coordinate."""
    n = B.shape[1]
    V, rel = reachable_directions(A, B, rtol)
    if V.shape[1] == n:
        return ()
    if V.shape[1] == 0:
        return tuple(range(n))
    Q = np.linalg.svd(V, full_matrices=True)[0][:, V.shape[1] :]  # (n, n - r) orthogonal complement
    pivots = scipy.linalg.qr(Q.T, pivoting=True)[2]
    return tuple(sorted(int(i) for i in pivots[: Q.shape[1]]))
