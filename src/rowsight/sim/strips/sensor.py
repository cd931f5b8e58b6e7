"""The sensors: exposure and white balance to 8-bit sRGB, reflectance bands with noise, depth with noise and holes."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from rowsight.io.strips_scene import FrameImages
from rowsight.sim.strips.render import Rendered

_LUT_SIZE = 4096
_SRGB = np.clip(np.where(np.linspace(0, 1, _LUT_SIZE) <= 0.0031308, 12.92 * np.linspace(0, 1, _LUT_SIZE),
                         1.055 * np.linspace(0, 1, _LUT_SIZE) ** (1 / 2.4) - 0.055) * 255.0, 0, 255).astype(np.float32)


@dataclass(frozen=True)
class Sensor:
    """The camera's settings for a scene: exposure gain, white balance (R, G, B), noise levels, depth model."""

    gain: float
    white_balance: tuple[float, float, float]
    colour_noise: float
    band_noise: float
    depth_sigma_m: float
    depth_dropout: float

    @staticmethod
    def draw(rng: np.random.Generator, lux: float, colour_noise: float, band_noise: float, depth_sigma_m: float,
             depth_dropout: float) -> Sensor:
        """Auto-exposure that does not quite level the light (bright days come out brighter), a tinted balance."""
        gain = 1.15 * (lux / 30000.0) ** 0.18 * float(rng.uniform(0.85, 1.15))
        wb = tuple(float(v) for v in rng.uniform(0.92, 1.08, 3))
        noise = colour_noise * math.sqrt(30000.0 / max(lux, 1.0)) ** 0.5
        return Sensor(gain, wb, noise, band_noise, depth_sigma_m, depth_dropout)  # type: ignore[arg-type]


def expose(frame: Rendered, sensor: Sensor, rng: np.random.Generator, depth: bool) -> FrameImages:
    """Colour, red, NIR and depth images of a rendered frame."""
    h, w = frame.depth_m.shape
    lin = frame.refl[..., :3] * np.asarray(sensor.white_balance, np.float32) * np.float32(sensor.gain)
    q = np.clip(lin * (_LUT_SIZE - 1), 0, _LUT_SIZE - 1).astype(np.int32)
    srgb = _SRGB[q] + rng.normal(0.0, sensor.colour_noise, (h, w, 3)).astype(np.float32)
    rgb = np.clip(np.rint(srgb), 0, 255).astype(np.uint8)
    bands = []
    for ch in (4, 3):
        r = frame.refl[..., ch]
        noise = rng.normal(0.0, 1.0, (h, w)).astype(np.float32) * (sensor.band_noise + 0.015 * r)
        bands.append(np.clip(r + noise, 0.0, 1.5).astype(np.float32))
    depth_m = None
    if depth:
        d = frame.depth_m.astype(np.float32)
        d = d + rng.normal(0.0, 1.0, (h, w)).astype(np.float32) * np.float32(sensor.depth_sigma_m) * d * d
        small = rng.random((max(1, h // 6), max(1, w // 6))).astype(np.float32)
        holes = cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR) < sensor.depth_dropout
        holes |= rng.random((h, w)) < sensor.depth_dropout * 0.2
        d[holes | ~np.isfinite(d)] = np.nan
        depth_m = d
    return FrameImages(rgb, bands[0], bands[1], depth_m)
