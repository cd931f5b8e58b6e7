"""ROS bags as frame sources: storages × encodings, time stamps, skipped frames, topics, camera, odometry, depth."""

from __future__ import annotations

import logging
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from rowsight.apps.common import find_camera
from rowsight.core.camera import Camera
from rowsight.core.errors import CalibrationError, InputError
from rowsight.io.bags import is_bag
from rowsight.io.bags.camera_info import bag_camera
from rowsight.io.bags.source import BagSource, BagTopics
from rowsight.io.feed import FrameFeed
from rowsight.io.sources import open_source
from tests.io.bag_builders import STORAGES, T0_NS, BagBuilder, noise_image, png_bytes

IMG = "/cam/image_raw"
MS = 1_000_000
BGR = noise_image(8, 6)


def _write(b: BagBuilder, tmp_path: Path, storage: str, name: str = "bag") -> Path:
    return b.write(tmp_path / name, storage)


def _images(n: int = 3, topic: str = IMG, dt_ms: int = 100) -> BagBuilder:
    b = BagBuilder()
    for i in range(n):
        b.image(topic, T0_NS + i * dt_ms * MS, BGR, "bgr8")
    return b


# encoding → (pixels written, the BGR image expected back, extra builder keywords)
_GREY = cv2.cvtColor(BGR, cv2.COLOR_BGR2GRAY)
ENCODINGS = {
    "bgr8": (BGR, BGR, {}),
    "rgb8": (BGR[:, :, ::-1], BGR, {}),
    "rgb8-padded-rows": (BGR[:, :, ::-1], BGR, {"pad_bytes": 5}),
    "mono8": (_GREY, cv2.cvtColor(_GREY, cv2.COLOR_GRAY2BGR), {}),
    "rgba8": (cv2.cvtColor(BGR, cv2.COLOR_BGR2RGBA), BGR, {}),
    "bgra8": (cv2.cvtColor(BGR, cv2.COLOR_BGR2BGRA), BGR, {}),
    "mono16": (_GREY.astype(np.uint16) << 8, cv2.cvtColor(_GREY, cv2.COLOR_GRAY2BGR), {}),
    "mono16-bigendian": (_GREY.astype(np.uint16) << 8, cv2.cvtColor(_GREY, cv2.COLOR_GRAY2BGR), {"bigendian": True}),
}


@pytest.mark.parametrize("storage", STORAGES)
@pytest.mark.parametrize("case", list(ENCODINGS))
def test_every_storage_and_encoding_decodes_to_the_same_bgr_image(tmp_path, storage, case):
    pixels, expected, kw = ENCODINGS[case]
    encoding = case.split("-")[0]
    b = BagBuilder()
    for i in range(2):
        b.image(IMG, T0_NS + i * 40 * MS, pixels, encoding, **kw)
    with open_source(_write(b, tmp_path, storage)) as src:
        frames = list(src)
        assert src.kind == "bag" and src.num_frames == 2 and src.image_size == (8, 6)
    assert [f.index for f in frames] == [0, 1]
    for f in frames:
        np.testing.assert_array_equal(f.image, expected)


@pytest.mark.parametrize("storage", STORAGES)
def test_compressed_images_decode_and_a_corrupt_one_is_counted_and_skipped(tmp_path, storage, caplog):
    b = BagBuilder()
    b.compressed(IMG, T0_NS, png_bytes(BGR), "png")
    b.compressed(IMG, T0_NS + 40 * MS, b"not an image at all", "jpeg")
    b.compressed(IMG, T0_NS + 80 * MS, png_bytes(BGR), "png")
    with caplog.at_level(logging.WARNING), open_source(_write(b, tmp_path, storage)) as src:
        frames = list(src)
        assert (src.stats.frames, src.stats.undecodable) == (2, 1)
    assert [f.index for f in frames] == [0, 2] and [f.t_s for f in frames] == [0.0, 0.08]
    np.testing.assert_array_equal(frames[1].image, BGR)
    assert "message 1" in caplog.text and "undecodable" in caplog.text


def test_time_stamps_are_the_headers_relative_to_the_first_image_and_resume_works(tmp_path):
    b = BagBuilder()
    stamps = [T0_NS + 7, T0_NS + 7 + 33_333_333, T0_NS + 7 + 66_666_667]
    for i, s in enumerate(stamps):
        b.image(IMG, T0_NS + i * 50 * MS + 1000, BGR, "bgr8", stamp_ns=s)  # logged later, at another rate
    with open_source(_write(b, tmp_path, "mcap")) as src:
        assert [f.t_s for f in src] == [0.0, 0.033333333, 0.066666667]
        assert [f.t_s for f in src] == [0.0, 0.033333333, 0.066666667]  # re-iterable
        assert [(f.index, f.t_s) for f in src.iter_from(2)] == [(2, 0.066666667)]
        assert src.time_ns.tolist() == stamps and src.t0_ns == stamps[0]
        assert src.frame_rate_hz == pytest.approx(30.0, rel=1e-6)


def test_zero_stamps_fall_back_to_log_times_for_every_image(tmp_path):
    b = BagBuilder()
    for i, s in enumerate([T0_NS + 5, 0, T0_NS + 9]):
        b.image(IMG, T0_NS + i * 100 * MS, BGR, "bgr8", stamp_ns=s)
    with open_source(_write(b, tmp_path, "sqlite3")) as src:
        assert [f.t_s for f in src] == [0.0, 0.1, 0.2]


def test_an_unknown_encoding_is_skipped_with_its_name_and_refused_when_every_frame_has_it(tmp_path, caplog):
    b = _images(2)
    b.image(IMG, T0_NS + 500 * MS, np.zeros((6, 8, 2), np.uint8), "yuv422")
    with caplog.at_level(logging.WARNING), open_source(_write(b, tmp_path, "mcap")) as src:
        assert len(list(src)) == 2 and src.stats.undecodable == 1
    assert "'yuv422'" in caplog.text
    only = BagBuilder().image(IMG, T0_NS, np.zeros((6, 8, 2), np.uint8), "yuv422")
    with pytest.raises(InputError, match="every image in 'yuv422'"):
        open_source(_write(only, tmp_path, "mcap", "only"))


def _two_image_topics(tmp_path: Path) -> Path:
    b = _images(2)
    b.compressed("/other/image/compressed", T0_NS, png_bytes(BGR), "png")
    b.odometry("/odom", T0_NS, 0.0, 0.0, 0.0)
    return _write(b, tmp_path, "mcap")


@pytest.mark.parametrize(("topics", "message"), [
    (BagTopics(image="/nope"), "expected an image topic /nope (--topic), got no such topic; its image topics: "
                               "/cam/image_raw (sensor_msgs/msg/Image, 2 messages), /other/image/compressed "
                               "(sensor_msgs/msg/CompressedImage, 1 messages)"),
    (BagTopics(image="/odom"), "/odom (nav_msgs/msg/Odometry, 1 messages); its image topics: /cam/image_raw"),
    (BagTopics(), "expected --topic naming one of its image topics, got several: /cam/image_raw"),
    (BagTopics(image=IMG, odometry="/cam/image_raw"), "expected a nav_msgs/msg/Odometry topic as /cam/image_raw"),
    (BagTopics(image=IMG, depth="/missing"), "topic /missing (--depth-topic), got no such topic"),
])
def test_topic_problems_are_one_line_naming_the_bag_and_its_topics(tmp_path, topics, message):
    bag = _two_image_topics(tmp_path)
    with pytest.raises(InputError) as err:
        BagSource(bag, topics=topics)
    text = str(err.value)
    assert message in text and text.startswith(str(bag)) and "\n" not in text


def test_the_only_image_topic_is_used_and_a_bag_without_one_is_refused(tmp_path):
    with open_source(_write(_images(2), tmp_path, "ros1")) as src:
        assert src.topic == IMG and src.num_frames == 2
    none = _write(BagBuilder().odometry("/odom", T0_NS, 0, 0, 0), tmp_path, "mcap", "none")
    with pytest.raises(InputError, match=r"got none; its topics: /odom \(nav_msgs/msg/Odometry"):
        open_source(none)


@pytest.mark.parametrize("damage", ["truncated", "junk", "bad-metadata"])
@pytest.mark.parametrize("storage", ["mcap", "sqlite3", "ros1"])
def test_a_damaged_bag_is_one_line(tmp_path, storage, damage):
    bag = _write(_images(20), tmp_path, storage)
    files = sorted(bag.glob("*.mcap")) + sorted(bag.glob("*.db3")) if bag.is_dir() else [bag]
    if damage == "bad-metadata":
        if not bag.is_dir():
            pytest.skip("a ROS 1 bag has no metadata.yaml")
        (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    else:
        data = files[0].read_bytes()
        files[0].write_bytes(data[: len(data) // 2] if damage == "truncated" else b"\x00junk" * 50)
    with pytest.raises(InputError) as err:
        with open_source(bag) as src:
            list(src)
    text = str(err.value)
    assert text.startswith(str(bag)) and "\n" not in text and "expected a" in text


@pytest.mark.parametrize(("name", "expected"), [
    ("x.mcap", True), ("x.db3", True), ("x.bag", True), ("x.BAG", True), ("x.mp4", False), ("folder", False),
])
def test_is_bag_looks_at_the_path(tmp_path, name, expected):
    p = tmp_path / name
    p.mkdir() if name == "folder" else p.write_bytes(b"")
    assert is_bag(p) is expected
    if name == "folder":
        (p / "metadata.yaml").write_text("x")
        assert is_bag(p)


# ----------------------------------------------------------------------------------------------- the camera
K = np.array([[500.0, 0.0, 3.5], [0.0, 510.0, 2.5], [0.0, 0.0, 1.0]])
CAM = Camera.nadir(height_m=1.2, width_px=8, height_px=6, fx_px=500.0)


def _camera_bag(tmp_path: Path, storage: str = "mcap", tf: bool = True, dist: tuple[float, ...] = (0.1, 0, 0, 0, 0),
                model: str = "plumb_bob", name: str = "bag") -> Path:
    b = _images(2)
    b.camera_info("/cam/camera_info", T0_NS, K, (8, 6), dist, model)
    b.camera_info("/elsewhere/camera_info", T0_NS, K * 2, (8, 6))
    if tf:
        T_link_cam = CAM.T_robot_camera.matrix().copy()
        T_link_cam[2, 3] -= 0.2  # base_link 0.2 m above the ground
        T_foot_link = np.eye(4)
        T_foot_link[2, 3] = 0.2
        # the camera→base_link edge written child-to-parent: the chain is walked both ways
        b.tf_static(T0_NS, [("base_footprint", "base_link", T_foot_link),
                            ("camera_optical_frame", "base_link", np.linalg.inv(T_link_cam))])
    return _write(b, tmp_path, storage, name)


@pytest.mark.parametrize("storage", STORAGES)
def test_camera_info_beside_the_image_topic_and_tf_static_give_the_camera(tmp_path, storage):
    found = bag_camera(_camera_bag(tmp_path, storage))
    assert found is not None and found.camera is not None
    assert found.topic == "/cam/camera_info" and found.robot_frame == "base_footprint"
    np.testing.assert_allclose(found.camera.intrinsics.K, K)
    assert found.camera.intrinsics.dist == (0.1, 0.0, 0.0, 0.0, 0.0) and found.camera.intrinsics.size == (8, 6)
    np.testing.assert_allclose(found.camera.T_robot_camera.matrix(), CAM.T_robot_camera.matrix(), atol=1e-12)


def test_without_tf_static_the_bag_gives_intrinsics_only_and_find_camera_says_so(tmp_path):
    bag = _camera_bag(tmp_path, tf=False)
    found = bag_camera(bag)
    assert found is not None and found.camera is None and found.intrinsics.fx_px == 500.0
    told: list[str] = []
    assert find_camera(bag, None, warn=told.append) == (None, None)
    assert "no chain from base_footprint to camera_optical_frame" in told[0]
    cam, where = find_camera(_camera_bag(tmp_path, name="with_tf"), None)
    assert isinstance(cam, Camera) and where is not None


def test_a_distortion_model_outside_opencvs_pinhole_model_is_refused(tmp_path):
    with pytest.raises(CalibrationError, match="distortion_model plumb_bob or rational_polynomial"):
        bag_camera(_camera_bag(tmp_path, dist=(0.1, 0.01, 0.0, 0.0), model="equidistant"))


def test_several_camera_infos_none_beside_the_image_topic_are_refused(tmp_path):
    b = _images(2, topic="/front/image")
    b.camera_info("/a/camera_info", T0_NS, K, (8, 6)).camera_info("/b/camera_info", T0_NS, K, (8, 6))
    with pytest.raises(InputError, match="several elsewhere: /a/camera_info"):
        bag_camera(_write(b, tmp_path, "mcap"))


# --------------------------------------------------------------------------------------------- odometry, depth
def test_odometry_is_interpolated_at_each_images_time_with_yaw_across_pi(tmp_path):
    b = BagBuilder()
    for i in range(4):  # images at 0, 50, 100, 150 ms
        b.image(IMG, T0_NS + i * 50 * MS, BGR, "bgr8")
    b.odometry("/odom", T0_NS + 25 * MS, 0.0, 0.0, math.pi - 0.05, 0.4)
    b.odometry("/odom", T0_NS + 125 * MS, 0.04, 0.02, -math.pi + 0.05, 0.6)
    with open_source(_write(b, tmp_path, "sqlite3"), odometry_topic="/odom") as src:
        frames = list(src)
        track = src.odometry
    assert track is not None and track.frame.tolist() == [2, 3]  # frames 1 and 4 lie outside the odometry
    assert frames[0].odometry is None and frames[3].odometry is None
    odo = frames[1].odometry
    assert odo is not None
    assert (odo.T_odom_robot.x_m, odo.T_odom_robot.y_m) == pytest.approx((0.01, 0.005))
    assert odo.T_odom_robot.yaw_rad == pytest.approx(math.pi - 0.025) and odo.speed_mps == pytest.approx(0.45)
    assert frames[2].odometry.T_odom_robot.yaw_rad == pytest.approx(-math.pi + 0.025)  # through ±π, not round
    assert track.t_s.tolist() == [0.05, 0.1]


def test_depth_is_the_nearest_within_the_tolerance_and_a_missing_one_is_counted(tmp_path):
    b = BagBuilder()
    depth_mm = np.full((6, 8), 1500, np.uint16)
    depth_mm[0, 0] = 0  # no return
    for i in range(3):
        b.image(IMG, T0_NS + i * 100 * MS, BGR, "bgr8")
    b.image("/depth", T0_NS + 105 * MS, depth_mm, "16UC1")  # frame 1, 5 ms late, logged after it
    b.image("/depth", T0_NS + 4 * MS, depth_mm.astype(np.float32) / 500, "32FC1")  # frame 0, metres
    bag = _write(b, tmp_path, "mcap")
    feed = FrameFeed(bag, detector=_NoDetector(), topics=BagTopics(depth="/depth"))
    items = list(feed)
    d0, d1, d2 = (it.depth for it in items)
    assert d2 is None and feed.stats.depth_missing == 1
    assert d0 is not None and d0[1, 1] == pytest.approx(3.0) and np.isnan(d0[0, 0])
    assert d1 is not None and d1.dtype == np.float32 and d1[1, 1] == pytest.approx(1.5) and np.isnan(d1[0, 0])
    assert [it.frame for it in feed.iter_from(2)] == [2, 3]


def test_a_bag_feed_knows_its_rate_and_length_and_takes_its_odometry(tmp_path):
    b = _images(4, dt_ms=50)
    for i in range(5):
        b.odometry("/odom", T0_NS + i * 40 * MS, 0.01 * i, 0.0, 0.0, 0.25)
    feed = FrameFeed(_write(b, tmp_path, "ros1"), detector=_NoDetector(), topics=BagTopics(odometry="/odom"))
    assert feed.frame_rate_hz == pytest.approx(20.0) and feed.total_frames == 4 and feed.image_size == (8, 6)
    xs = [it.odometry.T_odom_robot.x_m for it in feed]
    assert xs == pytest.approx([0.0, 0.0125, 0.025, 0.0375])


def test_topics_for_another_kind_of_source_are_refused(tmp_path):
    cv2.imwrite(str(tmp_path / "a.png"), BGR)
    with pytest.raises(InputError, match="a ROS bag for --topic"):
        open_source(tmp_path, topic=IMG)
    with pytest.raises(InputError, match="a ROS bag for --topic"):
        FrameFeed(tmp_path, detector=_NoDetector(), topics=BagTopics(image=IMG))


class _NoDetector:
    def detect(self, frame):
        from rowsight.core.detections import Detections

        return Detections.empty()


def test_a_chain_from_base_link_alone_gives_no_camera_and_says_why(tmp_path):
    b = _images(2)
    b.camera_info("/cam/camera_info", T0_NS, K, (8, 6))
    b.tf_static(T0_NS, [("base_link", "camera_optical_frame", CAM.T_robot_camera.matrix())])
    found = bag_camera(_write(b, tmp_path, "mcap", "body"))
    assert found is not None and found.camera is None and found.robot_frame is None
    assert "only from base_link, whose height above the ground REP-105 leaves open" in found.note
