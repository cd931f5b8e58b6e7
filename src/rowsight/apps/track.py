"""The track application: detections (from a file or a detector) → a tracker → MOTChallenge tracks."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rowsight.apps.common import (
    DEFAULT_DETECTOR,
    FEED_PREFETCH,
    Progress,
    Warn,
    build_detector,
    build_tracker,
    no_progress,
    resolve_camera,
    warn_user,
)
from rowsight.apps.result_sinks import feed_results, tracker_pose
from rowsight.core.camera import Camera
from rowsight.core.tracks import Tracks
from rowsight.detect.base import class_names
from rowsight.io.bags.source import BagTopics
from rowsight.io.feed import FrameDetector, FrameFeed
from rowsight.io.mot import MotRecords, write_mot
from rowsight.io.odometry import OdometryTrack, read_odometry_csv
from rowsight.io.overlay import FrameResults
from rowsight.track.base import Tracker, check_tracker

__all__ = ["DEFAULT_DETECTOR", "TrackResult", "run_track"]


@dataclass
class TrackResult:
    """What a track run produced."""

    frames: int
    rows: int
    ids: int
    out_path: Path | None
    used_images: bool
    detections_from: str
    skipped: dict[str, int] = field(default_factory=dict)
    records: MotRecords = field(default_factory=MotRecords.empty)


class _TrackRows:
    """Accumulates tracker output as plain arrays (no per-frame objects kept alive)."""

    def __init__(self) -> None:
        self.frames: list[NDArray[np.int64]] = []
        self.ids: list[NDArray[np.int64]] = []
        self.boxes: list[NDArray[np.float64]] = []
        self.scores: list[NDArray[np.float64]] = []
        self.visibility: list[NDArray[np.float64]] = []
        self.count = 0

    def add(self, frame: int, t: Tracks) -> None:
        self.count += 1
        if len(t):
            self.frames.append(np.full(len(t), frame, dtype=np.int64))
            self.ids.append(t.ids)
            self.boxes.append(t.xyxy)
            self.scores.append(t.scores)
            vis = t.data.get("visibility")
            self.visibility.append(np.full(len(t), -1.0) if vis is None else np.asarray(vis, dtype=np.float64))

    def records(self) -> MotRecords:
        if not self.frames:
            return MotRecords.empty()
        return MotRecords(np.concatenate(self.frames), np.concatenate(self.ids), np.concatenate(self.boxes),
                          np.concatenate(self.scores), visibility=np.concatenate(self.visibility))


def run_track(
    source: str | Path,
    out: str | Path | None,
    tracker: str | Tracker = "fieldmap",
    detections: str | Path | None = None,
    odometry: str | Path | OdometryTrack | None = None,
    camera: str | Path | Camera | None = None,
    use_images: bool = True,
    detector: str | FrameDetector | None = None,
    progress: Progress = no_progress,
    config: str | Path | None = None,
    assume_camera: str | None = None,
    warn: Warn = warn_user,
    on_frame: Callable[[FrameResults], None] | None = None,
    topics: BagTopics | None = None,
) -> TrackResult:
    """Track plants through a sequence and write the MOTChallenge tracker file *out*.

    Args:
        source: A MOTChallenge sequence folder (its ``img1/``; its ``det/det.txt`` when *detections* is not
            given and the file exists), a video, an image folder, or a folder without images (then
            *detections* is required and the tracker runs on detections alone).
        out: Output file (``frame,id,left,top,width,height,score,-1,-1,-1``); ``None`` writes nothing.
        tracker: A registered tracker name or a tracker instance.
        detections: A MOTChallenge detection file; otherwise the detector runs on the images.
        odometry: Wheel odometry CSV (``frame,t_s,x_odom_m,y_odom_m,yaw_odom_rad[,speed_mps]``).
        camera: Calibration YAML or a :class:`Camera`; else the sequence's ``calib.yaml`` if present (a
            malformed one is refused, never skipped).
        use_images: Give images to the tracker (image ego-motion) when the source has them.
        detector: Detector (a registered name or an instance) used when there is no detection file
            (default: ``crops`` with the camera: the vegetation detector and the crop size prior).
        config: A YAML file in the layout of ``configs/default.yaml`` configuring the tracker and the detector
            named (only the keys it changes; unknown keys are refused).
        assume_camera: ``"HEIGHT_M,FOCAL_PX"``: the nadir camera to assume when there is no calibration
            (without it and without a calibration the tracker assumes the reference rig, with a warning).
        warn: Receives the visible warnings (no calibration, an assumed camera).
        on_frame: A sink given each frame's results (image, detections, tracks, the field pose): a bag, the
            live view (:class:`rowsight.apps.result_sinks.ResultSinks`).
        topics: A ROS bag source's topics (image, depth, odometry); the bag's CameraInfo with ``/tf_static`` is
            its camera when *camera* is not given.

    Raises:
        InputError: A malformed calibration, source or detection file.
        ConfigError: A tracker that cannot run on this source (one line).
    """
    src_path = Path(source)
    odo = odometry if isinstance(odometry, OdometryTrack) or odometry is None else read_odometry_csv(odometry)
    feed = FrameFeed(src_path, detections, odometry=odo, use_images=use_images, prefetch=FEED_PREFETCH,
                     topics=topics)
    cam = resolve_camera(src_path, feed, camera, assume_camera, acts=False, warn=warn).camera
    if isinstance(tracker, str):
        check_tracker(tracker, images=feed.reads_images)
        trk = build_tracker(tracker, cam, config)
    else:
        trk = tracker
    if feed.needs_detector:
        feed.detector = build_detector(detector, cam, config)
    out_rows = _TrackRows()
    for item in feed:
        image = item.image if use_images else None
        tracks = trk.update(item.detections, image=image, odometry=item.odometry, t_s=item.t_s)
        out_rows.add(item.frame, tracks)
        if on_frame is not None:
            on_frame(feed_results(item, item.detections, class_names(feed.detector) if feed.detector else (),
                                  tracks, tracker_pose(trk)))
        progress(out_rows.count, feed.total_frames)
    rec = out_rows.records()
    out_path = Path(out) if out is not None else None
    if out_path is not None:
        write_mot(out_path, rec, kind="tracks")
    return TrackResult(
        frames=out_rows.count, rows=len(rec), ids=len(np.unique(rec.ids)), out_path=out_path,
        used_images=feed.has_images and use_images, detections_from=feed.detections_from,
        skipped=feed.stats.as_dict() if feed.reads_images else {}, records=rec,
    )
