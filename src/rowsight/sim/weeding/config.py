"""``WeedingSceneConfig``: what the weeding-scene simulator draws, and the ranges it draws it from."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from rowsight.core.config import bounded, check_fields, from_mapping, load_yaml, short_repr
from rowsight.core.errors import ConfigError


@dataclass(frozen=True)
class WeedingSceneConfig:
    """Configuration of :func:`rowsight.sim.weeding.simulate_weeding` (every draw comes from the seed).

    Field (paper 002's greenhouse: 3 rows, 250 mm apart both ways, 12 crops in an 0.8 m × 0.8 m workspace):
        crop: The crop's species (lettuce; the top-down simulator's other rosettes also work).
        rows: Crop rows across the bed.
        row_spacing_m: Distance between rows (y).
        plant_spacing_m: Distance between crops along a row (x); the rows run on beyond the workspace.
        planting_jitter_m: Largest offset of a crop from its nominal spot; larger → a more irregular grid.
        row_offset_m: Largest shift of the whole grid in x and y.
        row_angle_deg: Largest rotation of the rows about the workspace centre.
        missing_rate: Probability that a crop spot is empty.
        crop_diameter_m: ``(min, max)`` crop diameter.
        crop_height_m: ``(min, max)`` crop height above the soil.
        weeds: ``(min, max)`` number of weeds in and around the workspace.
        intra_row_weed_fraction: Share of the weeds placed close to a crop (within 15-45 mm of its leaves).
        border_weed_fraction: Share of the weeds placed within 60 mm of the workspace border (inside or out).

    Soil and light:
        soil_undulation_m: Amplitude of the low-frequency soil relief (a few decimetres across).
        clod_relief_m: Amplitude of the clods' relief.
        stone_density_per_m2: Stones per m² (raised, grey, partly specular: depth holes).
        residue_density_per_m2: Straw and dead-leaf pieces per m².
        illuminance_lux: ``(min, max)`` illuminance, drawn log-uniformly; lower → darker, noisier images.
        shadow_probability: Probability of the gantry frame's shadow band across the patch.

    Cameras:
        top_height_m: Top camera height above the nominal soil (centred over the workspace).
        mount_jitter_m: Largest error of its mounting position (written to the scene: the file is the truth).
        mount_tilt_deg: Largest roll, pitch and yaw error of its mounting.
        wrist_width_px, wrist_height_px, wrist_fx_px: The wrist camera (D405-like, 87° horizontal FOV).
        wrist_above_tip_m: Wrist camera height above the gripper tip.
        wrist_side_m: Its offset from the tip along the gantry's y axis.

    Sensor:
        top_depth_sigma_m: Depth noise σ of the top camera at 1 m (σ grows with the square of the depth).
        wrist_depth_sigma_m: Depth noise σ of the wrist camera at 0.2 m (σ ∝ depth²).
        depth_dropout: Fraction of pixels without depth at random (small blobs).
        colour_noise: Colour noise σ in 8-bit levels at 20 000 lux (more in dim light).

    Raster:
        cell_m: World raster cell; smaller → finer plants, slower renders (the top camera's pixel is 1.5 mm).
    """

    crop: Literal["lettuce", "cabbage", "oakleaf", "endive", "spinach"] = "lettuce"
    rows: int = bounded(3, ge=1, le=6)
    row_spacing_m: float = bounded(0.25, ge=0.1, le=0.8, unit="m")
    plant_spacing_m: float = bounded(0.25, ge=0.1, le=0.8, unit="m")
    planting_jitter_m: float = bounded(0.015, ge=0.0, le=0.05, unit="m")
    row_offset_m: float = bounded(0.03, ge=0.0, le=0.1, unit="m")
    row_angle_deg: float = bounded(3.0, ge=0.0, le=15.0, unit="deg")
    missing_rate: float = bounded(0.08, ge=0.0, le=0.9)
    crop_diameter_m: tuple[float, float] = bounded((0.05, 0.15), ge=0.02, le=0.3, unit="m")
    crop_height_m: tuple[float, float] = bounded((0.02, 0.15), ge=0.01, le=0.3, unit="m")
    weeds: tuple[int, int] = bounded((6, 20), ge=0, le=60)
    intra_row_weed_fraction: float = bounded(0.3, ge=0.0, le=1.0)
    border_weed_fraction: float = bounded(0.15, ge=0.0, le=1.0)
    soil_undulation_m: float = bounded(0.015, ge=0.0, le=0.05, unit="m")
    clod_relief_m: float = bounded(0.003, ge=0.0, le=0.02, unit="m")
    stone_density_per_m2: float = bounded(40.0, ge=0.0, le=400.0, unit="per m²")
    residue_density_per_m2: float = bounded(15.0, ge=0.0, le=400.0, unit="per m²")
    illuminance_lux: tuple[float, float] = bounded((2000.0, 80000.0), ge=100.0, le=150000.0, unit="lx")
    shadow_probability: float = bounded(0.4, ge=0.0, le=1.0)
    top_height_m: float = bounded(1.0, ge=0.5, le=2.0, unit="m")
    mount_jitter_m: float = bounded(0.01, ge=0.0, le=0.05, unit="m")
    mount_tilt_deg: float = bounded(0.5, ge=0.0, le=3.0, unit="deg")
    wrist_width_px: int = bounded(848, ge=64, le=1280, unit="px")
    wrist_height_px: int = bounded(480, ge=48, le=800, unit="px")
    wrist_fx_px: float = bounded(447.0, ge=50.0, le=2000.0, unit="px")
    wrist_above_tip_m: float = bounded(0.25, ge=0.05, le=0.5, unit="m")
    wrist_side_m: float = bounded(0.04, ge=-0.2, le=0.2, unit="m")
    top_depth_sigma_m: float = bounded(0.0025, ge=0.0, le=0.02, unit="m")
    wrist_depth_sigma_m: float = bounded(0.0003, ge=0.0, le=0.005, unit="m")
    depth_dropout: float = bounded(0.005, ge=0.0, le=0.2)
    colour_noise: float = bounded(2.0, ge=0.0, le=20.0)
    cell_m: float = bounded(0.001, ge=0.0005, le=0.002, unit="m")

    def __post_init__(self) -> None:
        check_fields(self)
        for name in ("crop_diameter_m", "crop_height_m", "weeds", "illuminance_lux"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ConfigError(f"WeedingSceneConfig.{name}: expected (min, max) with min <= max, "
                                  f"got {short_repr(getattr(self, name))}")
        if self.intra_row_weed_fraction + self.border_weed_fraction > 1.0:
            raise ConfigError("WeedingSceneConfig: expected intra_row_weed_fraction + border_weed_fraction <= 1, "
                              f"got {self.intra_row_weed_fraction + self.border_weed_fraction:g}")

    @staticmethod
    def from_file(path: str | Path | None) -> WeedingSceneConfig:
        """The config in a YAML file of ``WeedingSceneConfig`` keys (the defaults for ``None``).

        Raises:
            ConfigError: An unreadable file, an unknown key or a value out of its range, naming the file and key.
        """
        if path is None:
            return WeedingSceneConfig()
        return from_mapping(WeedingSceneConfig, load_yaml(path), where=str(path))
