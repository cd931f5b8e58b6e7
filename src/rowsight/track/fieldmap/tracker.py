"""``fieldmap``: the default tracker — ego-motion, a persistent field map, and map-based re-identification.

Every detection is mapped through the camera model onto the ground and into the field frame with the
robot's estimated pose. Per frame, in named steps (see :meth:`FieldMapTracker.update`):

1. **predict** the pose change from image ego-motion, wheel odometry or the motion model's velocity, with
   its uncertainty (unknown at the start of a run: the search then spans the fastest plausible motion);
2. **register** the detections against the map by a search over translations when the pose is uncertain
   (rival alignments one plant spacing away are refused, not guessed);
3. **associate** detections one-to-one with the map's plants projected into the image (border-cut boxes
   compare only their inner edges), and fit the pose to the matched plants;
4. **update** the plants, the motion model and the counts of misses;
5. **spawn** candidates from unmatched detections that are neither fragments nor merged views of known
   plants;
6. **confirm** candidates into ids: only after ``min_hits`` matched frames with a registered pose, and only
   when no confirmed plant is there already — an id, once given, is the plant's for good;
7. **report** confirmed plants in view (the visible part of their box; plants less than ``min_visibility``
   inside the image are tracked but not reported).

A plant keeps its id however long it was out of view: when it comes back, it is found where the map says
it is. Ids are issued by this instance only and never to a second plant.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.detections import Detections
from rowsight.core.errors import InputError
from rowsight.core.frame import Odometry
from rowsight.core.rig import RIG_CAMERA_HEIGHT_M, RIG_FOCAL_PX, RIG_IMAGE_HEIGHT_PX, RIG_IMAGE_WIDTH_PX
from rowsight.core.tracks import Tracks
from rowsight.core.transforms import Pose2D
from rowsight.track.base import TRACKERS
from rowsight.track.egomotion import EgoMotion, ImageEgoMotion, odometry_delta
from rowsight.track.fieldmap.association import AssociationSteps
from rowsight.track.fieldmap.config import (
    AssociationConfig,
    FieldMapTrackerConfig,
    LifecycleConfig,
    MotionConfig,
    ReportConfig,
)
from rowsight.track.fieldmap.frame_view import FrameView
from rowsight.track.fieldmap.geometry import inferred_ground, visible_fraction
from rowsight.track.fieldmap.lifecycle import LifecycleSteps
from rowsight.track.fieldmap.motion import MotionModel
from rowsight.track.fieldmap.plant_map import PlantMap
from rowsight.track.fieldmap.report import report_tracks
from rowsight.track.fieldmap.state import IN_VIEW_VISIBILITY, SIGMA_FIT1, SIGMA_FIT3, PoseEstimate, Step

log = logging.getLogger(__name__)

STATE_VERSION = 2


class FieldMapTracker(AssociationSteps, LifecycleSteps):
    """Spray-once tracker on a persistent map of plants in field coordinates.

    Args:
        camera: Camera model (pixels ↔ robot metres). ``None`` assumes a downward camera at 1.5 m with
            a 1280 px focal length matching the image size seen first (the LettuceMOT set-up).
        motion: How the motion between frames is predicted (:class:`MotionConfig`).
        association: Registration and assignment (:class:`AssociationConfig`).
        lifecycle: When candidates become ids (:class:`LifecycleConfig`).
        report: What is reported, with which box (:class:`ReportConfig`).
    """

    def __init__(
        self,
        camera: Camera | None = None,
        motion: MotionConfig = MotionConfig(),
        association: AssociationConfig = AssociationConfig(),
        lifecycle: LifecycleConfig = LifecycleConfig(),
        report: ReportConfig = ReportConfig(),
    ) -> None:
        self.config = FieldMapTrackerConfig(motion, association, lifecycle, report)
        self.camera = camera
        self.map = PlantMap()
        self.motion = MotionModel(motion)
        self.T_field_robot = Pose2D.identity()
        self.sigma_m = 0.0
        self.frame = 0
        self._next_id = 1
        self._t_prev: float | None = None
        self._t_fix: float | None = None  # time of the last frame whose pose was measured
        self._prev_odom: Odometry | None = None
        self._vo: ImageEgoMotion | None = None
        self._lost_frames = 0
        self._blind_frames = 0
        self._residual_m = 0.0
        self._spacing_m = math.inf
        self._median_cache: tuple[int, NDArray[np.float64]] | None = None
        self._local: tuple[int, float, float, NDArray[np.int64], int] | None = None
        self.last_pose = PoseEstimate(self.T_field_robot, 0.0, 0, "init", False)

    def _camera_for(self, width: int, height: int) -> Camera:
        if self.camera is None:
            self.camera = Camera.nadir(height_m=RIG_CAMERA_HEIGHT_M, width_px=width, height_px=height,
                                       fx_px=RIG_FOCAL_PX)
            log.info("fieldmap: no camera given; assuming a downward camera at 1.5 m, fx 1280 px")
        return self.camera

    def _view(self, detections: Detections, image: NDArray[np.uint8] | None, t_s: float | None) -> FrameView:
        self.frame += 1
        if image is not None:
            H, W = image.shape[:2]
        elif self.camera is not None:
            W, H = self.camera.intrinsics.size
        else:
            W, H = RIG_IMAGE_WIDTH_PX, RIG_IMAGE_HEIGHT_PX
        cam = self._camera_for(W, H)
        rate = self.config.motion.frame_rate_hz
        t = float(t_s) if t_s is not None else (self.frame - 1) / rate
        dt = (t - self._t_prev) if self._t_prev is not None else 1.0 / rate
        dt = dt if dt > 0 else 1.0 / rate
        self._t_prev = t
        margin = max(self.config.association.border_margin_px, self._residual_m / cam.metres_per_pixel())
        med = self._median_size() if self.map.n else None
        return FrameView.build(detections, self.frame, (W, H), cam, t, dt, margin, med)

    def _predict(self, v: FrameView, image: NDArray[np.uint8] | None, odometry: Odometry | None) -> Step:
        """Predicted pose, its uncertainty and the source of the prediction."""
        if v.frame == 1:
            if odometry is not None:
                self._prev_odom = odometry
            if image is not None and self.config.motion.use_images:
                self._image_motion(v, image)
            return Step(self.T_field_robot, 0.0, "init")
        vo = self._image_motion(v, image) if image is not None else EgoMotion.failed("no image", "image")
        od = odometry_delta(self._prev_odom, odometry)
        if odometry is not None:
            self._prev_odom = odometry
        if vo.ok and od.ok:
            delta, add = self.motion.measured(self.motion.fuse(vo, od))
            source = "image+odometry"
        elif vo.ok or od.ok:
            ego = vo if vo.ok else od
            delta, add = self.motion.measured(ego)
            source = ego.source
        else:
            delta, add = self.motion.constant_velocity(v.dt_s, self._blind_frames)
            source = "constant-velocity"
        return Step(self.T_field_robot @ delta, self.sigma_m + add, source)

    def _image_motion(self, v: FrameView, image: NDArray[np.uint8]) -> EgoMotion:
        if not self.config.motion.use_images:
            return EgoMotion.failed("images not used", "image")
        if self._vo is None:
            self._vo = ImageEgoMotion(v.camera)
        return self._vo.update(image, exclude_xyxy=v.xyxy)

    def _update_pose(self, v: FrameView, s: Step) -> None:
        """Pose, its uncertainty, the motion model and the association residual after this frame."""
        assert s.T_corr is not None and s.match_cost is not None
        n_reg = s.n_reg
        if n_reg >= 3:
            s.sigma = SIGMA_FIT3
        elif n_reg > 0:
            s.sigma = min(s.sigma, SIGMA_FIT1)
        measured = n_reg > 0 or s.searched or s.source.startswith(("image", "odometry"))
        self._blind_frames = 0 if measured else self._blind_frames + 1
        if v.frame > 1 and measured:
            meas = self.T_field_robot.inverse() @ s.T_corr
            self.motion.update(meas, v.dt_s, s.sigma)
        else:
            self.motion.grow(v.dt_s)
        if n_reg > 0 or s.searched or v.frame == 1:
            self._t_fix = v.t_s
        self.T_field_robot = s.T_corr
        self.sigma_m = s.sigma
        if n_reg >= 3:  # track the typical association residual: noisy detectors widen the gate
            med_cost = float(np.sort(s.match_cost)[len(s.match_cost) // 2])
            self._residual_m += 0.05 * (med_cost - self._residual_m)
        self._lost_frames = (self._lost_frames + (1 if v.n else 0)) if s.lost else 0
        s.pose_ok = n_reg >= 2 or (n_reg >= 1 and s.sigma < 0.03) or (s.searched and not s.lost) or v.frame == 1

    def _update_plants(self, v: FrameView, s: Step, is_matched: NDArray[np.bool_],
                       px_now: NDArray[np.float64]) -> None:
        """Positions, sizes and offsets of matched plants; misses of plants in view; dead candidates."""
        m, r, lc = self.map, self.config.report, self.config.lifecycle
        assert s.det_to_row is not None and s.T_corr is not None and s.cand is not None
        det_to_row, T, cand = s.det_to_row, s.T_corr, s.cand
        g_field = T.apply(v.g_robot) if v.n else np.zeros((0, 2))
        mi = np.flatnonzero(det_to_row >= 0)
        mr = det_to_row[mi]
        fi, fr = mi[v.full[mi]], mr[v.full[mi]]
        if len(fi):
            k = np.minimum(m.n_pos[fr], self.config.association.position_window - 1) + 1
            m.xy_field_m[fr] += (g_field[fi] - m.xy_field_m[fr]) / k[:, None]
            m.n_pos[fr] += 1
            first = m.n_size[fr] == 0
            ks = np.minimum(m.n_size[fr] + 1, max(1, round(1.0 / r.size_smoothing)))
            ema = m.size_px[fr] + (v.sizes[fi] - m.size_px[fr]) / ks[:, None]
            m.size_px[fr] = np.where(first[:, None], v.sizes[fi], ema)
            m.n_size[fr] += 1
            proj = v.camera.field_to_pixel(m.xy_field_m[fr], T)
            px_now[fr] = proj
            m.offset_px[fr] += r.offset_smoothing * (v.centers[fi] - proj - m.offset_px[fr])
        pi = mi[~v.full[mi]]
        pr = det_to_row[pi]
        guess = m.n_pos[pr] == 0  # only partial views so far: re-infer the centre from the visible edges
        if guess.any():
            self._learn_partial_size(v, pi[guess], pr[guess])
            m.xy_field_m[pr[guess]] = T.apply(
                inferred_ground(v.camera, v.xyxy[pi[guess]], v.edges[pi[guess]], m.size_px[pr[guess]]))
        m.hits[mr] += 1
        m.misses[mr] = 0
        m.filled[mr] = 0
        m.last_frame[mr] = v.frame
        m.offset_px[cand[~is_matched[cand]]] *= 1.0 - r.offset_smoothing * 0.5
        # misses of plants well in view (only while the pose is trusted), deaths of missed candidates
        vis = visible_fraction(self._predicted_boxes(cand, px_now[cand]), v.width_px, v.height_px)
        in_view = cand[vis >= IN_VIEW_VISIBILITY] if s.pose_ok else np.zeros(0, np.int64)
        missed = in_view[~is_matched[in_view]]
        m.in_view[in_view] += 1
        m.misses[missed] += 1
        dead = missed[(m.ids[missed] < 0) & (m.misses[missed] > lc.max_tentative_misses)]
        m.alive[dead] = False

    def update(
        self,
        detections: Detections,
        image: NDArray[np.uint8] | None = None,
        odometry: Odometry | None = None,
        t_s: float | None = None,
    ) -> Tracks:
        """Track one frame; see :class:`rowsight.track.base.Tracker`."""
        v = self._view(detections, image, t_s)
        self._compact()
        s = self._predict(v, image, odometry)
        self._register(v, s)
        s.cand = self._candidates(v, s.T_pred)
        self._associate(v, s)
        assert s.T_corr is not None and s.det_to_row is not None
        m = self.map
        px_now = np.full((m.n + v.n, 2), np.nan)  # pixel position of each row's plant now
        px_now[s.cand] = v.camera.field_to_pixel(m.xy_field_m[s.cand], s.T_corr)
        is_matched = np.zeros(m.n, dtype=bool)
        is_matched[s.det_to_row[s.det_to_row >= 0]] = True
        self._take_over_partials(v, s, is_matched)
        self._update_pose(v, s)
        self._update_plants(v, s, is_matched, px_now)
        self._housekeeping()
        self._spawn(v, s, px_now)
        self._confirm(v, s, px_now)
        self.last_pose = PoseEstimate(s.T_corr, s.sigma, s.n_reg, s.source, s.lost)
        return report_tracks(self.map, self.config.report, v, s.det_to_row, s.cand, px_now,
                             detections, s.pose_ok, self._predicted_boxes)

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume this tracker in the same field frame (JSON-serialisable).

        The image ego-motion keeps the previous image; after :meth:`load_state_dict` call :meth:`prime` with
        the last processed frame's image and detections to continue exactly as an uninterrupted run would.
        """
        odo = self._prev_odom
        return {
            "version": STATE_VERSION,
            "frame": self.frame,
            "next_id": self._next_id,
            "pose": list(self.T_field_robot.as_tuple()),
            "sigma_m": self.sigma_m,
            "motion": self.motion.state(),
            "t_prev": self._t_prev,
            "t_fix": self._t_fix,
            "prev_odom": None if odo is None else [*odo.T_odom_robot.as_tuple(),
                                                    None if math.isnan(odo.speed_mps) else odo.speed_mps],
            "lost_frames": self._lost_frames,
            "blind_frames": self._blind_frames,
            "residual_m": self._residual_m,
            "spacing_m": None if not math.isfinite(self._spacing_m) else self._spacing_m,
            "median_cache": None if self._median_cache is None
            else [self._median_cache[0], self._median_cache[1].tolist()],
            "map": self.map.state(),
        }

    def load_state_dict(self, state: dict[str, Any], resume_sigma_m: float | None = 0.15) -> None:
        """Resume from :meth:`state_dict`.

        Args:
            state: A state from :meth:`state_dict`.
            resume_sigma_m: ``None`` continues exactly (replaying a recorded sequence after a crash). A number
                makes the pose that uncertain — a live robot may have moved while the process was down — and
                forgets the velocity, so the first frames re-register against the map.

        Raises:
            InputError: The state comes from another version of this tracker.
        """
        if state.get("version") != STATE_VERSION:
            raise InputError("fieldmap tracker state", f"version {STATE_VERSION}", f"version {state.get('version')}")
        self.frame = int(state["frame"])
        self._next_id = int(state["next_id"])
        self.T_field_robot = Pose2D(*state["pose"])
        self.map = PlantMap.from_state(state["map"])
        self._local = None
        self._lost_frames = int(state.get("lost_frames", 0))
        self._blind_frames = int(state.get("blind_frames", 0))
        self._residual_m = float(state.get("residual_m", 0.0))
        sp = state.get("spacing_m")
        self._spacing_m = math.inf if sp is None else float(sp)
        mc = state.get("median_cache")
        self._median_cache = None if mc is None else (int(mc[0]), np.asarray(mc[1], dtype=np.float64))
        if resume_sigma_m is None:
            self.sigma_m = float(state.get("sigma_m", 0.0))
            self.motion.load(state.get("motion", {}))
            self._t_prev = state.get("t_prev")
            self._t_fix = state.get("t_fix")
            po = state.get("prev_odom")
            self._prev_odom = None if po is None else Odometry(Pose2D(*po[:3]), float(po[3]) if po[3] is not None
                                                                else math.nan)
        else:
            self.sigma_m = max(float(state.get("sigma_m", 0.0)), resume_sigma_m)
            self.motion.reset()
            self._t_prev = None
            self._t_fix = None
            self._prev_odom = None
        if self._vo is not None:
            self._vo.reset()

    def prime(self, image: NDArray[np.uint8] | None, detections: Detections | None = None) -> None:
        """Give the image ego-motion the previous frame after a resume (no tracking happens)."""
        if image is None or not self.config.motion.use_images:
            return
        H, W = image.shape[:2]
        cam = self._camera_for(W, H)
        if self._vo is None:
            self._vo = ImageEgoMotion(cam)
        self._vo.update(image, exclude_xyxy=None if detections is None else detections.xyxy)


TRACKERS.register("fieldmap", config=FieldMapTrackerConfig)(FieldMapTracker)
