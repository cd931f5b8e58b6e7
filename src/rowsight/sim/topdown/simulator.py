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
from typing import Literal

import numpy as np

from rowsight.core.errors import InputError
from rowsight.sim.registry import SIMULATORS
from rowsight.sim.topdown.config import TopDownSimConfig
from rowsight.sim.topdown.effects import Photometric
from rowsight.sim.topdown.field import crop_size_m, make_field
from rowsight.sim.topdown.mosaic import FieldMosaic
from rowsight.sim.topdown.motion import SCENARIOS, Scenario, ScenarioContext, drive, wheel_odometry
from rowsight.sim.topdown.run import FrameTruth, SimFrame, SimRun
from rowsight.sim.topdown.texture import SoilStyle

#: Most frames one run may have (about 9 hours at 30 Hz).
MAX_FRAMES = 1_000_000

__all__ = ["FrameTruth", "SimFrame", "SimRun", "TopDownSimConfig", "TopDownSimulator"]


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
        crop: Literal["lettuce", "cabbage", "oakleaf", "endive", "spinach"] = "lettuce",
        growth_stage: float = 3.0,
        growth_variation: float = 0.4,
        plant_size_scale: float = 1.0,
        leaf_count_scale: float = 1.0,
        leaf_width_scale: float = 1.0,
        leaf_hue_shift_deg: float = 0.0,
        leaf_saturation_scale: float = 1.0,
        leaf_value_scale: float = 1.0,
        rows_per_bed: int = 2,
        beds: int = 1,
        row_spacing_m: float = 0.30,
        bed_spacing_m: float = 1.5,
        plant_spacing_m: tuple[float, float] = (0.30, 0.35),
        position_jitter_m: float = 0.015,
        missing_rate: float = 0.05,
        weed_density_per_m2: float = 5.0,
        residue_density_per_m2: float = 0.0,
        soil_dry_bgr: tuple[float, float, float] | None = None,
        soil_moist_bgr: tuple[float, float, float] | None = None,
        soil_moisture: float | None = None,
        soil_clod_size_m: float | None = None,
        soil_clod_relief: float | None = None,
        soil_grain: float | None = None,
        stone_density_per_m2: float | None = None,
        stone_size_scale: float = 1.0,
        soil_ridges: float = 0.0,
        sun_azimuth_rad: float | None = None,
        illumination_variation: float = 0.12,
        shadow_strength: float = 0.45,
        robot_shadow: bool = True,
        cloud_shadows: float = 0.2,
        overexposure: float = 0.5,
        overexposure_fraction: float = 0.08,
        vignetting: float = 0.15,
        exposure_time_s: float = 0.005,
        noise_sigma: float = 2.0,
        plant_shadow_strength: float = 0.35,
        white_balance_spread: float = 0.025,
        odometry_scale_error: float = 0.01,
        odometry_distance_noise: float = 0.02,
        odometry_yaw_noise_rad_per_sqrt_m: float = 0.005,
    ) -> None:
        args = {k: v for k, v in locals().items() if k != "self"}  # exactly the parameters
        args["speed_range_mps"] = tuple(speed_range_mps)
        args["plant_spacing_m"] = tuple(plant_spacing_m)
        for name in ("soil_dry_bgr", "soil_moist_bgr"):
            if args[name] is not None:
                args[name] = tuple(float(c) for c in args[name])
        self.config = TopDownSimConfig(**args)
        self.camera = self.config.camera()

    def run(self, scenario: str | Scenario = "straight", seed: int = 0, frames: int | None = None) -> SimRun:
        """Plan a run: motion, field and effects (frames are rendered when asked for).

        Args:
            scenario: A name in :data:`SCENARIOS` (``straight``, ``back-and-forth``, ``stop-and-go``,
                ``leave-reenter``) or a :class:`Scenario` instance.
            seed: Non-negative seed; the same seed gives the same images, byte for byte.
            frames: Number of frames, or ``None`` for the scenario's natural length (≈ 290 frames
                straight, ≈ 550 back-and-forth, ≈ 460 stop-and-go, ≈ 710 leave-reenter at the
                defaults). Scenarios scale their distances to fill *frames*; ``leave-reenter`` needs
                ≥ ≈ 450 frames at the default speeds to complete its loop (fewer: truncated).

        The field (plants, soil) depends on *seed* only: runs of different scenarios or lengths with
        one seed drive over the same field.

        Raises:
            UnknownNameError: An unknown scenario name (the message lists the known ones).
            InputError: A negative seed, or a frame count under 1 or over :data:`MAX_FRAMES`.
        """
        if isinstance(seed, bool) or int(seed) != seed or seed < 0:
            raise InputError("seed", "a non-negative integer", repr(seed))
        if frames is not None and (isinstance(frames, bool) or not isinstance(frames, int | float)
                                   or not 1 <= frames <= MAX_FRAMES or int(frames) != frames):
            raise InputError("frames", f"a positive integer up to {MAX_FRAMES} or None", repr(frames))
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
            cfg.layout.rows_y_m,
            crop_size_m(cfg.crop, 4.0, cfg.plant_size_scale),
            float(np.nanmax(np.hypot(*footprint.T))),
            cfg.speed_range_mps,
            cfg.frame_rate_hz,
            None if frames is None else int(frames),
        )
        plan = plan_maker.plan(ctx, r_motion)
        traj = drive(
            plan,
            frame_rate_hz=cfg.frame_rate_hz,
            frames=ctx.frames,
            speed_range_mps=cfg.speed_range_mps,
            lateral_drift_m=cfg.lateral_drift_m,
            heading_wobble_rad=cfg.heading_wobble_rad,
            rng=r_motion,
        )
        # The part of the field any frame sees.
        c, s = np.cos(traj.yaw_rad)[:, None], np.sin(traj.yaw_rad)[:, None]
        fx = traj.x_m[:, None] + c * footprint[None, :, 0] - s * footprint[None, :, 1]
        fy = traj.y_m[:, None] + s * footprint[None, :, 0] + c * footprint[None, :, 1]
        margin = 0.1
        plants = make_field(
            cfg.layout,
            (float(np.nanmin(fx)) - margin, float(np.nanmax(fx)) + margin),
            (float(np.nanmin(fy)) - margin, float(np.nanmax(fy)) + margin),
            crop=cfg.crop,
            growth_stage=cfg.growth_stage,
            growth_variation=cfg.growth_variation,
            plant_spacing_m=cfg.plant_spacing_m,
            position_jitter_m=cfg.position_jitter_m,
            missing_rate=cfg.missing_rate,
            weed_density_per_m2=cfg.weed_density_per_m2,
            seed=int(r_field.integers(0, 2**31 - 1)),
            size_scale=cfg.plant_size_scale,
            leaf_style=cfg.leaf_style,
        )
        soil = SoilStyle.random(r_soil, cfg.residue_density_per_m2)
        overrides = cfg.soil_overrides()
        if overrides:
            soil = dataclasses.replace(soil, **overrides)  # type: ignore[arg-type]
        mosaic = FieldMosaic(plants, soil, camera.metres_per_pixel(), plant_shadow=cfg.plant_shadow_strength)
        photometric = Photometric(
            camera,
            cfg.effects,
            soil.sun_azimuth_rad,
            len(traj) / cfg.frame_rate_hz,
            int(r_fx.integers(0, 2**31 - 1)),
        )
        odo = wheel_odometry(
            traj,
            scale_error=cfg.odometry_scale_error,
            distance_noise=cfg.odometry_distance_noise,
            yaw_noise_rad_per_sqrt_m=cfg.odometry_yaw_noise_rad_per_sqrt_m,
            rng=r_odo,
        )
        return SimRun(
            config=cfg,
            scenario=name,
            seed=int(seed),
            camera=camera,
            plants=plants,
            trajectory=traj,
            odometry=odo,
            soil=soil,
            mosaic=mosaic,
            photometric=photometric,
        )


SIMULATORS.register("topdown", config=TopDownSimConfig)(TopDownSimulator)
