"""Monocular visual odometry for a forward camera under the canopy (paper 003, section 3.2.1, and beyond).

Two modes share the front end — FAST corners (threshold 60), pyramidal KLT (15×15 window, 3 levels),
re-detection every 5 frames and frame skipping when too few features survive:

``"paper"`` (faithful): the five-point essential matrix with RANSAC between consecutive frames
    (``cv2.findEssentialMat`` / ``cv2.recoverPose``) and pose chaining ``T_k,0 = T_k-1,0 · T_k,k-1``.
    Monocular, so scale-less: ``recoverPose`` gives a unit translation per frame pair, and the trajectory
    advances :attr:`VOConfig.paper_step_m` per processed frame pair whatever the robot's speed (the paper
    scaled its trajectory to the ground truth by hand). Only its shape is meaningful; evaluate it with the
    Sim(3) alignment of :func:`rowsight.eval.vo.evaluate_vo`.

``"ground"`` (default, beyond the paper): METRIC. Soil features (detected where the image sees the ground
    within ``max_ground_range_m``) are intersected with the ground plane through the calibrated camera height
    and pitch (:mod:`rowsight.nav.vo_ground`). The features that move as one plane between the keyframe (the
    last re-detection) and the current frame are the RANSAC consensus of the ground homography — features
    on plants and weeds, above the ground, fall out — and the planar robot motion is the robust least-squares
    fit of their pixel reprojection, together with the body pitch and roll of both frames (the rover's
    vibration; a prior of ``attitude_sd_deg`` around level keeps them from trading with the translation).
    Optionally the essential matrix's relative rotation (all features, far ones included) joins the fit
    (``fuse_essential_rotation``; off by default, see :class:`MonocularVO`). The scale comes from the camera
    height: no hand-set factor. Poses are chained keyframe to keyframe: ``T_world_curr = T_world_key ·
    T_key_curr``.

Lost tracking (too few tracks, too few ground inliers, no essential matrix) is never an exception: the
step says ``ok=False`` and why, the pose is predicted (ground: constant velocity; paper: held), features
are re-detected on the current frame and tracking restarts from there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from rowsight.core.camera import Camera
from rowsight.core.config import bounded, check_fields
from rowsight.core.errors import ConfigError, InputError
from rowsight.core.transforms import Pose2D, Transform3D
from rowsight.nav.vo_features import detect_fast, track_klt
from rowsight.nav.vo_ground import (
    RefineSettings,
    ground_to_rays,
    plane_ransac,
    rays_to_ground,
    refine_motion,
    tilted,
)
from rowsight.vision.indices import exg

VOMode = Literal["ground", "paper"]
Gray = NDArray[np.uint8]  # a grey image, (H, W) uint8

#: ``VOStep.scale_source`` values.
SCALE_GROUND = "ground plane"
SCALE_NONE = "none (unit steps)"
SCALE_PREDICTED = "constant velocity"
SCALE_HELD = "held"
#: Measured frames before the motion gate (``max_step_change_m``) acts, and rejections in a row after which
#: it yields.
GATE_AFTER = 3


@dataclass(frozen=True)
class VOConfig:
    """Settings of :class:`MonocularVO` (see its docstring for what each does)."""

    mode: VOMode = "ground"
    fast_threshold: int = bounded(60, ge=1, le=255)
    min_fast_threshold: int = bounded(8, ge=1, le=255)
    adaptive_fast: bool = True
    max_features: int = bounded(400, ge=8, le=5000)
    grid: tuple[int, int] = (8, 6)
    klt_window_px: int = bounded(15, ge=5, le=61, unit="px")
    klt_levels: int = bounded(3, ge=1, le=8)
    fb_max_px: float = bounded(0.5, ge=0.0, le=10.0, unit="px")
    redetect_every: int = bounded(5, ge=1, le=1000)
    min_tracked_fraction: float = bounded(0.3, ge=0.0, le=1.0)
    min_tracks: int = bounded(12, ge=5, le=5000)
    essential_threshold_px: float = bounded(1.0, gt=0.0, le=20.0, unit="px")
    essential_iterations: int = bounded(300, ge=10, le=100_000)
    paper_step_m: float = bounded(1.0, gt=0.0, le=100.0, unit="m")
    min_parallax_px: float = bounded(0.5, ge=0.0, le=50.0, unit="px")
    max_ground_range_m: float = bounded(3.0, gt=0.0, le=50.0, unit="m")
    min_ground_inliers: int = bounded(6, ge=3, le=5000)
    estimate_attitude: bool = True
    attitude_sd_deg: float = bounded(0.2, gt=0.0, le=30.0, unit="deg")
    fuse_essential_rotation: bool = False
    essential_rotation_sd_deg: float = bounded(0.5, gt=0.0, le=30.0, unit="deg")
    reproj_threshold_px: float = bounded(2.0, gt=0.0, le=50.0, unit="px")
    vegetation_exg: float = bounded(0.12, ge=0.0, le=2.0)
    vegetation_margin_px: int = bounded(3, ge=0, le=50, unit="px")
    predict_tracks: bool = True
    max_refine_points: int = bounded(120, ge=10, le=5000)
    ground_feature_share: float = bounded(0.7, ge=0.0, le=1.0)
    report_attitude: bool = False
    motion_prior_sd_m: float = bounded(0.01, ge=0.0, le=10.0, unit="m")
    motion_prior_sd_deg: float = bounded(0.5, ge=0.0, le=90.0, unit="deg")
    equalize: bool = True
    max_step_change_m: float = bounded(0.1, ge=0.0, le=100.0, unit="m")

    def __post_init__(self) -> None:
        check_fields(self)
        if self.mode not in ("ground", "paper"):
            raise ConfigError(f"VOConfig.mode: expected 'ground' or 'paper', got {self.mode!r}")
        if len(self.grid) != 2 or min(self.grid) < 1:
            raise ConfigError(f"VOConfig.grid: expected two positive cell counts (columns, rows), got {self.grid!r}")


@dataclass(frozen=True)
class VOStep:
    """What one frame did to the odometry.

    Attributes:
        T_world_robot: Robot base_link pose in the odometry frame (the robot's pose at the first frame is
            the identity), metres (ground mode) or unit steps (paper mode).
        t_s: The frame's time stamp, seconds.
        ok: Whether this frame's motion was measured (``False``: predicted or held, see *reason*).
        reason: Why not ok (``"too few tracks (8 of 300)"``), or a note (``"initialised"``); empty when fine.
        n_tracks: Features tracked into this frame.
        inliers: Features supporting the motion (ground RANSAC and reprojection, or essential matrix).
        scale_source: Where the translation's scale came from: ``"ground plane"``, ``"none (unit steps)"``,
            ``"constant velocity"`` (lost, predicted) or ``"held"``.
        redetected: Whether features were detected anew on this frame.
        pitch_rad: Estimated body pitch (ground mode with attitude estimation), else 0.
        roll_rad: Estimated body roll, else 0.
    """

    T_world_robot: Transform3D
    t_s: float
    ok: bool
    reason: str = ""
    n_tracks: int = 0
    inliers: int = 0
    scale_source: str = SCALE_GROUND
    redetected: bool = False
    pitch_rad: float = 0.0
    roll_rad: float = 0.0

    @property
    def pose2d(self) -> Pose2D:
        """The planar pose ``(x, y, yaw)`` of :attr:`T_world_robot`."""
        T = self.T_world_robot
        return Pose2D(float(T.t_m[0]), float(T.t_m[1]), math.atan2(T.R[1, 0], T.R[0, 0]))


@dataclass
class _Track:
    """Tracking state between frames (internal)."""

    pyr: Gray                                 # the last frame, tracked from
    pts: NDArray[np.float32]                  # current positions (N, 2) px
    key_xn: NDArray[np.float64]               # normalised rays at the keyframe (N, 2)
    key_ground: NDArray[np.float64]           # ground points at the keyframe, robot metres (N, 2), NaN if none
    key_pts: NDArray[np.float32]              # positions at the keyframe (N, 2) px
    T_world_key: Pose2D
    key_tilt: tuple[float, float]
    n_key: int
    since_key: int = 0
    tilt: tuple[float, float] = (0.0, 0.0)
    T_key_curr: Pose2D = field(default_factory=Pose2D.identity)


class MonocularVO:
    """Visual odometry of one forward camera; call :meth:`process` once per frame, in time order.

    Args:
        config: :class:`VOConfig`:

            * ``mode`` — ``"ground"`` (metric, default) or ``"paper"`` (essential matrix, scale-less).
            * ``fast_threshold`` (60, the paper) / ``min_fast_threshold`` / ``adaptive_fast`` — FAST's
              threshold; with ``adaptive_fast`` it is halved down to the minimum while fewer than a quarter
              of ``max_features`` corners are found (the paper's 60 finds few on smooth rendered soil).
            * ``max_features`` and ``grid`` — corners kept, the strongest per grid cell. More features cost
              KLT time linearly and steady the fit. ``ground_feature_share`` (ground mode) — the part of them
              detected where the image sees the soil within ``max_ground_range_m``, the rest elsewhere
              (plants and the far corridor, for the essential matrix's rotation).
            * ``klt_window_px`` (15), ``klt_levels`` (3) — the pyramidal KLT; ``fb_max_px`` — forward-backward
              check (0 disables it and halves tracking time).
            * ``redetect_every`` (5, the paper) — frames between re-detections; the ground mode measures its
              motion from the keyframe (the last re-detection), so raising it lowers drift until tracks thin.
            * ``min_tracked_fraction`` and ``min_tracks`` — frame skipping: when fewer tracks survive, the
              frame's motion is predicted and features are re-detected.
            * ``essential_threshold_px`` / ``essential_iterations`` — RANSAC of the essential matrix; ``paper_step_m`` —
              paper mode's translation per frame pair; ``min_parallax_px`` — median flow below which the
              essential matrix is not trusted (no baseline).
            * ``max_ground_range_m`` — ground points farther than this are not used for scale (their
              position is too sensitive to pitch);
              ``min_ground_inliers`` — fewer agreeing soil features and the frame is lost.
            * ``estimate_attitude`` / ``attitude_sd_deg`` — estimate body pitch and roll per frame with a
              prior of this spread around the calibration (lower: trust the mount; higher: follow bumps).
            * ``fuse_essential_rotation`` / ``essential_rotation_sd_deg`` — add the essential matrix's relative
              rotation (all features, plants included) to the fit with this spread. Off by default: on the
              tuning seeds the five-point rotation of these mostly planar, low-parallax views was less
              precise than the ground fit alone and cost 40 % of the time.
            * ``reproj_threshold_px`` — the robust loss scale and inlier threshold of the refinement;
              ``max_refine_points`` — the refinement uses at most this many soil features (evenly thinned).
            * ``predict_tracks`` — start KLT where the constant-velocity motion puts each feature (ground
              features through the ground plane, others as if at infinity): follows fast motion with the
              paper's small window.
            * ``motion_prior_sd_m`` / ``motion_prior_sd_deg`` — a constant-velocity prior on each frame's
              motion with this spread per frame (0 disables it): steadies frames with few soil features;
              raising it follows harder accelerations.
            * ``equalize`` — contrast-limited histogram equalisation (CLAHE) of the grey image before
              detection and tracking (dark soil, dusk).
            * ``max_step_change_m`` — a measured motion whose translation differs from the last measured
              frame's by more than this is implausible (a dropped stretch, a repeated or mislabelled frame, a
              fit on a moving leaf) and is treated as lost: the frame is predicted instead. The limit is on the
              step in metres, not on the speed, because the steps' noise is in metres whatever the frame rate
              (a speed limit would reject most frames of a 60 fps camera); 0.1 m is a speed change of 1 m/s in
              one frame at 10 fps. The gate needs :data:`GATE_AFTER` measured frames first, and yields after
              :data:`GATE_AFTER` rejections in a row (the motion did change, or the last one was wrong).
              0 disables it; lower rejects more.
            * ``vegetation_exg`` / ``vegetation_margin_px`` — soil features are not detected on vegetation
              (chromatic excess green ``2g − r − b`` above the threshold) nor within the margin of it: weeds,
              leaves and stalks stand above the ground, so their rays meet the ground plane too far away and
              read the motion too long (on the low-pitch tuning seeds 29 % of the soil inliers were on plants
              and the scale came out 3.4 % long at worst; 0.7 % with the mask). 0 disables it; lowering it
              excludes more (dry, yellow plants), raising it keeps greenish soil.
            * ``report_attitude`` — include the estimated body pitch and roll in ``T_world_robot`` (the
              position stays on the ground, ``z = 0``); ``False`` gives planar poses.
        camera: The calibrated forward camera (its image size must match the frames).
    """

    def __init__(self, config: VOConfig, camera: Camera) -> None:
        self.config = config
        self.camera = camera
        self._state: _Track | None = None
        self._velocity = Pose2D.identity()  # last measured per-frame motion (constant-velocity prediction)
        self._measured = 0  # frames measured since the start (the motion gate's warm-up)
        self._gated = 0  # motion-gate rejections in a row
        self._paper_pose = Transform3D.identity()
        self._focal = 0.5 * (camera.intrinsics.fx_px + camera.intrinsics.fy_px)
        self._mask: NDArray[np.uint8] | None = None
        self._image_bgr: NDArray[np.uint8] | None = None
        self._clahe = cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8))

    def reset(self) -> None:
        """Forget everything; the next frame starts a new trajectory at the identity."""
        self._state = None
        self._velocity = Pose2D.identity()
        self._measured = self._gated = 0
        self._paper_pose = Transform3D.identity()

    # ------------------------------------------------------------------ public
    def process(self, image_bgr: NDArray[np.uint8], t_s: float) -> VOStep:
        """Add one frame ``(H, W, 3)`` BGR uint8 taken at *t_s* seconds; returns its :class:`VOStep`.

        Raises:
            InputError: The image is not the camera's size or not a BGR uint8 image.
        """
        img = np.asarray(image_bgr)
        w, h = self.camera.intrinsics.size
        if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            raise InputError("image_bgr", "an (H, W, 3) uint8 BGR image", f"{img.dtype} {img.shape}")
        if img.shape[:2] != (h, w):
            raise InputError("image_bgr", f"the calibrated size {w}x{h} px", f"{img.shape[1]}x{img.shape[0]} px")
        self._image_bgr = img
        gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        if self.config.equalize:
            gray = self._clahe.apply(gray)
        cfg = self.config
        pyr = gray  # what the next frame is tracked from
        st = self._state
        if st is None:
            self._state = self._new_key(gray, pyr, Pose2D.identity(), (0.0, 0.0))
            scale = SCALE_NONE if cfg.mode == "paper" else SCALE_GROUND
            return self._step(Pose2D.identity(), t_s, True, "initialised", self._state.n_key, 0, True, scale=scale)
        prev_pts = st.pts
        init = self._predict_pixels(st) if cfg.mode == "ground" and cfg.predict_tracks else None
        pts, good = track_klt(st.pyr, pyr, st.pts, cfg.klt_window_px, cfg.klt_levels, cfg.fb_max_px, init)
        n = int(good.sum())
        few = n < cfg.min_tracked_fraction * st.n_key
        if n < cfg.min_tracks or (few and cfg.mode == "paper"):
            return self._lost(gray, pyr, t_s, f"too few tracks ({n} of {st.n_key})", n)
        st.pyr, st.pts = pyr, pts[good]
        st.key_xn, st.key_ground, st.key_pts = st.key_xn[good], st.key_ground[good], st.key_pts[good]
        st.since_key += 1
        if cfg.mode == "paper":
            return self._paper(gray, pyr, prev_pts[good], t_s)
        return self._ground(gray, pyr, t_s, few)

    # ------------------------------------------------------------------ modes
    def _essential(self, xn_a: NDArray[np.float64], xn_b: NDArray[np.float64]
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64], int] | None:
        """``(R, t, inliers)`` with ``x_b = R x_a + t`` (unit t), or ``None`` when there is no baseline."""
        if len(xn_a) < 5:
            return None
        flow_px = np.median(np.linalg.norm(xn_b - xn_a, axis=1)) * self._focal
        if flow_px < self.config.min_parallax_px:
            return None
        thr = self.config.essential_threshold_px / self._focal
        E, mask = cv2.findEssentialMat(xn_a, xn_b, np.eye(3), method=cv2.RANSAC, prob=0.99, threshold=thr,
                                       maxIters=self.config.essential_iterations)
        if E is None or E.shape != (3, 3):
            return None
        n_in, R, t, _ = cv2.recoverPose(E, xn_a, xn_b, np.eye(3), mask=mask)
        if n_in < 5:
            return None
        return R, t.reshape(3), int(n_in)

    def _paper(self, gray: NDArray[np.uint8], pyr: Gray, prev_pts: NDArray[np.float32],
               t_s: float) -> VOStep:
        st = self._state
        assert st is not None
        cam = self.camera
        sol = self._essential(cam.undistort_pixels(prev_pts), cam.undistort_pixels(st.pts))
        pose = self._paper_pose
        if sol is None:
            reason, inl, ok = "no essential matrix (no parallax)", 0, False
        else:
            R, t, inl = sol
            T_c1_c2 = Transform3D(R, t * self.config.paper_step_m).inverse()  # camera k in camera k-1
            T_rc = cam.T_robot_camera
            pose = pose @ T_rc @ T_c1_c2 @ T_rc.inverse()
            self._paper_pose = pose
            reason, ok = "", True
        redetect = st.since_key >= self.config.redetect_every
        if redetect:
            self._state = self._new_key(gray, pyr, Pose2D.identity(), (0.0, 0.0))
        return VOStep(pose, float(t_s), ok, reason, len(st.pts), inl, SCALE_NONE if ok else SCALE_HELD, redetect)

    def _predict_pixels(self, st: _Track) -> NDArray[np.float32]:
        """Where the tracks should be in the next frame at constant velocity: ground features through the
        ground plane, the others (plants, far corridor) as if at infinity (rotation only)."""
        cam = self.camera
        T_pred = st.T_key_curr @ self._velocity
        T_cam = tilted(cam.T_robot_camera, *st.tilt)
        uv = st.pts.astype(np.float64).copy()
        on = np.all(np.isfinite(st.key_ground), axis=1)
        if on.any():
            xn = ground_to_rays(T_pred.inverse().apply(st.key_ground[on]), T_cam)
            uv[on] = self._xn_to_px(xn)
        off = ~on
        if off.any() and self._velocity.yaw_rad != 0.0:
            c, s = math.cos(-self._velocity.yaw_rad), math.sin(-self._velocity.yaw_rad)
            Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            Rc = T_cam.R.T @ Rz @ T_cam.R
            xn = cam.undistort_pixels(st.pts[off])
            r = np.column_stack([xn, np.ones(len(xn))]) @ Rc.T
            uv[off] = self._xn_to_px(r[:, :2] / np.maximum(r[:, 2:3], 1e-6))
        bad = ~np.all(np.isfinite(uv), axis=1)
        uv[bad] = st.pts[bad]
        return uv.astype(np.float32)

    def _xn_to_px(self, xn: NDArray[np.float64]) -> NDArray[np.float64]:
        """Normalised rays → pixels (with the camera's distortion)."""
        k = self.camera.intrinsics
        if k.has_distortion:
            pts = np.column_stack([xn, np.ones(len(xn))])
            uv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), k.K, k.dist_array)
            return uv.reshape(-1, 2)
        return np.column_stack([k.fx_px * xn[:, 0] + k.cx_px, k.fy_px * xn[:, 1] + k.cy_px])

    def _ground(self, gray: NDArray[np.uint8], pyr: Gray, t_s: float, few: bool = False) -> VOStep:
        st = self._state
        assert st is not None
        cfg, cam = self.config, self.camera
        xn = cam.undistort_pixels(st.pts)
        g_curr = rays_to_ground(xn, tilted(cam.T_robot_camera, *st.tilt))
        rng = cfg.max_ground_range_m
        use = np.all(np.isfinite(st.key_ground), axis=1) & (np.linalg.norm(st.key_ground, axis=1) < rng)
        n = len(st.pts)
        if use.sum() < cfg.min_ground_inliers:
            return self._lost(gray, pyr, t_s, f"too few ground features ({int(use.sum())})", n)
        fit = plane_ransac(st.key_xn[use], xn[use], cfg.reproj_threshold_px / self._focal, st.key_ground[use],
                           g_curr[use])
        if fit is None or fit.inliers.sum() < cfg.min_ground_inliers:
            got = 0 if fit is None else int(fit.inliers.sum())
            return self._lost(gray, pyr, t_s, f"too few ground inliers ({got} of {int(use.sum())})", n)
        R_e = None
        if cfg.fuse_essential_rotation:
            sol = self._essential(st.key_xn, xn)
            if sol is not None:
                R_e = sol[0].T  # R of T_camkey_camcurr
        idx = np.flatnonzero(use)[fit.inliers]
        if len(idx) > cfg.max_refine_points:  # evenly thinned: the solver's time is linear in the features
            idx = idx[np.linspace(0, len(idx) - 1, cfg.max_refine_points).astype(np.int64)]
        prior = st.T_key_curr @ self._velocity if cfg.motion_prior_sd_m > 0 else None
        settings = RefineSettings(self._focal, cfg.reproj_threshold_px, math.radians(cfg.attitude_sd_deg),
                                  cfg.estimate_attitude, math.radians(cfg.essential_rotation_sd_deg),
                                  motion_prior=prior, motion_sd_m=max(cfg.motion_prior_sd_m, 1e-6),
                                  motion_sd_rad=math.radians(max(cfg.motion_prior_sd_deg, 1e-6)))
        mf = refine_motion(st.key_xn[idx], xn[idx], cam.T_robot_camera, fit.T_a_b, st.key_tilt, st.tilt,
                           settings, R_e)
        n_in = int(mf.inliers.sum())
        if n_in < cfg.min_ground_inliers:
            return self._lost(gray, pyr, t_s, f"too few ground inliers after refinement ({n_in})", n)
        motion = st.T_key_curr.inverse() @ mf.T_key_curr
        jump = self._step_jump_m(motion)
        if jump is not None:
            return self._lost(gray, pyr, t_s, f"implausible motion change ({jump:.3f} m from the last step)", n)
        self._velocity = motion
        st.T_key_curr, st.tilt = mf.T_key_curr, mf.tilt
        pose = st.T_world_key @ mf.T_key_curr
        redetect = few or st.since_key >= cfg.redetect_every
        if redetect:
            self._state = self._new_key(gray, pyr, pose, st.tilt)
        return self._step(pose, t_s, True, "", n, n_in, redetect, st.tilt)

    # ------------------------------------------------------------------ helpers
    def _step_jump_m(self, motion: Pose2D) -> float | None:
        """How far *motion* (this frame's) is from the last measured one, metres, when the gate rejects it;
        ``None`` when it passes (and it is counted as measured)."""
        limit = self.config.max_step_change_m
        if limit > 0 and self._measured >= GATE_AFTER and self._gated < GATE_AFTER:
            v = self._velocity
            jump = math.hypot(motion.x_m - v.x_m, motion.y_m - v.y_m)
            if jump > limit:
                self._gated += 1
                return jump
        self._measured += 1
        self._gated = 0
        return None

    def _lost(self, gray: NDArray[np.uint8], pyr: Gray, t_s: float, reason: str,
              n_tracks: int) -> VOStep:
        """Predict this frame's pose, re-detect on it and report why."""
        st = self._state
        assert st is not None
        if self.config.mode == "paper":
            self._state = self._new_key(gray, pyr, Pose2D.identity(), (0.0, 0.0))
            return VOStep(self._paper_pose, float(t_s), False, reason, n_tracks, 0, SCALE_HELD, True)
        pose = st.T_world_key @ st.T_key_curr @ self._velocity
        self._state = self._new_key(gray, pyr, pose, st.tilt)
        return self._step(pose, t_s, False, reason, n_tracks, 0, True, st.tilt, SCALE_PREDICTED)

    def _ground_mask(self) -> NDArray[np.uint8]:
        """Pixels whose ray meets the ground within ``max_ground_range_m`` (255) — where soil features are."""
        if self._mask is None:
            k = self.camera.intrinsics
            vv, uu = np.mgrid[0:k.height_px, 0:k.width_px]
            g = self.camera.pixel_to_ground(np.column_stack([uu.ravel(), vv.ravel()]))
            ok = np.all(np.isfinite(g), axis=1) & (np.linalg.norm(g, axis=1) < self.config.max_ground_range_m)
            self._mask = (ok.reshape(k.height_px, k.width_px) * 255).astype(np.uint8)
        return self._mask

    def _soil_mask(self, image_bgr: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """255 where the pixel is not vegetation (excess green ≤ ``vegetation_exg``, ``vegetation_margin_px``
        away from it): plants stand above the ground, so their features would read too far away."""
        veg = (exg(image_bgr) > self.config.vegetation_exg).astype(np.uint8)
        m = self.config.vegetation_margin_px
        if m > 0:
            veg = cv2.dilate(veg, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * m + 1, 2 * m + 1)))
        return ((1 - veg) * 255).astype(np.uint8)

    def _new_key(self, gray: NDArray[np.uint8], pyr: Gray, T_world_key: Pose2D,
                 tilt: tuple[float, float]) -> _Track:
        cfg, cam = self.config, self.camera
        lo = cfg.min_fast_threshold if cfg.adaptive_fast else None
        if cfg.mode == "ground" and cfg.ground_feature_share > 0:
            n_ground = round(cfg.max_features * cfg.ground_feature_share)
            mask = self._ground_mask()
            off_mask = 255 - mask
            if cfg.vegetation_exg > 0 and self._image_bgr is not None:
                mask = cv2.bitwise_and(mask, self._soil_mask(self._image_bgr))
            on = detect_fast(gray, cfg.fast_threshold, n_ground, cfg.grid, min_threshold=lo, mask=mask)
            off = detect_fast(gray, cfg.fast_threshold, cfg.max_features - n_ground, cfg.grid, min_threshold=lo,
                              mask=off_mask)
            pts = np.vstack([on, off]).astype(np.float32)
        else:
            pts = detect_fast(gray, cfg.fast_threshold, cfg.max_features, cfg.grid, min_threshold=lo)
        xn = cam.undistort_pixels(pts) if len(pts) else np.zeros((0, 2))
        ground = rays_to_ground(xn, tilted(cam.T_robot_camera, *tilt)) if len(pts) else np.zeros((0, 2))
        return _Track(pyr, pts, xn, ground, pts.copy(), T_world_key, tilt, len(pts), 0, tilt)

    def _step(self, pose: Pose2D, t_s: float, ok: bool, reason: str, n: int, inliers: int, redetected: bool,
              tilt: tuple[float, float] = (0.0, 0.0), scale: str = SCALE_GROUND) -> VOStep:
        T = Transform3D.from_pose2d(pose)
        if self.config.report_attitude:
            R = Rotation.from_euler("YX", list(tilt)).as_matrix()
            T = Transform3D(T.R @ R, T.t_m)
        return VOStep(T, float(t_s), ok, reason, n, inliers, scale, redetected, tilt[0], tilt[1])
