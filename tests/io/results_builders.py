"""Builders of per-frame results for the bag and live-view sink tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from rowsight.core.detections import Detections
from rowsight.core.rows import CropRows, RowEstimate
from rowsight.core.tracks import Tracks
from rowsight.core.transforms import Pose2D
from rowsight.io.overlay import DriveCommand, FrameResults, GantryState, nozzle_states

#: The first frame's time (ns): an absolute time, as a bag source gives.
T0_NS = 1_700_000_000_123_456_789
#: Frames of :func:`frame_results` the tests write.
FRAMES = 3


def frame_results(k: int) -> FrameResults:
    """Frame *k* (0-based): two detections, two tracks (ids 5 and 9; 9 predicted), plant 5 treated from k = 2, one
    crop row, a row estimate (offset ``0.01 k`` m), a steering command (``0.1 k`` rad/s; a stop at k = 2) and a
    gantry state (tool x ``0.1 k`` m, gripper closed at k = 1, target 7 descending)."""
    xyxy = np.array([[10.0 + k, 20.0, 50.0 + k, 70.0], [100.0, 30.0 + k, 130.0, 90.0 + k]])
    det = Detections(xyxy, scores=[0.9, 0.4], class_ids=[0, 1])
    tracks = Tracks([5, 9], xyxy, scores=[0.8, 0.3], det_index=[0, -1], xy_field_m=[[1.0 + k / 10, 0.2], [1.5, -0.1]],
                    class_ids=[0, 1], data={"radius_m": [0.04, 0.06]})
    return FrameResults(k + 1, T0_NS + k * 33_000_000, np.full((60, 80, 3), 40 * k, np.uint8), det, ("crop", "weed"),
                        tracks, treated=frozenset({5}) if k >= 2 else frozenset(),
                        nozzles=nozzle_states({0: (-0.5, 0.1, 0.1, 0.08), 1: (-0.5, -0.1, 0.1, 0.08)},
                                              {1: 9} if k == 1 else {}),
                        T_field_robot=Pose2D(0.1 * k, 0.0, 0.05),
                        rows=CropRows((np.array([[40.0, 59.0], [44.0, 0.0]]),), (80, 60)),
                        row_estimate=RowEstimate(0.02, 0.01 * k, 0.9),
                        command=DriveCommand(0.5, 0.1 * k, stop=k == 2, reason="row lost" if k == 2 else ""),
                        gantry=GantryState((0.1 * k, 0.2, 0.3), k == 1, 7, "descend", np.array([7]),
                                           np.array([[0.1, 0.2, 0.05]]), ("descend",)))


def read_bag(path: Path) -> tuple[dict[str, str], dict[str, list[tuple[int, object]]]]:
    """Topic → type, and topic → ``(log time, message)`` list, decoded with the bag's own definitions."""
    msgs: dict[str, list[tuple[int, object]]] = {}
    with AnyReader([path]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for con, t_ns, raw in reader.messages():
            msgs.setdefault(con.topic, []).append((t_ns, reader.deserialize(raw, con.msgtype)))
    return types, msgs


def boxes_of(msg: object) -> np.ndarray:
    """``(N, 4)`` boxes ``[x1, y1, x2, y2]`` of a ``vision_msgs/msg/Detection2DArray``."""
    return np.array([[d.bbox.center.position.x - d.bbox.size_x / 2, d.bbox.center.position.y - d.bbox.size_y / 2,
                      d.bbox.center.position.x + d.bbox.size_x / 2, d.bbox.center.position.y + d.bbox.size_y / 2]
                     for d in msg.detections])


def check_navigate_commands(run: Path, msgs: dict[str, list[tuple[int, object]]]) -> None:
    """The bag of ``rowsight navigate --sim --out-bag`` (*msgs*, :func:`read_bag`) holds one row estimate and one
    steering command per step, with nav.csv's values."""
    from rowsight.eval.nav import read_nav_table

    table = read_nav_table(run / "nav.csv")
    n = len(table["t_s"])
    assert len(msgs["/rowsight/cmd_vel"]) == len(msgs["/rowsight/row_estimate"]) == len(msgs["/rowsight/image"]) == n
    assert [t for t, _ in msgs["/rowsight/cmd_vel"]] == [round(t * 1e9) for t in table["t_s"]]
    twist = np.array([[m.linear.x, m.angular.z] for _, m in msgs["/rowsight/cmd_vel"]])
    np.testing.assert_allclose(twist, np.column_stack([table["v_mps"], table["omega_radps"]]), atol=1e-9)
    est = np.array([m.data for _, m in msgs["/rowsight/row_estimate"]])
    np.testing.assert_allclose(est[:, 2], table["confidence"], atol=1e-9)
    ok = np.isfinite(table["est_offset_m"])
    assert ok.any()
    np.testing.assert_allclose(est[ok, 1], table["est_offset_m"][ok], atol=1e-9)
    assert len(msgs["/rowsight/cmd_reason"]) == n and len(msgs["/rowsight/annotations"]) == n
