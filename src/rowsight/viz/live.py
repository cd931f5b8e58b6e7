"""The Foxglove live view (``--live [PORT]``): a WebSocket server on 127.0.0.1 showing a pipeline as it runs.

Open Foxglove (app or https://app.foxglove.dev), "Open connection", ``ws://127.0.0.1:8765``. Channels use
Foxglove's own schemas where it has one (``foxglove-sdk``'s messages): the image (``foxglove.CompressedImage``),
its overlay (``foxglove.ImageAnnotations``), the field map and the nozzles (``foxglove.SceneUpdate``), the robot's
pose (``foxglove.FrameTransforms``: field → robot), the weeding gantry (``foxglove.SceneUpdate``). Detections,
tracks, odometry, the row estimate, the steering command and the tool point have none: they go as the
same ROS 2 messages a bag holds (CDR with their ``ros2msg`` schema, :mod:`rowsight.io.bags.results`). The look
(colours, labels, statuses) comes from :mod:`rowsight.io.overlay`, shared with the bag sink.

Needs the ``live`` extra (``pip install "rowsight[live]"``: foxglove-sdk), imported when a view starts.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rowsight.core.errors import InputError, RowsightError
from rowsight.io.bags.results import (
    CAMERA_FRAME,
    FIELD_FRAME,
    GANTRY_FRAME,
    ROBOT_FRAME,
    TOPICS,
    result_messages,
)
from rowsight.io.bags.types import msgdef, typestore
from rowsight.io.overlay import (
    STATUS_NAMES,
    FieldMap,
    FieldPlants,
    FrameResults,
    GantryState,
    NozzleStates,
    Overlay,
    ResultSink,
    annotation_primitives,
    frame_overlay,
    jpeg_bytes,
    yaw_quaternion,
)

#: The port ``--live`` uses when given without one.
DEFAULT_PORT = 8765
#: The only host the view binds to by default (no network exposure).
DEFAULT_HOST = "127.0.0.1"
#: Topic of the robot's pose as a transform.
TF_TOPIC = "/rowsight/tf"
#: Result kinds sent as ROS 2 CDR messages (Foxglove has no schema of its own for them).
ROS_KINDS = ("detections", "tracks", "odometry", "row_estimate", "cmd_vel", "cmd_reason", "gantry_tool")


def import_foxglove() -> Any:
    """The ``foxglove`` module (foxglove-sdk).

    Raises:
        RowsightError: foxglove-sdk is not installed (one line naming the extra).
    """
    try:
        import foxglove
        import foxglove.channels
        import foxglove.messages
    except ImportError:
        raise RowsightError('the live view needs foxglove-sdk: pip install "rowsight[live]"') from None
    return foxglove


def _ts(fm: Any, t_ns: int) -> Any:
    return fm.Timestamp(int(t_ns // 1_000_000_000), int(t_ns % 1_000_000_000))


def _color(fm: Any, rgba: Any) -> Any:
    r, g, b, a = (float(v) for v in rgba)
    return fm.Color(r=r, g=g, b=b, a=a)


def _pose(fm: Any, x: float, y: float, yaw_rad: float = 0.0, z: float = 0.0) -> Any:
    q = yaw_quaternion(yaw_rad)
    return fm.Pose(position=fm.Vector3(x=float(x), y=float(y), z=z),
                   orientation=fm.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))


def annotations(fm: Any, overlay: Overlay, t_ns: int) -> Any:
    """``foxglove.ImageAnnotations`` of an overlay (:func:`rowsight.io.overlay.annotation_primitives`, as the
    bag's ``foxglove_msgs`` annotations)."""
    ts, p2 = _ts(fm, t_ns), fm.Point2
    polys, labels, dots = annotation_primitives(overlay)
    kind = fm.PointsAnnotationType
    points = [fm.PointsAnnotation(timestamp=ts, type=kind.LineLoop if p.closed else kind.LineStrip,
                                  points=[p2(x=float(u), y=float(v)) for u, v in p.points_uv],
                                  outline_color=_color(fm, p.rgba), thickness=p.thickness_px) for p in polys]
    texts = [fm.TextAnnotation(timestamp=ts, position=p2(x=t.uv[0], y=t.uv[1]), text=t.text, font_size=t.font_px,
                               text_color=_color(fm, t.rgba), background_color=_color(fm, t.background_rgba))
             for t in labels]
    circles = [fm.CircleAnnotation(timestamp=ts, position=p2(x=d.uv[0], y=d.uv[1]), diameter=d.diameter_px,
                                   thickness=1.0, fill_color=_color(fm, d.rgba), outline_color=_color(fm, d.rgba))
               for d in dots]
    return fm.ImageAnnotations(circles=circles, points=points, texts=texts)


def field_scene(fm: Any, plants: FieldPlants, t_ns: int) -> Any:
    """``foxglove.SceneUpdate``: an entity per changed plant (``id`` ``plant/<id>``), a disc coloured by status."""
    rgba = plants.rgba()
    entities = [fm.SceneEntity(
        timestamp=_ts(fm, t_ns), frame_id=FIELD_FRAME, id=f"plant/{int(pid)}",
        metadata=[fm.KeyValuePair(key="status", value=STATUS_NAMES[int(plants.status[k])])],
        cylinders=[fm.CylinderPrimitive(pose=_pose(fm, *plants.xy_field_m[k]),
                                        size=fm.Vector3(x=2 * float(plants.radius_m[k]),
                                                        y=2 * float(plants.radius_m[k]), z=0.02),
                                        bottom_scale=1.0, top_scale=1.0, color=_color(fm, rgba[k]))])
        for k, pid in enumerate(plants.ids)]
    return fm.SceneUpdate(entities=entities)


def nozzle_scene(fm: Any, states: NozzleStates, t_ns: int) -> Any:
    """``foxglove.SceneUpdate``: one entity (``boom``) in the robot frame, a flat box per nozzle footprint."""
    rgba = states.rgba()
    cubes = [fm.CubePrimitive(pose=_pose(fm, *states.xy_robot_m[k]),
                              size=fm.Vector3(x=float(states.size_m[k, 0]), y=float(states.size_m[k, 1]), z=0.01),
                              color=_color(fm, rgba[k])) for k in range(len(states.indices))]
    meta = [fm.KeyValuePair(key=f"nozzle {int(i)}", value=f"open #{int(p)}" if o else "closed")
            for i, o, p in zip(states.indices, states.open, states.plant_ids, strict=True)]
    return fm.SceneUpdate(entities=[fm.SceneEntity(timestamp=_ts(fm, t_ns), frame_id=ROBOT_FRAME, id="boom",
                                                   metadata=meta, cubes=cubes)])


def gantry_scene(fm: Any, state: GantryState, t_ns: int) -> Any:
    """``foxglove.SceneUpdate`` in the gantry frame: the tool (entity ``tool``, a sphere coloured by the gripper's
    state) and each target whose state changed (``target/<plant id>``, a sphere at its pick point)."""
    ts, rgba = _ts(fm, t_ns), state.target_rgba()
    x, y, z = state.tool_xyz_gantry_m
    tool = fm.SceneEntity(timestamp=ts, frame_id=GANTRY_FRAME, id="tool",
                          metadata=[fm.KeyValuePair(key="state", value=state.tool_text())],
                          spheres=[fm.SpherePrimitive(pose=_pose(fm, x, y, z=float(z)),
                                                      size=fm.Vector3(x=state.tool_diameter_m, y=state.tool_diameter_m,
                                                                      z=state.tool_diameter_m),
                                                      color=_color(fm, state.tool_rgba()))])
    d = state.target_diameter_m
    targets = [fm.SceneEntity(timestamp=ts, frame_id=GANTRY_FRAME, id=f"target/{int(pid)}",
                              metadata=[fm.KeyValuePair(key="state", value=state.target_states[k])],
                              spheres=[fm.SpherePrimitive(pose=_pose(fm, *state.target_xyz_gantry_m[k, :2],
                                                                     z=float(state.target_xyz_gantry_m[k, 2])),
                                                          size=fm.Vector3(x=d, y=d, z=d), color=_color(fm, rgba[k]))])
               for k, pid in enumerate(state.target_ids)]
    return fm.SceneUpdate(entities=[tool, *targets])


class LiveView(ResultSink):
    """A Foxglove WebSocket server with rowsight's channels; call it with each :class:`FrameResults`.

    Args:
        port: TCP port (0: any free port; :attr:`port` says which).
        host: Interface to bind (default 127.0.0.1 only).

    Raises:
        RowsightError: foxglove-sdk is missing.
        InputError: The server cannot listen on *host*:*port* (in use, not allowed).
    """

    def __init__(self, port: int = DEFAULT_PORT, host: str = DEFAULT_HOST) -> None:
        fox = import_foxglove()
        ch, self._fm = fox.channels, fox.messages
        self.context = fox.Context()
        try:
            self.server = fox.start_server(name="rowsight", host=host, port=int(port), context=self.context)
        except Exception as exc:  # the SDK raises its own error types for bind failures
            raise InputError(f"--live {port}", f"a free port to listen on at {host}", str(exc)) from None
        ctx = self.context
        self.channels: dict[str, Any] = {
            "image": ch.CompressedImageChannel(TOPICS["image"][0], context=ctx),
            "annotations": ch.ImageAnnotationsChannel(TOPICS["annotations"][0], context=ctx),
            "field_map": ch.SceneUpdateChannel(TOPICS["field_map"][0], context=ctx),
            "nozzles": ch.SceneUpdateChannel(TOPICS["nozzles"][0], context=ctx),
            "tf": ch.FrameTransformsChannel(TF_TOPIC, context=ctx),
            "gantry": ch.SceneUpdateChannel(TOPICS["gantry"][0], context=ctx),
        }
        for kind in ROS_KINDS:
            topic, msgtype = TOPICS[kind]
            schema = fox.Schema(name=msgtype, encoding="ros2msg", data=msgdef(msgtype).encode())
            self.channels[kind] = fox.Channel(topic, schema=schema, message_encoding="cdr", context=ctx)
        self.field_map = FieldMap()

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self.server.port)

    def __call__(self, res: FrameResults) -> None:
        fm, t = self._fm, res.t_ns
        if res.image is not None:
            self.channels["image"].log(fm.CompressedImage(timestamp=_ts(fm, t), frame_id=CAMERA_FRAME,
                                                          data=jpeg_bytes(res.image), format="jpeg"), log_time=t)
        overlay = frame_overlay(res)
        if overlay is not None:
            self.channels["annotations"].log(annotations(fm, overlay, t), log_time=t)
        if res.tracks is not None:
            changed = self.field_map.update(res.tracks, res.treated, res.claimed)
            if len(changed):
                self.channels["field_map"].log(field_scene(fm, changed, t), log_time=t)
        if res.gantry is not None:
            self.channels["gantry"].log(gantry_scene(fm, res.gantry, t), log_time=t)
        if res.nozzles is not None:
            self.channels["nozzles"].log(nozzle_scene(fm, res.nozzles, t), log_time=t)
        if res.T_field_robot is not None:
            p = res.T_field_robot
            q = yaw_quaternion(p.yaw_rad)
            tf = fm.FrameTransform(timestamp=_ts(fm, t), parent_frame_id=res.pose_frame, child_frame_id=ROBOT_FRAME,
                                   translation=fm.Vector3(x=p.x_m, y=p.y_m, z=0.0),
                                   rotation=fm.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))
            self.channels["tf"].log(fm.FrameTransforms(transforms=[tf]), log_time=t)
        for kind, msg in result_messages(res, kinds=ROS_KINDS).items():
            data = typestore().serialize_cdr(msg, TOPICS[kind][1])
            self.channels[kind].log(bytes(np.asarray(data, dtype=np.uint8)), log_time=t)

    def close(self) -> None:
        """Stop the server."""
        self.server.stop()
