"""Planar rigid registration (the one home of 2-D point-set alignment in rowsight)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from rowsight.core.transforms import Pose2D


def fit_rigid_2d(src: ArrayLike, dst: ArrayLike, weights: ArrayLike | None = None,
                 allow_rotation: bool = True) -> Pose2D:
    """Least-squares rigid transform ``T`` with ``T.apply(src) ≈ dst`` (Kabsch/Umeyama without scale).

    Args:
        src: ``(N, 2)`` points (metres) in the child frame.
        dst: ``(N, 2)`` corresponding points in the parent frame.
        weights: ``(N,)`` non-negative weights (default 1).
        allow_rotation: ``False`` fits a translation only (use with one or two points).

    Returns:
        The transform as a :class:`Pose2D` (identity when there are no points).
    """
    s = np.asarray(src, dtype=np.float64).reshape(-1, 2)
    d = np.asarray(dst, dtype=np.float64).reshape(-1, 2)
    if len(s) == 0:
        return Pose2D.identity()
    w = np.ones(len(s)) if weights is None else np.asarray(weights, dtype=np.float64).reshape(-1)
    wsum = w.sum()
    if wsum <= 0:
        return Pose2D.identity()
    cs = (w[:, None] * s).sum(axis=0) / wsum
    cd = (w[:, None] * d).sum(axis=0) / wsum
    if not allow_rotation or len(s) < 2:
        t = cd - cs
        return Pose2D(float(t[0]), float(t[1]), 0.0)
    a, b = s - cs, d - cd
    # 2-D cross-covariance gives the optimal angle in closed form
    sxx = float((w * (a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])).sum())
    sxy = float((w * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])).sum())
    yaw = math.atan2(sxy, sxx)
    c, sn = math.cos(yaw), math.sin(yaw)
    t = cd - np.array([c * cs[0] - sn * cs[1], sn * cs[0] + c * cs[1]])
    return Pose2D(float(t[0]), float(t[1]), yaw)
