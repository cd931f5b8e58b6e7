"""rowsight's results as ROS 2 messages, and the bag sink that writes them (``--out-bag``).

One builder per conversion, from the neutral primitives of :mod:`rowsight.io.overlay`:

==========================  ========================================  =========================================
topic                       type                                      content
==========================  ========================================  =========================================
``/rowsight/image``         ``sensor_msgs/msg/CompressedImage``       the frame (JPEG), ``frame_id`` camera
``/rowsight/detections``    ``vision_msgs/msg/Detection2DArray``      boxes (centre, size in pixels), class, score
``/rowsight/tracks``        ``vision_msgs/msg/Detection2DArray``      the same, with ``id`` = the plant's id
``/rowsight/annotations``   ``foxglove_msgs/msg/ImageAnnotations``    boxes, id labels, treated dots, rows
``/rowsight/field_map``     ``visualization_msgs/msg/MarkerArray``    plants (field metres) coloured by status
``/rowsight/nozzles``       ``visualization_msgs/msg/MarkerArray``    nozzle footprints (robot frame), open/closed
``/rowsight/odometry``      ``nav_msgs/msg/Odometry``                 the robot's pose in the field (VO: odom)
``/rowsight/row_estimate``  ``std_msgs/msg/Float64MultiArray``        heading, offset, confidence, row lost
``/rowsight/cmd_vel``       ``geometry_msgs/msg/Twist``               steering: linear x m/s, angular z rad/s
``/rowsight/cmd_reason``    ``std_msgs/msg/String``                   ``stop: why``, why it slows, or empty
``/rowsight/gantry``        ``visualization_msgs/msg/MarkerArray``    weeding tool (gripper state), targets
``/rowsight/gantry/tool``   ``geometry_msgs/msg/PointStamped``        the tool tip (gantry frame, metres)
==========================  ========================================  =========================================

Every message's header stamp is the frame's time, as is the bag's log time. The field map sends, per frame,
only the plants that moved or changed status (marker ``ns`` ``plants``, ``id`` = plant id: a viewer keeps
the latest of each).
"""

from __future__ import annotations

from collections.abc import Collection
from pathlib import Path
from typing import Any

import numpy as np

from rowsight.core.detections import Detections
from rowsight.core.rows import RowEstimate
from rowsight.core.tracks import Tracks
from rowsight.core.transforms import Pose2D
from rowsight.io.bags.types import typestore
from rowsight.io.bags.writer import BagWriter
from rowsight.io.overlay import (
    STATUS_NAMES,
    DriveCommand,
    FieldMap,
    FieldPlants,
    FrameResults,
    GantryState,
    NozzleStates,
    Overlay,
    ResultSink,
    annotation_primitives,
    class_label,
    frame_overlay,
    jpeg_bytes,
    yaw_quaternion,
)

#: Frame ids: the camera's optical frame, the field, the robot.
CAMERA_FRAME, FIELD_FRAME, ROBOT_FRAME = "camera", "field", "robot"
#: Result kind → (topic, message type): the topics rowsight writes.
TOPICS: dict[str, tuple[str, str]] = {
    "image": ("/rowsight/image", "sensor_msgs/msg/CompressedImage"),
    "detections": ("/rowsight/detections", "vision_msgs/msg/Detection2DArray"),
    "tracks": ("/rowsight/tracks", "vision_msgs/msg/Detection2DArray"),
    "annotations": ("/rowsight/annotations", "foxglove_msgs/msg/ImageAnnotations"),
    "field_map": ("/rowsight/field_map", "visualization_msgs/msg/MarkerArray"),
    "nozzles": ("/rowsight/nozzles", "visualization_msgs/msg/MarkerArray"),
    "odometry": ("/rowsight/odometry", "nav_msgs/msg/Odometry"),
    "row_estimate": ("/rowsight/row_estimate", "std_msgs/msg/Float64MultiArray"),
    "cmd_vel": ("/rowsight/cmd_vel", "geometry_msgs/msg/Twist"),
    "cmd_reason": ("/rowsight/cmd_reason", "std_msgs/msg/String"),
    "gantry": ("/rowsight/gantry", "visualization_msgs/msg/MarkerArray"),
    "gantry_tool": ("/rowsight/gantry/tool", "geometry_msgs/msg/PointStamped"),
}
#: The weeding gantry's frame (origin at the workspace corner on the soil plane, z up).
GANTRY_FRAME = "gantry"
#: Height of the field map's plant discs, metres.
PLANT_HEIGHT_M = 0.02


def _t(name: str) -> Any:
    return typestore().types[name]


def stamp(t_ns: int) -> Any:
    """``builtin_interfaces/msg/Time`` of *t_ns* nanoseconds."""
    return _t("builtin_interfaces/msg/Time")(sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))


def header(t_ns: int, frame_id: str) -> Any:
    """``std_msgs/msg/Header``."""
    return _t("std_msgs/msg/Header")(stamp=stamp(t_ns), frame_id=frame_id)


def _pose(x: float = 0.0, y: float = 0.0, yaw_rad: float = 0.0, z: float = 0.0) -> Any:
    q = yaw_quaternion(yaw_rad)
    return _t("geometry_msgs/msg/Pose")(position=_t("geometry_msgs/msg/Point")(x=float(x), y=float(y), z=float(z)),
                                        orientation=_t("geometry_msgs/msg/Quaternion")(x=q[0], y=q[1], z=q[2],
                                                                                       w=q[3]))


def _detection(hdr: Any, xyxy: np.ndarray, class_id: str, score: float, det_id: str) -> Any:
    x1, y1, x2, y2 = (float(v) for v in xyxy)
    hyp = _t("vision_msgs/msg/ObjectHypothesisWithPose")(
        hypothesis=_t("vision_msgs/msg/ObjectHypothesis")(class_id=class_id, score=float(score)),
        pose=_t("geometry_msgs/msg/PoseWithCovariance")(pose=_pose(), covariance=np.zeros(36)))
    centre = _t("vision_msgs/msg/Pose2D")(position=_t("vision_msgs/msg/Point2D")(x=(x1 + x2) / 2, y=(y1 + y2) / 2),
                                         theta=0.0)
    bbox = _t("vision_msgs/msg/BoundingBox2D")(center=centre, size_x=x2 - x1, size_y=y2 - y1)
    return _t("vision_msgs/msg/Detection2D")(header=hdr, results=[hyp], bbox=bbox, id=det_id)


def detections_msg(detections: Detections, t_ns: int, class_names: tuple[str, ...] = (),
                   frame_id: str = CAMERA_FRAME) -> Any:
    """``vision_msgs/msg/Detection2DArray``: one ``Detection2D`` per box (pixels), its class name (or id) and
    score as the one hypothesis, ``id`` empty."""
    hdr = header(t_ns, frame_id)
    dets = [_detection(hdr, detections.xyxy[k], class_label(int(detections.class_ids[k]), class_names),
                       detections.scores[k], "") for k in range(len(detections))]
    return _t("vision_msgs/msg/Detection2DArray")(header=hdr, detections=dets)


def tracks_msg(tracks: Tracks, t_ns: int, class_names: tuple[str, ...] = (), frame_id: str = CAMERA_FRAME) -> Any:
    """``vision_msgs/msg/Detection2DArray`` of tracks: ``id`` = the plant's id (decimal), box, class, score."""
    hdr = header(t_ns, frame_id)
    dets = [_detection(hdr, tracks.xyxy[k], class_label(int(tracks.class_ids[k]), class_names), tracks.scores[k],
                       str(int(tracks.ids[k]))) for k in range(len(tracks))]
    return _t("vision_msgs/msg/Detection2DArray")(header=hdr, detections=dets)


def _color(rgba: Any, name: str = "foxglove_msgs/msg/Color") -> Any:
    r, g, b, a = (float(v) for v in rgba)
    return _t(name)(r=r, g=g, b=b, a=a)


def annotations_msg(overlay: Overlay, t_ns: int) -> Any:
    """``foxglove_msgs/msg/ImageAnnotations``: each box a closed polygon, its label a text, each dot a circle
    (:func:`rowsight.io.overlay.annotation_primitives`)."""
    ts, p2, col = stamp(t_ns), _t("foxglove_msgs/msg/Point2"), _color
    polys, labels, dots = annotation_primitives(overlay)
    kind = _t("foxglove_msgs/msg/PointsAnnotation")
    points = [kind(timestamp=ts, type=kind.LINE_LOOP if p.closed else kind.LINE_STRIP,
                   points=[p2(x=float(u), y=float(v)) for u, v in p.points_uv],
                   outline_color=col(p.rgba), outline_colors=[], fill_color=col((0, 0, 0, 0)),
                   thickness=p.thickness_px) for p in polys]
    texts = [_t("foxglove_msgs/msg/TextAnnotation")(timestamp=ts, position=p2(x=t.uv[0], y=t.uv[1]), text=t.text,
                                                    font_size=t.font_px, text_color=col(t.rgba),
                                                    background_color=col(t.background_rgba)) for t in labels]
    circles = [_t("foxglove_msgs/msg/CircleAnnotation")(timestamp=ts, position=p2(x=d.uv[0], y=d.uv[1]),
                                                        diameter=d.diameter_px, thickness=1.0, fill_color=col(d.rgba),
                                                        outline_color=col(d.rgba)) for d in dots]
    return _t("foxglove_msgs/msg/ImageAnnotations")(circles=circles, points=points, texts=texts)


def _marker(t_ns: int, frame_id: str, ns: str, marker_id: int, kind: int, pose: Any, scale: tuple[float, ...],
            rgba: Any, text: str = "") -> Any:
    m = _t("visualization_msgs/msg/Marker")
    vec = _t("geometry_msgs/msg/Vector3")(x=float(scale[0]), y=float(scale[1]), z=float(scale[2]))
    empty_texture = _t("sensor_msgs/msg/CompressedImage")(header=header(0, ""), format="", data=np.zeros(0, np.uint8))
    return m(header=header(t_ns, frame_id), ns=ns, id=int(marker_id), type=kind, action=m.ADD, pose=pose, scale=vec,
             color=_color(rgba, "std_msgs/msg/ColorRGBA"), lifetime=_t("builtin_interfaces/msg/Duration")(sec=0,
                                                                                                         nanosec=0),
             frame_locked=False, points=[], colors=[], texture_resource="", texture=empty_texture,
             uv_coordinates=[], text=text, mesh_resource="",
             mesh_file=_t("visualization_msgs/msg/MeshFile")(filename="", data=np.zeros(0, np.uint8)),
             mesh_use_embedded_materials=False)


def field_map_msg(plants: FieldPlants, t_ns: int, frame_id: str = FIELD_FRAME) -> Any:
    """``visualization_msgs/msg/MarkerArray``: a disc per plant (``ns`` plants, ``id`` = plant id) at its field
    position, diameter 2 × radius, coloured by status; ``text`` is the status name."""
    kind = _t("visualization_msgs/msg/Marker").CYLINDER
    markers = [_marker(t_ns, frame_id, "plants", int(pid), kind, _pose(*plants.xy_field_m[k]),
                       (2 * plants.radius_m[k], 2 * plants.radius_m[k], PLANT_HEIGHT_M), plants.rgba()[k],
                       STATUS_NAMES[int(plants.status[k])]) for k, pid in enumerate(plants.ids)]
    return _t("visualization_msgs/msg/MarkerArray")(markers=markers)


def nozzles_msg(states: NozzleStates, t_ns: int, frame_id: str = ROBOT_FRAME) -> Any:
    """``visualization_msgs/msg/MarkerArray``: a flat box per nozzle footprint (``ns`` nozzles, ``id`` = valve
    number) in the robot frame, cyan when open; ``text`` is ``open #plant`` or ``closed``."""
    kind = _t("visualization_msgs/msg/Marker").CUBE
    rgba = states.rgba()
    markers = [_marker(t_ns, frame_id, "nozzles", int(idx), kind, _pose(*states.xy_robot_m[k]),
                       (states.size_m[k, 0], states.size_m[k, 1], 0.01), rgba[k],
                       f"open #{int(states.plant_ids[k])}" if states.open[k] else "closed")
               for k, idx in enumerate(states.indices)]
    return _t("visualization_msgs/msg/MarkerArray")(markers=markers)


def image_msg(image_bgr: np.ndarray, t_ns: int, frame_id: str = CAMERA_FRAME) -> Any:
    """``sensor_msgs/msg/CompressedImage``, JPEG."""
    data = np.frombuffer(jpeg_bytes(image_bgr), dtype=np.uint8)
    return _t("sensor_msgs/msg/CompressedImage")(header=header(t_ns, frame_id), format="jpeg", data=data)


def odometry_msg(T_field_robot: Pose2D, t_ns: int, speed_mps: float = float("nan"), frame_id: str = FIELD_FRAME
                 ) -> Any:
    """``nav_msgs/msg/Odometry``: the robot's pose in the field, or in *frame_id* (``child_frame_id`` robot); the
    twist's linear x is the forward speed when known (covariances zero: unknown)."""
    vec = _t("geometry_msgs/msg/Vector3")
    speed = float(speed_mps) if np.isfinite(speed_mps) else 0.0
    twist = _t("geometry_msgs/msg/Twist")(linear=vec(x=speed, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0))
    return _t("nav_msgs/msg/Odometry")(
        header=header(t_ns, frame_id), child_frame_id=ROBOT_FRAME,
        pose=_t("geometry_msgs/msg/PoseWithCovariance")(
            pose=_pose(T_field_robot.x_m, T_field_robot.y_m, T_field_robot.yaw_rad), covariance=np.zeros(36)),
        twist=_t("geometry_msgs/msg/TwistWithCovariance")(twist=twist, covariance=np.zeros(36)))


#: The values of ``/rowsight/row_estimate`` (its layout's one dimension is labelled with them).
ROW_ESTIMATE_FIELDS = ("heading_rad", "offset_m", "confidence", "row_lost")


def row_estimate_msg(estimate: RowEstimate) -> Any:
    """``std_msgs/msg/Float64MultiArray``: heading (rad), offset (m), confidence and row-lost (0/1), NaN where
    unknown; the layout's dimension label names them (:data:`ROW_ESTIMATE_FIELDS`)."""
    n = len(ROW_ESTIMATE_FIELDS)
    dim = _t("std_msgs/msg/MultiArrayDimension")(label=",".join(ROW_ESTIMATE_FIELDS), size=n, stride=n)
    data = np.array([estimate.heading_rad, estimate.offset_m, estimate.confidence, float(estimate.row_lost)])
    return _t("std_msgs/msg/Float64MultiArray")(layout=_t("std_msgs/msg/MultiArrayLayout")(dim=[dim], data_offset=0),
                                                data=data)


def cmd_vel_msg(command: DriveCommand) -> Any:
    """``geometry_msgs/msg/Twist``: linear x = forward speed (m/s), angular z = yaw rate (rad/s); zero when the
    command stops the robot."""
    vec = _t("geometry_msgs/msg/Vector3")
    v, w = (0.0, 0.0) if command.stop else (float(command.v_mps), float(command.omega_radps))
    return _t("geometry_msgs/msg/Twist")(linear=vec(x=v, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=w))


def cmd_reason_msg(command: DriveCommand) -> Any:
    """``std_msgs/msg/String``: ``stop: <why>`` when the command stops the robot, else why it slows (or empty)."""
    text = f"stop: {command.reason}" if command.stop else command.reason
    return _t("std_msgs/msg/String")(data=text)


def gantry_msg(state: GantryState, t_ns: int, frame_id: str = GANTRY_FRAME) -> Any:
    """``visualization_msgs/msg/MarkerArray`` of the weeding gantry: the tool tip (``ns`` tool, ``id`` 0) a sphere
    coloured by the gripper's state, ``text`` :meth:`~rowsight.io.overlay.GantryState.tool_text`; each target
    whose state changed (``ns`` targets, ``id`` = plant id) a sphere at its pick point coloured by state,
    ``text`` its state."""
    kind = _t("visualization_msgs/msg/Marker").SPHERE
    x, y, z = state.tool_xyz_gantry_m
    tool = _marker(t_ns, frame_id, "tool", 0, kind, _pose(x, y, z=z), (state.tool_diameter_m,) * 3,
                   state.tool_rgba(), state.tool_text())
    rgba = state.target_rgba()
    targets = [_marker(t_ns, frame_id, "targets", int(pid), kind,
                       _pose(state.target_xyz_gantry_m[k, 0], state.target_xyz_gantry_m[k, 1],
                             z=state.target_xyz_gantry_m[k, 2]), (state.target_diameter_m,) * 3, rgba[k],
                       state.target_states[k]) for k, pid in enumerate(state.target_ids)]
    return _t("visualization_msgs/msg/MarkerArray")(markers=[tool, *targets])


def tool_point_msg(state: GantryState, t_ns: int, frame_id: str = GANTRY_FRAME) -> Any:
    """``geometry_msgs/msg/PointStamped``: the tool tip in the gantry frame, metres."""
    x, y, z = (float(v) for v in state.tool_xyz_gantry_m)
    return _t("geometry_msgs/msg/PointStamped")(header=header(t_ns, frame_id),
                                                point=_t("geometry_msgs/msg/Point")(x=x, y=y, z=z))


def result_messages(res: FrameResults, field_map: FieldMap | None = None,
                    kinds: Collection[str] = tuple(TOPICS)) -> dict[str, Any]:
    """Result kind (:data:`TOPICS`, those in *kinds*) → message of one frame; *field_map* accumulates the
    plants (without one there is no ``field_map`` message)."""
    out: dict[str, Any] = {}
    t = res.t_ns
    if res.image is not None and "image" in kinds:
        out["image"] = image_msg(res.image, t)
    if res.detections is not None and "detections" in kinds:
        out["detections"] = detections_msg(res.detections, t, res.class_names)
    if res.tracks is not None and "tracks" in kinds:
        out["tracks"] = tracks_msg(res.tracks, t, res.class_names)
    if res.tracks is not None and field_map is not None and "field_map" in kinds:
        changed = field_map.update(res.tracks, res.treated, res.claimed)
        if len(changed):
            out["field_map"] = field_map_msg(changed, t)
    overlay = frame_overlay(res) if "annotations" in kinds else None
    if overlay is not None:
        out["annotations"] = annotations_msg(overlay, t)
    if res.nozzles is not None and "nozzles" in kinds:
        out["nozzles"] = nozzles_msg(res.nozzles, t)
    if res.T_field_robot is not None and "odometry" in kinds:
        speed = res.odometry.speed_mps if res.odometry is not None else float("nan")
        out["odometry"] = odometry_msg(res.T_field_robot, t, speed, res.pose_frame)
    if res.row_estimate is not None and "row_estimate" in kinds:
        out["row_estimate"] = row_estimate_msg(res.row_estimate)
    if res.command is not None:
        for kind, make in (("cmd_vel", cmd_vel_msg), ("cmd_reason", cmd_reason_msg)):
            if kind in kinds:
                out[kind] = make(res.command)
    if res.gantry is not None:
        for kind, build in (("gantry", gantry_msg), ("gantry_tool", tool_point_msg)):
            if kind in kinds:
                out[kind] = build(res.gantry, t)
    return out


class BagSink(ResultSink):
    """The ``--out-bag`` sink: each :class:`FrameResults` → its messages (:data:`TOPICS`) in a new bag.

    A topic is added when its first message comes. Use it as a context manager (closes the bag).

    Args:
        path: ``*.mcap`` or a folder path (:class:`~rowsight.io.bags.writer.BagWriter`).
    """

    def __init__(self, path: str | Path) -> None:
        self.writer = BagWriter(path)
        self.field_map = FieldMap()

    def __call__(self, res: FrameResults) -> None:
        for kind, msg in result_messages(res, self.field_map).items():
            topic, msgtype = TOPICS[kind]
            self.writer.add_topic(topic, msgtype)
            self.writer.write(topic, res.t_ns, msg)

    def close(self) -> None:
        """Finish the bag."""
        self.writer.close()
