"""The ROS 2 node: one line without rclpy; its frame logic (FramePipeline) runs without ROS."""

from __future__ import annotations

import sys

import cv2
import numpy as np
import pytest

from rowsight.core.camera import Camera
from rowsight.core.frame import Frame
from rowsight.io.bags.types import typestore
from rowsight.io.calibration import save_opencv_yaml
from rowsight.ros.node import RCLPY_MISSING, main, parse_args
from rowsight.ros.pipeline import FramePipeline, NodeSettings

W, H = 320, 240


def image_cdr(img: np.ndarray, t_ns: int, compressed: bool = False) -> bytes:
    store = typestore()
    T = store.types
    hdr = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9),
                                   frame_id="camera")
    if compressed:
        data = np.frombuffer(cv2.imencode(".png", img)[1].tobytes(), np.uint8)
        msg = T["sensor_msgs/msg/CompressedImage"](header=hdr, format="png", data=data)
        return bytes(store.serialize_cdr(msg, "sensor_msgs/msg/CompressedImage"))
    msg = T["sensor_msgs/msg/Image"](header=hdr, height=img.shape[0], width=img.shape[1], encoding="bgr8",
                                     is_bigendian=0, step=img.shape[1] * 3, data=img.reshape(-1).copy())
    return bytes(store.serialize_cdr(msg, "sensor_msgs/msg/Image"))


def frame(k: int) -> np.ndarray:
    """Two green discs on soil, moving down 6 px a frame."""
    img = np.full((H, W, 3), (40, 70, 110), np.uint8)
    for x in (90, 220):
        cv2.circle(img, (x, 60 + 6 * k), 22, (40, 170, 60), -1)
    return img


def decode(cdr: bytes, msgtype: str = "vision_msgs/msg/Detection2DArray"):
    return typestore().deserialize_cdr(cdr, msgtype)


def test_without_rclpy_one_line(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "rclpy", None)  # import rclpy → ImportError
    assert main([]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: {RCLPY_MISSING}"]


def test_args_mirror_the_cli():
    s = parse_args(["--image-topic", "/cam/image/compressed", "--detector", "vegetation", "--tracker", "sort"])
    assert (s.detector, s.tracker, s.image_type) == ("vegetation", "sort", "sensor_msgs/msg/CompressedImage")
    assert s.info_topic == "/cam/camera_info"
    assert NodeSettings(image_topic="/camera/image_raw").info_topic == "/camera/camera_info"


@pytest.mark.parametrize("compressed", [False, True])
def test_pipeline_publishes_what_the_detector_and_tracker_find(compressed):
    topic = "/cam/image/compressed" if compressed else "/cam/image_raw"
    pipe = FramePipeline(NodeSettings(image_topic=topic, detector="vegetation", tracker="sort"))
    outs = [pipe.on_image(image_cdr(frame(k), 10**9 + k * 10**8, compressed)) for k in range(4)]
    assert pipe.frames == 4 and pipe.skipped == 0
    assert {"/rowsight/detections", "/rowsight/tracks", "/rowsight/annotations"} <= set(outs[-1])
    assert "/rowsight/image" not in outs[-1]
    dets = decode(outs[0]["/rowsight/detections"])
    ref = pipe.detector.detect(Frame(frame(0), 0, 0.0))
    assert len(dets.detections) == len(ref) == 2
    got = sorted((d.bbox.center.position.x, d.bbox.size_x) for d in dets.detections)
    want = sorted(((b[0] + b[2]) / 2, b[2] - b[0]) for b in ref.xyxy)
    assert np.allclose(got, want)
    assert dets.header.stamp.sec == 1 and dets.header.stamp.nanosec == 0
    ids = [sorted(d.id for d in decode(o["/rowsight/tracks"]).detections) for o in outs[2:]]
    assert ids[0] == ids[1] and len(ids[0]) == 2  # the same two plants keep their ids


def test_detect_only_and_image_republished():
    pipe = FramePipeline(NodeSettings(detector="vegetation", tracker="none", publish_image=True, namespace="/rs"))
    out = pipe.on_image(image_cdr(frame(0), 5))
    assert set(out) == {"/rs/image", "/rs/detections", "/rs/annotations"}
    img = decode(out["/rs/image"], "sensor_msgs/msg/CompressedImage")
    assert cv2.imdecode(np.asarray(img.data, np.uint8), cv2.IMREAD_COLOR).shape == (H, W, 3)


def test_undecodable_messages_are_counted_and_skipped():
    pipe = FramePipeline(NodeSettings(detector="vegetation", tracker="none"))
    assert pipe.on_image(b"\x00\x01\x00\x00garbage") == {}
    bad = image_cdr(frame(0), 0)[:-100]  # truncated pixels
    assert pipe.on_image(bad) == {}
    assert pipe.skipped == 2 and pipe.frames == 0
    assert pipe.on_image(image_cdr(frame(0), 0))  # the next good frame goes through


def camera_info_cdr(w: int, h: int) -> bytes:
    store = typestore()
    T = store.types
    msg = T["sensor_msgs/msg/CameraInfo"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="c"),
        height=h, width=w, distortion_model="plumb_bob", d=np.zeros(5),
        k=np.array([300.0, 0, w / 2, 0, 300, h / 2, 0, 0, 1]), r=np.eye(3).reshape(-1),
        p=np.zeros(12), binning_x=0, binning_y=0,
        roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))
    return bytes(store.serialize_cdr(msg, "sensor_msgs/msg/CameraInfo"))


def test_camera_info_checked_against_the_calibration(tmp_path):
    save_opencv_yaml(Camera.nadir(1.0, W, H, 300.0), tmp_path / "calib.yaml")
    pipe = FramePipeline(NodeSettings(detector="vegetation", tracker="sort", camera=tmp_path / "calib.yaml"))
    assert pipe.on_camera_info(camera_info_cdr(W, H)) is None
    assert "scale the calibration by 2" in pipe.on_camera_info(camera_info_cdr(2 * W, 2 * H))
    no_cam = FramePipeline(NodeSettings(detector="vegetation", tracker="sort"))
    assert "pass --camera calib.yaml" in no_cam.on_camera_info(camera_info_cdr(W, H))


@pytest.mark.parametrize(("settings", "match"), [
    (NodeSettings(detector="nope"), "unknown detector 'nope'"),
    (NodeSettings(tracker="nope"), "nope"),
])
def test_bad_options_refused_before_any_frame(settings, match):
    from rowsight.core.errors import RowsightError

    with pytest.raises(RowsightError, match=match):
        FramePipeline(settings)
