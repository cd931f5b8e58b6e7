"""``TopDownSimConfig``: the simulator's configuration (mirrors :class:`TopDownSimulator`'s constructor)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from rowsight.core.camera import Camera
from rowsight.core.config import bounded, check_fields, short_repr
from rowsight.core.errors import ConfigError
from rowsight.sim.topdown.effects import EffectParams
from rowsight.sim.topdown.field import RowLayout
from rowsight.sim.topdown.plants import CROP_SPECIES, LeafStyle

#: Largest image side (px) and image size (px) the simulator renders.
MAX_IMAGE_SIDE_PX = 8192
MAX_IMAGE_PIXELS = 40_000_000
#: Ground sampling distance range (m/px): finer makes huge sprites, coarser makes plants sub-pixel.
MIN_GSD_M, MAX_GSD_M = 1e-4, 0.05
#: Largest camera footprint side on the ground, metres.
MAX_FOOTPRINT_M = 20.0
#: Smallest in-row plant spacing, metres (closer plants are one canopy, and the field holds millions).
MIN_PLANT_SPACING_M = 0.02
#: Longest motion blur the renderer draws, pixels.
MAX_MOTION_BLUR_PX = 150.0


@dataclass(frozen=True)
class TopDownSimConfig:
    """Configuration of :class:`TopDownSimulator` (same names and defaults as its constructor).

    Camera (the robot always drives towards the image top; :func:`~rowsight.sim.topdown.look.random_look`
    draws every look field below from a seed):
        width_px, height_px: Image size (LettuceMOT: 810 × 1080); landscape or portrait.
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
        crop: ``"lettuce"``, ``"cabbage"`` (rounder, bluish-green, waxy, 1.35× larger), ``"oakleaf"``
            (deeply lobed leaves), ``"endive"`` (many long, narrow, serrated leaves, pale heart) or
            ``"spinach"`` (few dark glossy ovate leaves on thin stalks).
        growth_stage: Mean growth stage, 1 (seedling) … 4 (heading); sets plant size and form.
        growth_variation: Standard deviation of the per-plant stage; larger → more mixed sizes.
        plant_size_scale: Factor on the crop's size at every stage (> 1: larger plants).
        leaf_count_scale: Factor on the number of leaves per layer (> 1: denser rosettes).
        leaf_width_scale: Factor on the leaves' width-to-length ratio (< 1: narrower leaves).
        leaf_hue_shift_deg: Hue rotation of the crop's colours in degrees (> 0 bluer, < 0 yellower);
            within ±40 so the leaves stay green.
        leaf_saturation_scale: Factor on the crop colours' saturation (< 1: greyer leaves).
        leaf_value_scale: Factor on the crop colours' brightness (< 1: darker leaves).
        rows_per_bed, beds, row_spacing_m, bed_spacing_m: Row layout (default: one bed of two rows
            0.30 m apart, like LettuceMOT).
        plant_spacing_m: ``(min, max)`` in-row distance between plants.
        position_jitter_m: Standard deviation of a plant's offset from its nominal spot.
        missing_rate: Probability that a plant spot is empty.
        weed_density_per_m2: Mean weeds per m² (small grasses and broadleaf weeds).
        residue_density_per_m2: Straw pieces and dead-leaf bits per m² (0 = clean soil).

    Soil (``None``: drawn from the run seed, as the default look does):
        soil_dry_bgr: Colour of dry soil, BGR 0-255.
        soil_moist_bgr: Colour of the moister patches, BGR 0-255.
        soil_moisture: How far the patches reach the moist colour, ``[0, 1]`` (1: wet soil).
        soil_clod_size_m: Typical clod diameter; larger → coarser, lumpier soil.
        soil_clod_relief: Sun shading of the clods, ``[0, 1]`` (0 flat).
        soil_grain: Per-pixel grain amplitude (relative brightness).
        stone_density_per_m2: Stones per m² (at most 600).
        stone_size_scale: Factor on every stone's radius (1.5-9 mm at 1).
        soil_ridges: Brightness modulation across the rows, ``[0, 0.5]`` (raised beds: lighter ridges
            under the rows, darker furrows between them); 0 = flat.
        sun_azimuth_rad: Direction towards the sun in the field frame (shading and shadows).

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
        plant_shadow_strength: Darkening of the ground in the plants' own shadows (0 = none).
        white_balance_spread: Standard deviation of the per-run white-balance error per channel
            (relative gain; it also drifts slowly by half of it).

    Odometry:
        odometry_scale_error: Standard deviation of the per-run wheel scale error (relative).
        odometry_distance_noise: Standard deviation of the per-frame relative error of the increment.
        odometry_yaw_noise_rad_per_sqrt_m: Heading random walk, radians per √metre travelled.
    """

    width_px: int = bounded(810, ge=16, le=MAX_IMAGE_SIDE_PX, unit="px")
    height_px: int = bounded(1080, ge=16, le=MAX_IMAGE_SIDE_PX, unit="px")
    camera_height_m: float = bounded(1.5, gt=0.0, le=20.0, unit="m")
    fx_px: float = bounded(1280.0, gt=0.0, le=1e5, unit="px")
    camera_forward_offset_m: float = bounded(0.0, ge=-10.0, le=10.0, unit="m")
    frame_rate_hz: float = bounded(30.0, ge=0.5, le=240.0, unit="Hz")
    speed_range_mps: tuple[float, float] = bounded((0.35, 0.45), ge=0.05, le=5.0, unit="m/s")
    lateral_drift_m: float = bounded(0.02, ge=0.0, le=1.0, unit="m")
    heading_wobble_rad: float = bounded(0.008, ge=0.0, le=0.5, unit="rad")
    crop: Literal["lettuce", "cabbage", "oakleaf", "endive", "spinach"] = "lettuce"
    growth_stage: float = 3.0
    growth_variation: float = bounded(0.4, ge=0.0, le=3.0)
    plant_size_scale: float = bounded(1.0, gt=0.0, le=5.0)
    leaf_count_scale: float = bounded(1.0, gt=0.0, le=5.0)
    leaf_width_scale: float = bounded(1.0, gt=0.0, le=5.0)
    leaf_hue_shift_deg: float = 0.0
    leaf_saturation_scale: float = bounded(1.0, gt=0.0, le=5.0)
    leaf_value_scale: float = bounded(1.0, gt=0.0, le=5.0)
    rows_per_bed: int = bounded(2, ge=1, le=20)
    beds: int = bounded(1, ge=1, le=20)
    row_spacing_m: float = bounded(0.30, ge=0.05, le=5.0, unit="m")
    bed_spacing_m: float = bounded(1.5, ge=0.05, le=20.0, unit="m")
    plant_spacing_m: tuple[float, float] = bounded((0.30, 0.35), ge=MIN_PLANT_SPACING_M, le=10.0, unit="m")
    position_jitter_m: float = bounded(0.015, ge=0.0, le=1.0, unit="m")
    missing_rate: float = 0.05
    weed_density_per_m2: float = bounded(5.0, ge=0.0, le=1000.0, unit="per m²")
    residue_density_per_m2: float = bounded(0.0, ge=0.0, le=5000.0, unit="per m²")
    soil_dry_bgr: tuple[float, float, float] | None = None
    soil_moist_bgr: tuple[float, float, float] | None = None
    soil_moisture: float | None = None
    soil_clod_size_m: float | None = None
    soil_clod_relief: float | None = None
    soil_grain: float | None = None
    stone_density_per_m2: float | None = None
    stone_size_scale: float = bounded(1.0, gt=0.0, le=10.0)
    soil_ridges: float = 0.0
    sun_azimuth_rad: float | None = None
    illumination_variation: float = bounded(0.12, ge=0.0, le=2.0)
    shadow_strength: float = 0.45
    robot_shadow: bool = True
    cloud_shadows: float = 0.2
    overexposure: float = bounded(0.5, ge=0.0, le=10.0)
    overexposure_fraction: float = 0.08
    vignetting: float = bounded(0.15, ge=0.0, le=1.0)
    exposure_time_s: float = bounded(0.005, ge=0.0, le=0.1, unit="s")
    noise_sigma: float = bounded(2.0, ge=0.0, le=100.0)
    plant_shadow_strength: float = 0.35
    white_balance_spread: float = bounded(0.025, ge=0.0, le=1.0)
    odometry_scale_error: float = bounded(0.01, ge=0.0, le=1.0)
    odometry_distance_noise: float = bounded(0.02, ge=0.0, le=1.0)
    odometry_yaw_noise_rad_per_sqrt_m: float = bounded(0.005, ge=0.0, le=1.0, unit="rad/√m")

    def __post_init__(self) -> None:
        def need(ok: bool, what: str, got: object) -> None:
            if not ok:
                raise ConfigError(f"TopDownSimConfig: expected {what}, got {short_repr(got)}")

        check_fields(self)  # the declared bounds: finite, and sizes and counts that cannot hang a run

        for name in ("width_px", "height_px", "rows_per_bed", "beds"):
            need(
                int(getattr(self, name)) == getattr(self, name) and getattr(self, name) > 0,
                f"a positive integer {name}",
                getattr(self, name),
            )
        for name in (
            "camera_height_m",
            "fx_px",
            "frame_rate_hz",
            "row_spacing_m",
            "bed_spacing_m",
            "plant_size_scale",
            "leaf_count_scale",
            "leaf_width_scale",
            "leaf_saturation_scale",
            "leaf_value_scale",
            "stone_size_scale",
        ):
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
            "white_balance_spread",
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
        need(self.crop in CROP_SPECIES, f"crop one of {', '.join(CROP_SPECIES)}", self.crop)
        need(
            math.isfinite(self.leaf_hue_shift_deg) and abs(self.leaf_hue_shift_deg) <= 40.0,
            "leaf_hue_shift_deg within ±40 (leaves stay green)",
            self.leaf_hue_shift_deg,
        )
        need(0.0 <= self.soil_ridges <= 0.5, "soil_ridges in [0, 0.5]", self.soil_ridges)
        need(0.0 <= self.plant_shadow_strength <= 1.0, "plant_shadow_strength in [0, 1]", self.plant_shadow_strength)
        for name in ("soil_dry_bgr", "soil_moist_bgr"):
            v = getattr(self, name)
            need(
                v is None or (len(v) == 3 and all(math.isfinite(c) and 0.0 <= c <= 255.0 for c in v)),
                f"{name} None or three BGR values in [0, 255]",
                v,
            )
        optional = {
            "soil_moisture": (0.0, 1.0),
            "soil_clod_size_m": (1e-4, 1.0),
            "soil_clod_relief": (0.0, 1.0),
            "soil_grain": (0.0, 1.0),
            "stone_density_per_m2": (0.0, 600.0),
            "sun_azimuth_rad": (-10.0, 10.0),
        }
        for name, (lo, hi) in optional.items():
            v = getattr(self, name)
            need(v is None or (math.isfinite(v) and lo <= v <= hi), f"{name} None or in [{lo}, {hi}]", v)
        need(1.0 <= self.growth_stage <= 4.0, "growth_stage in [1, 4]", self.growth_stage)
        lo, hi = self.speed_range_mps
        need(0 < lo <= hi, "speed_range_mps (min, max) with 0 < min <= max", self.speed_range_mps)
        lo, hi = self.plant_spacing_m
        need(0 < lo <= hi, "plant_spacing_m (min, max) with 0 < min <= max", self.plant_spacing_m)
        need(self.width_px * self.height_px <= MAX_IMAGE_PIXELS,
             f"width_px × height_px at most {MAX_IMAGE_PIXELS} px", f"{self.width_px} × {self.height_px}")
        gsd = self.camera_height_m / self.fx_px
        need(MIN_GSD_M <= gsd <= MAX_GSD_M,
             f"a ground sampling distance camera_height_m / fx_px in [{MIN_GSD_M:g}, {MAX_GSD_M:g}] m/px",
             f"{gsd:.3g} m/px")
        side = max(self.width_px, self.height_px) * gsd
        need(side <= MAX_FOOTPRINT_M, f"a camera footprint of at most {MAX_FOOTPRINT_M:g} m "
             "(width_px, height_px × camera_height_m / fx_px)", f"{side:.3g} m")
        blur = self.speed_range_mps[1] * self.exposure_time_s / gsd
        need(blur <= MAX_MOTION_BLUR_PX, f"motion blur (speed × exposure_time_s / ground sampling distance) of "
             f"at most {MAX_MOTION_BLUR_PX:g} px", f"{blur:.3g} px")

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
            self.white_balance_spread,
        )

    @property
    def leaf_style(self) -> LeafStyle:
        return LeafStyle(
            self.leaf_hue_shift_deg,
            self.leaf_saturation_scale,
            self.leaf_value_scale,
            self.leaf_count_scale,
            self.leaf_width_scale,
        )

    def soil_overrides(self) -> dict[str, object]:
        """The soil fields this config fixes (``SoilStyle`` names → values); empty for the default look."""
        pairs = {
            "dry_bgr": self.soil_dry_bgr,
            "moist_bgr": self.soil_moist_bgr,
            "moisture": self.soil_moisture,
            "clod_size_m": self.soil_clod_size_m,
            "clod_relief": self.soil_clod_relief,
            "grain": self.soil_grain,
            "stone_density_per_m2": self.stone_density_per_m2,
            "sun_azimuth_rad": self.sun_azimuth_rad,
        }
        out: dict[str, object] = {
            k: (tuple(v) if isinstance(v, list) else v) for k, v in pairs.items() if v is not None
        }
        if self.stone_size_scale != 1.0:
            out["stone_size_scale"] = self.stone_size_scale
        if self.soil_ridges > 0:
            out.update(
                ridge_amplitude=self.soil_ridges,
                ridge_period_m=self.row_spacing_m,
                ridge_offset_m=self.layout.rows_y_m[0],
            )
        return out

    def camera(self) -> Camera:
        """The simulated nadir camera."""
        return Camera.nadir(
            self.camera_height_m,
            self.width_px,
            self.height_px,
            self.fx_px,
            forward_offset_m=self.camera_forward_offset_m,
        )
