"""``fieldmap``: the default tracker — ego-motion, a persistent field map, and map-based re-identification.

Every detection is mapped through the camera model onto the ground and into the field frame with the
robot's estimated pose. The pose is predicted from image ego-motion, wheel odometry or a constant-velocity
model (whichever are available, fused), then corrected by registering the detections against the plants
already in the map. A plant keeps its id however long it was out of view: when it comes back, it is found
where the map says it is. Ids are issued by this instance only, once a candidate has been seen in
``min_hits`` frames, and never to a second plant.

Boxes that touch the image border are partial views: their centres are biased, so they never move a map
plant or the pose; they are matched by overlap with the map's predicted (clipped) box instead.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.assignment import assign
from rowsight.core.boxes import touches_border
from rowsight.core.camera import Camera
from rowsight.core.detections import Detections
from rowsight.core.frame import Odometry
from rowsight.core.tracks import Tracks
from rowsight.core.transforms import Pose2D
from rowsight.track.base import TRACKERS
from rowsight.track.egomotion import EgoMotion, ImageEgoMotion, odometry_delta
from rowsight.track.fieldmap.geometry import border_flags, box_cost, inferred_ground, translate_fit, visible_fraction
from rowsight.track.fieldmap.plant_map import PlantMap
from rowsight.track.fieldmap.relocalize import relocalize, relocalize_any_heading
from rowsight.track.registration import fit_rigid_2d

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FieldMapTrackerConfig:
    """Parameters of :class:`FieldMapTracker` (mirrors its constructor, ``camera`` aside)."""

    use_images: bool = True
    frame_rate_hz: float = 30.0
    gate_m: float = 0.05
    max_gate_m: float = 0.12
    min_hits: int = 2
    max_tentative_misses: int = 3
    min_separation_m: float = 0.07
    position_window: int = 40
    refine_boxes: bool = True
    offset_smoothing: float = 0.25
    size_smoothing: float = 0.1
    border_blend: float = 1.0
    fill_missing: bool = True
    max_fill_frames: int = 8
    min_detection_ratio: float = 0.6
    border_margin_px: float = 8.0
    relocalize_sigma_m: float = 0.06
    relocalize_tol_m: float = 0.02
    global_search_sigma_m: float = 0.3
    lost_patience_frames: int = 45
    vo_weight: float = 0.7
    max_accel_mps2: float = 3.0


@dataclass(frozen=True)
class PoseEstimate:
    """The tracker's pose after a frame (for sinks, the ledger and tests)."""

    T_field_robot: Pose2D
    sigma_m: float
    matched: int
    source: str
    lost: bool


class FieldMapTracker:
    """Spray-once tracker on a persistent map of plants in field coordinates.

    Args:
        camera: Camera model (pixels ↔ robot metres). ``None`` assumes a downward camera at 1.5 m with
            a 1280 px focal length matching the image size seen first (the LettuceMOT set-up).
        use_images: Estimate ego-motion from images when they are given.
        frame_rate_hz: Frames per second, for time stamps when ``t_s`` is not given.
        gate_m: Largest ground distance (m) between a detection and its predicted plant when the pose is
            certain. Raising it tolerates worse predictions but risks swapping neighbours.
        max_gate_m: The gate's ceiling while the pose is uncertain (keep below half the plant spacing).
        min_hits: Frames a new plant must be seen before it gets an id. Raising it suppresses
            false positives but reports new plants later.
        max_tentative_misses: In-view frames a candidate may be missed before it is dropped.
        min_separation_m: An unmatched detection this close to a known plant is treated as a fragment of
            it, never as a new plant (guards against second ids).
        position_window: Observations averaged into a plant's position; higher is smoother, lower adapts
            faster to pose drift.
        refine_boxes: Report boxes from the map (smoothed size, projected position plus a smoothed offset)
            instead of raw detections.
        offset_smoothing: EMA gain of each plant's offset between its detected centre and the map's
            projection. Higher follows the detections more closely (and their noise); lower trusts the map.
        size_smoothing: EMA gain of each plant's box size (after the first ``1/size_smoothing``
            observations, which are averaged). Higher adapts faster to a plant's apparent size changes.
        border_blend: Weight of the detection's own box (against the map's clipped box) for plants cut by
            the image border, where a few pixels matter most.
        fill_missing: Report confirmed plants the detector missed in this frame (predicted boxes).
        max_fill_frames: Longest run of consecutive filled-in frames for one plant.
        min_detection_ratio: Least fraction of in-view frames a plant was detected in to be filled in.
        border_margin_px: Boxes within this many pixels of the image edge count as clipped.
        relocalize_sigma_m: Pose uncertainty (m) beyond which a global search against the map runs.
        relocalize_tol_m: Inlier distance of the global search.
        global_search_sigma_m: Pose uncertainty (m) beyond which the search also tries every heading (long
            blind stretches without images or odometry, where the robot may have turned).
        lost_patience_frames: While lost near mapped plants, new ids are withheld this many frames.
        vo_weight: Weight of image ego-motion against wheel odometry when both are available.
        max_accel_mps2: Largest change of the robot's speed the motion model accepts per second (also
            bounds the yaw-rate change, ×4 in rad/s²). Lower resists bad registrations; higher follows
            abrupt stops.
    """

    def __init__(
        self,
        camera: Camera | None = None,
        use_images: bool = True,
        frame_rate_hz: float = 30.0,
        gate_m: float = 0.05,
        max_gate_m: float = 0.12,
        min_hits: int = 2,
        max_tentative_misses: int = 3,
        min_separation_m: float = 0.07,
        position_window: int = 40,
        refine_boxes: bool = True,
        offset_smoothing: float = 0.25,
        size_smoothing: float = 0.1,
        border_blend: float = 1.0,
        fill_missing: bool = True,
        max_fill_frames: int = 8,
        min_detection_ratio: float = 0.6,
        border_margin_px: float = 8.0,
        relocalize_sigma_m: float = 0.06,
        relocalize_tol_m: float = 0.02,
        global_search_sigma_m: float = 0.3,
        lost_patience_frames: int = 45,
        vo_weight: float = 0.7,
        max_accel_mps2: float = 3.0,
    ) -> None:
        self.camera = camera
        self.use_images = use_images
        self.frame_rate_hz = frame_rate_hz
        self.gate_m = gate_m
        self.max_gate_m = max_gate_m
        self.min_hits = min_hits
        self.max_tentative_misses = max_tentative_misses
        self.min_separation_m = min_separation_m
        self.position_window = position_window
        self.refine_boxes = refine_boxes
        self.offset_smoothing = offset_smoothing
        self.size_smoothing = size_smoothing
        self.border_blend = border_blend
        self.fill_missing = fill_missing
        self.max_fill_frames = max_fill_frames
        self.min_detection_ratio = min_detection_ratio
        self.border_margin_px = border_margin_px
        self.relocalize_sigma_m = relocalize_sigma_m
        self.relocalize_tol_m = relocalize_tol_m
        self.global_search_sigma_m = global_search_sigma_m
        self.lost_patience_frames = lost_patience_frames
        self.vo_weight = vo_weight
        self.max_accel_mps2 = max_accel_mps2
        self.map = PlantMap()
        self.T_field_robot = Pose2D.identity()
        self.sigma_m = 0.0
        self.frame = 0
        self._next_id = 1
        self._velocity = Pose2D.identity()  # per-second body motion (x, y, yaw rates)
        self._t_prev: float | None = None
        self._prev_odom: Odometry | None = None
        self._vo: ImageEgoMotion | None = None
        self._lost_frames = 0
        self._blind_frames = 0
        self._residual_m = 0.0
        self._median_cache: tuple[int, NDArray[np.float64]] | None = None
        self._local: tuple[int, float, float, NDArray[np.int64], int] | None = None
        self.last_pose = PoseEstimate(self.T_field_robot, 0.0, 0, "init", False)

    # ------------------------------------------------------------------ geometry
    def _camera_for(self, width: int, height: int) -> Camera:
        if self.camera is None:
            self.camera = Camera.nadir(height_m=1.5, width_px=width, height_px=height, fx_px=1280.0)
            log.info("fieldmap: no camera given; assuming a downward camera at 1.5 m, fx 1280 px")
        return self.camera

    # ------------------------------------------------------------------ prediction
    def _predict(self, image: NDArray[np.uint8] | None, odometry: Odometry | None, dt_s: float,
                 det_xyxy: NDArray[np.float64]) -> tuple[Pose2D, str, float]:
        """Predicted ``T_prev_curr``, its source, and the uncertainty it adds (m)."""
        if image is None and odometry is None and self._prev_odom is None:
            return self._constant_velocity(dt_s)
        vo = EgoMotion.failed("no image", "image")
        if image is not None and self.use_images and self.camera is not None:
            if self._vo is None:
                self._vo = ImageEgoMotion(self.camera)
            vo = self._vo.update(image, exclude_xyxy=det_xyxy)
        od = odometry_delta(self._prev_odom, odometry)
        if odometry is not None:
            self._prev_odom = odometry
        if vo.ok and od.ok:
            w = self.vo_weight
            a, b = vo.T_prev_curr, od.T_prev_curr
            delta = Pose2D(w * a.x_m + (1 - w) * b.x_m, w * a.y_m + (1 - w) * b.y_m,
                           w * a.yaw_rad + (1 - w) * b.yaw_rad)
            return delta, "image+odometry", 0.001 + 0.01 * math.hypot(delta.x_m, delta.y_m)
        if vo.ok:
            d = vo.T_prev_curr
            return d, "image", 0.001 + 0.02 * math.hypot(d.x_m, d.y_m)
        if od.ok:
            d = od.T_prev_curr
            return d, "odometry", 0.001 + 0.03 * math.hypot(d.x_m, d.y_m)
        return self._constant_velocity(dt_s)

    def _constant_velocity(self, dt_s: float) -> tuple[Pose2D, str, float]:
        v = self._velocity
        if self._blind_frames > 15:  # long without any evidence: do not extrapolate a stale velocity
            v = Pose2D(v.x_m * 0.9, v.y_m * 0.9, v.yaw_rad * 0.9)
            self._velocity = v
        d = Pose2D(v.x_m * dt_s, v.y_m * dt_s, v.yaw_rad * dt_s)
        return d, "constant-velocity", 0.004 + 0.1 * math.hypot(d.x_m, d.y_m)

    # ------------------------------------------------------------------ main step
    def update(
        self,
        detections: Detections,
        image: NDArray[np.uint8] | None = None,
        odometry: Odometry | None = None,
        t_s: float | None = None,
    ) -> Tracks:
        """Track one frame; see :class:`rowsight.track.base.Tracker`."""
        self.frame += 1
        frame = self.frame
        if image is not None:
            H, W = image.shape[:2]
        elif self.camera is not None:
            W, H = self.camera.intrinsics.size
        else:
            W, H = 810, 1080
        cam = self._camera_for(W, H)
        t = float(t_s) if t_s is not None else (frame - 1) / self.frame_rate_hz
        dt = (t - self._t_prev) if self._t_prev is not None else 1.0 / self.frame_rate_hz
        dt = dt if dt > 0 else 1.0 / self.frame_rate_hz
        self._t_prev = t

        delta, source, sigma_add = self._predict(image, odometry, dt, detections.xyxy)
        T_prev = self.T_field_robot
        T_pred = T_prev @ delta if frame > 1 else T_prev
        sigma = self.sigma_m + sigma_add if frame > 1 else 0.0

        xyxy = detections.xyxy
        n_det = len(xyxy)
        centers = (xyxy[:, 0:2] + xyxy[:, 2:4]) * 0.5
        g_robot = cam.pixel_to_ground(centers) if n_det else np.zeros((0, 2))
        valid_g = np.isfinite(g_robot).all(axis=1)
        sizes = xyxy[:, 2:4] - xyxy[:, 0:2]
        # a box is cut by the border when it reaches within the margin (widened for noisy detectors), or
        # when it is near the border and much smaller than a typical plant along the border's normal
        margin = max(self.border_margin_px, self._residual_m / cam.metres_per_pixel())
        edges = border_flags(xyxy, W, H, margin)
        if n_det and self.map.n:
            med = self._median_size()
            near = border_flags(xyxy, W, H, 3.0 * margin)
            small_x, small_y = sizes[:, 0] < 0.7 * med[0], sizes[:, 1] < 0.7 * med[1]
            edges = edges | (near & np.column_stack([small_x, small_y, small_x, small_y]))
        clipped = edges.any(axis=1) if n_det else np.zeros(0, bool)
        full = ~clipped & valid_g

        m = self.map
        if m.n > 64 and frame % 16 == 0 and (~m.alive[: m.n]).sum() > m.n // 4:
            m.compact()  # drop dead candidates (rows are renumbered; nothing refers to them across frames)
            self._local = None
        rows = np.flatnonzero(m.alive[: m.n])
        # ---- relocalise when the pose is too uncertain for local matching
        lost = False
        if sigma > self.relocalize_sigma_m and m.n:
            conf = rows[m.ids[rows] >= 0]
            if len(conf) and full.sum() >= 2:
                if sigma > self.global_search_sigma_m:
                    # long blind (no images, no odometry): the robot may have turned anywhere
                    rel = relocalize_any_heading(g_robot[full], m.xy_field_m[conf], (T_pred.x_m, T_pred.y_m),
                                                 search_radius_m=min(3.0 * sigma + 1.0, 8.0),
                                                 tol_m=self.relocalize_tol_m)
                else:
                    rel = relocalize(g_robot[full], m.xy_field_m[conf], T_pred,
                                     search_radius_m=min(3.0 * sigma + 0.1, 5.0), tol_m=self.relocalize_tol_m,
                                     yaw_offsets_rad=(0.0, -0.03, 0.03, -0.07, 0.07))
                if rel.ok:
                    T_pred, sigma = rel.T_field_robot, 0.01
                    source += "+relocalized"
                elif rel.reason != "no map nearby":
                    lost = True  # seen plants, near mapped ones, but cannot tell which: no new ids for now
        base_gate = max(self.gate_m, 3.0 * self._residual_m)
        gate = min(base_gate + 2.0 * sigma, self.max_gate_m)

        # ---- candidates: live map plants predicted near the view
        cand = np.zeros(0, dtype=np.int64)
        if len(rows):
            fp_r = math.hypot(W, H) * cam.metres_per_pixel()
            local = self._local_rows(rows, T_pred, fp_r + 1.3)
            near = local[np.linalg.norm(m.xy_field_m[local] - [T_pred.x_m, T_pred.y_m], axis=1) < fp_r + 0.3]
            cand = near[np.isfinite(m.xy_field_m[near]).all(axis=1) & m.alive[near]]

        def project(T: Pose2D, r: NDArray[np.int64]) -> NDArray[np.float64]:
            return cam.field_to_pixel(m.xy_field_m[r], T)

        det_to_row = np.full(n_det, -1, dtype=np.int64)
        T_corr = T_pred
        n_reg = 0
        mpp = cam.metres_per_pixel()
        if len(cand) and n_det:
            for _ in range(2):  # associate, correct the pose, associate again with the corrected pose
                cand_px = project(T_corr, cand)
                pred = self._predicted_boxes(cand, cand_px)
                sw = np.where(m.n_size[cand] >= 3, 0.25, 0.0)
                cost = box_cost(xyxy, edges, pred, sw) * mpp
                cost[~valid_g] = np.inf
                # confirmed plants are preferred over tentatives at equal cost
                cost = cost + np.where(m.ids[cand] >= 0, 0.0, 0.25 * self.gate_m)[None, :]
                a = assign(cost, max_cost=gate)
                match_cost = cost[a.rows, a.cols]
                det_to_row[:] = -1
                det_to_row[a.rows] = cand[a.cols]
                mr = cand[a.cols]
                # while the pose is uncertain only confirmed plants may anchor it: candidates created in
                # that state sit wherever the uncertain pose put them
                anchor = (m.ids[mr] >= 0) | ((m.hits[mr] >= 2) & (sigma <= self.relocalize_sigma_m))
                ok = full[a.rows] & (m.n_pos[mr] >= 1) & anchor
                src_pts = g_robot[a.rows[ok]]
                dst_pts = m.xy_field_m[mr[ok]]
                n_reg = len(src_pts)
                if n_reg == 0:
                    break
                w = np.minimum(m.n_pos[mr[ok]], self.position_window).astype(np.float64) + 1.0
                T_before = T_corr
                if n_reg >= 3:
                    T_corr = fit_rigid_2d(src_pts, dst_pts, w)
                else:  # one or two plants: fit the translation, keep the predicted heading
                    T_corr = translate_fit(T_pred, src_pts, dst_pts, w)
                moved = math.hypot(T_corr.x_m - T_before.x_m, T_corr.y_m - T_before.y_m)
                if moved + abs(T_corr.yaw_rad - T_before.yaw_rad) * 0.6 < 0.5 * self.gate_m:
                    break  # the association cannot change: skip the second pass
                gate = min(base_gate + 2.0 * (0.005 if n_reg >= 3 else 0.02), self.max_gate_m)
        cand_px = project(T_corr, cand)
        px_now = np.full((m.n + n_det, 2), np.nan)  # pixel position of each row's plant now (for the report)
        px_now[cand] = cand_px
        vis = visible_fraction(self._predicted_boxes(cand, cand_px), W, H)
        is_matched = np.zeros(m.n, dtype=bool)
        is_matched[det_to_row[det_to_row >= 0]] = True
        # plants known only from partial views have uncertain centres: a full view nearby takes them over
        soft = np.flatnonzero((m.n_pos[cand] == 0) & ~is_matched[cand])
        free = np.flatnonzero((det_to_row < 0) & full)
        if len(soft) and len(free):
            cand_r = T_corr.inverse().apply(m.xy_field_m[cand[soft]])
            dist = np.linalg.norm(g_robot[free][:, None, :] - cand_r[None, :, :], axis=2)
            # at most half a plant away: a false positive beside the plant must not take it over
            soft_gate = min(self.max_gate_m, 0.5 * float(np.mean(self._median_size())) * mpp)
            a = assign(dist, max_cost=soft_gate)
            det_to_row[free[a.rows]] = cand[soft[a.cols]]
            is_matched[cand[soft[a.cols]]] = True

        # ---- pose bookkeeping
        if n_reg >= 3:
            sigma = 0.005
        elif n_reg > 0:
            sigma = min(sigma, 0.02)
        self._blind_frames = 0 if n_reg or source.startswith(("image", "odometry")) else self._blind_frames + 1
        if frame > 1 and (n_reg > 0 or source != "constant-velocity"):
            meas = T_prev.inverse() @ T_corr
            v = self._velocity
            # a robot cannot change its speed faster than max_accel_mps2: clamp what one frame may do
            dv = self.max_accel_mps2 * dt
            self._velocity = Pose2D(
                v.x_m + min(max(meas.x_m / dt - v.x_m, -dv), dv),
                v.y_m + min(max(meas.y_m / dt - v.y_m, -dv), dv),
                v.yaw_rad + min(max(meas.yaw_rad / dt - v.yaw_rad, -4 * dv), 4 * dv),
            )
        self.T_field_robot = T_corr
        self.sigma_m = sigma
        if n_reg >= 3:  # track the typical association residual: noisy detectors widen the gate
            med_cost = float(np.sort(match_cost)[len(match_cost) // 2])
            self._residual_m += 0.05 * (med_cost - self._residual_m)
        # patience counts frames seen while lost (blind frames do not use it up)
        self._lost_frames = (self._lost_frames + (1 if n_det else 0)) if lost else 0
        trusted = n_reg >= 2 or (n_reg >= 1 and sigma < 0.03) or (frame == 1)

        # ---- update matched plants (rows are unique: the assignment is one-to-one)
        g_field = T_corr.apply(g_robot) if n_det else np.zeros((0, 2))
        mi = np.flatnonzero(det_to_row >= 0)
        mr = det_to_row[mi]
        fi, fr = mi[full[mi]], mr[full[mi]]
        if len(fi):
            k = np.minimum(m.n_pos[fr], self.position_window - 1) + 1
            m.xy_field_m[fr] += (g_field[fi] - m.xy_field_m[fr]) / k[:, None]
            m.n_pos[fr] += 1
            first = m.n_size[fr] == 0
            ks = np.minimum(m.n_size[fr] + 1, max(1, round(1.0 / self.size_smoothing)))
            ema = m.size_px[fr] + (sizes[fi] - m.size_px[fr]) / ks[:, None]
            m.size_px[fr] = np.where(first[:, None], sizes[fi], ema)
            m.n_size[fr] += 1
            proj = cam.field_to_pixel(m.xy_field_m[fr], T_corr)
            px_now[fr] = proj
            m.offset_px[fr] += self.offset_smoothing * (centers[fi] - proj - m.offset_px[fr])
        pi = mi[~full[mi]]
        pr = det_to_row[pi]
        guess = m.n_pos[pr] == 0  # only partial views so far: re-infer the centre from the visible edges
        if guess.any():
            m.xy_field_m[pr[guess]] = T_corr.apply(
                inferred_ground(cam, xyxy[pi[guess]], edges[pi[guess]], m.size_px[pr[guess]]))
        m.hits[mr] += 1
        m.misses[mr] = 0
        m.filled[mr] = 0
        m.last_frame[mr] = frame
        m.offset_px[cand[~is_matched[cand]]] *= 1.0 - self.offset_smoothing * 0.5  # (far plants: see below)

        # ---- misses, in-view counts, tentative deaths
        in_view = cand[vis >= 0.6] if trusted else np.zeros(0, np.int64)
        missed = in_view[~is_matched[in_view]]
        m.in_view[in_view] += 1
        m.misses[missed] += 1
        dead = missed[(m.ids[missed] < 0) & (m.misses[missed] > self.max_tentative_misses)]
        m.alive[dead] = False
        # tentatives not seen for a long while (left the view before confirmation) are dropped too
        if frame % 16 == 0:  # whole-map housekeeping now and then (the map can hold thousands of plants)
            stale = rows[(m.ids[rows] < 0) & (frame - m.last_frame[rows] > 2 * self.max_tentative_misses + 2)]
            m.alive[stale] = False
            away = rows[frame - m.last_frame[rows] > 30]
            m.offset_px[away] = 0.0  # a plant back after a long absence starts from the map's projection

        # ---- new candidates from unmatched detections
        new = np.flatnonzero((det_to_row < 0) & valid_g)
        if len(new):
            med = self._median_size()
            part = new[~full[new]]
            xy_new = g_field[new].copy()
            size_new = sizes[new].astype(np.float64)
            if len(part):
                sel = ~full[new]
                xy_new[sel] = T_corr.apply(inferred_ground(cam, xyxy[part], edges[part],
                                                                 np.tile(med, (len(part), 1))))
                size_new[sel] = med
            known_xy = m.xy_field_m[cand[m.alive[cand]]]  # plants near the view (a new plant lies there)
            for k_new, di in enumerate(new):
                xy = xy_new[k_new]
                if len(known_xy) and (np.abs(known_xy - xy).max(axis=1) < self.min_separation_m).any() and (
                        np.linalg.norm(known_xy - xy, axis=1) < self.min_separation_m).any():
                    continue  # a fragment or duplicate of a known plant: never a new one
                det_to_row[di] = m.add(xy, size_new[k_new], frame, position_known=bool(full[di]))
                known_xy = np.vstack([known_xy, xy[None]])

        # ---- confirm candidates that have been seen enough
        withhold = lost and self._lost_frames <= self.lost_patience_frames
        if not withhold:
            seen = np.unique(det_to_row[det_to_row >= 0])  # only plants matched or created this frame
            ready = seen[(m.ids[seen] < 0) & (m.hits[seen] >= self.min_hits) & m.alive[seen]]
            for r in ready:
                m.ids[r] = self._next_id
                self._next_id += 1

        self.last_pose = PoseEstimate(T_corr, sigma, n_reg, source, lost)
        return self._report(cam, det_to_row, detections, W, H, trusted, cand, vis, px_now)

    # ------------------------------------------------------------------ output
    def _report(self, cam: Camera, det_to_row: NDArray[np.int64], detections: Detections, W: int, H: int,
                trusted: bool, cand: NDArray[np.int64], vis: NDArray[np.float64],
                px_now: NDArray[np.float64]) -> Tracks:
        m = self.map
        frame = self.frame
        di = np.flatnonzero(det_to_row >= 0)
        rows = det_to_row[di]
        keep = m.ids[rows] >= 0
        di, rows = di[keep], rows[keep]
        d_arr = di.astype(np.int64)
        r_arr = rows.astype(np.int64)
        if self.fill_missing and trusted and len(cand):
            # confirmed plants the detector missed this frame, predicted well inside the image
            c = cand[(vis >= 0.6) & (m.ids[cand] >= 0) & (m.last_frame[cand] != frame) & (m.n_size[cand] >= 3)]
            ratio = m.hits[c] / np.maximum(m.in_view[c], 1)
            c = c[(ratio >= self.min_detection_ratio) & (m.filled[c] < self.max_fill_frames)
                  & (m.hits[c] >= self.min_hits + 1)]
            if len(c):
                m.filled[c] += 1
                r_arr = np.concatenate([r_arr, c])
                d_arr = np.concatenate([d_arr, np.full(len(c), -1, dtype=np.int64)])
        if len(r_arr) == 0:
            return Tracks.empty()
        xy = m.xy_field_m[r_arr]
        px = px_now[r_arr]
        boxes = self._predicted_boxes(r_arr, px)
        use_det = d_arr >= 0
        det_boxes = detections.xyxy[np.maximum(d_arr, 0)]
        refine = (m.n_size[r_arr] >= 3) if self.refine_boxes else np.zeros(len(r_arr), dtype=bool)
        final = np.where((use_det & ~refine)[:, None], det_boxes, boxes)
        # at the image border the detection's partial box is more exact than the map's clipped box
        at_border = use_det & refine & touches_border(det_boxes, W, H, self.border_margin_px)
        final[at_border] = (1 - self.border_blend) * final[at_border] + self.border_blend * det_boxes[at_border]
        np.clip(final, 0.0, np.array([W, H, W, H], dtype=np.float64), out=final)
        sel = (final[:, 2] - final[:, 0] >= 1.0) & (final[:, 3] - final[:, 1] >= 1.0)
        scores = np.where(use_det, detections.scores[np.maximum(d_arr, 0)], 0.5)
        radius = 0.25 * (m.size_px[r_arr, 0] + m.size_px[r_arr, 1]) * cam.metres_per_pixel()
        return Tracks(
            ids=m.ids[r_arr][sel],
            xyxy=final[sel],
            scores=scores[sel],
            det_index=d_arr[sel],
            xy_field_m=xy[sel],
            data={"radius_m": radius[sel], "hits": m.hits[r_arr][sel], "filled": (~use_det)[sel]},
        )

    # ------------------------------------------------------------------ helpers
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
        if self._median_cache is None or self.frame - self._median_cache[0] >= 16:
            m = self.map
            known = m.n_size[: m.n] > 0
            med = np.median(m.size_px[: m.n][known], axis=0) if known.any() else np.array([100.0, 100.0])
            self._median_cache = (self.frame, med)
        return self._median_cache[1]

    def _predicted_boxes(self, rows: NDArray[np.int64], px: NDArray[np.float64]) -> NDArray[np.float64]:
        px = px + self.map.offset_px[rows]
        size = self.map.size_px[rows].copy()
        unknown = ~np.isfinite(size).all(axis=1)
        if unknown.any():
            size[unknown] = self._median_size()
        half = size * 0.5
        return np.concatenate([px - half, px + half], axis=1) if len(rows) else np.zeros((0, 4))

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume this tracker in the same field frame (JSON-serialisable).

        The image ego-motion keeps the previous image; after :meth:`load_state_dict` call :meth:`prime` with
        the last processed frame's image and detections to continue exactly as an uninterrupted run would.
        """
        odo = self._prev_odom
        return {
            "version": 1,
            "frame": self.frame,
            "next_id": self._next_id,
            "pose": list(self.T_field_robot.as_tuple()),
            "sigma_m": self.sigma_m,
            "velocity": list(self._velocity.as_tuple()),
            "t_prev": self._t_prev,
            "prev_odom": None if odo is None else [*odo.T_odom_robot.as_tuple(),
                                                    None if math.isnan(odo.speed_mps) else odo.speed_mps],
            "lost_frames": self._lost_frames,
            "blind_frames": self._blind_frames,
            "residual_m": self._residual_m,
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
                drops the motion history, so the first frames re-localise against the map.
        """
        self.frame = int(state["frame"])
        self._next_id = int(state["next_id"])
        self.T_field_robot = Pose2D(*state["pose"])
        self.map = PlantMap.from_state(state["map"])
        self._local = None
        self._lost_frames = int(state.get("lost_frames", 0))
        self._blind_frames = int(state.get("blind_frames", 0))
        self._residual_m = float(state.get("residual_m", 0.0))
        mc = state.get("median_cache")
        self._median_cache = None if mc is None else (int(mc[0]), np.asarray(mc[1], dtype=np.float64))
        if resume_sigma_m is None:
            self.sigma_m = float(state.get("sigma_m", 0.0))
            self._velocity = Pose2D(*state.get("velocity", (0.0, 0.0, 0.0)))
            self._t_prev = state.get("t_prev")
            po = state.get("prev_odom")
            self._prev_odom = None if po is None else Odometry(Pose2D(*po[:3]), float(po[3]) if po[3] is not None
                                                                else math.nan)
        else:
            self.sigma_m = max(float(state.get("sigma_m", 0.0)), resume_sigma_m)
            self._velocity = Pose2D.identity()
            self._t_prev = None
            self._prev_odom = None
        if self._vo is not None:
            self._vo.reset()

    def prime(self, image: NDArray[np.uint8] | None, detections: Detections | None = None) -> None:
        """Give the image ego-motion the previous frame after a resume (no tracking happens)."""
        if image is None or not self.use_images:
            return
        H, W = image.shape[:2]
        cam = self._camera_for(W, H)
        if self._vo is None:
            self._vo = ImageEgoMotion(cam)
        self._vo.update(image, exclude_xyxy=None if detections is None else detections.xyxy)


TRACKERS.register("fieldmap", config=FieldMapTrackerConfig)(FieldMapTracker)
