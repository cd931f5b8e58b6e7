"""``SimRun``: one planned sequence; renders frames lazily and gives the truth beside them."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.detections import Detections
from rowsight.core.frame import Frame, Odometry
from rowsight.core.transforms import Pose2D
from rowsight.sim.topdown.config import TopDownSimConfig
from rowsight.sim.topdown.effects import Photometric
from rowsight.sim.topdown.field import CROP, PlantTable
from rowsight.sim.topdown.mosaic import FieldMosaic
from rowsight.sim.topdown.motion import Trajectory, WheelOdometry
from rowsight.sim.topdown.texture import SoilStyle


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

    def __post_init__(self) -> None:
        for name in ("ids", "class_ids", "xyxy", "visibility"):
            getattr(self, name).setflags(write=False)

    def __len__(self) -> int:
        return len(self.ids)

    def select(self, mask: NDArray[np.bool_]) -> FrameTruth:
        """The rows picked by a boolean mask (or index array)."""
        return FrameTruth(
            self.index,
            self.t_s,
            self.T_field_robot,
            self.ids[mask],
            self.class_ids[mask],
            self.xyxy[mask],
            self.visibility[mask],
        )

    def crops(self) -> FrameTruth:
        """Only the crops (what ``gt.txt`` lists)."""
        return self.select(self.class_ids == CROP)

    def as_detections(self) -> Detections:
        """The truth as :class:`Detections` (score 1; ``data["id"]``, ``data["visibility"]``)."""
        return Detections(
            self.xyxy, class_ids=self.class_ids, data={"id": self.ids, "visibility": self.visibility}
        )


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
        self,
        *,
        config: TopDownSimConfig,
        scenario: str,
        seed: int,
        camera: Camera,
        plants: PlantTable,
        trajectory: Trajectory,
        odometry: WheelOdometry,
        soil: SoilStyle,
        mosaic: FieldMosaic,
        photometric: Photometric,
    ) -> None:
        self.config, self.scenario, self.seed = config, scenario, seed
        self.camera, self.plants, self.trajectory, self.odometry, self.soil = (
            camera,
            plants,
            trajectory,
            odometry,
            soil,
        )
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
        return FrameTruth(
            i,
            float(self.trajectory.t_s[i]),
            pose,
            self.plants.ids[rows],
            self.plants.class_ids[rows],
            xyxy,
            vis,
        )

    # ------------------------------------------------------------------------ images
    def _image_velocity(self, i: int) -> tuple[float, float]:
        n = len(self)
        if n < 2:
            return (0.0, 0.0)
        a, b = max(i - 1, 0), min(i + 1, n - 1)
        p_field = self.trajectory.pose(i).apply(self._ground_centre[None, :])
        uv = [
            self.camera.ground_to_pixel(self.trajectory.pose(j).inverse().apply(p_field))[0] for j in (a, b)
        ]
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
        M = (
            self._H
            @ pose.inverse().matrix()
            @ np.array([[res, 0.0, wc * res], [0.0, res, wr * res], [0, 0, 1.0]])
        )
        M = M / M[2, 2]
        k = self.camera.intrinsics
        if abs(M[2, 0]) < 1e-12 and abs(M[2, 1]) < 1e-12:
            return cv2.warpAffine(
                win, M[:2], (k.width_px, k.height_px), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
            )
        return cv2.warpPerspective(
            win, M, (k.width_px, k.height_px), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )

    def render(self, index: int) -> NDArray[np.uint8]:
        """The camera image of frame *index*: ``(H, W, 3)`` uint8 BGR, effects applied."""
        i = self._check(index)
        ground = self.ground_image(i)
        return self.photometric.apply(
            ground, i, float(self.trajectory.t_s[i]), self.trajectory.pose(i), self._image_velocity(i)
        )

    def frame(self, index: int) -> Frame:
        """The :class:`Frame` of *index* (image, time, noisy wheel odometry)."""
        i = self._check(index)
        odo = Odometry(self.odometry.pose(i), float(self.odometry.speed_mps[i]))
        return Frame(
            self.render(i),
            i,
            float(self.trajectory.t_s[i]),
            odo,
            name=f"sim:{self.scenario}:{self.seed}:{i + 1:06d}",
        )

    def write(
        self,
        out_dir: str | Path,
        progress: Callable[[int], None] | None = None,
        *,
        jpeg_quality: int = 90,
        name: str | None = None,
        min_visibility: float = 0.0,
    ) -> Path:
        """Write the run as a MOTChallenge sequence folder (see :func:`write_sequence`)."""
        from rowsight.sim.topdown.sequence import write_sequence

        return write_sequence(
            self, out_dir, progress, jpeg_quality=jpeg_quality, name=name, min_visibility=min_visibility
        )
