"""The field-map tracker's motion model: the robot's body velocity, with its uncertainty.

The velocity (per second, in the robot frame: forward, left, yaw rate) is estimated by a small Kalman
filter per component: each registered frame measures the pose change, the process noise is the largest
plausible acceleration. At the start of a run (and after a resume of a live robot) the velocity is unknown:
its uncertainty is the largest plausible speed, so the first frames search the whole range a robot could
have moved instead of assuming it stood still.
"""

from __future__ import annotations

import math
from typing import Any

from rowsight.core.transforms import Pose2D
from rowsight.track.egomotion import EgoMotion
from rowsight.track.fieldmap.config import MotionConfig

#: Position noise (m) every prediction adds, whatever its source (vibration, unmodelled slip).
_BASE_NOISE_M = 0.001
#: Relative error of a predicted translation, by source (image ego-motion, wheel odometry, both fused).
_REL_ERROR = {"image": 0.02, "odometry": 0.03, "image+odometry": 0.01}
#: Frames without any evidence of motion after which the constant-velocity guess decays towards standing.
_BLIND_DECAY_AFTER = 15
_BLIND_DECAY = 0.9


class MotionModel:
    """Body velocity and its standard deviations; predicts the pose change of the next frame.

    Args:
        config: The motion settings (speed and acceleration limits).
    """

    def __init__(self, config: MotionConfig) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        """Forget the velocity: standing still, with the full plausible range as its uncertainty."""
        self.velocity = Pose2D.identity()
        self.sigma_v_mps = self.config.max_speed_mps
        self.sigma_w_rad_s = self.config.max_yaw_rate_rad_s

    @property
    def known(self) -> bool:
        """Whether the velocity has been measured (its uncertainty is well below the speed limit)."""
        return self.sigma_v_mps < 0.25 * self.config.max_speed_mps

    def constant_velocity(self, dt_s: float, blind_frames: int) -> tuple[Pose2D, float]:
        """The pose change over *dt_s* at the current velocity, and the position uncertainty it adds (m).

        After ``_BLIND_DECAY_AFTER`` frames without evidence the velocity decays (a stale velocity is not
        extrapolated for ever).
        """
        v = self.velocity
        if blind_frames > _BLIND_DECAY_AFTER:
            v = self.velocity = Pose2D(v.x_m * _BLIND_DECAY, v.y_m * _BLIND_DECAY, v.yaw_rad * _BLIND_DECAY)
        d = Pose2D(v.x_m * dt_s, v.y_m * dt_s, v.yaw_rad * dt_s)
        step = math.hypot(d.x_m, d.y_m)
        return d, 0.004 + 0.1 * step + self.sigma_v_mps * dt_s

    def measured(self, ego: EgoMotion) -> tuple[Pose2D, float]:
        """A measured pose change (image or odometry) and the uncertainty it adds (m)."""
        d = ego.T_prev_curr
        return d, _BASE_NOISE_M + _REL_ERROR.get(ego.source, 0.03) * math.hypot(d.x_m, d.y_m)

    def fuse(self, image: EgoMotion, odometry: EgoMotion) -> EgoMotion:
        """Weighted mean of image and odometry ego-motion (both ok), weight ``vo_weight`` on the image."""
        w = self.config.vo_weight
        a, b = image.T_prev_curr, odometry.T_prev_curr
        delta = Pose2D(w * a.x_m + (1 - w) * b.x_m, w * a.y_m + (1 - w) * b.y_m,
                       w * a.yaw_rad + (1 - w) * b.yaw_rad)
        return EgoMotion(True, delta, image.inliers, "", "image+odometry")

    def update(self, delta: Pose2D, dt_s: float, sigma_meas_m: float) -> None:
        """Fold a measured pose change over *dt_s* into the velocity (one Kalman step per component).

        Args:
            delta: Measured ``T_prev_curr``.
            dt_s: Time between the two frames (s).
            sigma_meas_m: Standard deviation of the measured pose change (m); the yaw's is taken as
                ``sigma_meas_m / 0.3 m``.
        """
        if dt_s <= 0:
            return
        q_v = self.config.max_accel_mps2 * dt_s
        q_w = 4.0 * self.config.max_accel_mps2 * dt_s
        pv = self.sigma_v_mps ** 2 + q_v ** 2
        pw = self.sigma_w_rad_s ** 2 + q_w ** 2
        rv = (max(sigma_meas_m, 1e-4) * math.sqrt(2.0) / dt_s) ** 2
        rw = (max(sigma_meas_m, 1e-4) / 0.3 * math.sqrt(2.0) / dt_s) ** 2
        kv, kw = pv / (pv + rv), pw / (pw + rw)
        v = self.velocity
        self.velocity = Pose2D(v.x_m + kv * (delta.x_m / dt_s - v.x_m), v.y_m + kv * (delta.y_m / dt_s - v.y_m),
                               v.yaw_rad + kw * (delta.yaw_rad / dt_s - v.yaw_rad))
        self.sigma_v_mps = math.sqrt((1 - kv) * pv)
        self.sigma_w_rad_s = math.sqrt((1 - kw) * pw)

    def grow(self, dt_s: float) -> None:
        """A frame without a measurement: the velocity's uncertainty grows by the process noise."""
        cap_v, cap_w = self.config.max_speed_mps, self.config.max_yaw_rate_rad_s
        self.sigma_v_mps = min(math.hypot(self.sigma_v_mps, self.config.max_accel_mps2 * dt_s), cap_v)
        self.sigma_w_rad_s = min(math.hypot(self.sigma_w_rad_s, 4.0 * self.config.max_accel_mps2 * dt_s), cap_w)

    def state(self) -> dict[str, Any]:
        return {"velocity": list(self.velocity.as_tuple()), "sigma_v_mps": self.sigma_v_mps,
                "sigma_w_rad_s": self.sigma_w_rad_s}

    def load(self, state: dict[str, Any]) -> None:
        self.velocity = Pose2D(*state.get("velocity", (0.0, 0.0, 0.0)))
        self.sigma_v_mps = float(state.get("sigma_v_mps", self.config.max_speed_mps))
        self.sigma_w_rad_s = float(state.get("sigma_w_rad_s", self.config.max_yaw_rate_rad_s))
