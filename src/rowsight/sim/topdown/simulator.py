"""``TopDownSimulator``: a nadir camera over rows of crops, with exact ground truth.

Example::

    sim = TopDownSimulator(crop="lettuce", weed_density_per_m2=5.0)
    run = sim.run("back-and-forth", seed=3)
    for item in run:                       # SimFrame: the Frame a real source would give, plus truth
        detections = detector.detect(item.frame)
        gt = item.truth.crops()            # ids, xyxy, visibility of the crops in view
    run.write("out/BF-sim-3")              # MOTChallenge folder (img1/, gt/gt.txt, seqinfo.ini, …)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.detections import Detections
from rowsight.core.errors import ConfigError, InputError
from rowsight.core.frame import Frame, Odometry
from rowsight.core.transforms import Pose2D
from rowsight.sim.topdown.effects import EffectParams, Photometric
from rowsight.sim.topdown.field import CROP, PlantTable, RowLayout, crop_size_m, make_field
from rowsight.sim.topdown.mosaic import FieldMosaic
from rowsight.sim.topdown.motion import (
    SCENARIOS,
    Scenario,
    ScenarioContext,
    Trajectory,
    WheelOdometry,
    drive,
    wheel_odometry,
)
from rowsight.sim.topdown.texture import SoilStyle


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
            need(int(getattr(self, name)) == getattr(self, name) and getattr(self, name) > 0,
                 f"a positive integer {name}", getattr(self, name))
        for name in ("camera_height_m", "fx_px", "frame_rate_hz", "row_spacing_m", "bed_spacing_m"):
            need(math.isfinite(getattr(self, name)) and getattr(self, name) > 0, f"{name} > 0", getattr(self, name))
        for name in ("lateral_drift_m", "heading_wobble_rad", "growth_variation", "position_jitter_m",
                     "weed_density_per_m2", "residue_density_per_m2", "illumination_variation",
                     "overexposure", "vignetting", "exposure_time_s", "noise_sigma", "odometry_scale_error",
                     "odometry_distance_noise", "odometry_yaw_noise_rad_per_sqrt_m"):
            need(math.isfinite(getattr(self, name)) and getattr(self, name) >= 0, f"{name} >= 0", getattr(self, name))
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
            self.illumination_variation, self.shadow_strength, self.robot_shadow, self.cloud_shadows,
            self.overexposure, self.overexposure_fraction, self.vignetting, self.exposure_time_s,
            self.noise_sigma,
        )

    def camera(self) -> Camera:
        """The simulated nadir camera."""
        return Camera.nadir(self.camera_height_m, self.width_px, self.height_px, self.fx_px,
                            forward_offset_m=self.camera_forward_offset_m)


@dataclass(frozen=True, eq=False)
class FrameTruth:
    """Ground truth of one frame: the plants in view (crops and weeds), sorted by id.

    Attributes:
        index: 0-based frame index.
        t_s: Time stamp, seconds.
        T_field_robot: True robot pose.
        ids: ``(n,)`` int64 persistent plant ids (rows of :attr:`SimRun.plants` by id).
        class_ids: ``(n,)`` int64, 0 = crop, 1 = weed.
        xyxy: ``(n, 4)`` float64 boxes of the leaves, pixel-edge coordinates, clipped to the image.
        visibility: ``(n,)`` float64 visible fraction of each box (1 = fully inside the image).
    """

    index: int
    t_s: float
    T_field_robot: Pose2D
    ids: NDArray[np.int64]
    class_ids: NDArray[np.int64]
    xyxy: NDArray[np.float64]
    visibility: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.ids)

    def select(self, mask: NDArray[np.bool_]) -> FrameTruth:
        return FrameTruth(self.index, self.t_s, self.T_field_robot, self.ids[mask], self.class_ids[mask],
                          self.xyxy[mask], self.visibility[mask])

    def crops(self) -> FrameTruth:
        """Only the crops (what ``gt.txt`` lists)."""
        return self.select(self.class_ids == CROP)

    def as_detections(self) -> Detections:
        """The truth as :class:`Detections` (score 1; ``data["id"]``, ``data["visibility"]``)."""
        return Detections(self.xyxy, class_ids=self.class_ids,
                          data={"id": self.ids, "visibility": self.visibility})


@dataclass(frozen=True, eq=False)
class SimFrame:
    """What iterating a :class:`SimRun` yields: the source's :class:`Frame` and the truth beside it."""

    frame: Frame
    truth: FrameTruth


class SimRun:
    """One simulated sequence. Frames are rendered lazily; iterate it, index it, or write it to disk.

    Attributes:
        config: The simulator configuration.
        scenario: Scenario name.
        seed: Seed of the run.
        camera: The camera (``T_robot_camera`` included).
        plants: Every plant of the field (crops have the ids used in ``gt.txt``).
        trajectory: True poses, times and speeds per frame.
        odometry: Noisy wheel odometry per frame.
        soil: The soil's look.
    """

    def __init__(
        self, *, config: TopDownSimConfig, scenario: str, seed: int, camera: Camera, plants: PlantTable,
        trajectory: Trajectory, odometry: WheelOdometry, soil: SoilStyle, mosaic: FieldMosaic,
        photometric: Photometric,
    ) -> None:
        self.config, self.scenario, self.seed = config, scenario, seed
        self.camera, self.plants, self.trajectory, self.odometry, self.soil = camera, plants, trajectory, odometry, soil
        self.mosaic, self.photometric = mosaic, photometric
        self._H = camera.ground_homography()
        self._footprint = camera.footprint_robot_m()
        centre = np.nanmean(self._footprint, axis=0)
        self._fp_centre = centre
        self._fp_radius = float(np.nanmax(np.hypot(*(self._footprint - centre).T)))
        k = camera.intrinsics
        self._ground_centre = camera.pixel_to_ground([[k.cx_px, k.cy_px]])[0]

    @property
    def frame_rate_hz(self) -> float:
        return self.config.frame_rate_hz

    def __len__(self) -> int:
        return len(self.trajectory)

    def _check(self, index: int) -> int:
        i = int(index)
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(f"frame {index} out of range for a run of {len(self)} frames")
        return i

    def __getitem__(self, index: int) -> SimFrame:
        i = self._check(index)
        return SimFrame(self.frame(i), self.truth(i))

    def __iter__(self) -> Iterator[SimFrame]:
        for i in range(len(self)):
            yield self[i]

    def frames(self) -> Iterator[Frame]:
        """The frames alone, as a real source would give them."""
        for i in range(len(self)):
            yield self.frame(i)

    # ------------------------------------------------------------------------ truth
    def truth(self, index: int) -> FrameTruth:
        """Ground truth of frame *index* (no rendering)."""
        i = self._check(index)
        pose = self.trajectory.pose(i)
        c = pose.apply(self._fp_centre[None, :])[0]
        cand = self.plants.near(c, self._fp_radius)
        rows, xyxy, vis = self.plants.boxes_in_view(self.camera, pose, cand)
        return FrameTruth(i, float(self.trajectory.t_s[i]), pose, self.plants.ids[rows], self.plants.class_ids[rows],
                          xyxy, vis)

    # ------------------------------------------------------------------------ images
    def _image_velocity(self, i: int) -> tuple[float, float]:
        n = len(self)
        if n < 2:
            return (0.0, 0.0)
        a, b = max(i - 1, 0), min(i + 1, n - 1)
        p_field = self.trajectory.pose(i).apply(self._ground_centre[None, :])
        uv = [self.camera.ground_to_pixel(self.trajectory.pose(j).inverse().apply(p_field))[0] for j in (a, b)]
        dt = float(self.trajectory.t_s[b] - self.trajectory.t_s[a])
        return (float((uv[1][0] - uv[0][0]) / dt), float((uv[1][1] - uv[0][1]) / dt))

    def ground_image(self, index: int) -> NDArray[np.uint8]:
        """The ground seen in frame *index* before any photometric effect: ``(H, W, 3)`` uint8 BGR."""
        i = self._check(index)
        pose = self.trajectory.pose(i)
        res = self.mosaic.m_per_px
        fp = pose.apply(self._footprint) / res
        c0, r0 = np.floor(np.nanmin(fp, axis=0)).astype(int) - 2
        c1, r1 = np.ceil(np.nanmax(fp, axis=0)).astype(int) + 3
        win, wr, wc = self.mosaic.window(int(r0), int(c0), int(r1), int(c1))
        # window pixel → global mosaic pixel → field metres → robot metres → image pixel
        M = self._H @ pose.inverse().matrix() @ np.array([[res, 0.0, wc * res], [0.0, res, wr * res], [0, 0, 1.0]])
        M = M / M[2, 2]
        k = self.camera.intrinsics
        if abs(M[2, 0]) < 1e-12 and abs(M[2, 1]) < 1e-12:
            return cv2.warpAffine(win, M[:2], (k.width_px, k.height_px), flags=cv2.INTER_LINEAR,
                                  borderMode=cv2.BORDER_REPLICATE)
        return cv2.warpPerspective(win, M, (k.width_px, k.height_px), flags=cv2.INTER_LINEAR,
                                   borderMode=cv2.BORDER_REPLICATE)

    def render(self, index: int) -> NDArray[np.uint8]:
        """The camera image of frame *index*: ``(H, W, 3)`` uint8 BGR, effects applied."""
        i = self._check(index)
        ground = self.ground_image(i)
        return self.photometric.apply(ground, i, float(self.trajectory.t_s[i]), self.trajectory.pose(i),
                                      self._image_velocity(i))

    def frame(self, index: int) -> Frame:
        """The :class:`Frame` of *index* (image, time, noisy wheel odometry)."""
        i = self._check(index)
        odo = Odometry(self.odometry.pose(i), float(self.odometry.speed_mps[i]))
        return Frame(self.render(i), i, float(self.trajectory.t_s[i]), odo,
                     name=f"sim:{self.scenario}:{self.seed}:{i + 1:06d}")

    def write(
        self, out_dir: str | Path, progress: Callable[[int], None] | None = None, *, jpeg_quality: int = 90,
        name: str | None = None,
    ) -> Path:
        """Write the run as a MOTChallenge sequence folder (see :func:`write_sequence`)."""
        from rowsight.sim.topdown.sequence import write_sequence

        return write_sequence(self, out_dir, progress, jpeg_quality=jpeg_quality, name=name)


class TopDownSimulator:
    """Simulates a camera looking straight down from a robot driving along crop rows.

    Parameters are those of :class:`TopDownSimConfig` (same names, defaults and meaning).
    """

    def __init__(
        self,
        width_px: int = 810,
        height_px: int = 1080,
        camera_height_m: float = 1.5,
        fx_px: float = 1280.0,
        camera_forward_offset_m: float = 0.0,
        frame_rate_hz: float = 30.0,
        speed_range_mps: tuple[float, float] = (0.35, 0.45),
        lateral_drift_m: float = 0.02,
        heading_wobble_rad: float = 0.008,
        crop: Literal["lettuce", "cabbage"] = "lettuce",
        growth_stage: float = 3.0,
        growth_variation: float = 0.4,
        rows_per_bed: int = 2,
        beds: int = 1,
        row_spacing_m: float = 0.30,
        bed_spacing_m: float = 1.5,
        plant_spacing_m: tuple[float, float] = (0.30, 0.35),
        position_jitter_m: float = 0.015,
        missing_rate: float = 0.05,
        weed_density_per_m2: float = 5.0,
        residue_density_per_m2: float = 0.0,
        illumination_variation: float = 0.12,
        shadow_strength: float = 0.45,
        robot_shadow: bool = True,
        cloud_shadows: float = 0.2,
        overexposure: float = 0.5,
        overexposure_fraction: float = 0.08,
        vignetting: float = 0.15,
        exposure_time_s: float = 0.005,
        noise_sigma: float = 2.0,
        odometry_scale_error: float = 0.01,
        odometry_distance_noise: float = 0.02,
        odometry_yaw_noise_rad_per_sqrt_m: float = 0.005,
    ) -> None:
        args = {k: v for k, v in locals().items() if k != "self"}  # exactly the parameters
        args["speed_range_mps"] = tuple(speed_range_mps)
        args["plant_spacing_m"] = tuple(plant_spacing_m)
        self.config = TopDownSimConfig(**args)
        self.camera = self.config.camera()

    @classmethod
    def from_config(cls, config: TopDownSimConfig) -> TopDownSimulator:
        """Build from a config (e.g. ``from_mapping(TopDownSimConfig, yaml_section)``)."""
        return cls(**{f.name: getattr(config, f.name) for f in dataclasses.fields(config)})

    def run(self, scenario: str | Scenario = "straight", seed: int = 0, frames: int | None = None) -> SimRun:
        """Plan a run: motion, field and effects (frames are rendered when asked for).

        Args:
            scenario: A name in :data:`SCENARIOS` (``straight``, ``back-and-forth``, ``stop-and-go``,
                ``leave-reenter``) or a :class:`Scenario` instance.
            seed: Non-negative seed; the same seed gives the same images, byte for byte.
            frames: Number of frames, or ``None`` for the scenario's natural length (≈ 300 frames
                straight, ≈ 560 back-and-forth, ≈ 470 stop-and-go, ≈ 660 leave-reenter at the
                defaults). Scenarios scale their distances to fill *frames*; ``leave-reenter`` needs
                ≈ 600 frames at the default speeds to complete its loop.

        Raises:
            UnknownNameError: An unknown scenario name (the message lists the known ones).
            InputError: A negative seed or a frame count under 1.
        """
        if isinstance(seed, bool) or int(seed) != seed or seed < 0:
            raise InputError("seed", "a non-negative integer", repr(seed))
        if frames is not None and (isinstance(frames, bool) or int(frames) != frames or frames < 1):
            raise InputError("frames", "a positive integer or None", repr(frames))
        if isinstance(scenario, str):
            name, plan_maker = scenario, SCENARIOS.create(scenario)
        else:
            name, plan_maker = type(scenario).__name__, scenario
        cfg = self.config
        seq = np.random.SeedSequence([int(seed), 0x51D])
        r_motion, r_field, r_soil, r_fx, r_odo = (np.random.default_rng(s) for s in seq.spawn(5))
        camera = self.camera
        footprint = camera.footprint_robot_m()
        ctx = ScenarioContext(
            cfg.layout.rows_y_m, crop_size_m(cfg.crop, 4.0), float(np.nanmax(np.hypot(*footprint.T))),
            cfg.speed_range_mps, cfg.frame_rate_hz, None if frames is None else int(frames),
        )
        plan = plan_maker.plan(ctx, r_motion)
        traj = drive(plan, frame_rate_hz=cfg.frame_rate_hz, frames=ctx.frames, speed_range_mps=cfg.speed_range_mps,
                     lateral_drift_m=cfg.lateral_drift_m, heading_wobble_rad=cfg.heading_wobble_rad, rng=r_motion)
        # The part of the field any frame sees.
        c, s = np.cos(traj.yaw_rad)[:, None], np.sin(traj.yaw_rad)[:, None]
        fx = traj.x_m[:, None] + c * footprint[None, :, 0] - s * footprint[None, :, 1]
        fy = traj.y_m[:, None] + s * footprint[None, :, 0] + c * footprint[None, :, 1]
        margin = 0.1
        plants = make_field(
            cfg.layout, (float(np.nanmin(fx)) - margin, float(np.nanmax(fx)) + margin),
            (float(np.nanmin(fy)) - margin, float(np.nanmax(fy)) + margin), crop=cfg.crop,
            growth_stage=cfg.growth_stage, growth_variation=cfg.growth_variation,
            plant_spacing_m=cfg.plant_spacing_m, position_jitter_m=cfg.position_jitter_m,
            missing_rate=cfg.missing_rate, weed_density_per_m2=cfg.weed_density_per_m2, rng=r_field,
        )
        soil = SoilStyle.random(r_soil, cfg.residue_density_per_m2)
        mosaic = FieldMosaic(plants, soil, camera.metres_per_pixel())
        photometric = Photometric(camera, cfg.effects, soil.sun_azimuth_rad, len(traj) / cfg.frame_rate_hz,
                                  int(r_fx.integers(0, 2**31 - 1)))
        odo = wheel_odometry(traj, scale_error=cfg.odometry_scale_error, distance_noise=cfg.odometry_distance_noise,
                             yaw_noise_rad_per_sqrt_m=cfg.odometry_yaw_noise_rad_per_sqrt_m, rng=r_odo)
        return SimRun(config=cfg, scenario=name, seed=int(seed), camera=camera, plants=plants, trajectory=traj,
                      odometry=odo, soil=soil, mosaic=mosaic, photometric=photometric)
