"""``rowsight rows`` and ``rowsight eval rows``: crop rows through an image folder or a video.

``run_rows(SOURCE, OUT)``:

* ``OUT`` ends in ``.csv`` → the per-frame table ``frame,heading_rad,offset_m,confidence,row_lost``
  (:mod:`rowsight.io.row_table`; ``frame`` is 0-based in sorted file order, or the video frame index). It needs
  a camera (``--camera``, or ``calib.yaml`` / ``camera.yaml`` / ``camera_info.yaml`` beside the source):
  without one it stops with a one-line error.
* otherwise ``OUT`` is a folder that gets ``rows.json`` = ``{"<image file name>": [polyline, …]}`` (each
  polyline a list of ``[u, v]`` pixels along one crop row, image bottom to top, rows left to right at the
  bottom; every row seen) and, when a camera is known, ``rows.csv`` (the table above). For a video source the
  keys are ``"<video file name>:<frame index, 6 digits>"``, e.g. ``"video_1.mp4:000042"``.

``run_eval_rows(kind, data, pred_json)`` scores a ``rows.json`` against CRBD (CRDA) or CRDLD (centre-line IoU
and angle error), see :mod:`rowsight.eval.croprows`.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

from rowsight.apps.common import Progress, find_camera, no_progress, warn_user, write_json
from rowsight.core.camera import MIN_FORWARD_DEPRESSION_DEG, Camera
from rowsight.core.config import build, from_mapping
from rowsight.core.errors import ConfigError, InputError
from rowsight.core.files import write_text_atomic
from rowsight.eval.croprows import evaluate_crbd, evaluate_crdld, read_rows_json
from rowsight.io.bags.source import BagTopics
from rowsight.io.overlay import FrameResults, t_ns_of
from rowsight.io.row_table import RowTableWriter
from rowsight.io.sources import open_source
from rowsight.nav.base import RowDetector, load_row_detectors
from rowsight.nav.fusion import RowFilter, RowFilterConfig
from rowsight.nav.row_tracker import RowTracker
from rowsight.nav.vo import MonocularVO, VOConfig

#: Top-level keys of a ``rowsight rows --config`` file.
CONFIG_KEYS = ("row_detector", "filter", "vo")


def _config(config_path: Path | None) -> dict[str, Any]:
    if config_path is None:
        return {}
    from rowsight.core.config import load_yaml

    doc = load_yaml(config_path)
    unknown = sorted(set(doc) - set(CONFIG_KEYS))
    if unknown:
        raise ConfigError(f"{config_path}: unknown section {unknown[0]!r}; known: {', '.join(CONFIG_KEYS)}")
    for key in CONFIG_KEYS:
        if not isinstance(doc.get(key) or {}, dict):
            raise ConfigError(f"{config_path}: expected a mapping under {key!r}, got {type(doc[key]).__name__}")
    return doc


def build_row_detector(name: str, config_path: Path | None = None) -> RowDetector:
    """A registered row detector, configured from the ``row_detector: {<name>: {...}}`` section of *config_path*."""
    registry = load_row_detectors()
    section = (_config(config_path).get("row_detector") or {}).get(name) or None
    return registry.build(name, section, where=f"{config_path}: row_detector.{name}")


def build_row_tracker(camera: Camera, detector: RowDetector, config_path: Path | None = None) -> RowTracker:
    """The detector fused with visual odometry (``vo:`` and ``filter:`` sections of *config_path*)."""
    doc = _config(config_path)
    where = str(config_path or "rows")
    row_filter = build(RowFilter, from_mapping(RowFilterConfig, doc.get("filter") or {}, f"{where}: filter"))
    vo = MonocularVO(from_mapping(VOConfig, doc.get("vo") or {}, f"{where}: vo"), camera)
    return RowTracker(camera, detector, row_filter, vo)


def _frame_key(kind: str, source: Path, index: int, name: str) -> str:
    if kind == "video":
        return f"{source.name}:{index:06d}"
    return Path(name).name or f"{index:06d}"


def run_rows(source: Path, out: Path, *, camera_path: Path | None = None, fps: float | None = None,
             detector: str = "croprows", config_path: Path | None = None, progress: Progress | None = None,
             temporal: bool = True, topics: BagTopics | None = None,
             on_frame: Callable[[FrameResults], None] | None = None) -> str:
    """Detect crop rows in every frame of *source* and write *out* (module docstring).

    Args:
        temporal: With a camera and a sequence (a video, or a folder of more than one image), the table's heading
            and offset are tracked over time — each frame's measurement fused with visual odometry in the row
            filter (:class:`~rowsight.nav.row_tracker.RowTracker`), outliers gated, ``row_lost`` once nothing has
            been accepted for ``filter.alarm_after_s``. ``False``: each frame's own measurement alone.
        topics: A ROS bag source's topics; the bag's CameraInfo with ``/tf_static`` is the camera without
            *camera_path*, and its time stamps are the frames' (*fps* only sets the nominal rate).
        on_frame: A sink given each frame's image, crop rows and (with a camera) row estimate (a bag, the live
            view).

    Returns:
        A one-line summary.

    Raises:
        InputError: A ``.csv`` output without a camera, a bad source or calibration.
        ConfigError: An unknown detector or a bad configuration.
    """
    source, out = Path(source), Path(out)
    progress = progress or no_progress
    camera, _ = find_camera(source, camera_path, min_depression_deg=MIN_FORWARD_DEPRESSION_DEG, topics=topics)
    to_csv = out.suffix.lower() == ".csv"
    if to_csv and camera is None:
        raise InputError(source, "a camera calibration (--camera calib.yaml, or calib.yaml beside the source) "
                         "for a .csv of heading and offset; without one, give a folder for rows.json", "none")
    det = build_row_detector(detector, config_path)
    tracker: RowTracker | None = None
    rows_json: dict[str, Any] = {}
    csv_path = out if to_csv else out / "rows.csv"
    writer = RowTableWriter(csv_path) if camera is not None else None
    n = lost = 0
    cam_for_size: Camera | None = None
    try:
        with open_source(source, frame_rate_hz=fps, topics=topics) as src:
            total = src.num_frames
            for frame in src:
                if camera is not None and cam_for_size is None:
                    h, w = frame.image.shape[:2]
                    cam_for_size = camera if camera.check_image_size(w, h, source) is None \
                        else camera.scaled_to(w, h)
                    if temporal and (total is None or total > 1):
                        tracker = build_row_tracker(cam_for_size, det, config_path)
                        if fps is None and source.is_dir() and src.kind != "bag":
                            warn_user(f"{source}: no --fps for an image folder: time stamps assume "
                                      f"{src.frame_rate_hz:g} Hz; the row-lost alarm's timing follows them")
                if tracker is not None:
                    tracked = tracker.update(frame.image, frame.t_s)
                    obs, estimate = tracked.observation, tracked.estimate
                else:
                    obs = det.detect(frame.image, cam_for_size)
                    estimate = obs.estimate
                rows_json[_frame_key(src.kind, source, frame.index, frame.name)] = obs.rows.as_lists()
                if on_frame is not None:
                    on_frame(FrameResults(frame.index + 1, t_ns_of(frame.t_s), frame.image, rows=obs.rows,
                                          row_estimate=estimate if camera is not None else None))
                if writer is not None:
                    writer.write(frame.index, estimate)
                    lost += int(estimate.row_lost)
                n += 1
                progress(n, total)
    finally:
        if writer is not None:
            writer.close()
    if not to_csv:
        out.mkdir(parents=True, exist_ok=True)
        write_text_atomic(out / "rows.json", json.dumps(rows_json) + "\n", "rows.json")
    seen = sum(1 for v in rows_json.values() if v)
    mode = " (tracked with visual odometry)" if tracker is not None else ""
    tail = f", {lost} row-lost{mode}" if camera is not None else " (no camera: image rows only)"
    return f"{n} frames, rows in {seen}{tail} -> {out}"


def run_eval_rows(kind: Literal["crbd", "crdld"], data: Path, pred_json: Path,
                  json_out: Path | None = None, report: Path | None = None, command: str = "") -> dict[str, Any]:
    """Score *pred_json* (a ``rows.json``) on CRBD (``"crbd"``: CRDA) or CRDLD (``"crdld"``: IoU, angle); with
    *report*, also write the HTML report (showing *command*).

    Raises:
        InputError: Unknown *kind*, a bad dataset folder, ground-truth file or ``rows.json``.
    """
    preds = read_rows_json(pred_json)
    if kind == "crbd":
        result = evaluate_crbd(data, preds)
    elif kind == "crdld":
        result = evaluate_crdld(data, preds)
    else:
        raise InputError("kind", "'crbd' or 'crdld'", repr(kind))
    if json_out is not None:
        write_json(json_out, result)
    if report is not None:
        from rowsight.apps.eval_reports import write_rows_dataset_report

        write_rows_dataset_report(report, result, pred_path=Path(pred_json), gt=Path(data), command=command)
    return result
