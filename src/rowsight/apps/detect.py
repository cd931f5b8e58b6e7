"""The detect application: run a detector over a source and write MOTChallenge detections."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from rowsight.apps.common import Progress, no_progress
from rowsight.core.detections import Detections
from rowsight.core.frame import Frame
from rowsight.detect.base import Detector, create_detector
from rowsight.io.mot import detections_to_mot, write_mot
from rowsight.io.sources import open_source


@dataclass
class DetectResult:
    """What a detect run produced."""

    frames: int
    detections: int
    skipped: dict[str, int] = field(default_factory=dict)
    det_path: Path | None = None
    masks_dir: Path | None = None
    overlay_path: Path | None = None
    per_frame: dict[int, Detections] = field(default_factory=dict)


def mask_stem(frame: Frame) -> str:
    """File stem for a frame's mask: the image's stem, or the 1-based frame number for video."""
    name = Path(frame.name).name if frame.name else ""
    if name and not name.startswith("video:"):
        return Path(name).stem
    return f"{frame.index + 1:06d}"


def run_detect(
    source: str | Path,
    out_dir: str | Path,
    detector: Detector | None = None,
    write_masks: bool = False,
    overlay: bool = False,
    progress: Progress = no_progress,
) -> DetectResult:
    """Detect plants in every frame of *source*.

    Writes ``out_dir/det.txt`` (``frame,-1,left,top,width,height,score,-1,-1,-1``, frames numbered 1… in
    source order), with *write_masks* one ``out_dir/masks/<image stem>.png`` per frame (255 = vegetation),
    and with *overlay* ``out_dir/overlay.mp4``.
    """
    from rowsight.viz.draw import draw_detections, draw_mask
    from rowsight.viz.video import VideoSink

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    det = detector or create_detector("vegetation")
    masks_dir = out / "masks" if write_masks else None
    if masks_dir is not None:
        masks_dir.mkdir(exist_ok=True)
    per_frame: dict[int, Detections] = {}
    sink = VideoSink(out / "overlay.mp4") if overlay else None
    with open_source(source) as src:
        total = src.num_frames
        for frame in src:
            d = det.detect(frame)
            per_frame[frame.index + 1] = d.without_masks()
            veg = None
            if masks_dir is not None:
                veg = _vegetation_mask(det, frame, d)
                cv2.imwrite(str(masks_dir / f"{mask_stem(frame)}.png"), veg.astype(np.uint8) * 255)
            if sink is not None:
                img = draw_mask(frame.image, veg) if veg is not None else frame.image
                sink.write(draw_detections(img, d.without_masks()))
            progress(len(per_frame), total)
        skipped = {k: v for k, v in src.stats.as_dict().items() if k != "frames"}
    if sink is not None:
        sink.close()
    det_path = out / "det.txt"
    write_mot(det_path, detections_to_mot(per_frame), kind="det")
    return DetectResult(
        frames=len(per_frame),
        detections=sum(len(d) for d in per_frame.values()),
        skipped=skipped,
        det_path=det_path,
        masks_dir=masks_dir,
        overlay_path=out / "overlay.mp4" if overlay else None,
        per_frame=per_frame,
    )


def _vegetation_mask(detector: Detector, frame: Frame, detections: Detections) -> np.ndarray:
    segment = getattr(detector, "segment", None)
    if callable(segment):
        return np.asarray(segment(frame.image, frame.nir), dtype=bool)
    mask = np.zeros(frame.image.shape[:2], dtype=bool)
    if detections.masks is not None and len(detections):
        return detections.union_mask()
    for x1, y1, x2, y2 in detections.xyxy.astype(int):
        mask[y1:y2, x1:x2] = True
    return mask
