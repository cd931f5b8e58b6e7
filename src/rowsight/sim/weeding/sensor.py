"""RGB-D sensor effects: exposure and colour temperature, colour noise and blur, RealSense-like depth.

Depth (active stereo, the depth aligned to the colour pixels):

* noise σ(z) = ``sigma_ref_m · (z / z_ref_m)²`` (stereo: depth error grows with the square of the depth):
  the top camera (D435-like) 2.5 mm at 1 m, the wrist camera (D405-like) 0.3 mm at 0.2 m; 60 % white and 80 %
  spatially correlated (σ 1.5 px), so σ is the per-pixel standard deviation;
* quantised to ``quant_m`` (top 1 mm, the PNG's unit; wrist 0.1 mm, the D405's default depth unit);
* holes (NaN): the stereo occlusion band on the left of every nearer surface (a background pixel the right
  imager cannot see: some pixel ``k`` to its right has a disparity ``f·B/z`` larger by at least ``k``;
  baseline ``B`` 50 mm top, 18 mm wrist), very dark surfaces (radiance under 6 % of white: 60 % of them),
  stones (25 %, specular), a random fraction in small blobs, and depths outside the working range
  (top 0.3-3 m, wrist 0.07-0.5 m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.sim.weeding.plants import STONE


@dataclass(frozen=True)
class Exposure:
    """The colour pipeline of one scene (shared by the top and wrist cameras).

    Attributes:
        gain: Brightness factor after auto-exposure (below 1 in dim light; above 1 in bright sun, highlights
            clip).
        wb_rgb: Per-channel gain of the colour temperature (warm light: red up, blue down).
        noise_sigma: Colour noise σ in 8-bit levels.
        blur_sigma_px: Optical blur σ, pixels.
    """

    gain: float
    wb_rgb: tuple[float, float, float]
    noise_sigma: float
    blur_sigma_px: float = 0.6

    @staticmethod
    def for_light(illuminance_lux: float, colour_temp_k: float, noise_at_20klx: float) -> Exposure:
        """Auto-exposure leaves ``(lux / 20 000)^0.3`` of the brightness (clipped to 0.55-1.35); noise grows as
        ``√(20 000 / lux)`` (shot noise amplified in dim light, at most 4×)."""
        gain = float(np.clip((illuminance_lux / 20000.0) ** 0.3, 0.55, 1.35))
        t = (5500.0 - colour_temp_k) / 1700.0
        wb = (1.0 + 0.12 * t, 1.0, 1.0 - 0.12 * t)
        noise = noise_at_20klx * float(np.clip(math.sqrt(20000.0 / illuminance_lux), 0.7, 4.0))
        return Exposure(gain, wb, noise)


def colour_image(radiance: NDArray[np.float32], exposure: Exposure, rng: np.random.Generator) -> NDArray[np.uint8]:
    """Radiance ``(H, W, 3)`` (0-255 = white in full sun) → ``(H, W, 3)`` uint8 RGB with the sensor's effects."""
    img = radiance * np.asarray(exposure.wb_rgb, np.float32) * np.float32(exposure.gain)
    if exposure.blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), exposure.blur_sigma_px)
    if exposure.noise_sigma > 0:
        img = img + rng.standard_normal(img.shape, dtype=np.float32) * np.float32(exposure.noise_sigma)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class DepthModel:
    """A RealSense-like depth sensor (see the module docstring).

    Attributes:
        sigma_ref_m: Noise σ at *z_ref_m*; larger → noisier depth.
        z_ref_m: Depth at which σ is *sigma_ref_m*.
        quant_m: Depth unit.
        baseline_m: Stereo baseline (wider → wider occlusion bands).
        z_min_m: Nearest valid depth.
        z_max_m: Farthest valid depth.
        dropout: Random fraction of pixels without depth.
    """

    sigma_ref_m: float
    z_ref_m: float
    quant_m: float
    baseline_m: float
    z_min_m: float
    z_max_m: float
    dropout: float

    @staticmethod
    def top(sigma_at_1m: float = 0.0025, dropout: float = 0.005) -> DepthModel:
        """The D435-like top camera."""
        return DepthModel(sigma_at_1m, 1.0, 0.001, 0.05, 0.3, 3.0, dropout)

    @staticmethod
    def wrist(sigma_at_02m: float = 0.0003, dropout: float = 0.005) -> DepthModel:
        """The D405-like wrist camera."""
        return DepthModel(sigma_at_02m, 0.2, 0.0001, 0.018, 0.07, 0.5, dropout)

    def sigma(self, z_m: NDArray[np.float32]) -> NDArray[np.float32]:
        """Noise σ at depths *z_m*, metres."""
        return (np.float32(self.sigma_ref_m) * (z_m / np.float32(self.z_ref_m)) ** 2).astype(np.float32)


def occlusion_band(z_m: NDArray[np.float32], fx_px: float, baseline_m: float) -> NDArray[np.bool_]:
    """Pixels the second imager (to the right) cannot see: a nearer surface to their right covers them."""
    with np.errstate(invalid="ignore", divide="ignore"):
        disp = np.where(np.isfinite(z_m), fx_px * baseline_m / z_m, 0.0).astype(np.float32)
    span = float(disp.max() - disp[disp > 0].min()) if (disp > 0).any() else 0.0
    out = np.zeros(z_m.shape, bool)
    for k in range(1, min(math.ceil(span) + 1, 64)):
        out[:, :-k] |= (disp[:, k:] - disp[:, :-k]) >= k
    return out


def depth_image(
    z_m: NDArray[np.float32], radiance: NDArray[np.float32], material: NDArray[np.uint8], fx_px: float,
    model: DepthModel, rng: np.random.Generator,
) -> NDArray[np.float32]:
    """True z-depth ``(H, W)`` (NaN: nothing) → measured depth ``(H, W)`` float32 metres, NaN = no depth.

    Args:
        z_m: True z-depth per pixel.
        radiance: ``(H, W, 3)`` the pixels' radiance (dark surfaces lose depth).
        material: ``(H, W)`` the visible surface's material (stones are partly specular).
        fx_px: Focal length (sets the disparity).
        model: The sensor.
        rng: Random source.
    """
    H, W = z_m.shape
    white = rng.standard_normal((H, W), dtype=np.float32)
    smooth = cv2.GaussianBlur(rng.standard_normal((H, W), dtype=np.float32), (0, 0), 1.5)
    smooth *= np.float32(1.0 / max(float(smooth.std()), 1e-6))
    noise = np.float32(0.6) * white + np.float32(0.8) * smooth
    d = z_m + model.sigma(np.nan_to_num(z_m, nan=1.0)) * noise
    d = (np.rint(d / np.float32(model.quant_m)) * np.float32(model.quant_m)).astype(np.float32)
    holes = ~np.isfinite(z_m) | occlusion_band(z_m, fx_px, model.baseline_m)
    u = rng.random((H, W), dtype=np.float32)
    dark = radiance.mean(axis=2) < 0.06 * 255
    holes |= (dark & (u < 0.6)) | ((material == STONE) & (u < 0.25))
    if model.dropout > 0:
        seeds = (rng.random((H, W), dtype=np.float32) < model.dropout / 9).astype(np.uint8)
        holes |= cv2.dilate(seeds, np.ones((3, 3), np.uint8)) > 0
    holes |= (d < model.z_min_m) | (d > model.z_max_m)
    d[holes] = np.nan
    return d
