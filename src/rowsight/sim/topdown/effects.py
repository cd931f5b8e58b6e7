"""Per-frame photometric effects: illumination drift, shadows, over-exposure, vignetting, blur, noise.

All spatially varying gains (sun, white balance, vignetting, the robot's shadow, moving cloud shadows,
over-exposure) are evaluated on a coarse grid (every 8 px), upsampled once and applied with one
saturating multiply, so clipping of highlights happens the way a sensor clips. Motion blur is a 1-D
box along the image motion; sensor noise is drawn from a pre-computed bank with a random offset per
frame. Every effect is a pure function of the run seed, the frame index and the pose, so frames can be
rendered in any order and give the same bytes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.transforms import Pose2D

_GRID = 8
_NOISE_PAD = 16
_NOISE_BANK = 2


@dataclass(frozen=True)
class EffectParams:
    """Knobs of the photometric effects (see :class:`rowsight.sim.topdown.TopDownSimConfig`)."""

    illumination_variation: float = 0.12
    shadow_strength: float = 0.45
    robot_shadow: bool = True
    cloud_shadows: float = 0.2
    overexposure: float = 0.5
    overexposure_fraction: float = 0.08
    vignetting: float = 0.15
    exposure_time_s: float = 0.005
    noise_sigma: float = 2.0
    white_balance_spread: float = 0.025


class Photometric:
    """The effects of one run.

    Args:
        camera: The camera (the coarse grid is projected on the ground through it).
        params: Effect knobs.
        sun_azimuth_rad: Direction towards the sun in the field frame (the robot's shadow falls opposite).
        duration_s: Length of the run (over-exposure events are placed inside it).
        seed: Seed of every random choice.
    """

    def __init__(
        self, camera: Camera, params: EffectParams, sun_azimuth_rad: float, duration_s: float, seed: int
    ) -> None:
        self.camera, self.p, self.seed = camera, params, int(seed)
        rng = np.random.default_rng([self.seed, 1])
        k = camera.intrinsics
        self.size = (k.width_px, k.height_px)
        gw, gh = math.ceil(k.width_px / _GRID), math.ceil(k.height_px / _GRID)
        self.grid_shape = (gh, gw)
        su, sv = k.width_px / gw, k.height_px / gh  # the scale cv2.resize will use
        uu, vv = np.meshgrid((np.arange(gw) + 0.5) * su - 0.5, (np.arange(gh) + 0.5) * sv - 0.5)
        self._uv = np.column_stack([uu.ravel(), vv.ravel()])
        ground = camera.pixel_to_ground(self._uv)
        self._ground_robot = np.where(np.isfinite(ground), ground, 0.0)
        r2 = ((uu - k.cx_px) ** 2 + (vv - k.cy_px) ** 2) / ((k.width_px / 2) ** 2 + (k.height_px / 2) ** 2)
        self._vignette = (1.0 - params.vignetting * r2).astype(np.float32)
        # Global illumination: three slow sinusoids; a per-run brightness and colour temperature.
        iv = min(1.0, params.illumination_variation / 0.12)
        self._base = 1.0 + float(rng.uniform(-0.1, 0.08)) * iv
        self._illum = [
            (rng.uniform(4.0, 25.0), rng.uniform(0, 2 * math.pi), rng.uniform(0.5, 1.0)) for _ in range(3)
        ]
        self._wb = rng.normal(0.0, params.white_balance_spread, 3) * iv
        self._wb_drift = [(rng.uniform(8.0, 30.0), rng.uniform(0, 2 * math.pi)) for _ in range(3)]
        # Over-exposure events (auto-exposure overshoot): bumps of 0.4-1.2 s covering the asked fraction.
        self._events: list[tuple[float, float]] = []
        if params.overexposure > 0 and params.overexposure_fraction > 0:
            t = float(rng.uniform(0.0, 2.0))
            while t < duration_s:
                length = float(rng.uniform(0.4, 1.2))
                gap = length * (1.0 - params.overexposure_fraction) / params.overexposure_fraction
                t += float(rng.exponential(gap))
                self._events.append((t, length))
                t += length
        # The robot's own shadow: a soft half-plane beyond a line, on the side away from the sun.
        self._sun = float(sun_azimuth_rad)
        self._robot_edge_m = float(rng.uniform(0.2, 0.5))
        self._penumbra_m = float(rng.uniform(0.02, 0.05))
        # Cloud shadows: a few plane waves in the field frame drifting with the wind.
        self._waves = [
            (2.0 * math.pi / rng.uniform(1.5, 5.0), rng.uniform(0, 2 * math.pi), rng.uniform(0, 2 * math.pi))
            for _ in range(4)
        ]
        wind_dir = rng.uniform(0, 2 * math.pi)
        wind = rng.uniform(0.3, 1.5)
        self._wind = (wind * math.cos(wind_dir), wind * math.sin(wind_dir))
        self._cloud_thr = (
            NormalDist().inv_cdf(1.0 - params.cloud_shadows) if 0 < params.cloud_shadows < 1 else 9.0
        )
        # Sensor noise bank.
        W, H = self.size
        self._noise: list[tuple[NDArray[np.uint8], NDArray[np.uint8]]] = []
        for _ in range(_NOISE_BANK if params.noise_sigma > 0 else 0):
            n = rng.standard_normal((H + _NOISE_PAD, W + _NOISE_PAD, 3), dtype=np.float32)
            n *= np.float32(params.noise_sigma)
            np.rint(n, out=n)
            np.clip(n, -255.0, 255.0, out=n)
            # Positive and negative parts: two saturating uint8 ops equal one saturating signed add.
            self._noise.append((np.maximum(n, 0).astype(np.uint8), np.maximum(-n, 0).astype(np.uint8)))

    # --------------------------------------------------------------------------- gain terms
    def global_gain(self, t_s: float) -> float:
        """Brightness factor at time *t_s* (slow drift times over-exposure bumps)."""
        s = sum(a * math.sin(2 * math.pi * t_s / period + ph) for period, ph, a in self._illum)
        s /= sum(a for _, _, a in self._illum)
        g = self._base * (1.0 + self.p.illumination_variation * s)
        for t0, length in self._events:
            if t0 <= t_s <= t0 + length:
                g *= 1.0 + self.p.overexposure * math.sin(math.pi * (t_s - t0) / length) ** 2
        return g

    def _shadow(self, pose: Pose2D, t_s: float) -> NDArray[np.float32]:
        gh, gw = self.grid_shape
        shade = np.zeros(gh * gw, np.float32)
        g = self._ground_robot
        if self.p.robot_shadow:
            a = self._sun - pose.yaw_rad + math.pi  # away from the sun, in the robot frame
            d = g[:, 0] * math.cos(a) + g[:, 1] * math.sin(a) - self._robot_edge_m
            shade = np.maximum(shade, np.clip(0.5 + d / (2 * self._penumbra_m), 0.0, 1.0).astype(np.float32))
        if self.p.cloud_shadows > 0:
            f = pose.apply(g)
            x = f[:, 0] - self._wind[0] * t_s
            y = f[:, 1] - self._wind[1] * t_s
            n = np.zeros(len(g))
            for kk, ang, ph in self._waves:
                n += np.cos(kk * (x * math.cos(ang) + y * math.sin(ang)) + ph)
            n /= math.sqrt(len(self._waves) / 2.0)  # unit variance
            cloud = np.clip((n - self._cloud_thr) / 0.8 + 0.5, 0.0, 1.0)
            shade = np.maximum(shade, (0.75 * cloud * cloud * (3 - 2 * cloud)).astype(np.float32))
        return shade.reshape(gh, gw)

    def gain_map(self, pose: Pose2D, t_s: float) -> NDArray[np.float32]:
        """Coarse ``(gh, gw, 3)`` BGR gain of the frame at *t_s* taken from *pose*."""
        g = self.global_gain(t_s) * self._vignette
        if self.p.shadow_strength > 0 and (self.p.robot_shadow or self.p.cloud_shadows > 0):
            g = g * (1.0 - self.p.shadow_strength * self._shadow(pose, t_s))
        wb = [
            1.0 + self._wb[c] * (1.0 + 0.5 * math.sin(2 * math.pi * t_s / per + ph))
            for c, (per, ph) in enumerate(self._wb_drift)
        ]
        return np.stack([g * wb[0], g * wb[1], g * wb[2]], axis=2).astype(np.float32)

    # --------------------------------------------------------------------------- apply
    def apply(
        self,
        image: NDArray[np.uint8],
        index: int,
        t_s: float,
        pose: Pose2D,
        velocity_px_s: tuple[float, float],
    ) -> NDArray[np.uint8]:
        """Blur, light and add noise to a rendered ground image ``(H, W, 3)`` uint8; returns a new image.

        Args:
            image: The warped, noise-free ground image.
            index: Frame index (seeds the noise offset).
            t_s: Frame time.
            pose: True ``T_field_robot`` (shadows depend on it).
            velocity_px_s: Image motion ``(du/dt, dv/dt)`` of the ground at the image centre, px/s.
        """
        out = _motion_blur(image, velocity_px_s, self.p.exposure_time_s)
        W, H = self.size
        gain = cv2.resize(self.gain_map(pose, t_s), (W, H), interpolation=cv2.INTER_LINEAR)
        out = cv2.multiply(out, gain, dtype=cv2.CV_8U)
        if self._noise:
            rng = np.random.default_rng([self.seed, 2, index])
            pos, neg = self._noise[int(rng.integers(len(self._noise)))]
            dy, dx = (int(v) for v in rng.integers(0, _NOISE_PAD, 2))
            out = cv2.subtract(cv2.add(out, pos[dy : dy + H, dx : dx + W]), neg[dy : dy + H, dx : dx + W])
        return out


def _motion_blur(
    image: NDArray[np.uint8], velocity_px_s: tuple[float, float], exposure_s: float
) -> NDArray[np.uint8]:
    """Box blur of length ``|v| · exposure`` along the image motion (none under half a pixel)."""
    vu, vv = velocity_px_s
    length = math.hypot(vu, vv) * exposure_s
    if length < 0.5 or not math.isfinite(length):
        return image
    half = length / 2.0
    n = 2 * math.ceil(half) + 1
    pos = np.arange(n) - n // 2
    # Exact coverage of each tap by the interval [-half, half].
    kernel = np.clip(np.minimum(pos + 0.5, half) - np.maximum(pos - 0.5, -half), 0.0, None).astype(np.float32)
    kernel /= kernel.sum()
    ang = math.atan2(vv, vu)
    if abs(math.sin(ang)) > math.cos(math.radians(20)):  # nearly vertical motion (the usual case)
        return cv2.sepFilter2D(image, -1, np.ones(1, np.float32), kernel)
    if abs(math.cos(ang)) > math.cos(math.radians(20)):
        return cv2.sepFilter2D(image, -1, kernel, np.ones(1, np.float32))
    k2 = np.zeros((n, n), np.float32)
    c = n // 2
    for p, w in zip(pos, kernel, strict=True):
        x, y = c + p * math.cos(ang), c + p * math.sin(ang)
        x0, y0 = math.floor(x), math.floor(y)
        fx, fy = x - x0, y - y0
        for xx, yy, ww in (
            (x0, y0, (1 - fx) * (1 - fy)),
            (x0 + 1, y0, fx * (1 - fy)),
            (x0, y0 + 1, (1 - fx) * fy),
            (x0 + 1, y0 + 1, fx * fy),
        ):
            if 0 <= xx < n and 0 <= yy < n:
                k2[yy, xx] += w * ww
    k2 /= k2.sum()
    return cv2.filter2D(image, -1, k2)
