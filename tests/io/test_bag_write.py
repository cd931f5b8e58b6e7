"""Results written as ROS 2 bags (``--out-bag``): topics, schema names, times and contents round-trip."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from rowsight.core.errors import InputError
from rowsight.io.bags.results import TOPICS, BagSink
from rowsight.io.bags.types import typestore
from rowsight.io.bags.writer import COMMIT_EVERY, BagWriter
from tests.io.results_builders import FRAMES, T0_NS, boxes_of, frame_results, read_bag

SCHEMAS = {
    "/rowsight/image": "sensor_msgs/msg/CompressedImage",
    "/rowsight/detections": "vision_msgs/msg/Detection2DArray",
    "/rowsight/tracks": "vision_msgs/msg/Detection2DArray",
    "/rowsight/annotations": "foxglove_msgs/msg/ImageAnnotations",
    "/rowsight/field_map": "visualization_msgs/msg/MarkerArray",
    "/rowsight/nozzles": "visualization_msgs/msg/MarkerArray",
    "/rowsight/odometry": "nav_msgs/msg/Odometry",
    "/rowsight/row_estimate": "std_msgs/msg/Float64MultiArray",
    "/rowsight/cmd_vel": "geometry_msgs/msg/Twist",
    "/rowsight/cmd_reason": "std_msgs/msg/String",
    "/rowsight/gantry": "visualization_msgs/msg/MarkerArray",
    "/rowsight/gantry/tool": "geometry_msgs/msg/PointStamped",
}


def write_bag(path: Path) -> Path:
    with BagSink(path) as sink:
        for k in range(FRAMES):
            sink(frame_results(k))
    return path


@pytest.fixture(params=["results.mcap", "results_bag"], ids=["mcap", "sqlite3"])
def bag(request: pytest.FixtureRequest, tmp_path: Path) -> Path:
    return write_bag(tmp_path / request.param)


def test_topics_and_schema_names(bag: Path) -> None:
    types, msgs = read_bag(bag)
    assert types == SCHEMAS == {topic: msgtype for topic, msgtype in TOPICS.values()}
    counts = {t: len(v) for t, v in msgs.items()}
    # the field map sends only changed plants: frame 0 both, then plant 5 (it moves), frame 2 also its status
    assert counts == {**dict.fromkeys(SCHEMAS, FRAMES), "/rowsight/field_map": FRAMES}


def test_times_are_the_frames_stamps(bag: Path) -> None:
    _, msgs = read_bag(bag)
    want = [T0_NS + k * 33_000_000 for k in range(FRAMES)]
    for topic, rows in msgs.items():
        assert [t for t, _ in rows] == want, topic
        m = rows[0][1]
        hdr = getattr(m, "header", None)
        if hdr is not None:
            assert hdr.stamp.sec * 1_000_000_000 + hdr.stamp.nanosec == want[0]


def test_detections_and_tracks_round_trip(bag: Path) -> None:
    _, msgs = read_bag(bag)
    for k in range(FRAMES):
        want = frame_results(k)
        det, trk = msgs["/rowsight/detections"][k][1], msgs["/rowsight/tracks"][k][1]
        np.testing.assert_allclose(boxes_of(det), want.detections.xyxy)
        assert [d.results[0].hypothesis.class_id for d in det.detections] == ["crop", "weed"]
        assert [d.results[0].hypothesis.score for d in det.detections] == pytest.approx([0.9, 0.4])
        assert [d.id for d in det.detections] == ["", ""]
        np.testing.assert_allclose(boxes_of(trk), want.tracks.xyxy)
        assert [d.id for d in trk.detections] == ["5", "9"]
        assert [d.results[0].hypothesis.score for d in trk.detections] == pytest.approx([0.8, 0.3])
        assert det.header.frame_id == "camera"


def test_annotations_image_and_markers(bag: Path) -> None:
    _, msgs = read_bag(bag)
    ann = msgs["/rowsight/annotations"][2][1]
    assert [t.text for t in ann.texts] == ["#5 sprayed", "#9"]
    assert [len(p.points) for p in ann.points] == [4, 4, 2]  # two boxes, one crop row
    assert [p.type for p in ann.points] == [2, 2, 3]  # LINE_LOOP, LINE_LOOP, LINE_STRIP
    assert [p.thickness for p in ann.points] == [2.0, 1.0, 3.0]  # plant 9 is predicted
    assert (ann.points[2].points[1].x, ann.points[2].points[1].y) == (44.0, 0.0)
    assert len(ann.circles) == 1 and ann.circles[0].position.x == pytest.approx(32.0)
    img = msgs["/rowsight/image"][1][1]
    assert img.format == "jpeg" and bytes(img.data[:2]) == b"\xff\xd8"
    first, last = msgs["/rowsight/field_map"][0][1], msgs["/rowsight/field_map"][2][1]
    assert [(m.ns, m.id) for m in first.markers] == [("plants", 5), ("plants", 9)]
    assert first.markers[0].header.frame_id == "field"
    assert first.markers[1].scale.x == pytest.approx(0.12)  # diameter of a 6 cm radius
    assert [(m.id, m.text) for m in last.markers] == [(5, "treated")]
    noz = msgs["/rowsight/nozzles"][1][1]
    assert [(m.id, m.text) for m in noz.markers] == [(0, "closed"), (1, "open #9")]
    odo = msgs["/rowsight/odometry"][2][1]
    assert (odo.header.frame_id, odo.child_frame_id) == ("field", "robot")
    assert odo.pose.pose.position.x == pytest.approx(0.2)
    assert 2 * np.arcsin(odo.pose.pose.orientation.z) == pytest.approx(0.05)
    row = msgs["/rowsight/row_estimate"][1][1]
    assert row.data.tolist() == pytest.approx([0.02, 0.01, 0.9, 0.0])
    assert row.layout.dim[0].label == "heading_rad,offset_m,confidence,row_lost"


def test_mcap_channels_are_ros2(tmp_path: Path) -> None:
    mcap_reader = pytest.importorskip("mcap.reader", reason="the mcap package is not installed")
    path = write_bag(tmp_path / "r.mcap")
    with path.open("rb") as f:
        summary = mcap_reader.make_reader(f).get_summary()
    assert summary is not None
    chans = {c.topic: (summary.schemas[c.schema_id], c.message_encoding) for c in summary.channels.values()}
    assert {t: s.name for t, (s, _) in chans.items()} == SCHEMAS
    assert {s.encoding for s, _ in chans.values()} == {"ros2msg"}
    assert {enc for _, enc in chans.values()} == {"cdr"}
    assert summary.statistics.message_count == FRAMES * len(SCHEMAS)
    assert b"string id" in summary.schemas[next(c.schema_id for c in summary.channels.values()
                                                if c.topic == "/rowsight/tracks")].data


@pytest.mark.parametrize("name, make, expected", [
    ("old.mcap", lambda p: p.write_bytes(b"x"), "it exists already"),
    ("old_bag", lambda p: p.mkdir(), "it exists already"),
    ("crashed.mcap", lambda p: (p.parent / "crashed.mcap.partial").mkdir(), "an interrupted run left it"),
    ("results.bag", lambda p: None, "the suffix '.bag'"),
    ("results.db3", lambda p: None, "the suffix '.db3'"),
])
def test_refusals_are_one_line(tmp_path: Path, name: str, make, expected: str) -> None:
    path = tmp_path / name
    make(path)
    before = sorted(tmp_path.iterdir())
    with pytest.raises(InputError, match=expected) as err:
        BagWriter(path)
    assert "\n" not in str(err.value)
    assert sorted(tmp_path.iterdir()) == before  # nothing written, nothing overwritten


def _detections_msg(k: int) -> object:
    from rowsight.io.bags.results import detections_msg

    return detections_msg(frame_results(k % FRAMES).detections, k)


def test_a_crash_leaves_the_partial_mcap_and_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    w = BagWriter(path)  # never closed: what SIGKILL leaves
    w.add_topic("/d", "vision_msgs/msg/Detection2DArray")
    for k in range(4000):  # > 1 MiB: the storage has written a chunk
        w.write("/d", k, _detections_msg(k))
    partial = tmp_path / "run.mcap.partial" / "run.mcap.partial.mcap"
    assert not path.exists() and partial.stat().st_size > 0
    assert partial.read_bytes()[:8] == b"\x89MCAP0\r\n"
    with pytest.raises(InputError, match="interrupted run"):
        BagWriter(path)


def test_sqlite_commits_as_it_goes(tmp_path: Path) -> None:
    path = tmp_path / "run"
    w = BagWriter(path)  # never closed
    w.add_topic("/d", "vision_msgs/msg/Detection2DArray")
    for k in range(COMMIT_EVERY + 3):
        w.write("/d", k, _detections_msg(k))
    with sqlite3.connect(f"file:{path / 'run.db3'}?mode=ro", uri=True) as db:
        assert db.execute("SELECT count(*) FROM messages").fetchone()[0] == COMMIT_EVERY


def test_writer_checks_topics(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "t.mcap") as w:
        w.add_topic("/d", "vision_msgs/msg/Detection2DArray")
        w.add_topic("/d", "vision_msgs/msg/Detection2DArray")  # the same again: fine
        with pytest.raises(ValueError, match="not std_msgs"):
            w.add_topic("/d", "std_msgs/msg/String")
        with pytest.raises(ValueError, match="unknown message type"):
            w.add_topic("/e", "no_msgs/msg/Nothing")
        with pytest.raises(ValueError, match=">= 0"):
            w.write("/d", -1, _detections_msg(0))
        assert w.topics == {"/d": "vision_msgs/msg/Detection2DArray"}
    assert not (tmp_path / "t.mcap").exists() and not (tmp_path / "t.mcap.partial").exists()  # no messages


@pytest.mark.parametrize("name", ["empty.mcap", "empty_bag"])
def test_a_bag_without_messages_is_not_left_behind(tmp_path: Path, name: str) -> None:
    with BagWriter(tmp_path / name) as w:
        w.add_topic("/d", "vision_msgs/msg/Detection2DArray")
    assert list(tmp_path.iterdir()) == []
    with BagWriter(tmp_path / name) as w:  # the same path again: fine
        w.add_topic("/d", "vision_msgs/msg/Detection2DArray")
        w.write("/d", 1, _detections_msg(0))
    assert [p.name for p in tmp_path.iterdir()] == [name]


def test_custom_types_match_the_bag_definitions(bag: Path) -> None:
    """The bag's embedded definitions decode to the same fields as rowsight's typestore."""
    with AnyReader([bag], default_typestore=typestore()) as reader:
        con = next(c for c in reader.connections if c.topic == "/rowsight/tracks")
        _, _, raw = next(reader.messages(connections=[con]))
        assert [d.id for d in reader.deserialize(raw, con.msgtype).detections] == ["5", "9"]
