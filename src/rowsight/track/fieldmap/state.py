"""Shared state of the field-map tracker's steps: the per-frame hand-over, the constants, the map helpers.

:class:`TrackerState` holds what every step reads (the plant map, the camera, the pose, the motion model,
the association residual and the plant spacing) and the helpers they share; the steps live in
:mod:`~rowsight.track.fieldmap.association` (register, associate) and
:mod:`~rowsight.track.fieldmap.lifecycle` (spawn, confirm, housekeeping), composed by
:class:`~rowsight.track.fieldmap.tracker.FieldMapTracker`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.frame import Odometry
from rowsight.core.rig import RIG_PLANT_SIZE_PX
from rowsight.core.transforms import Pose2D
from rowsight.track.egomotion import ImageEgoMotion
from rowsight.track.fieldmap.config import FieldMapTrackerConfig
from rowsight.track.fieldmap.motion import MotionModel
from rowsight.track.fieldmap.plant_map import PlantMap

#: Pose uncertainty (m) after a fit to ≥ 3 plants, to 1–2 plants, and after a translation search.
SIGMA_FIT3, SIGMA_FIT1, SIGMA_SEARCH = 0.005, 0.02, 0.01
#: Plant box size (px) assumed before any plant has been measured.
DEFAULT_SIZE_PX = RIG_PLANT_SIZE_PX
#: Map housekeeping (dead candidates, stale offsets, plant spacing) runs every this many frames.
HOUSEKEEPING_EVERY = 16
#: A plant predicted at least this much inside the image counts as in view (for misses and fill-ins).
IN_VIEW_VISIBILITY = 0.6


@dataclass(frozen=True)
class PoseEstimate:
    """The tracker's pose after a frame (for sinks, the ledger and tests)."""

    T_field_robot: Pose2D
    sigma_m: float
    matched: int
    source: str
    lost: bool


@dataclass
class Step:
    """What one frame's steps hand each other."""

    T_pred: Pose2D
    sigma: float
    source: str
    lost: bool = False
    searched: bool = False  # a translation search registered the pose this frame
    cand: NDArray[np.int64] | None = None
    det_to_row: NDArray[np.int64] | None = None
    T_corr: Pose2D | None = None
    n_reg: int = 0
    match_cost: NDArray[np.float64] | None = None
    pose_ok: bool = False


class TrackerState:
    """The state every step of the field-map tracker reads and writes (set up by the tracker)."""

    config: FieldMapTrackerConfig
    camera: Camera | None
    map: PlantMap
    motion: MotionModel
    T_field_robot: Pose2D
    sigma_m: float
    frame: int
    _next_id: int
    _t_prev: float | None
    _t_fix: float | None
    _prev_odom: Odometry | None
    _vo: ImageEgoMotion | None
    _lost_frames: int
    _blind_frames: int
    _residual_m: float
    _spacing_m: float
    _median_cache: tuple[int, NDArray[np.float64]] | None
    _local: tuple[int, float, float, NDArray[np.int64], int] | None

    def _local_rows(self, rows: NDArray[np.int64], T: Pose2D, radius_m: float) -> NDArray[np.int64]:
        """Rows near the robot, from a cache refreshed every 15 frames or after a 0.5 m move (the map may
        hold thousands of plants; per-frame work stays with the few near the view). Rows added since the
        refresh are always included."""
        c = self._local
        if c is None or self.frame - c[0] >= 15 or math.hypot(T.x_m - c[1], T.y_m - c[2]) > 0.5:
            m = self.map
            sel = rows[np.linalg.norm(m.xy_field_m[rows] - [T.x_m, T.y_m], axis=1) < radius_m + 0.5]
            self._local = c = (self.frame, T.x_m, T.y_m, sel, self.map.n)
        sel, n_then = c[3], c[4]
        if self.map.n > n_then:
            sel = np.concatenate([sel, np.arange(n_then, self.map.n)])
        return sel

    def _median_size(self) -> NDArray[np.float64]:
        """Median box size of the plants with a known size (recomputed every 16 frames)."""
        if self._median_cache is None or self.frame - self._median_cache[0] >= HOUSEKEEPING_EVERY:
            m = self.map
            known = (m.n_size[: m.n] > 0) & m.alive[: m.n]  # live rows only: a resumed map has no dead ones
            if not known.any():
                return np.array([DEFAULT_SIZE_PX, DEFAULT_SIZE_PX])  # nothing measured yet: not cached
            self._median_cache = (self.frame, np.median(m.size_px[: m.n][known], axis=0))
        return self._median_cache[1]

    def _predicted_boxes(self, rows: NDArray[np.int64], px: NDArray[np.float64]) -> NDArray[np.float64]:
        """Full (unclipped) boxes ``(N, 4)`` of map *rows* centred at pixel positions *px* plus their offsets."""
        px = px + self.map.offset_px[rows]
        size = self.map.size_px[rows].copy()
        unknown = ~np.isfinite(size).all(axis=1)
        if unknown.any():
            size[unknown] = self._median_size()
        half = size * 0.5
        return np.concatenate([px - half, px + half], axis=1) if len(rows) else np.zeros((0, 4))
