"""``StripsSceneConfig``: what the strip-cropping simulator draws, and the ranges it draws it from."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from rowsight.core.config import bounded, check_fields, from_mapping, load_yaml, short_repr
from rowsight.core.errors import ConfigError

_RANGES = ("camera_height_m", "pitch_deg", "rows", "row_spacing_m", "strip_gap_m", "plant_spacing_m", "radius_m",
           "height_fraction", "weeds", "stop_spacing_m", "illuminance_lux", "sun_elevation_deg")


@dataclass(frozen=True)
class StripsSceneConfig:
    """Configuration of :func:`rowsight.sim.strips.simulate_strips` (every draw comes from the seed).

    Camera (the rig: 1.40 m, 30° from the vertical, 1280x960, f = 1100 px; the drawn truth goes to calib.yaml):
        width_px, height_px, fx_px: The image and focal length.
        camera_height_m: ``(min, max)`` height of the optical centre above the soil.
        pitch_deg: ``(min, max)`` angle of the optical axis from the vertical (forward).
        roll_yaw_deg: Largest roll and yaw error of the mounting.
        mount_x_m: Camera position along the robot's x (behind the robot's centre: negative).
        k1_max: Largest magnitude of the radial distortion k1 (0: none).
        distortion_probability: Probability that a scene's camera has distortion.

    Field:
        rows: ``(min, max)`` crop rows across the field (strips of 1-2 rows, green and red cabbage alternating).
        row_spacing_m: ``(min, max)`` distance between the rows of a strip.
        strip_gap_m: ``(min, max)`` extra distance between strips.
        plant_spacing_m: ``(min, max)`` distance between plants along a row (drawn per row).
        planting_jitter_m: Largest offset of a plant from its nominal spot.
        gap_rate: Probability that a plant spot is empty.
        radius_m: ``(min, max)`` canopy radius.
        threshold_margin_m: No canopy diameter within this of the "small" threshold (0.25 m).
        height_fraction: ``(min, max)`` canopy height as a fraction of the radius.
        needy_fraction: Share of nitrogen-deficient plants.
        weeds: ``(min, max)`` small weeds in the field.

    Robot and light:
        stop_spacing_m: ``(min, max)`` distance between stops.
        lateral_jitter_m: Largest lateral deviation of the robot from its lane.
        yaw_jitter_deg: Largest heading error of the robot.
        illuminance_lux: ``(min, max)``, drawn log-uniformly.
        sun_elevation_deg: ``(min, max)`` sun elevation.

    Sensor and survey:
        colour_noise: Colour noise σ, 8-bit levels.
        band_noise: Reflectance noise σ of the red and NIR bands.
        depth_sigma_m: Depth noise σ at 1 m (grows with the square of the depth).
        depth_dropout: Fraction of pixels without depth (small holes).
        map_offset_m: Largest offset of the survey's map frame from the field frame, x and y.
        map_yaw_deg: Largest yaw of the map frame.
        map_m_per_px: The NDVI map's cell.
        map_ndvi_change: σ of the change of a plant's NDVI between the survey and today.
    """

    frames: int = bounded(12, ge=1, le=500)
    width_px: int = bounded(1280, ge=64, le=4096, unit="px")
    height_px: int = bounded(960, ge=48, le=4096, unit="px")
    fx_px: float = bounded(1100.0, ge=30.0, le=10000.0, unit="px")
    camera_height_m: tuple[float, float] = bounded((1.30, 1.50), ge=0.5, le=3.0, unit="m")
    pitch_deg: tuple[float, float] = bounded((25.0, 35.0), ge=0.0, le=60.0, unit="deg")
    roll_yaw_deg: float = bounded(1.5, ge=0.0, le=5.0, unit="deg")
    mount_x_m: float = bounded(-0.45, ge=-2.0, le=2.0, unit="m")
    k1_max: float = bounded(0.04, ge=0.0, le=0.3)
    distortion_probability: float = bounded(0.5, ge=0.0, le=1.0)
    rows: tuple[int, int] = bounded((5, 7), ge=1, le=20)
    row_spacing_m: tuple[float, float] = bounded((0.45, 0.55), ge=0.2, le=1.5, unit="m")
    strip_gap_m: tuple[float, float] = bounded((0.05, 0.15), ge=0.0, le=1.0, unit="m")
    plant_spacing_m: tuple[float, float] = bounded((0.30, 0.45), ge=0.1, le=1.5, unit="m")
    planting_jitter_m: float = bounded(0.03, ge=0.0, le=0.1, unit="m")
    gap_rate: float = bounded(0.07, ge=0.0, le=0.9)
    radius_m: tuple[float, float] = bounded((0.06, 0.22), ge=0.02, le=0.4, unit="m")
    threshold_margin_m: float = bounded(0.006, ge=0.0, le=0.05, unit="m")
    height_fraction: tuple[float, float] = bounded((0.35, 0.8), ge=0.1, le=2.0)
    needy_fraction: float = bounded(0.3, ge=0.0, le=1.0)
    weeds: tuple[int, int] = bounded((8, 25), ge=0, le=500)
    stop_spacing_m: tuple[float, float] = bounded((0.30, 0.40), ge=0.05, le=2.0, unit="m")
    lateral_jitter_m: float = bounded(0.03, ge=0.0, le=0.3, unit="m")
    yaw_jitter_deg: float = bounded(1.0, ge=0.0, le=10.0, unit="deg")
    illuminance_lux: tuple[float, float] = bounded((5000.0, 90000.0), ge=100.0, le=150000.0, unit="lx")
    sun_elevation_deg: tuple[float, float] = bounded((30.0, 70.0), ge=10.0, le=90.0, unit="deg")
    colour_noise: float = bounded(2.0, ge=0.0, le=20.0)
    band_noise: float = bounded(0.004, ge=0.0, le=0.1)
    depth_sigma_m: float = bounded(0.0015, ge=0.0, le=0.02, unit="m")
    depth_dropout: float = bounded(0.01, ge=0.0, le=0.3)
    map_offset_m: float = bounded(0.05, ge=0.0, le=1.0, unit="m")
    map_yaw_deg: float = bounded(1.5, ge=0.0, le=10.0, unit="deg")
    map_m_per_px: float = bounded(0.01, ge=0.002, le=0.1, unit="m")
    map_ndvi_change: float = bounded(0.03, ge=0.0, le=0.3)

    def __post_init__(self) -> None:
        check_fields(self)
        for name in _RANGES:
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ConfigError(f"StripsSceneConfig.{name}: expected (min, max) with min <= max, "
                                  f"got {short_repr(getattr(self, name))}")

    @staticmethod
    def from_file(path: str | Path | None) -> StripsSceneConfig:
        """The config in a YAML file of ``StripsSceneConfig`` keys (the defaults for ``None``).

        Raises:
            ConfigError: An unreadable file, an unknown key or a value out of its range, naming the file and key.
        """
        if path is None:
            return StripsSceneConfig()
        return from_mapping(StripsSceneConfig, load_yaml(path), where=str(path))
