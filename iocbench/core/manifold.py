"""The state manifold a system declares through ``System.project_observed`` (e.g. unit quaternions):
the projection's Jacobian and the manifold's normal directions, by central differences.

A system that keeps the default projection (the identity) has no manifold: Jacobian I, no normals.
Central differences with step h = 1e-6 max(1, max |x|): error O(h^2) times the projection's third
derivatives (about 1e-12 for the normalisation of a unit quaternion).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from iocbench.system import System


def declares_manifold(system: System) -> bool:
    """True when the system's class overrides ``System.project_observed``."""
    return type(system).project_observed is not System.project_observed


def projection_jacobian(system: System, x: np.ndarray) -> np.ndarray:
    """d project_observed(x) / dx (n, n) at x (n,): column j is the derivative w.r.t. x_j."""
    x = np.asarray(x, dtype=float)
    n = x.size
    if not declares_manifold(system):
        return np.eye(n)
    h = 1e-6 * max(1.0, float(np.abs(x).max(initial=0.0)))
    steps = h * np.eye(n)
    plus = np.asarray(system.project_observed(x + steps), dtype=float)
    minus = np.asarray(system.project_observed(x - steps), dtype=float)
    return ((plus - minus) / (2 * h)).T


def normal_directions(system: System, x: np.ndarray) -> np.ndarray:
    """Orthonormal normal directions (n, r) of the manifold at x (n,): the left singular vectors of the
    projection's Jacobian with singular value below 1/2 (about 0 across the manifold, about 1 along it).
    (n, 0) when the system declares no manifold."""
    if not declares_manifold(system):
        return np.zeros((system.n, 0))
    left, sv, _ = np.linalg.svd(projection_jacobian(system, x))
    return left[:, sv < 0.5]


def coordinates_across(system: System, x: np.ndarray) -> tuple[int, ...]:
    """The r coordinates of x (n,) that carry the manifold's r normal directions most (QR with column
    pivoting of the normals): fixing the other n - r coordinates on the manifold fixes these too, near
    x. () when the system declares no manifold."""
    normals = normal_directions(system, x)
    if not normals.shape[1]:
        return ()
    pivots = scipy.linalg.qr(normals.T, pivoting=True)[2]
    return tuple(sorted(int(i) for i in pivots[: normals.shape[1]]))
