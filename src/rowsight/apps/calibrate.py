"""``rowsight calibrate``: intrinsics from board views, ``T_robot_camera`` from a ground view, files and a picture.

The algorithm is :mod:`rowsight.vision.calibration`; the files are :mod:`rowsight.io.calibration`'s (OpenCV
``FileStorage`` YAML and ROS ``camera_info`` YAML); the picture (``reprojection.png``) is drawn by
:mod:`rowsight.viz.calibration`. The images come from any source :func:`rowsight.io.sources.open_source` reads
(an image folder, a video; with ``topic`` a bag).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.apps.common import Progress, no_progress
from rowsight.core.camera import Camera, CameraIntrinsics
from rowsight.core.errors import CalibrationError, InputError
from rowsight.core.transforms import Transform3D
from rowsight.io.calibration import save_opencv_yaml, save_ros_yaml
from rowsight.io.images import read_image
from rowsight.io.sources import open_source
from rowsight.vision.calibration import (
    MIN_VIEWS,
    BoardDetector,
    BoardSpec,
    BoardView,
    Calibration,
    board_on_ground,
    calibrate_views,
    ground_extrinsics,
)
from rowsight.viz.calibration import compose_figure, draw_reprojection, error_bars

#: Longest side of the thumbnails kept for the picture, pixels.
THUMB_PX = 640
#: File names listed in a message before "and N more".
LIST_NAMES = 6


@dataclass(frozen=True)
class GroundTarget:
    """The ground view: an image of the board lying face up on the ground and where its origin is.

    Attributes:
        image: The image file (same camera and size as the calibration views).
        x_m: Board origin, robot x (forward), metres.
        y_m: Board origin, robot y (left), metres.
        yaw_deg: Board x axis from robot x, counter-clockwise seen from above, degrees.
    """

    image: Path
    x_m: float
    y_m: float
    yaw_deg: float = 0.0

    @property
    def T_robot_board(self) -> Transform3D:
        return board_on_ground(self.x_m, self.y_m, math.radians(self.yaw_deg))


def parse_board_origin(text: str, flag: str = "--board-origin-robot") -> tuple[float, float, float]:
    """``"X_M,Y_M[,YAW_DEG]"`` → ``(x_m, y_m, yaw_deg)``, finite, |x|, |y| ≤ 100 m.

    Raises:
        InputError: Not two or three numbers, or out of bounds (naming *flag*).
    """
    parts = [s.strip() for s in str(text).split(",")]
    try:
        vals = [float(p) for p in parts] if len(parts) in (2, 3) else []
    except ValueError:
        vals = []
    if not vals or not all(math.isfinite(v) for v in vals):
        raise InputError(flag, "X_M,Y_M[,YAW_DEG]: the board origin in the robot frame (e.g. 0.8,0.1,90)",
                         repr(text))
    if max(abs(vals[0]), abs(vals[1])) > 100:
        raise InputError(flag, "a board origin within 100 m of the robot origin", repr(text))
    return vals[0], vals[1], vals[2] if len(vals) == 3 else 0.0


@dataclass
class _Found:
    views: list[BoardView] = field(default_factory=list)
    thumbs: list[tuple[NDArray[np.uint8], float]] = field(default_factory=list)
    missed: list[str] = field(default_factory=list)
    size: tuple[int, int] | None = None


def _names(names: list[str]) -> str:
    more = f" and {len(names) - LIST_NAMES} more" if len(names) > LIST_NAMES else ""
    return ", ".join(names[:LIST_NAMES]) + more if names else "none"


def _thumb(image: NDArray[np.uint8]) -> tuple[NDArray[np.uint8], float]:
    f = min(1.0, THUMB_PX / max(image.shape[:2]))
    if f == 1.0:
        return image.copy(), 1.0
    return cv2.resize(image, (round(image.shape[1] * f), round(image.shape[0] * f)), interpolation=cv2.INTER_AREA), f


def find_views(images: Path, detector: BoardDetector, *, step: int = 1, topic: str | None = None,
               max_views: int = 40, progress: Progress = no_progress) -> _Found:
    """The board in every *step*-th frame of *images* (folder, video or bag), with thumbnails for the picture.

    At most ``2 * max_views`` views are kept, spread evenly over those found (a long video holds no more).
    """
    if step < 1:
        raise InputError("--step", "a positive frame step", str(step))
    found = _Found()
    every, seen = 1, 0
    with open_source(images, topic=topic) as source:
        total = source.num_frames
        for frame in source:
            progress(frame.index + 1, total)
            if frame.index % step:
                continue
            name = frame.name or f"frame {frame.index}"
            view = detector.detect(frame.image, name)
            if view is None:
                found.missed.append(name)
                continue
            found.size = (frame.image.shape[1], frame.image.shape[0])
            seen += 1
            if (seen - 1) % every:
                continue
            found.views.append(view)
            found.thumbs.append(_thumb(frame.image))
            if len(found.views) > 2 * max_views:  # thin to every other view, and keep every other from now on
                found.views, found.thumbs, every = found.views[::2], found.thumbs[::2], every * 2
    return found


def _even(n: int, keep: int) -> list[int]:
    """*keep* indices spread evenly over ``range(n)`` (all when ``n <= keep``)."""
    if n <= keep:
        return list(range(n))
    return sorted({round(i * (n - 1) / (keep - 1)) for i in range(keep)})


@dataclass(frozen=True)
class CalibrateResult:
    """What ``rowsight calibrate`` did.

    Attributes:
        calibration: The fit (intrinsics, errors per view).
        camera: The camera with ``T_robot_camera`` when a ground view was given, else ``None``.
        ground_rms_px: The ground view's reprojection error through the fitted intrinsics, pixels.
        missed: Images in which the board was not found.
        written: The files written.
    """

    calibration: Calibration
    camera: Camera | None
    ground_rms_px: float | None
    missed: tuple[str, ...]
    written: tuple[Path, ...]

    def lines(self) -> list[str]:
        """The report: intrinsics, overall and per-view errors (flagged views marked), files."""
        c, k = self.calibration, self.calibration.intrinsics
        out = [f"{len(c.views)} views ({len(self.missed)} images without the board"
               + (f": {_names(list(self.missed))}" if self.missed else "") + ")",
               f"fx {k.fx_px:.2f} px, fy {k.fy_px:.2f} px, cx {k.cx_px:.2f} px, cy {k.cy_px:.2f} px, "
               f"distortion [{', '.join(f'{d:.5g}' for d in k.dist)}]",
               f"RMS reprojection error {c.rms_px:.3f} px"]
        for v, e, bad in zip(c.views, c.view_rms_px, c.outliers, strict=True):
            out.append(f"  {v.name}: {e:.3f} px" + ("  <- outlier: check or drop this image" if bad else ""))
        if self.camera is not None:
            t = self.camera.T_robot_camera.t_m
            out.append(f"T_robot_camera: camera at x {t[0]:.3f} m, y {t[1]:.3f} m, height {t[2]:.3f} m, looking "
                       f"{self.camera.depression_deg:.1f}° below the horizon (ground view {self.ground_rms_px:.3f} px)")
        out.append("wrote " + ", ".join(str(p) for p in self.written))
        return out


def _ground(target: GroundTarget, detector: BoardDetector, intr: CameraIntrinsics
            ) -> tuple[Camera, BoardView, NDArray[np.float64], float, NDArray[np.uint8]]:
    if not detector.board.orientable:
        raise InputError("--ground", "a ChArUco board, or a checkerboard with one even and one odd count of inner "
                         "corners, for the ground view (its origin must not be ambiguous by a half turn)",
                         f"a {detector.board.describe()}")
    image = read_image(target.image)
    if (image.shape[1], image.shape[0]) != intr.size:
        raise CalibrationError(target.image, f"a ground view of the calibrated size {intr.width_px}x"
                               f"{intr.height_px} px", f"{image.shape[1]}x{image.shape[0]} px")
    view = detector.detect(image, target.image.name)
    if view is None:
        raise InputError(target.image, f"the board ({detector.board.describe()}) lying on the ground",
                         "no board found")
    T, reproj, rms = ground_extrinsics(view, intr, target.T_robot_board)
    try:
        camera = Camera(intr, T)
    except InputError as exc:
        raise CalibrationError(target.image, f"{exc.expected} (check --board-origin-robot and that the board lies "
                               "face up under the camera)", exc.got) from None
    return camera, view, reproj, rms, image


def write_picture(path: Path, cal: Calibration, thumbs: list[tuple[NDArray[np.uint8], float]],
                  ground: tuple[BoardView, NDArray[np.float64], float, NDArray[np.uint8]] | None) -> Path:
    """``reprojection.png``: the worst and the best view (and the ground view) with detected and reprojected
    corners above the per-view error chart."""
    order = np.argsort(cal.view_rms_px)
    picks = [int(order[-1])] + ([int(order[0])] if len(order) > 1 else [])
    panels = []
    for i, label in zip(picks, ("worst", "best"), strict=False):
        img, f = thumbs[i]
        panels.append(draw_reprojection(img, cal.views[i].image_px, cal.reprojected_px[i],
                                        f"{label}: {cal.views[i].name} {cal.view_rms_px[i]:.3f} px", f))
    if ground is not None:
        view, reproj, rms, image = ground
        img, f = _thumb(image)
        panels.append(draw_reprojection(img, view.image_px, reproj, f"ground view {view.name}: {rms:.3f} px", f))
    chart = error_bars([v.name for v in cal.views], cal.view_rms_px.tolist(), cal.outliers.tolist(), cal.rms_px)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), compose_figure(panels, chart)):
        raise InputError(path, "a writable .png path for the picture", "a failed write")
    return path


def run_calibrate(images: Path, board: BoardSpec, out: Path, *, ros_out: Path | None = None,
                  picture: Path | None = None, ground: GroundTarget | None = None, topic: str | None = None,
                  step: int = 1, max_views: int = 40, dist_coeffs: int = 5, camera_name: str = "camera",
                  progress: Progress = no_progress) -> CalibrateResult:
    """Calibrate from the board views in *images*; write *out* (OpenCV YAML), *ros_out* (ROS camera_info) and
    *picture* (default ``reprojection.png`` beside *out*).

    Raises:
        InputError: The board is found in fewer than :data:`MIN_VIEWS` images (the message names the images
            with and without it), the ground view shows no board, or the fitted pose is no camera above the
            ground looking at it.
    """
    if max_views < MIN_VIEWS:
        raise InputError("--max-views", f"at least {MIN_VIEWS} views", str(max_views))
    detector = BoardDetector(board)
    found = find_views(Path(images), detector, step=step, topic=topic, max_views=max_views, progress=progress)
    if len(found.views) < MIN_VIEWS or found.size is None:
        raise InputError(images, f"the board ({board.describe()}) in at least {MIN_VIEWS} images",
                         f"{len(found.views)} (found in: {_names([v.name for v in found.views])}; "
                         f"not found in: {_names(found.missed)})")
    keep = _even(len(found.views), max_views)
    cal = calibrate_views([found.views[i] for i in keep], found.size, dist_coeffs=dist_coeffs, source=str(images))
    thumbs = [found.thumbs[i] for i in keep]
    camera, ground_info, ground_rms = None, None, None
    if ground is not None:
        camera, view, reproj, ground_rms, image = _ground(ground, detector, cal.intrinsics)
        ground_info = (view, reproj, ground_rms, image)
    written = [Path(out)]
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    save_opencv_yaml(camera if camera is not None else cal.intrinsics, out)
    if ros_out is not None:
        Path(ros_out).parent.mkdir(parents=True, exist_ok=True)
        save_ros_yaml(camera if camera is not None else cal.intrinsics, ros_out, camera_name)
        written.append(Path(ros_out))
    pic = Path(picture) if picture is not None else Path(out).parent / "reprojection.png"
    written.append(write_picture(pic, cal, thumbs, ground_info))
    return CalibrateResult(cal, camera, ground_rms, tuple(found.missed), tuple(written))


__all__ = ["CalibrateResult", "GroundTarget", "find_views", "parse_board_origin", "run_calibrate", "write_picture"]
