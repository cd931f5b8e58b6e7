"""The detect application: run a detector over a source; write MOTChallenge and COCO detections."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.apps.common import Progress, no_progress
from rowsight.core.detections import Detections
from rowsight.core.errors import ConfigError
from rowsight.core.frame import Frame
from rowsight.detect.base import Detector, class_names, create_detector
from rowsight.io.bags.source import BagTopics
from rowsight.io.coco import CocoImage, CocoWriter
from rowsight.io.mot import detections_to_mot, write_mot
from rowsight.io.overlay import FrameResults, t_ns_of
from rowsight.io.sources import open_source

#: Values of the ``classes/`` maps.
SOIL, WEED, CROP = 0, 1, 2
#: The detections' class id of a crop plant (every other class is a weed) in class maps.
CROP_CLASS_ID = 0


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
    coco_path: Path | None = None
    classes_dir: Path | None = None


def mask_stem(frame: Frame) -> str:
    """File stem for a frame's mask: the image's stem, or the 1-based frame number for video."""
    name = Path(frame.name).name if frame.name else ""
    if name and not name.startswith("video:"):
        return Path(name).stem
    return f"{frame.index + 1:06d}"


def coco_image(frame: Frame) -> CocoImage:
    """The COCO image record of a frame: id = 1-based frame number (as in ``det.txt``), the image's file name
    (the frame number for video frames)."""
    name = Path(frame.name).name if frame.name else ""
    file_name = name if name and not name.startswith("video:") else f"{frame.index + 1:06d}"
    return CocoImage(frame.index + 1, file_name, int(frame.image.shape[1]), int(frame.image.shape[0]))


def class_map(detections: Detections, hw: tuple[int, int]) -> NDArray[np.uint8]:
    """``(H, W)`` uint8 map of one frame: 0 = soil, 1 = weed, 2 = crop (class id 0).

    Instance masks are painted from the lowest score up, so where they overlap the higher-scoring one wins
    (of equal scores, the later detection).

    Raises:
        ConfigError: The detections have no masks.
    """
    out = np.zeros(hw, dtype=np.uint8)
    if not len(detections):
        return out
    if detections.masks is None:
        raise ConfigError("class maps need instance masks: a detector with return_masks")
    for i in np.argsort(detections.scores, kind="stable"):
        out[detections.masks[i]] = CROP if detections.class_ids[i] == CROP_CLASS_ID else WEED
    return out


def _check_class_maps(det: Detector) -> None:
    """Class maps need crop/weed classes and instance masks (``onnx`` with ``crop`` and ``return_masks``)."""
    if getattr(det, "crop", None) is None:
        raise ConfigError("class maps (classes/) need a detector that tells crop from weed: --detector onnx "
                          "--crop NAME")
    if not getattr(det, "return_masks", False):
        raise ConfigError("class maps (classes/) need instance masks: a detector with return_masks (--masks)")


def run_detect(
    source: str | Path,
    out_dir: str | Path,
    detector: Detector | None = None,
    write_masks: bool = False,
    overlay: bool = False,
    progress: Progress = no_progress,
    class_maps: bool = False,
    on_frame: Callable[[FrameResults], None] | None = None,
    topics: BagTopics | None = None,
) -> DetectResult:
    """Detect plants in every frame of *source*.

    Writes ``out_dir/det.txt`` (``frame,-1,left,top,width,height,score,-1,-1,-1``, frames numbered 1… in
    source order) and ``out_dir/detections.json`` (COCO style, :mod:`rowsight.io.coco`: categories are the
    detector's class names, :func:`rowsight.detect.base.class_names`; RLE segmentations when the detections
    have masks); with *write_masks* one ``out_dir/masks/<image stem>.png`` per frame (255 = vegetation), with
    *class_maps* one ``out_dir/classes/<image stem>.png`` per frame (uint8, image size: 0 = soil, 1 = weed,
    2 = crop; :func:`class_map`), and with *overlay* ``out_dir/overlay.mp4``. *on_frame* (a bag, the live view:
    :class:`rowsight.apps.result_sinks.ResultSinks`) is given each frame's image and detections.
    *topics* names a ROS bag source's topics (:class:`~rowsight.io.bags.source.BagTopics`).

    Raises:
        ConfigError: *class_maps* with a detector that has no crop/weed classes or returns no masks.
    """
    from rowsight.viz.draw import draw_detections, draw_mask
    from rowsight.viz.video import VideoSink

    det = detector or create_detector("vegetation")
    if class_maps:
        _check_class_maps(det)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    masks_dir = out / "masks" if write_masks else None
    classes_dir = out / "classes" if class_maps else None
    for d in (masks_dir, classes_dir):
        if d is not None:
            d.mkdir(exist_ok=True)
    per_frame: dict[int, Detections] = {}
    coco = CocoWriter(class_names(det))
    sink = VideoSink(out / "overlay.mp4") if overlay else None
    with open_source(source, topics=topics) as src:
        total = src.num_frames
        for frame in src:
            d = det.detect(frame)
            per_frame[frame.index + 1] = d.without_masks()
            coco.add(coco_image(frame), d)
            veg = None
            if masks_dir is not None:
                veg = _vegetation_mask(det, frame, d)
                cv2.imwrite(str(masks_dir / f"{mask_stem(frame)}.png"), veg.astype(np.uint8) * 255)
            if classes_dir is not None:
                cv2.imwrite(str(classes_dir / f"{mask_stem(frame)}.png"), class_map(d, frame.image.shape[:2]))
            if sink is not None:
                img = draw_mask(frame.image, veg) if veg is not None else frame.image
                sink.write(draw_detections(img, d.without_masks()))
            if on_frame is not None:
                on_frame(FrameResults(frame.index + 1, t_ns_of(frame.t_s), frame.image, per_frame[frame.index + 1],
                                      class_names(det)))
            progress(len(per_frame), total)
        skipped = {k: v for k, v in src.stats.as_dict().items() if k != "frames"}
    if sink is not None:
        sink.close()
    det_path = out / "det.txt"
    write_mot(det_path, detections_to_mot(per_frame), kind="det")
    coco_path = coco.write(out / "detections.json")
    return DetectResult(
        frames=len(per_frame),
        detections=sum(len(d) for d in per_frame.values()),
        skipped=skipped,
        det_path=det_path,
        masks_dir=masks_dir,
        overlay_path=out / "overlay.mp4" if overlay else None,
        per_frame=per_frame,
        coco_path=coco_path,
        classes_dir=classes_dir,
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
