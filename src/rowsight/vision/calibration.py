"""Camera calibration from board views: checkerboard or ChArUco detection, intrinsics, and the mounting pose.

The algorithm only (files, pictures and the command are ``rowsight.apps.calibrate``):

* :class:`BoardSpec` describes the target; :class:`BoardDetector` finds it in an image and returns a
  :class:`BoardView` (corner pixels and their board coordinates) or ``None``.
* :func:`calibrate_views` runs OpenCV's ``calibrateCamera`` over the views and returns the intrinsics, the RMS
  reprojection error (overall and per view) and each view's reprojected corners (:class:`Calibration`).
* :func:`ground_extrinsics` solves one view of the board lying flat on the ground (``solvePnP``) for the
  camera's ``T_robot_camera``, given where the board is in the robot frame (:func:`board_on_ground`).

Board frame: OpenCV's. x along the first row of corners (``cols``), y along the columns (``rows``), z = x × y,
which points *into* the ground for a board lying face up. The origin is the first inner corner of a
checkerboard, and the top-left outer corner of a ChArUco board (its first inner corner is at
``(square_m, square_m)``). OpenCV finds a checkerboard's corners up to a half turn; the detector turns them so
that the square diagonally outside the origin is the dark one (:func:`orient_checkerboard`). That fixes the
origin only on a board whose inner-corner counts differ in parity (one even, one odd: the two ends of the
diagonal then differ in colour); on any other checkerboard the origin stays ambiguous, and the ground view
refuses it (:attr:`BoardSpec.orientable`). A ChArUco board has no such ambiguity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import CameraIntrinsics
from rowsight.core.errors import InputError
from rowsight.core.transforms import Transform3D

BOARD_KINDS = ("checkerboard", "charuco")
#: ArUco dictionaries a ChArUco board may use (OpenCV's predefined ``DICT_*`` names).
ARUCO_DICTIONARIES: tuple[str, ...] = tuple(sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_")))
#: Fewest views :func:`calibrate_views` accepts.
MIN_VIEWS = 3
#: Fewest ChArUco corners a view needs (fewer, or all on one line, and the view is not used).
MIN_CHARUCO_CORNERS = 6
#: A view whose RMS error exceeds this many times the median view's (and :data:`OUTLIER_MIN_PX`) is flagged.
OUTLIER_FACTOR = 2.0
OUTLIER_MIN_PX = 0.5


@dataclass(frozen=True)
class BoardSpec:
    """A calibration target.

    Args:
        kind: ``"checkerboard"`` or ``"charuco"``.
        cols: Checkerboard: inner corners along a row; ChArUco: squares along a row (OpenCV's conventions).
        rows: Checkerboard: inner corners along a column; ChArUco: squares along a column.
        square_m: Side of one square, metres.
        marker_m: ChArUco: side of one marker, metres (smaller than ``square_m``).
        dictionary: ChArUco: OpenCV's predefined ArUco dictionary (``DICT_4X4_50``, ...).
    """

    kind: str
    cols: int
    rows: int
    square_m: float
    marker_m: float | None = None
    dictionary: str = "DICT_4X4_50"

    def __post_init__(self) -> None:
        if self.kind not in BOARD_KINDS:
            raise InputError("--board", " or ".join(BOARD_KINDS), repr(self.kind))
        low = 2 if self.kind == "checkerboard" else 3
        for name in ("cols", "rows"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= 100:
                what = "inner corners" if self.kind == "checkerboard" else "squares"
                raise InputError(f"--{name}", f"{what} of the {self.kind} as an integer in {low}..100", repr(v))
        if not (math.isfinite(self.square_m) and 0 < self.square_m <= 10):
            raise InputError("--square-m", "the side of a square in (0, 10] m", repr(self.square_m))
        if self.kind == "charuco":
            if self.marker_m is None or not (math.isfinite(self.marker_m) and 0 < self.marker_m < self.square_m):
                raise InputError("--marker-m", f"the side of a ChArUco marker in (0, {self.square_m:g}) m "
                                 "(smaller than a square)", repr(self.marker_m))
            if self.dictionary not in ARUCO_DICTIONARIES:
                raise InputError("--dictionary", "an OpenCV ArUco dictionary such as DICT_4X4_50 or "
                                 "DICT_5X5_100", repr(self.dictionary))
            need = (self.cols * self.rows) // 2
            size = int(self.dictionary.rsplit("_", 1)[-1]) if self.dictionary.rsplit("_", 1)[-1].isdigit() else need
            if size < need:
                raise InputError("--dictionary", f"a dictionary of at least {need} markers for a "
                                 f"{self.cols}x{self.rows} board", f"{self.dictionary} ({size})")

    @property
    def orientable(self) -> bool:
        """Whether the board's origin can be told from a half turn of it: a ChArUco board, or a checkerboard
        with one even and one odd count of inner corners."""
        return self.kind == "charuco" or (self.cols + self.rows) % 2 == 1

    def describe(self) -> str:
        """``"checkerboard 9x6 inner corners, 25 mm squares"`` (for messages)."""
        what = "inner corners" if self.kind == "checkerboard" else f"squares, {self.dictionary}"
        return f"{self.kind} {self.cols}x{self.rows} {what}, {1000 * self.square_m:g} mm squares"

    def corners_m(self) -> NDArray[np.float32]:
        """Every inner corner of the board in board metres ``(N, 3)`` (z = 0), row by row; a view's ``ids``
        index this table."""
        if self.kind == "charuco":
            return np.asarray(self.charuco_board().getChessboardCorners(), dtype=np.float32).reshape(-1, 3)
        n, m = self.cols, self.rows
        jj, ii = np.mgrid[0:m, 0:n]
        pts = np.column_stack([ii.ravel(), jj.ravel(), np.zeros(n * m)]) * self.square_m
        return pts.astype(np.float32)

    def charuco_board(self) -> cv2.aruco.CharucoBoard:
        """The OpenCV ChArUco board (``kind == "charuco"`` only)."""
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard((self.cols, self.rows), self.square_m, float(self.marker_m or 0), dictionary)


@dataclass(frozen=True, eq=False)
class BoardView:
    """The board found in one image.

    Attributes:
        name: The image's name (file name or frame).
        image_px: ``(N, 2)`` float32 corner pixels (sub-pixel).
        ids: ``(N,)`` int64 indices into :meth:`BoardSpec.corners_m`.
        object_m: ``(N, 3)`` float32 the corners in board metres.
    """

    name: str
    image_px: NDArray[np.float32]
    ids: NDArray[np.int64]
    object_m: NDArray[np.float32]


class BoardDetector:
    """Finds a :class:`BoardSpec`'s corners in images (the ChArUco detector is built once)."""

    def __init__(self, board: BoardSpec) -> None:
        self.board = board
        self._corners = board.corners_m()
        self._charuco = cv2.aruco.CharucoDetector(board.charuco_board()) if board.kind == "charuco" else None

    def detect(self, image: NDArray[np.uint8], name: str = "") -> BoardView | None:
        """The board's corners in *image* (``(H, W)`` grey or ``(H, W, 3)`` BGR uint8), or ``None`` when it is
        not found (a checkerboard must be seen whole; a ChArUco board needs :data:`MIN_CHARUCO_CORNERS`
        corners not all on one line)."""
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        if self._charuco is not None:
            return self._detect_charuco(gray, name)
        size = (self.board.cols, self.board.rows)
        ok, corners = cv2.findChessboardCornersSB(gray, size, flags=cv2.CALIB_CB_NORMALIZE_IMAGE)
        if not ok:
            ok, corners = cv2.findChessboardCorners(
                gray, size, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
            if not ok:
                return None
            criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 1e-3)
            corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), criteria)
        ids = np.arange(len(self._corners), dtype=np.int64)
        px = orient_checkerboard(gray, corners.reshape(-1, 2).astype(np.float32), self.board.cols)
        return BoardView(name, px, ids, self._corners)

    def _detect_charuco(self, gray: NDArray[np.uint8], name: str) -> BoardView | None:
        assert self._charuco is not None
        corners, ids, _, _ = self._charuco.detectBoard(gray)
        if ids is None or len(ids) < MIN_CHARUCO_CORNERS:
            return None
        ids = ids.reshape(-1).astype(np.int64)
        obj = self._corners[ids]
        spread = np.linalg.svd(obj[:, :2] - obj[:, :2].mean(axis=0), compute_uv=False)
        if spread[1] < 1e-6 * self.board.square_m:  # every corner on one line: no pose, no calibration
            return None
        return BoardView(name, corners.reshape(-1, 2).astype(np.float32), ids, obj)


def _mean_grey(gray: NDArray[np.uint8], xy: NDArray[np.float32], radius_px: float) -> float:
    h, w = gray.shape
    r = max(1, round(radius_px))
    x, y = round(float(xy[0])), round(float(xy[1]))
    patch = gray[max(0, y - r):min(h, y + r + 1), max(0, x - r):min(w, x + r + 1)]
    return float(patch.mean()) if patch.size else math.nan


def orient_checkerboard(gray: NDArray[np.uint8], image_px: NDArray[np.float32], cols: int) -> NDArray[np.float32]:
    """A checkerboard's corners turned so that the square diagonally outside the first corner is the darker one.

    OpenCV returns the inner corners row by row, starting at either end of the board's diagonal. The squares
    diagonally outside the two ends are compared (mean grey over a fifth of a square): when the first one is the
    lighter, the order is reversed (a half turn of the board). On a board with one even and one odd count of
    inner corners those two squares differ in colour, so this fixes the origin; on other boards it is harmless.

    Args:
        gray: ``(H, W)`` uint8 image.
        image_px: ``(rows·cols, 2)`` corner pixels in OpenCV's order.
        cols: Inner corners along a row.

    Returns:
        ``(rows·cols, 2)`` the same corners, possibly in reverse order.
    """
    c = image_px
    step_a, step_b = c[1] - c[0], c[cols] - c[0]
    radius = 0.2 * min(float(np.linalg.norm(step_a)), float(np.linalg.norm(step_b)))
    first = _mean_grey(gray, c[0] - 0.5 * (step_a + step_b), radius)
    end_a, end_b = c[-2] - c[-1], c[-1 - cols] - c[-1]
    last = _mean_grey(gray, c[-1] - 0.5 * (end_a + end_b), radius)
    if math.isfinite(first) and math.isfinite(last) and first > last:
        return np.ascontiguousarray(c[::-1])
    return c


@dataclass(frozen=True, eq=False)
class Calibration:
    """What :func:`calibrate_views` found.

    Attributes:
        intrinsics: The camera matrix and distortion, for the views' image size.
        rms_px: RMS reprojection error over every corner of every view, pixels.
        views: The views used, in order.
        view_rms_px: ``(V,)`` RMS reprojection error of each view, pixels.
        reprojected_px: Each view's corners reprojected through its fitted pose, ``(N_v, 2)``.
        T_camera_board: Each view's fitted board pose in the camera frame.
        outliers: ``(V,)`` bool: views whose error stands out (:func:`outlier_views`).
    """

    intrinsics: CameraIntrinsics
    rms_px: float
    views: tuple[BoardView, ...]
    view_rms_px: NDArray[np.float64]
    reprojected_px: tuple[NDArray[np.float64], ...]
    T_camera_board: tuple[Transform3D, ...]
    outliers: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, bool))


def outlier_views(view_rms_px: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Views whose RMS error exceeds :data:`OUTLIER_FACTOR` times the median view's and :data:`OUTLIER_MIN_PX`
    (a blurred frame, a misdetected corner, a bent board): worth dropping and calibrating again."""
    e = np.asarray(view_rms_px, dtype=np.float64)
    if len(e) == 0:
        return np.zeros(0, bool)
    return (e > OUTLIER_FACTOR * float(np.median(e))) & (e > OUTLIER_MIN_PX)


def _transform(rvec: NDArray[np.float64], tvec: NDArray[np.float64]) -> Transform3D:
    R, _ = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3))
    return Transform3D(R, np.asarray(tvec, dtype=np.float64).reshape(3))


def _reproject(view: BoardView, T_camera_board: Transform3D, K: NDArray[np.float64],
               dist: NDArray[np.float64]) -> NDArray[np.float64]:
    rvec, _ = cv2.Rodrigues(T_camera_board.R)
    uv, _ = cv2.projectPoints(view.object_m.astype(np.float64), rvec, T_camera_board.t_m, K, dist)
    return uv.reshape(-1, 2)


def _rms(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    return float(np.sqrt(np.mean(np.sum((np.asarray(a, np.float64) - b) ** 2, axis=1))))


def calibrate_views(views: list[BoardView], image_size: tuple[int, int], *, dist_coeffs: int = 5,
                    source: str | None = None) -> Calibration:
    """Calibrate a camera from its board views (OpenCV ``calibrateCamera``).

    Args:
        views: At least :data:`MIN_VIEWS` views of the board, all from images of *image_size*.
        image_size: ``(width_px, height_px)``.
        dist_coeffs: Distortion coefficients to fit: 4 (k1, k2, p1, p2), 5 (+ k3) or 8 (rational model).
        source: Named in errors (the images' folder).

    Raises:
        InputError: Too few views, or an unsupported *dist_coeffs*.
    """
    if len(views) < MIN_VIEWS:
        raise InputError(source, f"the board in at least {MIN_VIEWS} images", f"{len(views)}")
    flags = {4: cv2.CALIB_FIX_K3, 5: 0, 8: cv2.CALIB_RATIONAL_MODEL}.get(dist_coeffs)
    if flags is None:
        raise InputError("--dist-coeffs", "4, 5 or 8 distortion coefficients", str(dist_coeffs))
    w, h = image_size
    obj = [v.object_m.reshape(-1, 1, 3) for v in views]
    img = [v.image_px.reshape(-1, 1, 2) for v in views]
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-9)
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj, img, (w, h), None, None, flags=flags, criteria=criteria)
    dist = np.asarray(dist, dtype=np.float64).reshape(-1)[:dist_coeffs]
    poses = tuple(_transform(r, t) for r, t in zip(rvecs, tvecs, strict=True))
    reproj = tuple(_reproject(v, T, K, dist) for v, T in zip(views, poses, strict=True))
    per_view = np.array([_rms(v.image_px, r) for v, r in zip(views, reproj, strict=True)])
    intr = CameraIntrinsics(w, h, float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), tuple(dist))
    return Calibration(intr, float(rms), tuple(views), per_view, reproj, poses, outlier_views(per_view))


def board_on_ground(x_m: float, y_m: float, yaw_rad: float = 0.0) -> Transform3D:
    """``T_robot_board`` of a board lying face up on the ground (robot z = 0).

    Args:
        x_m: The board origin's robot x (forward), metres.
        y_m: The board origin's robot y (left), metres.
        yaw_rad: Angle of the board's x axis from the robot's x axis, counter-clockwise seen from above.
            The board's y axis is then 90° clockwise from its x axis (seen from above) and its z axis points
            down (a face-up board seen from a camera above it).
    """
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    R = np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])
    return Transform3D(R, np.array([x_m, y_m, 0.0]))


def board_pose(view: BoardView, intrinsics: CameraIntrinsics) -> tuple[Transform3D, NDArray[np.float64], float]:
    """``T_camera_board`` of one view through known intrinsics (planar ``solvePnP``, IPPE then refined), the
    reprojected corners ``(N, 2)`` and their RMS error, pixels.

    Raises:
        InputError: ``solvePnP`` finds no pose (degenerate corners).
    """
    K, dist = intrinsics.K, intrinsics.dist_array
    obj = view.object_m.astype(np.float64).reshape(-1, 1, 3)
    img = view.image_px.astype(np.float64).reshape(-1, 1, 2)
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise InputError(view.name, "a view of the board OpenCV's solvePnP can solve", "no pose")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec)
    T = _transform(rvec, tvec)
    reproj = _reproject(view, T, K, dist)
    return T, reproj, _rms(view.image_px, reproj)


def ground_extrinsics(view: BoardView, intrinsics: CameraIntrinsics, T_robot_board: Transform3D
                      ) -> tuple[Transform3D, NDArray[np.float64], float]:
    """The camera's mounting ``T_robot_camera`` from one view of the board on the ground.

    Args:
        view: The board lying flat on the ground under the robot.
        intrinsics: The calibrated intrinsics (for images of that view's size).
        T_robot_board: Where the board is (:func:`board_on_ground`).

    Returns:
        ``T_robot_camera``, the view's reprojected corners ``(N, 2)`` and their RMS error, pixels.
    """
    T_camera_board, reproj, rms = board_pose(view, intrinsics)
    return T_robot_board @ T_camera_board.inverse(), reproj, rms


__all__ = ["ARUCO_DICTIONARIES", "BOARD_KINDS", "MIN_VIEWS", "BoardDetector", "BoardSpec", "BoardView",
           "Calibration", "board_on_ground", "board_pose", "calibrate_views", "ground_extrinsics", "outlier_views"]
