"""``TopDownSimConfig``: the simulator's configuration (mirrors :class:`TopDownSimulator`'s constructor)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from rowsight.core.camera import Camera
from rowsight.core.errors import ConfigError
from rowsight.sim.topdown.effects import EffectParams
from rowsight.sim.topdown.field import RowLayout


@dataclass(frozen=True)
class TopDownSimConfig:
    """Configuration of :class:`TopDownSimulator` (same names and defaults as its constructor).

    Camera:
        width_px, height_px: Image size (LettuceMOT: 810 × 1080).
        camera_height_m: Height of the camera above the ground; higher → larger footprint, fewer
            pixels per plant.
        fx_px: Focal length in pixels (1280 at 1.5 m: ≈ 1.17 mm per pixel, a 0.95 m × 1.27 m footprint).
        camera_forward_offset_m: Camera position ahead of the robot origin.
        frame_rate_hz: Frames per second.

    Motion:
        speed_range_mps: ``(min, max)`` cruise speed; it wanders inside the band.
        lateral_drift_m: Typical distance of the robot from its nominal path (steering error).
        heading_wobble_rad: Standard deviation of the fast heading vibration.

    Field:
        crop: ``"lettuce"`` or ``"cabbage"`` (rounder, bluish-green, waxy, 1.35× larger).
        growth_stage: Mean growth stage, 1 (seedling) … 4 (heading); sets plant size and form.
        growth_variation: Standard deviation of the per-plant stage; larger → more mixed sizes.
        rows_per_bed, beds, row_spacing_m, bed_spacing_m: Row layout (default: one bed of two rows
            0.30 m apart, like LettuceMOT).
        plant_spacing_m: ``(min, max)`` in-row distance between plants.
        position_jitter_m: Standard deviation of a plant's offset from its nominal spot.
        missing_rate: Probability that a plant spot is empty.
        weed_density_per_m2: Mean weeds per m² (small grasses and broadleaf weeds).
        residue_density_per_m2: Straw pieces and dead-leaf bits per m² (0 = clean soil).

    Image effects:
        illumination_variation: Relative amplitude of the slow global brightness drift (0 = constant).
        shadow_strength: Darkening inside cast shadows (0 = no shadows, 1 = black).
        robot_shadow: Draw the robot's own soft shadow (a half-plane on the side away from the sun).
        cloud_shadows: Fraction of the ground under moving, very soft cloud shadows (0 = none).
        overexposure: Extra gain at the peak of an over-exposure event (0.5 → ×1.5, highlights clip).
        overexposure_fraction: Fraction of the time spent in over-exposure events.
        vignetting: Brightness loss in the image corners (0 = none).
        exposure_time_s: Exposure time; motion blur length = image speed × this.
        noise_sigma: Standard deviation of the sensor noise in 8-bit levels.

    Odometry:
        odometry_scale_error: Standard deviation of the per-run wheel scale error (relative).
        odometry_distance_noise: Standard deviation of the per-frame relative error of the increment.
        odometry_yaw_noise_rad_per_sqrt_m: Heading random walk, radians per √metre travelled.
    """

    width_px: int = 810
    height_px: int = 1080
    camera_height_m: float = 1.5
    fx_px: float = 1280.0
    camera_forward_offset_m: float = 0.0
    frame_rate_hz: float = 30.0
    speed_range_mps: tuple[float, float] = (0.35, 0.45)
    lateral_drift_m: float = 0.02
    heading_wobble_rad: float = 0.008
    crop: Literal["lettuce", "cabbage"] = "lettuce"
    growth_stage: float = 3.0
    growth_variation: float = 0.4
    rows_per_bed: int = 2
    beds: int = 1
    row_spacing_m: float = 0.30
    bed_spacing_m: float = 1.5
    plant_spacing_m: tuple[float, float] = (0.30, 0.35)
    position_jitter_m: float = 0.015
    missing_rate: float = 0.05
    weed_density_per_m2: float = 5.0
    residue_density_per_m2: float = 0.0
    illumination_variation: float = 0.12
    shadow_strength: float = 0.45
    robot_shadow: bool = True
    cloud_shadows: float = 0.2
    overexposure: float = 0.5
    overexposure_fraction: float = 0.08
    vignetting: float = 0.15
    exposure_time_s: float = 0.005
    noise_sigma: float = 2.0
    odometry_scale_error: float = 0.01
    odometry_distance_noise: float = 0.02
    odometry_yaw_noise_rad_per_sqrt_m: float = 0.005

    def __post_init__(self) -> None:
        def need(ok: bool, what: str, got: object) -> None:
            if not ok:
                raise ConfigError(f"TopDownSimConfig: expected {what}, got {got!r}")

        for name in ("width_px", "height_px", "rows_per_bed", "beds"):
            need(
                int(getattr(self, name)) == getattr(self, name) and getattr(self, name) > 0,
                f"a positive integer {name}",
                getattr(self, name),
            )
        for name in ("camera_height_m", "fx_px", "frame_rate_hz", "row_spacing_m", "bed_spacing_m"):
            need(
                math.isfinite(getattr(self, name)) and getattr(self, name) > 0,
                f"{name} > 0",
                getattr(self, name),
            )
        for name in (
            "lateral_drift_m",
            "heading_wobble_rad",
            "growth_variation",
            "position_jitter_m",
            "weed_density_per_m2",
            "residue_density_per_m2",
            "illumination_variation",
            "overexposure",
            "vignetting",
            "exposure_time_s",
            "noise_sigma",
            "odometry_scale_error",
            "odometry_distance_noise",
            "odometry_yaw_noise_rad_per_sqrt_m",
        ):
            need(
                math.isfinite(getattr(self, name)) and getattr(self, name) >= 0,
                f"{name} >= 0",
                getattr(self, name),
            )
        for name in ("shadow_strength", "cloud_shadows", "missing_rate", "overexposure_fraction"):
            v = getattr(self, name)
            need(0.0 <= v < 1.0 if name != "shadow_strength" else 0.0 <= v <= 1.0, f"{name} in [0, 1)", v)
        need(self.crop in ("lettuce", "cabbage"), "crop 'lettuce' or 'cabbage'", self.crop)
        need(1.0 <= self.growth_stage <= 4.0, "growth_stage in [1, 4]", self.growth_stage)
        lo, hi = self.speed_range_mps
        need(0 < lo <= hi, "speed_range_mps (min, max) with 0 < min <= max", self.speed_range_mps)
        lo, hi = self.plant_spacing_m
        need(0 < lo <= hi, "plant_spacing_m (min, max) with 0 < min <= max", self.plant_spacing_m)

    @property
    def layout(self) -> RowLayout:
        return RowLayout(self.rows_per_bed, self.beds, self.row_spacing_m, self.bed_spacing_m)

    @property
    def effects(self) -> EffectParams:
        return EffectParams(
            self.illumination_variation,
            self.shadow_strength,
            self.robot_shadow,
            self.cloud_shadows,
            self.overexposure,
            self.overexposure_fraction,
            self.vignetting,
            self.exposure_time_s,
            self.noise_sigma,
        )

    def camera(self) -> Camera:
        """The simulated nadir camera."""
        return Camera.nadir(
            self.camera_height_m,
            self.width_px,
            self.height_px,
            self.fx_px,
            forward_offset_m=self.camera_forward_offset_m,
        )
