"""``simulate_weeding``: draw a weeding scene from a seed, render the top camera, write the scene folder."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from rowsight.core.camera import R_ROBOT_CAMERA_NADIR, Camera, CameraIntrinsics
from rowsight.core.rgbd import RGBDImage
from rowsight.core.transforms import Transform3D
from rowsight.io.weeding_scene import CROP_CLASS, WEED_CLASS, GroundTruthPlant, WeedingScene, read_scene, write_scene
from rowsight.sim.weeding.config import WeedingSceneConfig
from rowsight.sim.weeding.layout import PlantSpec, draw_layout
from rowsight.sim.weeding.plants import make_sprite
from rowsight.sim.weeding.render import gather, render
from rowsight.sim.weeding.sensor import DepthModel, Exposure, colour_image, depth_image
from rowsight.sim.weeding.world import Grid, World, shadow_band, soil_layers

#: The workspace (gantry x, y), metres.
PATCH_M = (0.8, 0.8)
#: Top camera (D435-like colour stream): 1280×720, 87° horizontal field of view.
TOP_SIZE_PX, TOP_FX_PX = (1280, 720), 674.0
#: World area always covered besides the top camera's view (where the wrist camera can look), gantry metres.
WRIST_REACH_M = ((-0.25, 1.05), (-0.25, 1.05))
WORLD_FILE = "world.npz"


@dataclass(frozen=True, eq=False)
class DrawnScene:
    """A simulated scene in memory (what :func:`simulate_weeding` writes).

    Attributes:
        seed: The seed.
        config: The config.
        specs: The plants as drawn.
        world: The world raster and sprites.
        top: The top camera's image.
        instances: ``(H, W)`` uint16 top-view instance ids of green plant tissue (0 = soil).
        classes: ``(H, W)`` uint8 0 soil, 1 weed, 2 crop.
        plants: Ground truth per plant.
        illuminance_lux: The drawn illuminance.
        wrist_intrinsics: The wrist camera.
        T_tool_camera: The wrist camera's mounting.
        notes: What was drawn for the light (shadow band).
    """

    seed: int
    config: WeedingSceneConfig
    specs: tuple[PlantSpec, ...]
    world: World
    top: RGBDImage
    instances: NDArray[np.uint16]
    classes: NDArray[np.uint8]
    plants: tuple[GroundTruthPlant, ...]
    illuminance_lux: float
    wrist_intrinsics: CameraIntrinsics
    T_tool_camera: Transform3D
    notes: str


def top_camera(rng: np.random.Generator, cfg: WeedingSceneConfig) -> Camera:
    """The top camera centred over the workspace, with the seed's small mounting errors."""
    j, tilt = cfg.mount_jitter_m, math.radians(cfg.mount_tilt_deg)
    t = np.array([PATCH_M[0] / 2, PATCH_M[1] / 2, cfg.top_height_m]) + rng.uniform(-j, j, 3)
    R_err = Transform3D.from_xyz_rpy(np.zeros(3), rng.uniform(-tilt, tilt, 3)).R
    w, h = TOP_SIZE_PX
    intr = CameraIntrinsics(w, h, TOP_FX_PX, TOP_FX_PX, (w - 1) / 2, (h - 1) / 2)
    return Camera(intr, Transform3D(R_err @ R_ROBOT_CAMERA_NADIR, t))


def wrist_camera_model(cfg: WeedingSceneConfig) -> tuple[CameraIntrinsics, Transform3D]:
    """The wrist camera's intrinsics and ``T_tool_camera`` (looking straight down beside the gripper)."""
    w, h = cfg.wrist_width_px, cfg.wrist_height_px
    intr = CameraIntrinsics(w, h, cfg.wrist_fx_px, cfg.wrist_fx_px, (w - 1) / 2, (h - 1) / 2)
    return intr, Transform3D(R_ROBOT_CAMERA_NADIR, np.array([0.0, cfg.wrist_side_m, cfg.wrist_above_tip_m]))


def _grid(cfg: WeedingSceneConfig) -> Grid:
    """Cells covering the nominal top view (with a margin for mounting errors and relief) and the wrist's reach."""
    w, h = TOP_SIZE_PX
    nominal = Camera.nadir(cfg.top_height_m, w, h, TOP_FX_PX, forward_offset_m=PATCH_M[0] / 2,
                           lateral_offset_m=PATCH_M[1] / 2)
    fp = nominal.footprint_robot_m()
    margin = 0.04 + cfg.mount_jitter_m + cfg.top_height_m * math.radians(cfg.mount_tilt_deg) * 2
    x0 = min(fp[:, 0].min() - margin, WRIST_REACH_M[0][0])
    x1 = max(fp[:, 0].max() + margin, WRIST_REACH_M[0][1])
    y0 = min(fp[:, 1].min() - margin, WRIST_REACH_M[1][0])
    y1 = max(fp[:, 1].max() + margin, WRIST_REACH_M[1][1])
    c = cfg.cell_m
    return Grid(float(x0), float(y0), c, (math.ceil((y1 - y0) / c), math.ceil((x1 - x0) / c)))


def _truth(world: World, specs: tuple[PlantSpec, ...], instances: NDArray[np.uint16]) -> tuple[GroundTruthPlant, ...]:
    slices = ndimage.find_objects(instances)
    g = world.grid
    out = []
    by_id = {sp.plant_id: sp for sp in world.sprites}
    for spec in specs:
        sprite = by_id[spec.id]
        pixels = fragments = 0
        if spec.id <= len(slices) and slices[spec.id - 1] is not None:
            m = (instances[slices[spec.id - 1]] == spec.id).astype(np.uint8)
            pixels = int(m.sum())
            fragments = int(cv2.connectedComponents(m, connectivity=8)[0]) - 1
        mat = sprite.material > 0
        yy, xx = np.nonzero(mat)
        dx = g.x0_m + (xx + sprite.left) * g.cell_m - spec.xy_m[0]
        dy = g.y0_m + (yy + sprite.top) * g.cell_m - spec.xy_m[1]
        radius = float(np.hypot(dx, dy).max() + g.cell_m / 2) if len(xx) else 0.0
        height = float(sprite.height_m[mat].max()) if len(xx) else 0.0
        r, c = g.cell_of(*spec.xy_m)
        r, c = min(max(r, 0), g.shape[0] - 1), min(max(c, 0), g.shape[1] - 1)
        out.append(GroundTruthPlant(spec.id, "crop" if spec.plant_class == "crop" else "weed", spec.kind,
                                    (round(spec.xy_m[0], 6), round(spec.xy_m[1], 6)), round(radius, 6),
                                    round(height, 6), round(float(world.soil_z_m[r, c]), 6), fragments, pixels))
    return tuple(out)


def _light(rng: np.random.Generator, cfg: WeedingSceneConfig) -> tuple[float, float, Exposure]:
    lo, hi = cfg.illuminance_lux
    lux = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    kelvin = float(rng.uniform(3800.0, 7000.0))
    return lux, kelvin, Exposure.for_light(lux, kelvin, cfg.colour_noise)


def draw_scene(seed: int, config: WeedingSceneConfig | None = None) -> DrawnScene:
    """Draw everything from *seed* and render the top camera (nothing is written)."""
    cfg = config or WeedingSceneConfig()
    rng = np.random.default_rng([int(seed), 20261217])
    grid = _grid(cfg)
    camera = top_camera(rng, cfg)
    lux, kelvin, exposure = _light(rng, cfg)
    soil_rgb, soil_z, soil_mat, sun = soil_layers(rng, grid, cfg.soil_undulation_m, cfg.clod_relief_m,
                                                  cfg.stone_density_per_m2, cfg.residue_density_per_m2)
    light = np.full(grid.shape, 255, np.uint8)
    notes = "no shadow band"
    if rng.random() < cfg.shadow_probability:
        light, notes = shadow_band(rng, grid, PATCH_M)
    x_range = (grid.x0_m, grid.x0_m + grid.shape[1] * grid.cell_m)
    specs = tuple(draw_layout(rng, cfg, PATCH_M, x_range))
    sun_dir = (math.cos(sun), math.sin(sun))
    sprites = [make_sprite(s, grid.x0_m, grid.y0_m, grid.cell_m, sun_dir) for s in specs]
    wrist_intr, T_tool_camera = wrist_camera_model(cfg)
    header: dict[str, Any] = {
        "seed": int(seed), "illuminance_lux": lux, "colour_temp_k": kelvin, "exposure_gain": exposure.gain,
        "wb_rgb": list(exposure.wb_rgb), "colour_noise": exposure.noise_sigma,
        "wrist_depth_sigma_m": cfg.wrist_depth_sigma_m, "depth_dropout": cfg.depth_dropout, "light": notes,
    }
    world = World(grid, soil_rgb, soil_z, soil_mat, light, sprites, header)
    view = render(world, camera)
    radiance = gather(world.lit_rgb(), view, world.soil_radiance()).astype(np.float32)
    material = gather(world.material, view, world.soil_material)
    rgb = colour_image(radiance, exposure, np.random.default_rng([int(seed), 1]))
    depth = depth_image(view.depth_m, radiance, material, camera.intrinsics.fx_px,
                        DepthModel.top(cfg.top_depth_sigma_m, cfg.depth_dropout), np.random.default_rng([int(seed), 2]))
    instances = gather(world.green_owner(), view).astype(np.uint16)
    lut = np.zeros(len(specs) + 2, np.uint8)
    for s in specs:
        lut[s.id] = CROP_CLASS if s.plant_class == "crop" else WEED_CLASS
    classes = lut[instances]
    top = RGBDImage(rgb, depth, camera, source=f"simulated weeding scene {seed}")
    plants = _truth(world, specs, instances)
    return DrawnScene(int(seed), cfg, specs, world, top, instances, classes, plants, lux, wrist_intr, T_tool_camera,
                      notes)


def simulate_weeding(seed: int, config: WeedingSceneConfig | None = None, *, out: str | Path) -> WeedingScene:
    """Draw the scene of *seed*, write it to the folder *out* and read it back.

    The same seed and config give byte-identical files. See :mod:`rowsight.io.weeding_scene` for the layout.
    """
    drawn = draw_scene(seed, config)
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    drawn.world.save(folder / WORLD_FILE)
    write_scene(folder, top=drawn.top, wrist_intrinsics=drawn.wrist_intrinsics, T_tool_camera=drawn.T_tool_camera,
                crop=drawn.config.crop, seed=drawn.seed, illuminance_lux=drawn.illuminance_lux,
                ground_truth=drawn.plants, instances=drawn.instances, classes=drawn.classes, world_file=WORLD_FILE,
                patch_m=PATCH_M)
    return read_scene(folder)
