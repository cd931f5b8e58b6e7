"""Ego-motion: how the robot moved over the ground between two frames.

Three sources, fused by the field-map tracker:

* :class:`ImageEgoMotion` — sparse optical flow on the soil, mapped to the ground plane through the
  camera model, with a RANSAC rigid fit (moving leaves and plants are masked out and rejected as outliers).
* :func:`odometry_delta` — the difference of two wheel-odometry poses.
* the detections themselves (registration of the plant constellation against the field map; see
  :mod:`rowsight.track.fieldmap`).

Every estimate is an :class:`EgoMotion` result object that says whether it succeeded and why not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.frame import Odometry
from rowsight.core.transforms import Pose2D
from rowsight.track.registration import fit_rigid_2d

_RANSAC_SEED = 0x5EED


@dataclass(frozen=True)
class EgoMotion:
    """Robot motion between the previous and the current frame.

    Attributes:
        ok: Whether the estimate can be used.
        T_prev_curr: Current robot pose in the previous robot frame (identity when not ok).
        inliers: Number of supporting features (0 when not ok).
        reason: Why the estimate failed (empty when ok).
        source: ``"image"``, ``"odometry"`` or ``"none"``.
    """

    ok: bool
    T_prev_curr: Pose2D
    inliers: int = 0
    reason: str = ""
    source: str = "none"

    @staticmethod
    def failed(reason: str, source: str) -> EgoMotion:
        return EgoMotion(False, Pose2D.identity(), 0, reason, source)


def odometry_delta(prev: Odometry | None, curr: Odometry | None) -> EgoMotion:
    """Motion from two wheel-odometry readings (``T_prev_curr = T_odom_prev⁻¹ · T_odom_curr``)."""
    if prev is None or curr is None:
        return EgoMotion.failed("no odometry", "odometry")
    return EgoMotion(True, prev.T_odom_robot.inverse() @ curr.T_odom_robot, 1, "", "odometry")


class ImageEgoMotion:
    """Visual odometry over the ground plane from a downward (or tilted) camera.

    Tracks Shi–Tomasi corners on the soil with pyramidal Lucas–Kanade flow on a down-scaled grey image,
    back-projects both ends of every track to the ground through the camera model, and fits a rigid
    transform with RANSAC (:func:`cv2.estimateAffinePartial2D`, scale rejected if far from 1).

    Args:
        camera: The calibrated camera (its image size is the full-resolution size).
        scale: Down-scaling of the image before tracking; lower is faster but less precise.
        max_features: Corners tracked per frame; more is more robust but slower.
        ransac_threshold_m: RANSAC inlier threshold on the ground, metres.
        min_inliers: Fewer inliers than this → ``ok=False``.
        exclude_margin_px: Pixels added around excluded boxes (plants) when choosing corners.
        win_size_px: Lucas–Kanade window side at the down-scaled resolution (odd). Larger windows track
            blurrier, flatter soil but cost about ``win²`` per corner.
        max_level: Pyramid levels above the down-scaled image. Each level doubles the largest motion that can
            be followed (about ``win / 2 · 2^level`` down-scaled pixels per frame).
        check_backward: Track every corner back to the previous image and drop those that do not return within
            a pixel (twice the flow cost; RANSAC rejects most bad tracks in any case).
    """

    def __init__(self, camera: Camera, scale: float = 0.25, max_features: int = 120,
                 ransac_threshold_m: float = 0.004, min_inliers: int = 12, exclude_margin_px: float = 8.0,
                 win_size_px: int = 11, max_level: int = 3, check_backward: bool = True) -> None:
        self.camera = camera
        self.scale = scale
        self.max_features = max_features
        self.ransac_threshold_m = ransac_threshold_m
        self.min_inliers = min_inliers
        self.exclude_margin_px = exclude_margin_px
        self.win_size_px = int(win_size_px)
        self.max_level = int(max_level)
        self.check_backward = bool(check_backward)
        self._prev_gray: NDArray[np.uint8] | None = None
        self._prev_pts: NDArray[np.float32] | None = None

    def reset(self) -> None:
        self._prev_gray = None
        self._prev_pts = None

    def _gray(self, image: NDArray[np.uint8]) -> NDArray[np.uint8]:
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        steps = math.log2(1.0 / self.scale)
        if abs(steps - round(steps)) < 1e-9:  # a power of two: Gaussian pyramid steps are fastest
            for _ in range(round(steps)):
                gray = cv2.pyrDown(gray)
            return gray
        h, w = gray.shape
        return cv2.resize(gray, (max(1, round(w * self.scale)), max(1, round(h * self.scale))),
                          interpolation=cv2.INTER_AREA)

    def _corners(self, gray: NDArray[np.uint8], exclude_xyxy: NDArray[np.float64] | None) -> NDArray[np.float32]:
        mask = np.full(gray.shape, 255, dtype=np.uint8)
        if exclude_xyxy is not None and len(exclude_xyxy):
            m = self.exclude_margin_px
            for x1, y1, x2, y2 in exclude_xyxy:
                cv2.rectangle(mask, (int((x1 - m) * self.scale), int((y1 - m) * self.scale)),
                              (int((x2 + m) * self.scale), int((y2 + m) * self.scale)), 0, -1)
        pts = cv2.goodFeaturesToTrack(gray, self.max_features, 0.01, max(3.0, 40 * self.scale), mask=mask,
                                      blockSize=5)
        return np.zeros((0, 1, 2), np.float32) if pts is None else pts.astype(np.float32)

    def update(self, image: NDArray[np.uint8], exclude_xyxy: NDArray[np.float64] | None = None) -> EgoMotion:
        """Estimate the motion since the previous call's image.

        Args:
            image: ``(H, W, 3)`` BGR image at the camera's full resolution.
            exclude_xyxy: ``(N, 4)`` boxes (full-resolution pixels) to keep corners away from (plants).
        """
        gray = self._gray(image)
        prev_gray, prev_pts = self._prev_gray, self._prev_pts
        self._prev_gray = gray
        self._prev_pts = self._corners(gray, exclude_xyxy)
        if prev_gray is None or prev_pts is None or prev_gray.shape != gray.shape:
            return EgoMotion.failed("first frame", "image")
        if len(prev_pts) < self.min_inliers:
            return EgoMotion.failed(f"only {len(prev_pts)} corners on the ground", "image")
        win = (self.win_size_px, self.win_size_px)
        nxt, status, _ = cv2.calcOpticalFlowPyrLK(prev_gray, gray, prev_pts, None, winSize=win, maxLevel=self.max_level)
        good = status.reshape(-1) == 1
        if self.check_backward:
            back, status_b, _ = cv2.calcOpticalFlowPyrLK(gray, prev_gray, nxt, None, winSize=win,
                                                         maxLevel=self.max_level)
            good &= status_b.reshape(-1) == 1
            good &= np.linalg.norm((back - prev_pts).reshape(-1, 2), axis=1) < 1.0
        if good.sum() < self.min_inliers:
            return EgoMotion.failed(f"only {int(good.sum())} corners tracked", "image")
        inv = 1.0 / self.scale
        p0 = (prev_pts.reshape(-1, 2)[good] + 0.5) * inv - 0.5
        p1 = (nxt.reshape(-1, 2)[good] + 0.5) * inv - 0.5
        g0 = self.camera.pixel_to_ground(p0)
        g1 = self.camera.pixel_to_ground(p1)
        finite = np.isfinite(g0).all(axis=1) & np.isfinite(g1).all(axis=1)
        g0, g1 = g0[finite], g1[finite]
        if len(g0) < self.min_inliers:
            return EgoMotion.failed("corners do not see the ground", "image")
        # a fixed ground point: g0 (prev robot frame) = T_prev_curr · g1 (curr robot frame). RANSAC draws from
        # OpenCV's process-wide generator: seed it, so a resumed process estimates exactly what an
        # uninterrupted one would have
        cv2.setRNGSeed(_RANSAC_SEED)
        M, inl = cv2.estimateAffinePartial2D(g1.astype(np.float64), g0.astype(np.float64), method=cv2.RANSAC,
                                             ransacReprojThreshold=self.ransac_threshold_m, maxIters=200,
                                             confidence=0.99, refineIters=5)
        if M is None or inl is None:
            return EgoMotion.failed("no consistent motion", "image")
        inl = inl.reshape(-1).astype(bool)
        if inl.sum() < self.min_inliers:
            return EgoMotion.failed(f"only {int(inl.sum())} RANSAC inliers", "image")
        scale = math.hypot(M[0, 0], M[1, 0])
        if abs(scale - 1.0) > 0.05:
            return EgoMotion.failed(f"implausible scale {scale:.3f}", "image")
        T = fit_rigid_2d(g1[inl], g0[inl])
        return EgoMotion(True, T, int(inl.sum()), "", "image")
