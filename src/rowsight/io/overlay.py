"""What a results sink shows of one frame, computed once for every sink (a bag, the Foxglove live view).

An app hands each frame's outputs to its sinks as a :class:`FrameResults`. The look — a box's colour and
label, a plant's status colour in the field map, a nozzle's state — is decided here, in neutral primitives
(:class:`Overlay`, :class:`FieldPlants`, :class:`NozzleStates`); :mod:`rowsight.io.bags.results` turns them
into ROS messages and :mod:`rowsight.viz.live` into Foxglove's own schemas, so neither repeats the other.
Colours are RGBA floats in ``[0, 1]``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from types import TracebackType
from typing import ClassVar, Self

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.detections import Detections
from rowsight.core.frame import Odometry
from rowsight.core.rows import CropRows, RowEstimate
from rowsight.core.tracks import Tracks
from rowsight.core.transforms import Pose2D

#: The named colours of every overlay, BGR uint8 (the one home of the palette: :mod:`rowsight.viz.draw` draws
#: with them, the sinks send them as RGBA through :func:`rgba`).
GREEN, RED, YELLOW, CYAN = (60, 220, 60), (40, 40, 230), (0, 220, 255), (230, 200, 40)
WHITE, BLACK = (255, 255, 255), (0, 0, 0)


def rgba(bgr: tuple[int, int, int], alpha: float = 1.0) -> tuple[float, float, float, float]:
    """A BGR uint8 colour of the palette as RGBA floats in ``[0, 1]``."""
    b, g, r = bgr
    return (r / 255, g / 255, b / 255, float(alpha))


#: A detection's box colour (green), RGBA.
DETECTION_RGBA = rgba(GREEN)
#: A treated plant's dot: diameter, pixels, and colour (cyan).
DOT_DIAMETER_PX, TREATED_RGBA = 14.0, rgba(CYAN)
#: Plant status in the field map: code → name.
STATUS_NAMES = {0: "seen", 1: "claimed", 2: "treated"}
#: Status code → RGBA (seen: white, claimed: yellow, treated: cyan).
STATUS_RGBA = {0: (0.9, 0.9, 0.9, 0.9), 1: rgba(YELLOW), 2: TREATED_RGBA}
#: Nozzle state → RGBA (closed: grey, open: cyan).
NOZZLE_RGBA = {False: (0.3, 0.3, 0.3, 0.6), True: TREATED_RGBA}
#: Box outline thickness of a matched and a predicted box, pixels.
BOX_THICKNESS_PX, PREDICTED_THICKNESS_PX = 2.0, 1.0
#: Labels: font height, pixels, and background.
LABEL_FONT_PX, LABEL_BACKGROUND_RGBA = 14.0, (0.0, 0.0, 0.0, 0.6)
#: Crop rows: colour (yellow) and thickness, pixels.
ROW_RGBA, ROW_THICKNESS_PX = rgba(YELLOW), 3.0
#: JPEG quality of images sent to sinks.
JPEG_QUALITY = 85
#: Plant radius drawn when the tracker reports none, metres.
DEFAULT_RADIUS_M = 0.05


def id_rgb(track_id: int) -> tuple[int, int, int]:
    """A stable, well-separated ``(r, g, b)`` uint8 colour for an id (golden-ratio hue walk); the one home of
    id colours (:func:`rowsight.viz.draw.id_color` is its BGR order)."""
    hue = int((track_id * 0.618033988749895 % 1.0) * 179)
    b, g, r = cv2.cvtColor(np.uint8([[[hue, 200, 255]]]), cv2.COLOR_HSV2BGR)[0, 0]
    return (int(r), int(g), int(b))


def id_rgba(track_id: int) -> tuple[float, float, float, float]:
    """:func:`id_rgb` as RGBA floats in ``[0, 1]``."""
    r, g, b = id_rgb(track_id)
    return (r / 255, g / 255, b / 255, 1.0)


@dataclass(frozen=True, eq=False)
class Overlay:
    """Image-space primitives of one frame (pixels of its image).

    Attributes:
        xyxy: ``(N, 4)`` boxes ``[x1, y1, x2, y2]``, pixels.
        rgba: ``(N, 4)`` box colours.
        labels: N texts, drawn at each box's top-left corner.
        dashed: ``(N,)`` bool: a predicted box (no detection matched it this frame).
        dots_uv: ``(M, 2)`` filled dots (a treated plant's centre), pixels.
        lines_uv: Open polylines, each ``(K, 2)`` pixels (crop rows), drawn in :data:`ROW_RGBA`.
    """

    xyxy: NDArray[np.float64]
    rgba: NDArray[np.float64]
    labels: tuple[str, ...]
    dashed: NDArray[np.bool_]
    dots_uv: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    lines_uv: tuple[NDArray[np.float64], ...] = ()

    def __len__(self) -> int:
        return len(self.xyxy)


@dataclass(frozen=True)
class Polygon:
    """An outline through ``points_uv`` ``(K, 2)`` pixels, ``rgba``, ``thickness_px``; ``closed``: back to the
    first point (a box), else an open polyline (a crop row)."""

    points_uv: NDArray[np.float64]
    rgba: tuple[float, ...]
    thickness_px: float
    closed: bool = True


@dataclass(frozen=True)
class Label:
    """A text with its bottom-left at ``uv`` (pixels), ``font_px`` high, on a ``background_rgba`` box."""

    uv: tuple[float, float]
    text: str
    rgba: tuple[float, ...]
    font_px: float = LABEL_FONT_PX
    background_rgba: tuple[float, ...] = LABEL_BACKGROUND_RGBA


@dataclass(frozen=True)
class Dot:
    """A filled circle at ``uv`` (pixels), ``diameter_px`` across."""

    uv: tuple[float, float]
    diameter_px: float
    rgba: tuple[float, ...]


def annotation_primitives(overlay: Overlay) -> tuple[list[Polygon], list[Label], list[Dot]]:
    """An overlay as outlines (a box each: thinner when predicted), labels (at each box's top-left) and dots:
    what every image-annotation format (``foxglove_msgs``, foxglove-sdk) draws."""
    rgba = [tuple(float(v) for v in c) for c in overlay.rgba]
    polys = [Polygon(corners, rgba[k], PREDICTED_THICKNESS_PX if overlay.dashed[k] else BOX_THICKNESS_PX)
             for k, corners in enumerate(box_corners(overlay.xyxy))]
    labels = [Label((float(overlay.xyxy[k, 0]), float(overlay.xyxy[k, 1])), text, rgba[k])
              for k, text in enumerate(overlay.labels)]
    dots = [Dot((float(u), float(v)), DOT_DIAMETER_PX, TREATED_RGBA) for u, v in overlay.dots_uv]
    polys += [Polygon(np.asarray(line), ROW_RGBA, ROW_THICKNESS_PX, closed=False) for line in overlay.lines_uv]
    return polys, labels, dots


def detection_overlay(detections: Detections, class_names: tuple[str, ...] = ()) -> Overlay:
    """Green boxes labelled ``class score`` (the class name when *class_names* has it)."""
    n = len(detections)
    labels = tuple(f"{class_label(int(c), class_names)} {s:.2f}"
                   for c, s in zip(detections.class_ids, detections.scores, strict=True))
    return Overlay(detections.xyxy, np.tile(DETECTION_RGBA, (n, 1)), labels, np.zeros(n, dtype=bool))


def track_overlay(tracks: Tracks, treated: frozenset[int] = frozenset()) -> Overlay:
    """Boxes coloured by id, labelled ``#id`` (``#id sprayed`` and a dot when treated), dashed when predicted."""
    ids = tracks.ids.tolist()
    rgba = np.array([id_rgba(i) for i in ids]).reshape(-1, 4)
    labels = tuple(f"#{i}" + (" sprayed" if i in treated else "") for i in ids)
    done = np.array([i in treated for i in ids], dtype=bool)
    centres = (tracks.xyxy[:, 0:2] + tracks.xyxy[:, 2:4]) / 2
    return Overlay(tracks.xyxy, rgba, labels, tracks.det_index < 0, centres[done])


def class_label(class_id: int, class_names: tuple[str, ...] = ()) -> str:
    """The class name of *class_id*, or the id as text."""
    return class_names[class_id] if 0 <= class_id < len(class_names) else str(class_id)


@dataclass(frozen=True, eq=False)
class FieldPlants:
    """Plants of the field map (field frame, metres).

    Attributes:
        ids: ``(N,)`` plant ids.
        xy_field_m: ``(N, 2)`` positions.
        radius_m: ``(N,)`` radii.
        status: ``(N,)`` status codes (:data:`STATUS_NAMES`).
    """

    ids: NDArray[np.int64]
    xy_field_m: NDArray[np.float64]
    radius_m: NDArray[np.float64]
    status: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.ids)

    def rgba(self) -> NDArray[np.float64]:
        """``(N, 4)`` colours by status."""
        return np.array([STATUS_RGBA[int(s)] for s in self.status]).reshape(-1, 4)


class FieldMap:
    """The field map a sink keeps: every plant with a field position, its latest position and status."""

    def __init__(self) -> None:
        self._rows: dict[int, tuple[float, float, float, int]] = {}

    def update(self, tracks: Tracks, treated: frozenset[int] = frozenset(),
               claimed: frozenset[int] = frozenset()) -> FieldPlants:
        """Take this frame's tracks and statuses; return the plants that changed (what a sink sends)."""
        radius = tracks.data.get("radius_m")
        changed: list[int] = []
        for k, pid in enumerate(tracks.ids.tolist()):
            x, y = tracks.xy_field_m[k]
            if not (np.isfinite(x) and np.isfinite(y)):
                continue
            r = float(radius[k]) if radius is not None and np.isfinite(radius[k]) else DEFAULT_RADIUS_M
            row = (float(x), float(y), r, self._status(pid, treated, claimed))
            if self._rows.get(pid) != row:
                self._rows[pid] = row
                changed.append(pid)
        for pid in (treated | claimed) & self._rows.keys():  # a status change of a plant out of view
            x, y, r, old = self._rows[pid]
            new = self._status(pid, treated, claimed)
            if new != old:
                self._rows[pid] = (x, y, r, new)
                changed.append(pid)
        return self._plants(sorted(set(changed)))

    def plants(self) -> FieldPlants:
        """Every plant in the map."""
        return self._plants(sorted(self._rows))

    @staticmethod
    def _status(pid: int, treated: frozenset[int], claimed: frozenset[int]) -> int:
        return 2 if pid in treated else 1 if pid in claimed else 0

    def _plants(self, ids: list[int]) -> FieldPlants:
        rows = np.array([self._rows[i] for i in ids], dtype=np.float64).reshape(-1, 4)
        return FieldPlants(np.array(ids, dtype=np.int64), rows[:, 0:2], rows[:, 2], rows[:, 3].astype(np.int64))


@dataclass(frozen=True, eq=False)
class NozzleStates:
    """The boom's valves now (robot frame, metres).

    Attributes:
        indices: ``(N,)`` valve numbers.
        xy_robot_m: ``(N, 2)`` footprint centres.
        size_m: ``(N, 2)`` footprint length (robot x) and width (robot y).
        open: ``(N,)`` bool: the valve is open.
        plant_ids: ``(N,)`` the plant an open valve sprays, -1 otherwise.
    """

    indices: NDArray[np.int64]
    xy_robot_m: NDArray[np.float64]
    size_m: NDArray[np.float64]
    open: NDArray[np.bool_]
    plant_ids: NDArray[np.int64]

    def rgba(self) -> NDArray[np.float64]:
        """``(N, 4)`` colours by state."""
        return np.array([NOZZLE_RGBA[bool(o)] for o in self.open]).reshape(-1, 4)


def nozzle_states(geometry: dict[int, tuple[float, float, float, float]], open_nozzles: dict[int, int]
                  ) -> NozzleStates:
    """Valve states from the boom's footprints (index → ``x_robot_m, y_robot_m, length_m, width_m``) and the
    open valves (index → plant id)."""
    idx = sorted(geometry)
    g = np.array([geometry[i] for i in idx], dtype=np.float64).reshape(-1, 4)
    is_open = np.array([i in open_nozzles for i in idx], dtype=bool)
    pids = np.array([open_nozzles.get(i, -1) for i in idx], dtype=np.int64)
    return NozzleStates(np.array(idx, dtype=np.int64), g[:, 0:2], g[:, 2:4], is_open, pids)


#: A weeding target's state → RGBA (pending: grey, done: cyan, skipped: white, failed or safe stop: red);
#: a target being worked on (approach … drop) is :data:`WORKING_RGBA` (yellow).
TARGET_STATE_RGBA = {"pending": (0.5, 0.5, 0.5, 0.8), "done": TREATED_RGBA, "skipped": (0.9, 0.9, 0.9, 0.9),
                     "failed": rgba(RED), "safe_stop": rgba(RED)}
WORKING_RGBA = rgba(YELLOW)
#: The gripper's colour by state (open: grey, closed: cyan), and the tool's and a target's sphere, metres.
GRIPPER_RGBA = {False: (0.6, 0.6, 0.6, 1.0), True: TREATED_RGBA}
TOOL_DIAMETER_M, TARGET_DIAMETER_M = 0.03, 0.02


@dataclass(frozen=True, eq=False)
class GantryState:
    """The weeding gantry at one moment of its cycle (gantry frame, metres).

    Attributes:
        tool_xyz_gantry_m: The tool tip ``(x, y, z)``.
        gripper_closed: The jaws are closed.
        active_target: The plant id of the target being worked on, -1 when none; active_state: its state.
        target_ids: ``(N,)`` plant ids of the targets whose state changed since the previous state (every
            target in the first); target_xyz_gantry_m: ``(N, 3)`` their pick points; target_states: their
            state machine states (``pending``, ``approach`` … ``done``, ``skipped``, ``failed``, ``safe_stop``).
    """

    tool_xyz_gantry_m: tuple[float, float, float]
    gripper_closed: bool
    active_target: int = -1
    active_state: str = ""
    target_ids: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    target_xyz_gantry_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    target_states: tuple[str, ...] = ()
    #: Diameters of the tool's and a target's sphere, metres.
    tool_diameter_m: ClassVar[float] = TOOL_DIAMETER_M
    target_diameter_m: ClassVar[float] = TARGET_DIAMETER_M

    def tool_rgba(self) -> tuple[float, float, float, float]:
        """The tool's colour by the gripper's state (:data:`GRIPPER_RGBA`)."""
        return GRIPPER_RGBA[bool(self.gripper_closed)]

    def target_rgba(self) -> NDArray[np.float64]:
        """``(N, 4)`` target colours by state (:data:`TARGET_STATE_RGBA`)."""
        return np.array([TARGET_STATE_RGBA.get(s, WORKING_RGBA) for s in self.target_states]).reshape(-1, 4)

    def tool_text(self) -> str:
        """``gripper open|closed`` and the active target with its state (``#12 descend``)."""
        text = f"gripper {'closed' if self.gripper_closed else 'open'}"
        return text + (f" · #{self.active_target} {self.active_state}" if self.active_target >= 0 else "")


@dataclass(frozen=True)
class DriveCommand:
    """A steering command sent to the drive: forward speed ``v_mps`` (m/s), yaw rate ``omega_radps`` (rad/s,
    CCW positive), ``stop`` (stand still) and why it stops or slows down (``reason``, empty when cruising)."""

    v_mps: float
    omega_radps: float
    stop: bool = False
    reason: str = ""


@dataclass(frozen=True, eq=False)
class FrameResults:
    """One frame's outputs, as an app hands them to its sinks (any field may be absent).

    Attributes:
        frame: 1-based frame number.
        t_ns: The frame's time, nanoseconds (the source's clock; a bag's header stamps for a bag source).
        image: ``(H, W, 3)`` uint8 BGR image.
        detections: This frame's detections, and the detector's class names.
        tracks: This frame's tracks.
        treated: Plant ids treated so far; claimed: claimed, not yet treated.
        nozzles: The boom's valve states.
        T_field_robot: The robot's pose in the field (in *pose_frame*: ``odom`` for visual odometry's).
        odometry: Wheel odometry at this frame.
        rows: The crop rows seen in the image; row_estimate: heading and offset relative to them.
        command: The steering command of this frame (``rowsight navigate``).
        gantry: The weeding gantry's state (``rowsight weed``).
        overlay: An app's own image overlay (wins over the one made of the tracks, detections and rows).
    """

    frame: int
    t_ns: int
    image: NDArray[np.uint8] | None = None
    detections: Detections | None = None
    class_names: tuple[str, ...] = ()
    tracks: Tracks | None = None
    treated: frozenset[int] = frozenset()
    claimed: frozenset[int] = frozenset()
    nozzles: NozzleStates | None = None
    T_field_robot: Pose2D | None = None
    odometry: Odometry | None = None
    pose_frame: str = "field"
    rows: CropRows | None = None
    row_estimate: RowEstimate | None = None
    command: DriveCommand | None = None
    gantry: GantryState | None = None
    overlay: Overlay | None = None


class ResultSink:
    """Base of the results sinks (a bag, the live view): called with each frame's :class:`FrameResults`,
    closed at the end; a context manager that closes it."""

    def __call__(self, res: FrameResults) -> None:
        raise NotImplementedError

    def close(self) -> None:
        """Finish (write what is pending, release the file or the port)."""

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def frame_overlay(res: FrameResults) -> Overlay | None:
    """The overlay of a frame: its tracks' when it has tracks, else its detections', with its crop rows
    (``None`` without any of them); the frame's own :attr:`~FrameResults.overlay` when it has one."""
    if res.overlay is not None:
        return res.overlay
    if res.tracks is not None:
        base = track_overlay(res.tracks, res.treated)
    elif res.detections is not None:
        base = detection_overlay(res.detections, res.class_names)
    elif res.rows is not None:
        base = Overlay(np.zeros((0, 4)), np.zeros((0, 4)), (), np.zeros(0, dtype=bool))
    else:
        return None
    return dataclasses.replace(base, lines_uv=res.rows.polylines_px) if res.rows is not None else base


def box_corners(xyxy: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(N, 4, 2)`` corners of boxes ``(N, 4)``, clockwise from the top-left (pixels)."""
    x1, y1, x2, y2 = (xyxy[:, k] for k in range(4))
    return np.stack([np.column_stack(p) for p in ((x1, y1), (x2, y1), (x2, y2), (x1, y2))], axis=1)


def yaw_quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of a rotation by *yaw_rad* about z."""
    return (0.0, 0.0, float(np.sin(yaw_rad / 2)), float(np.cos(yaw_rad / 2)))


def jpeg_bytes(image: NDArray[np.uint8], quality: int = JPEG_QUALITY) -> bytes:
    """A BGR image as JPEG bytes."""
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError(f"could not encode an image of shape {image.shape} as JPEG")
    return buf.tobytes()


def t_ns_of(t_s: float) -> int:
    """Seconds → integer nanoseconds (>= 0: bags and Foxglove have no negative times)."""
    return max(0, round(t_s * 1e9))
