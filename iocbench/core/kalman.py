"""Random-walk Kalman filter and Rauch-Tung-Striebel smoother, batched over process noises.

The model of the sliding-window KF (R. E. Kalman, "A new approach to linear filtering and prediction
problems", J. Basic Eng. 1960; H. E. Rauch, F. Tung, C. T. Striebel, "Maximum likelihood estimates of
linear dynamic systems", AIAA J. 1965):

    x_{w+1} = x_w + e_w,   e_w ~ N(0, q I)       (state transition F = I)
    z_w = H_w x_w + v_w,   v_w ~ N(0, r I)

from the prior N(x_0, P_0), predict then update at every step (filterpy's ``batch_filter`` order), the
covariance update in Joseph form, P = (I - K H) P (I - K H)^T + K R K^T; the RTS smoother
    P^-_k = P_k + Q,  C_k = P_k (P^-_k)^{-1},  x_k += C_k (x_{k+1} - x_k),  P_k += C_k (P_{k+1} - P^-_k) C_k^T.
These are the operations of filterpy 2.x's ``KalmanFilter.batch_filter`` and ``rts_smoother`` with F = I
(filterpy stays the reference implementation: the sliding-window KF's tests compare the two), done for
b process noises at once in stacked numpy products: the measurements are shared, only Q differs.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def random_walk_filter(
    zs: np.ndarray, Hs: np.ndarray, x0: np.ndarray, p0: float, q: ArrayLike, r: float
) -> tuple[np.ndarray, np.ndarray]:
    """Filtered means (b, W, k) and covariances (b, W, k, k) of W measurements for b process noises.

    zs (W, k) measurements, Hs (W, k, k) their matrices, x0 (k,) prior mean, p0 prior variance
    (P_0 = p0 I), q (b,) process noise variances (Q = q I) and r the measurement variance (R = r I),
    in the units of the state squared.
    """
    zs, Hs = np.asarray(zs, dtype=float), np.asarray(Hs, dtype=float)
    qs = np.asarray(q, dtype=float).reshape(-1)
    W, k = zs.shape
    b, eye = qs.size, np.eye(k)
    Q, R = qs[:, None, None] * eye, float(r) * eye
    x = np.broadcast_to(np.asarray(x0, dtype=float).reshape(1, k, 1), (b, k, 1)).copy()
    P = np.broadcast_to(float(p0) * eye, (b, k, k)).copy()
    means, covs = np.empty((b, W, k)), np.empty((b, W, k, k))
    for w in range(W):
        P = P + Q  # predict: F = I
        H = Hs[w]
        y = zs[w].reshape(k, 1) - H @ x
        PHT = P @ H.T
        K = PHT @ np.linalg.inv(H @ PHT + R)
        x = x + K @ y
        I_KH = eye - K @ H
        P = (I_KH @ P) @ I_KH.transpose(0, 2, 1) + (K @ R) @ K.transpose(0, 2, 1)
        means[:, w], covs[:, w] = x[:, :, 0], P
    return means, covs


def random_walk_smoother(means: np.ndarray, covs: np.ndarray, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """RTS-smoothed means (b, W, k) and covariances (b, W, k, k) of :func:`random_walk_filter`'s output."""
    qs = np.asarray(q, dtype=float).reshape(-1)
    x, P = means.copy(), covs.copy()
    Q = qs[:, None, None] * np.eye(x.shape[2])
    for w in range(x.shape[1] - 2, -1, -1):
        Pp = P[:, w] + Q
        C = P[:, w] @ np.linalg.inv(Pp)
        x[:, w] += (C @ (x[:, w + 1] - x[:, w])[:, :, None])[:, :, 0]
        P[:, w] += (C @ (P[:, w + 1] - Pp)) @ C.transpose(0, 2, 1)
    return x, P
