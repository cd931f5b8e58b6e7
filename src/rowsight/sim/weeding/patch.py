"""``SimulatedPatch``: the simulated world of a scene, for the wrist camera and the gripper."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from rowsight.core.camera import Camera, CameraIntrinsics
from rowsight.core.errors import InputError
from rowsight.core.rgbd import RGBDImage
from rowsight.core.transforms import Transform3D
from rowsight.io.weeding_scene import GraspOutcome, GroundTruthPlant, WeedingScene, plant_at_grasp, read_scene
from rowsight.sim.weeding.render import gather, render
from rowsight.sim.weeding.sensor import DepthModel, Exposure, colour_image, depth_image
from rowsight.sim.weeding.world import World


class SimulatedPatch:
    """The patch of a simulated scene: re-render it from any wrist-camera pose, pull plants out of it.

    Captures are deterministic: the *n*-th capture of a patch loaded from a scene always has the same noise.
    Instance ids stay those of the scene's ground truth; a removed plant no longer shows (what it covered
    shows again) and can no longer be pulled.

    Args:
        world: The world raster.
        wrist_intrinsics: The wrist camera's intrinsics.
        plants: Ground truth of the plants in the world.
        T_tool_camera: The wrist camera's mounting (for :meth:`camera_at`).
        source: Name for messages and image sources.
    """

    def __init__(self, world: World, wrist_intrinsics: CameraIntrinsics, plants: Sequence[GroundTruthPlant],
                 T_tool_camera: Transform3D, source: str = "simulated patch") -> None:
        self.world = world
        self.wrist_intrinsics = wrist_intrinsics
        self.T_tool_camera = T_tool_camera
        self.source = source
        self._plants = {p.id: p for p in plants}
        h = world.header
        self._seed = int(h.get("seed", 0))
        self._exposure = Exposure(float(h.get("exposure_gain", 1.0)), tuple(h.get("wb_rgb", (1.0, 1.0, 1.0))),
                                  float(h.get("colour_noise", 2.0)))
        self._depth = DepthModel.wrist(float(h.get("wrist_depth_sigma_m", 0.0003)),
                                       float(h.get("depth_dropout", 0.005)))
        self._captures = 0
        self._radiance, self._soil_radiance = world.lit_rgb(), world.soil_radiance()

    @classmethod
    def from_scene(cls, scene: WeedingScene | str | Path) -> SimulatedPatch:
        """Load the world of a simulated scene (a :class:`WeedingScene` or its folder).

        Raises:
            InputError: A real scene (no world) or an unreadable ``world.npz``.
        """
        sc = scene if isinstance(scene, WeedingScene) else read_scene(scene)
        if sc.world_path is None or sc.ground_truth is None:
            raise InputError(sc.path / "scene.json", "a simulated scene with a world and ground truth",
                             "a scene without them (a real scene?)")
        return cls(World.load(sc.world_path), sc.wrist_intrinsics, sc.ground_truth, sc.T_tool_camera, str(sc.path))

    # ------------------------------------------------------------------------------------------- camera
    def camera_at(self, tool_xyz_m: ArrayLike) -> Camera:
        """The wrist camera with the gripper tip at *tool_xyz_m* (gantry metres)."""
        T_gantry_tool = Transform3D(np.eye(3), np.asarray(tool_xyz_m, dtype=np.float64).reshape(3))
        return Camera(self.wrist_intrinsics, T_gantry_tool @ self.T_tool_camera)

    def capture(self, T_gantry_camera: Transform3D, t_s: float = 0.0) -> RGBDImage:
        """The wrist camera's colour and depth from pose *T_gantry_camera* (camera optical frame → gantry).

        Pixels that see nothing of the world (beyond its edge) are black with no depth; depths outside
        0.07-0.5 m are missing, as on a D405. The gripper itself is not drawn.

        Args:
            T_gantry_camera: The camera's optical frame in the gantry frame (:meth:`camera_at` gives it for a tool
                tip position).
            t_s: Capture time written on the image (the patch does not change with time).
        """
        camera = Camera(self.wrist_intrinsics, T_gantry_camera)
        view = render(self.world, camera)
        radiance = gather(self._radiance, view, self._soil_radiance).astype(np.float32)
        material = gather(self.world.material, view, self.world.soil_material)
        n = self._captures
        self._captures += 1
        rgb = colour_image(radiance, self._exposure, np.random.default_rng([self._seed, 11, n]))
        depth = depth_image(view.depth_m, radiance, material, self.wrist_intrinsics.fx_px, self._depth,
                            np.random.default_rng([self._seed, 12, n]))
        return RGBDImage(rgb, depth, camera, t_s=t_s, source=f"{self.source} wrist capture {n}")

    def instances(self, T_gantry_camera: Transform3D) -> np.ndarray:
        """``(H, W)`` uint16 ids of the green plant tissue the wrist camera sees from that pose (0 = soil)."""
        view = render(self.world, Camera(self.wrist_intrinsics, T_gantry_camera))
        return gather(self.world.green_owner(), view).astype(np.uint16)

    # ------------------------------------------------------------------------------------------- plants
    @property
    def plants(self) -> tuple[GroundTruthPlant, ...]:
        """The plants still in the soil."""
        return tuple(self._plants.values())

    def remove(self, plant_id: int) -> None:
        """Take a plant out of the world (later captures no longer show it).

        Raises:
            InputError: No such plant, or it was already removed.
        """
        if plant_id not in self._plants or not self.world.remove(plant_id):
            raise InputError(self.source, "the id of a plant still in the patch", repr(plant_id))
        del self._plants[plant_id]
        self._radiance, self._soil_radiance = self.world.lit_rgb(), self.world.soil_radiance()

    def pull(self, xyz_m: ArrayLike, jaw_reach_m: float = 0.02) -> GraspOutcome:
        """Close the gripper at gantry *xyz_m*: :func:`~rowsight.io.weeding_scene.plant_at_grasp` on the plants
        still in the soil; a pulled plant is removed."""
        outcome = plant_at_grasp(self.plants, xyz_m, jaw_reach_m)
        if outcome.pulled and outcome.plant_id is not None:
            self.remove(outcome.plant_id)
        return outcome
