"""``simulate_strips``: draw a strip-cropping field from a seed, render every stop, write the scene folder."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rowsight.core.camera import R_ROBOT_CAMERA_NADIR, Camera, CameraIntrinsics
from rowsight.core.georaster import GeoRaster
from rowsight.core.transforms import Pose2D, Transform3D
from rowsight.io.strips_scene import (
    FrameImages,
    GroundTruthStripPlant,
    StripsFrame,
    StripsScene,
    plant_class,
    read_strips_scene,
    write_strips_frame,
    write_strips_scene,
)
from rowsight.sim.strips.config import StripsSceneConfig
from rowsight.sim.strips.layout import Layout, draw_layout, robot_stops
from rowsight.sim.strips.plants import Look, PlantMesh, build_plant, draw_look
from rowsight.sim.strips.render import Geometry, pack, render_frame, render_ndvi_map
from rowsight.sim.strips.sensor import Sensor, expose
from rowsight.sim.strips.soil import Light, Soil, cast_shadows, draw_light, draw_soil

#: The arm's base on the robot: 0.35 m ahead, 0.45 m up, upright, over the middle row.
T_ROBOT_ARM = Transform3D(np.eye(3), np.array([0.35, 0.0, 0.45]))
_SALT = 20260811


@dataclass(frozen=True, eq=False)
class DrawnStrips:
    """A simulated field in memory: everything :func:`simulate_strips` renders and writes."""

    seed: int
    config: StripsSceneConfig
    camera: Camera
    layout: Layout
    look: Look
    meshes: tuple[PlantMesh, ...]
    geometry: Geometry
    soil: Soil
    light: Light
    sensor: Sensor
    frames: tuple[StripsFrame, ...]
    T_field_map: Pose2D
    ms_map: GeoRaster
    plants: tuple[GroundTruthStripPlant, ...]


def _rot(axis: int, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def draw_camera(rng: np.random.Generator, cfg: StripsSceneConfig) -> Camera:
    """The tilted camera: height, pitch (from the vertical, forward), small roll and yaw, maybe a little k1."""
    height = float(rng.uniform(*cfg.camera_height_m))
    pitch = math.radians(rng.uniform(*cfg.pitch_deg))
    ry = math.radians(cfg.roll_yaw_deg)
    roll, yaw = float(rng.uniform(-ry, ry)), float(rng.uniform(-ry, ry))
    R = _rot(2, yaw) @ _rot(1, -pitch) @ R_ROBOT_CAMERA_NADIR @ _rot(2, roll)
    t = np.array([cfg.mount_x_m + rng.uniform(-0.01, 0.01), rng.uniform(-0.01, 0.01), height])
    w, h = cfg.width_px, cfg.height_px
    dist: tuple[float, ...] = ()
    if rng.random() < cfg.distortion_probability and cfg.k1_max > 0:
        dist = (float(rng.uniform(-cfg.k1_max, cfg.k1_max)), 0.0, 0.0, 0.0, 0.0)
    cx, cy = (w - 1) / 2 + rng.uniform(-3, 3) * w / 1280, (h - 1) / 2 + rng.uniform(-3, 3) * h / 960
    return Camera(CameraIntrinsics(w, h, cfg.fx_px, cfg.fx_px, cx, cy, dist), Transform3D(R, t))


def _truth(meshes: tuple[PlantMesh, ...]) -> tuple[GroundTruthStripPlant, ...]:
    out = []
    for m in meshes:
        sp = m.spec
        if sp.species == "weed":
            continue
        out.append(GroundTruthStripPlant(sp.id, plant_class(sp.species, m.radius_m), sp.species,
                                         (round(sp.xy_m[0], 6), round(sp.xy_m[1], 6)), round(m.radius_m, 6),
                                         round(m.height_m, 6), round(m.ndvi, 6), sp.needs_fertilizer, sp.strip,
                                         sp.row))
    return tuple(out)


def draw_strips(seed: int, config: StripsSceneConfig | None = None, frames: int | None = None) -> DrawnStrips:
    """Draw the field, plants, light, camera, stops and the survey's map from *seed* (nothing rendered per frame)."""
    cfg = config or StripsSceneConfig()
    n_frames = cfg.frames if frames is None else int(frames)
    rng = np.random.default_rng([int(seed), _SALT])
    camera = draw_camera(rng, cfg)
    look = draw_look(rng)
    light = draw_light(rng, cfg.illuminance_lux, cfg.sun_elevation_deg)
    layout = draw_layout(rng, cfg, n_frames)
    poses, times = robot_stops(rng, cfg, n_frames, layout.lane_y_m)
    meshes = tuple(build_plant(rng, spec, look) for spec in (*layout.plants, *layout.weeds))
    soil = cast_shadows(draw_soil(rng, layout.size_m, 1.2), list(meshes), light)
    geometry = pack(list(meshes), light)
    sensor = Sensor.draw(rng, light.lux, cfg.colour_noise, cfg.band_noise, cfg.depth_sigma_m, cfg.depth_dropout)
    off, yaw = cfg.map_offset_m, math.radians(cfg.map_yaw_deg)
    T_field_map = Pose2D(float(rng.uniform(-off, off)), float(rng.uniform(-off, off)), float(rng.uniform(-yaw, yaw)))
    ms_map = render_ndvi_map(geometry, soil, layout.size_m, T_field_map, cfg.map_m_per_px, rng, cfg.map_ndvi_change)
    stops = tuple(StripsFrame(i, f"{i:06d}", times[i], poses[i]) for i in range(n_frames))
    return DrawnStrips(int(seed), cfg, camera, layout, look, meshes, geometry, soil, light, sensor, stops,
                       T_field_map, ms_map, _truth(meshes))


def render_stop(drawn: DrawnStrips, i: int, depth: bool = True) -> tuple[FrameImages, np.ndarray, np.ndarray]:
    """Frame *i*'s images and ``(instances, classes)``; each frame's noise has its own stream (seed, i)."""
    fr = drawn.frames[i]
    rendered = render_frame(drawn.geometry, drawn.soil, drawn.light, drawn.camera, fr.T_field_robot)
    rng = np.random.default_rng([drawn.seed, _SALT, 1 + i])
    return expose(rendered, drawn.sensor, rng, depth), rendered.instances, rendered.classes


def simulate_strips(
    seed: int, config: StripsSceneConfig | None = None, *, out: str | Path, frames: int | None = None,
    depth: bool = True, progress: Callable[[int, int], None] | None = None,
) -> StripsScene:
    """Draw, render and write a strips scene folder (the same seed and arguments give byte-identical files)."""
    drawn = draw_strips(seed, config, frames)
    folder = Path(out)
    lay = drawn.layout
    extra = {
        "strips": list(lay.strips), "field_size_m": [round(v, 6) for v in lay.size_m],
        "light": {"sun": [round(float(v), 6) for v in drawn.light.sun], "direct": round(drawn.light.direct, 6),
                  "diffuse": round(drawn.light.diffuse, 6)},
        "weeds": len(lay.weeds),
    }
    write_strips_scene(folder, camera=drawn.camera, T_robot_arm=T_ROBOT_ARM, frames=drawn.frames, seed=int(seed),
                       depth=depth, ms_map=drawn.ms_map, gt_plants=drawn.plants, gt_T_field_map=drawn.T_field_map,
                       illuminance_lux=drawn.light.lux, extra=extra)
    for i, fr in enumerate(drawn.frames):
        images, inst, cls = render_stop(drawn, i, depth)
        write_strips_frame(folder, fr.stem, images, instances=inst, classes=cls)
        if progress is not None:
            progress(i + 1, len(drawn.frames))
    return read_strips_scene(folder)
