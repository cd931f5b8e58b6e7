"""Constant-velocity Kalman filter for boxes (the one home of the Kalman step).

The state of one box is SORT's (Bewley et al., 2016)::

    x = [u, v, s, r, du, dv, ds]

with ``(u, v)`` the box centre in pixels, ``s`` its area in pixels², ``r`` its aspect ratio ``w / h``
(constant, no velocity) and ``du, dv, ds`` their rates per frame. A detection is measured as
``z = [u, v, s, r]``. :class:`BoxKalman` keeps a bank of such filters as stacked arrays, so a tracker
predicts and updates all of its tracks in one vectorised step.

The noise settings default to those of the SORT reference implementation: measurement noise 1 on
``u, v`` and 10 on ``s, r``; initial covariance 10 on the measured part and 10 000 on the velocities
(which are unknown at birth); process noise 1 on ``u, v, s, r``, 0.01 on ``du, dv`` and 0.0001 on ``ds``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.core.boxes import as_xyxy

_DIM_X = 7
_DIM_Z = 4

#: Smallest area (pixels²) and aspect ratio a state may hold, so a box can always be formed.
_MIN_AREA = 1e-6
_MIN_RATIO = 1e-6


def xyxy_to_z(xyxy: ArrayLike) -> NDArray[np.float64]:
    """Boxes ``(N, 4)`` ``[x1, y1, x2, y2]`` → measurements ``(N, 4)`` ``[u, v, s, r]``.

    Degenerate boxes (zero width or height) get a tiny area and ratio instead of 0 or inf.
    """
    b = as_xyxy(xyxy)
    w = np.maximum(b[:, 2] - b[:, 0], 1e-3)
    h = np.maximum(b[:, 3] - b[:, 1], 1e-3)
    return np.column_stack([(b[:, 0] + b[:, 2]) * 0.5, (b[:, 1] + b[:, 3]) * 0.5, w * h, w / h])


def z_to_xyxy(z: ArrayLike) -> NDArray[np.float64]:
    """States or measurements ``(N, >=4)`` ``[u, v, s, r, ...]`` → boxes ``(N, 4)`` ``[x1, y1, x2, y2]``.

    Area and ratio are clamped to small positive values, so the boxes are always finite.
    """
    a = np.asarray(z, dtype=np.float64)
    a = a.reshape(-1, a.shape[-1] if a.ndim else 4)
    s = np.maximum(a[:, 2], _MIN_AREA)
    r = np.maximum(a[:, 3], _MIN_RATIO)
    w = np.sqrt(s * r)
    h = s / w
    return np.column_stack([a[:, 0] - w / 2, a[:, 1] - h / 2, a[:, 0] + w / 2, a[:, 1] + h / 2])


class BoxKalman:
    """A bank of independent constant-velocity box filters, one row per track.

    Rows are addressed by position: :meth:`add` appends rows, :meth:`keep` drops rows, and the
    caller keeps its own per-track records in the same order.

    Args:
        measurement_noise: Diagonal of ``R`` for ``[u, v, s, r]``. Raising it trusts detections less
            (smoother, slower to follow); lowering it follows detections more closely.
        initial_covariance: Diagonal of the birth covariance ``P0`` for the 7 state entries. The large
            velocity entries say that a new track's motion is unknown.
        process_noise: Diagonal of ``Q`` for the 7 state entries. Raising the velocity entries lets
            tracks change speed faster (e.g. a robot that stops and reverses).

    Attributes:
        x: ``(N, 7)`` float64 states.
        P: ``(N, 7, 7)`` float64 covariances.
    """

    def __init__(
        self,
        measurement_noise: tuple[float, float, float, float] = (1.0, 1.0, 10.0, 10.0),
        initial_covariance: tuple[float, ...] = (10.0, 10.0, 10.0, 10.0, 1e4, 1e4, 1e4),
        process_noise: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1e-2, 1e-2, 1e-4),
    ) -> None:
        self.F = np.eye(_DIM_X)
        self.F[0, 4] = self.F[1, 5] = self.F[2, 6] = 1.0
        self.H = np.eye(_DIM_Z, _DIM_X)
        self.R = np.diag(np.asarray(measurement_noise, dtype=np.float64))
        self.P0 = np.diag(np.asarray(initial_covariance, dtype=np.float64))
        self.Q = np.diag(np.asarray(process_noise, dtype=np.float64))
        if self.R.shape != (_DIM_Z, _DIM_Z) or self.P0.shape != (_DIM_X, _DIM_X) or self.Q.shape != (
            _DIM_X, _DIM_X,
        ):
            raise ValueError("measurement_noise needs 4 values; initial_covariance and process_noise 7")
        self.x = np.zeros((0, _DIM_X))
        self.P = np.zeros((0, _DIM_X, _DIM_X))

    def __len__(self) -> int:
        return len(self.x)

    def add(self, xyxy: ArrayLike, velocity: ArrayLike | None = None) -> NDArray[np.int64]:
        """Start one filter per box.

        Args:
            xyxy: ``(K, 4)`` boxes in pixels.
            velocity: Optional ``(K, 2)`` or ``(2,)`` initial ``(du, dv)`` in pixels per frame (e.g. the
                current image motion of the ground); zero when omitted.

        Returns:
            ``(K,)`` the row indices of the new filters.
        """
        z = xyxy_to_z(xyxy)
        k = len(z)
        x = np.zeros((k, _DIM_X))
        x[:, :4] = z
        if velocity is not None:
            x[:, 4:6] = np.broadcast_to(np.asarray(velocity, dtype=np.float64), (k, 2))
        start = len(self.x)
        self.x = np.concatenate([self.x, x])
        self.P = np.concatenate([self.P, np.broadcast_to(self.P0, (k, _DIM_X, _DIM_X))])
        return np.arange(start, start + k, dtype=np.int64)

    def keep(self, mask: ArrayLike) -> None:
        """Keep only the rows where *mask* ``(N,)`` (bool) is true, or the rows listed (int)."""
        m = np.asarray(mask)
        self.x = self.x[m]
        self.P = self.P[m]

    def predict(self) -> NDArray[np.float64]:
        """Advance every filter by one frame and return the predicted boxes ``(N, 4)``.

        As in SORT, an area rate that would make the area non-positive is zeroed first.
        """
        if len(self.x):
            shrink = self.x[:, 2] + self.x[:, 6] <= 0
            self.x[shrink, 6] = 0.0
            self.x = self.x @ self.F.T
            self.P = self.F @ self.P @ self.F.T + self.Q
            self.x[:, 2] = np.maximum(self.x[:, 2], _MIN_AREA)
            self.x[:, 3] = np.maximum(self.x[:, 3], _MIN_RATIO)
        return self.boxes()

    def update(self, rows: ArrayLike, xyxy: ArrayLike) -> None:
        """Correct the filters *rows* ``(K,)`` with the measured boxes *xyxy* ``(K, 4)``."""
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        if len(rows) == 0:
            return
        z = xyxy_to_z(xyxy)
        if len(z) != len(rows):
            raise ValueError(f"{len(rows)} rows but {len(z)} boxes")
        x, P = self.x[rows], self.P[rows]
        H = self.H
        y = z - x @ H.T  # (K, 4) innovations
        S = H @ P @ H.T + self.R  # (K, 4, 4)
        PHt = P @ H.T  # (K, 7, 4)
        K = np.linalg.solve(S, PHt.transpose(0, 2, 1)).transpose(0, 2, 1)  # (K, 7, 4) = P H' S^-1
        x = x + np.einsum("kij,kj->ki", K, y)
        IKH = np.eye(_DIM_X) - K @ H
        # Joseph form keeps P symmetric positive definite.
        P = IKH @ P @ IKH.transpose(0, 2, 1) + K @ self.R @ K.transpose(0, 2, 1)
        x[:, 2] = np.maximum(x[:, 2], _MIN_AREA)
        x[:, 3] = np.maximum(x[:, 3], _MIN_RATIO)
        self.x[rows] = x
        self.P[rows] = P

    def boxes(self, rows: ArrayLike | None = None) -> NDArray[np.float64]:
        """Current boxes ``(N, 4)`` of all filters, or of *rows*."""
        x = self.x if rows is None else self.x[np.asarray(rows, dtype=np.int64)]
        return z_to_xyxy(x)

    def velocities(self, rows: ArrayLike | None = None) -> NDArray[np.float64]:
        """Centre velocities ``(N, 2)`` ``(du, dv)`` in pixels per frame."""
        x = self.x if rows is None else self.x[np.asarray(rows, dtype=np.int64)]
        return x[:, 4:6].copy()
