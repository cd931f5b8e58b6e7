"""The track application: detections (from a file or a detector) → a tracker → MOTChallenge tracks."""

from __future__ import annotations

import inspect
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rowsight.apps.common import Progress, no_progress
from rowsight.core.camera import Camera
from rowsight.core.detections import Detections
from rowsight.core.errors import InputError
from rowsight.core.frame import Odometry
from rowsight.core.tracks import Tracks
from rowsight.detect.base import DETECTORS, Detector, create_detector, load_builtin_detectors
from rowsight.io.calibration import load_camera
from rowsight.io.mot import MotRecords, read_mot, read_seqinfo, write_mot
from rowsight.io.odometry import OdometryTrack, read_odometry_csv
from rowsight.io.sources import open_source
from rowsight.track.base import Tracker, create_tracker

#: The detector ``rowsight track`` runs when there is no detection file (the spray app's, too).
DEFAULT_DETECTOR = "crops"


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


def detections_by_frame(rec: MotRecords, num_frames: int | None = None) -> dict[int, Detections]:
    """MOTChallenge detection rows → ``Detections`` for every 1-based frame (empty where none)."""
    return dict(iter_detections(rec, num_frames))


def iter_detections(rec: MotRecords, num_frames: int | None = None) -> Iterator[tuple[int, Detections]]:
    """``(frame, Detections)`` for every 1-based frame, built one at a time (long sequences hold no
    per-frame objects: that keeps the garbage collector's work flat)."""
    n = max(num_frames or 0, rec.max_frame())
    groups = rec.by_frame()
    for f in range(1, n + 1):
        rows = groups.get(f)
        yield f, (Detections(rec.xyxy[rows], scores=rec.scores[rows]) if rows is not None else Detections.empty())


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


def find_camera(source: Path, camera: str | Path | None) -> Camera | None:
    """The camera from *camera* (a calibration YAML), else from the sequence's own calibration file."""
    if camera is not None:
        return load_camera(camera)
    for name in ("calib.yaml", "camera.yaml", "camera_info.yaml"):
        p = (source if source.is_dir() else source.parent) / name
        if p.is_file():
            try:
                return load_camera(p)
            except InputError:
                continue
    return None


def source_has_images(source: Path) -> bool:
    """Whether *source* (video, image folder, MOTChallenge folder) has images, rather than detections only."""
    if not source.exists():
        raise InputError(source, "a video file, an image folder or a MOTChallenge sequence folder", "no such path")
    if source.is_file():
        return source.suffix.lower() not in (".txt", ".csv")
    if (source / "seqinfo.ini").is_file():
        info = read_seqinfo(source)
        d = source / info.im_dir
        return d.is_dir() and any(d.iterdir())
    from rowsight.io.images import iter_image_files

    return next(iter(iter_image_files(source)), None) is not None


def run_track(
    source: str | Path,
    out: str | Path | None,
    tracker: str | Tracker = "fieldmap",
    detections: str | Path | None = None,
    odometry: str | Path | OdometryTrack | None = None,
    camera: str | Path | Camera | None = None,
    use_images: bool = True,
    detector: str | Detector | None = None,
    progress: Progress = no_progress,
    config: str | Path | None = None,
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
        camera: Calibration YAML or a :class:`Camera`; else the sequence's ``calib.yaml`` if present.
        use_images: Give images to the tracker (image ego-motion) when the source has them.
        detector: Detector (a registered name or an instance) used when there is no detection file
            (default: ``crops`` with the camera: the vegetation detector and the crop size prior).
        config: A YAML file in the layout of ``configs/default.yaml`` configuring the tracker and the detector
            named (only the keys it changes; unknown keys are refused).
    """
    src_path = Path(source)
    has_images = source_has_images(src_path)
    cam = camera if isinstance(camera, Camera) else find_camera(src_path, camera)
    odo = odometry if isinstance(odometry, OdometryTrack) or odometry is None else read_odometry_csv(odometry)
    det_file = Path(detections) if detections is not None else None
    if det_file is None and (src_path / "det" / "det.txt").is_file():
        det_file = src_path / "det" / "det.txt"
    if det_file is None and not has_images:
        raise InputError(src_path, "images, a det/det.txt, or --detections", "none of them")
    num_frames = None
    if src_path.is_dir() and (src_path / "seqinfo.ini").is_file():
        num_frames = read_seqinfo(src_path).seq_length
    det_rec = read_mot(det_file) if det_file is not None else None
    if not isinstance(tracker, str):
        trk = tracker
    elif config is not None:
        from rowsight.apps.settings import build_component

        trk = build_component("tracker", tracker, config, camera=cam)
    else:
        trk = create_tracker(tracker, camera=cam)
    if det_rec is not None:
        det = None
    elif detector is None or isinstance(detector, str):
        name = detector or DEFAULT_DETECTOR
        load_builtin_detectors()
        kw = {"camera": cam} if "camera" in inspect.signature(DETECTORS.get(name)).parameters else {}
        if config is None:
            det = create_detector(name, **kw)
        else:
            from rowsight.apps.settings import build_component

            det = build_component("detector", name, config, **kw)
    else:
        det = detector

    out_rows = _TrackRows()
    skipped: dict[str, int] = {}
    frame_rate = 30.0

    def odom_at(index0: int) -> Odometry | None:
        return odo.at_frame(index0) if odo is not None else None

    if has_images and (use_images or det_rec is None):
        det_map = detections_by_frame(det_rec, num_frames) if det_rec is not None else None
        with open_source(src_path) as src:
            frame_rate = src.frame_rate_hz
            total = src.num_frames
            for frame in src:
                f = frame.index + 1
                d = det_map.get(f, Detections.empty()) if det_map is not None else det.detect(frame)  # type: ignore[union-attr]
                image: NDArray[np.uint8] | None = frame.image if use_images else None
                out_rows.add(f, trk.update(d, image=image, odometry=odom_at(frame.index), t_s=frame.t_s))
                progress(out_rows.count, total)
            skipped = src.stats.as_dict()
    else:
        assert det_rec is not None
        total = max(num_frames or 0, det_rec.max_frame())
        for f, d in iter_detections(det_rec, num_frames):
            t = odo.t_at_frame(f - 1) if odo is not None else None
            out_rows.add(f, trk.update(d, odometry=odom_at(f - 1), t_s=t if t is not None else (f - 1) / frame_rate))
            progress(f, total)
    rec = out_rows.records()
    out_path = Path(out) if out is not None else None
    if out_path is not None:
        write_mot(out_path, rec, kind="tracks")
    return TrackResult(
        frames=out_rows.count, rows=len(rec), ids=len(np.unique(rec.ids)), out_path=out_path,
        used_images=has_images and use_images, detections_from=str(det_file) if det_file else "detector",
        skipped=skipped, records=rec,
    )
