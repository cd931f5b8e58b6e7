"""Segmentation and plant-level metrics, and a reader for CWFID-style ground truth.

* :func:`mask_iou` — intersection over union of two ``(H, W)`` vegetation masks.
* :func:`match_plants` — plant-level precision / recall of detections against annotated plants.

**Plant matching rule.** Each annotated plant is a polygon; its reference box is the bounding box of the
ground-truth vegetation pixels inside the polygon (:func:`vegetation_boxes`: hand-drawn polygons run
loosely around thin leaves, and a detector boxes pixels), or the polygon's own box where it holds none.
A detection *matches* a plant when the IoU of the detection box and that reference box is at least
``iou_threshold`` (0.5 by default, the PASCAL VOC rule). Detections and plants are paired one-to-one by
the Hungarian method maximising the summed IoU (:func:`rowsight.core.assignment.assign_max_matches` on
``1 − IoU``, gated at ``1 − iou_threshold``). Matched detections are true positives, unmatched
detections false positives, unmatched plants false negatives. So a plant split into two detections
costs a false positive (and, if neither half overlaps it enough, a false negative), and two touching
plants found as one detection cost a false negative. Box IoU needs no instance masks.

CWFID (Haug & Ostermann 2014) layout read by :func:`read_cwfid`: ``images/NNN_image.png``,
``masks/NNN_mask.png`` (**0 = vegetation**, 255 = soil) and ``annotations/NNN_annotation.yaml`` (a list
of ``{type: crop|weed, points: {x: [...], y: [...]}}``). The data is research-only: read it in place,
never copy it.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from rowsight.core.assignment import assign_max_matches
from rowsight.core.boxes import as_xyxy, box_iou, clip_boxes
from rowsight.core.config import parse_yaml, read_text_limited
from rowsight.core.errors import InputError


# ------------------------------------------------------------------------------------------ masks
def mask_iou(pred: ArrayLike, gt: ArrayLike) -> float:
    """IoU ``|pred ∧ gt| / |pred ∨ gt|`` of two ``(H, W)`` bool masks; 1.0 when both are empty."""
    p = np.asarray(pred, dtype=bool)
    g = np.asarray(gt, dtype=bool)
    if p.shape != g.shape:
        raise InputError(None, f"masks of one shape {g.shape}", str(p.shape))
    union = int(np.count_nonzero(p | g))
    if union == 0:
        return 1.0
    return int(np.count_nonzero(p & g)) / union


@dataclass(frozen=True)
class MaskCounts:
    """Pixel counts of a predicted mask against a reference mask."""

    tp: int
    fp: int
    fn: int
    tn: int

    @property
    def iou(self) -> float:
        d = self.tp + self.fp + self.fn
        return self.tp / d if d else 1.0

    @property
    def precision(self) -> float:
        d = self.tp + self.fp
        return self.tp / d if d else 1.0

    @property
    def recall(self) -> float:
        d = self.tp + self.fn
        return self.tp / d if d else 1.0


def mask_counts(pred: ArrayLike, gt: ArrayLike) -> MaskCounts:
    """Pixel confusion counts of two ``(H, W)`` bool masks."""
    p = np.asarray(pred, dtype=bool)
    g = np.asarray(gt, dtype=bool)
    if p.shape != g.shape:
        raise InputError(None, f"masks of one shape {g.shape}", str(p.shape))
    tp = int(np.count_nonzero(p & g))
    fp = int(np.count_nonzero(p & ~g))
    fn = int(np.count_nonzero(~p & g))
    return MaskCounts(tp, fp, fn, int(p.size) - tp - fp - fn)


# ------------------------------------------------------------------------------------------ plants
@dataclass(frozen=True)
class PlantMetrics:
    """Plant-level detection counts and rates (see the module docstring for the matching rule)."""

    tp: int
    fp: int
    fn: int
    precision: float
    recall: float
    f1: float
    mean_iou: float
    iou_threshold: float

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)

    @staticmethod
    def from_counts(tp: int, fp: int, fn: int, ious: Sequence[float], iou_threshold: float) -> PlantMetrics:
        p = tp / (tp + fp) if tp + fp else 1.0
        r = tp / (tp + fn) if tp + fn else 1.0
        f1 = 2 * p * r / (p + r) if p + r else 0.0
        return PlantMetrics(tp, fp, fn, p, r, f1, float(np.mean(ious)) if len(ious) else 0.0, iou_threshold)

    def __add__(self, other: PlantMetrics) -> PlantMetrics:
        """Pool the counts of two evaluations (mean IoU weighted by matches)."""
        n1, n2 = self.tp, other.tp
        miou = (self.mean_iou * n1 + other.mean_iou * n2) / (n1 + n2) if n1 + n2 else 0.0
        m = PlantMetrics.from_counts(
            self.tp + other.tp, self.fp + other.fp, self.fn + other.fn, [], self.iou_threshold
        )
        return PlantMetrics(m.tp, m.fp, m.fn, m.precision, m.recall, m.f1, miou, self.iou_threshold)


def polygon_boxes(polygons: Sequence[ArrayLike], width_px: int, height_px: int) -> NDArray[np.float64]:
    """Bounding boxes ``(M, 4)`` of polygons (each ``(K, 2)`` ``(x, y)`` vertices), clipped to the image.

    Vertices are pixel coordinates; the box runs from the smallest to one past the largest vertex
    coordinate so that a polygon around pixels ``x0 … x1`` has ``x2 = x1 + 1`` (pixel-edge boxes, like
    detections).
    """
    boxes = np.zeros((len(polygons), 4))
    for i, poly in enumerate(polygons):
        p = np.asarray(poly, dtype=np.float64).reshape(-1, 2)
        if len(p) == 0:
            raise InputError(None, "polygons with at least one vertex", "an empty polygon")
        boxes[i] = [p[:, 0].min(), p[:, 1].min(), p[:, 0].max() + 1.0, p[:, 1].max() + 1.0]
    return clip_boxes(boxes, width_px, height_px)


def vegetation_boxes(polygons: Sequence[ArrayLike], vegetation: ArrayLike) -> NDArray[np.float64]:
    """Boxes ``(M, 4)`` of the vegetation pixels inside each polygon (the plant's own pixels).

    Each polygon is rasterised (``cv2.fillPoly``, vertices rounded to pixels) and intersected with the
    ``(H, W)`` bool *vegetation* mask; the box spans those pixels (pixel edges). A polygon holding no
    vegetation pixel keeps its :func:`polygon_boxes` box.
    """
    veg = np.asarray(vegetation, dtype=bool)
    h, w = veg.shape
    loose = polygon_boxes(polygons, w, h)
    out = loose.copy()
    for i, poly in enumerate(polygons):
        x1, y1, x2, y2 = (int(v) for v in np.round(loose[i]))
        x1, y1 = max(x1 - 1, 0), max(y1 - 1, 0)
        x2, y2 = min(x2 + 1, w), min(y2 + 1, h)
        if x2 <= x1 or y2 <= y1:
            continue
        pts = np.round(np.asarray(poly, dtype=np.float64).reshape(-1, 2)).astype(np.int32) - [x1, y1]
        m = np.zeros((y2 - y1, x2 - x1), dtype=np.uint8)
        cv2.fillPoly(m, [pts], 1)
        ys, xs = np.nonzero(m.view(bool) & veg[y1:y2, x1:x2])
        if len(xs):
            out[i] = [xs.min() + x1, ys.min() + y1, xs.max() + x1 + 1.0, ys.max() + y1 + 1.0]
    return out


def match_plants(
    det_xyxy: ArrayLike, gt_xyxy: ArrayLike, iou_threshold: float = 0.5
) -> tuple[PlantMetrics, NDArray[np.int64], NDArray[np.int64]]:
    """Match detection boxes to annotated plant boxes one-to-one (Hungarian, box IoU ≥ *iou_threshold*).

    Args:
        det_xyxy: ``(N, 4)`` detection boxes in pixels.
        gt_xyxy: ``(M, 4)`` reference plant boxes (e.g. :func:`polygon_boxes`).
        iou_threshold: Minimum box IoU of a match, in ``(0, 1]``. Raising it demands tighter boxes.

    Returns:
        The metrics, and the matched detection and plant indices (``(K,)`` each).
    """
    if not 0 < iou_threshold <= 1:
        raise InputError(None, "an IoU threshold in (0, 1]", repr(iou_threshold))
    d, g = as_xyxy(det_xyxy), as_xyxy(gt_xyxy)
    iou = box_iou(d, g)
    a = assign_max_matches(1.0 - iou, max_cost=1.0 - iou_threshold + 1e-12)
    tp = len(a)
    matched = iou[a.rows, a.cols].tolist()
    metrics = PlantMetrics.from_counts(tp, len(d) - tp, len(g) - tp, matched, iou_threshold)
    return metrics, a.rows, a.cols


# ------------------------------------------------------------------------------------------ CWFID
@dataclass(frozen=True, eq=False)
class CwfidSample:
    """One CWFID image with its ground truth.

    Attributes:
        name: Image number as in the file names (``"002"``).
        image_path: Path of ``images/NNN_image.png``.
        vegetation: ``(H, W)`` bool ground-truth vegetation mask (True = vegetation).
        polygons: Per-plant ``(K, 2)`` float64 polygon vertices ``(x, y)`` in pixels.
        kinds: Per-plant ``"crop"`` or ``"weed"``.
    """

    name: str
    image_path: Path
    vegetation: NDArray[np.bool_]
    polygons: tuple[NDArray[np.float64], ...]
    kinds: tuple[str, ...]

    def image(self) -> NDArray[np.uint8]:
        """The ``(H, W, 3)`` uint8 BGR image."""
        img = cv2.imread(str(self.image_path), cv2.IMREAD_COLOR)
        if img is None:
            raise InputError(self.image_path, "a readable image", "a file OpenCV cannot decode")
        return img

    def plant_boxes(self, tight: bool = True) -> NDArray[np.float64]:
        """Reference plant boxes ``(M, 4)``.

        Args:
            tight: Box of the ground-truth vegetation pixels inside each polygon
                (:func:`vegetation_boxes`; hand-drawn polygons are loose around thin leaves), else the
                polygon's own box (:func:`polygon_boxes`).
        """
        h, w = self.vegetation.shape
        if tight:
            return vegetation_boxes(self.polygons, self.vegetation)
        return polygon_boxes(self.polygons, w, h)


def read_cwfid_annotation(path: str | Path) -> tuple[tuple[NDArray[np.float64], ...], tuple[str, ...]]:
    """Per-plant polygons and types from a CWFID ``NNN_annotation.yaml``."""
    p = Path(path)
    try:
        doc = parse_yaml(read_text_limited(p))
    except (OSError, yaml.YAMLError) as exc:
        raise InputError(p, "a readable CWFID annotation YAML", type(exc).__name__) from None
    items = (doc or {}).get("annotation") or []
    if isinstance(items, dict):
        items = [items]
    polys: list[NDArray[np.float64]] = []
    kinds: list[str] = []
    for i, item in enumerate(items):
        try:
            pts = item["points"]
            xs = np.atleast_1d(np.asarray(pts["x"], dtype=np.float64))
            ys = np.atleast_1d(np.asarray(pts["y"], dtype=np.float64))
            kind = str(item.get("type", "plant"))
        except (KeyError, TypeError, ValueError):
            raise InputError(p, f"annotation[{i}] with points.x and points.y", repr(item)[:60]) from None
        if xs.shape != ys.shape or xs.size == 0:
            raise InputError(p, f"annotation[{i}] with as many x as y values", f"{xs.size} and {ys.size}")
        polys.append(np.column_stack([xs, ys]))
        kinds.append(kind)
    return tuple(polys), tuple(kinds)


def read_cwfid(data_dir: str | Path) -> Iterator[CwfidSample]:
    """Samples of a CWFID folder in name order (images without a mask are skipped).

    Raises:
        InputError: *data_dir* has no ``images/`` folder, or a mask or annotation cannot be read.
    """
    root = Path(data_dir)
    images = sorted((root / "images").glob("*_image.png"))
    if not images:
        raise InputError(root, "a CWFID folder with images/NNN_image.png", "no images")
    for img_path in images:
        name = img_path.name.split("_")[0]
        mask_path = root / "masks" / f"{name}_mask.png"
        if not mask_path.exists():
            continue
        mask = cv2.imread(str(mask_path), cv2.IMREAD_GRAYSCALE)
        if mask is None:
            raise InputError(mask_path, "a readable mask PNG", "a file OpenCV cannot decode")
        ann = root / "annotations" / f"{name}_annotation.yaml"
        polys, kinds = read_cwfid_annotation(ann) if ann.exists() else ((), ())
        yield CwfidSample(name, img_path, mask == 0, polys, kinds)
