"""COCO-style detection files (``detections.json``): a writer and a validating reader.

Layout (the COCO object-detection format, with a ``score`` per annotation as in COCO results files)::

    {"images":      [{"id": 1, "file_name": "000001.jpg", "width": 810, "height": 1080}, ...],
     "annotations": [{"id": 1, "image_id": 1, "bbox": [x, y, w, h], "area": 1234.0, "score": 0.9,
                      "category_id": 0, "iscrowd": 0, "segmentation": {"size": [h, w], "counts": [...]}}, ...],
     "categories":  [{"id": 0, "name": "crop"}, {"id": 1, "name": "weed"}]}

* ``bbox`` is ``[left, top, width, height]`` in pixels (floats, pixel edges); ``category_id`` is the detector's
  class id (from 0) and ``categories`` names them; image ids are rowsight's 1-based frame numbers (as in
  ``det.txt``); annotation ids count from 1 over the file.
* ``segmentation``, present when the detections have masks, is **uncompressed COCO RLE**: ``size`` is
  ``[height, width]`` and ``counts`` the lengths of alternating runs of 0 and 1 over the mask read
  column-major (Fortran order), starting with a run of 0 (possibly of length 0). It is lossless and
  ``pycocotools.mask.frPyObjects`` reads it. ``area`` is then the mask's pixel count, else the box's area.

Files are written atomically (:func:`rowsight.core.files.write_text_atomic`). :func:`read_coco` checks every
field and refuses a malformed file with one line naming it and the offending entry.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.boxes import xywh_to_xyxy, xyxy_to_xywh
from rowsight.core.config import YamlLimitError, read_text_limited, short_repr
from rowsight.core.detections import Detections
from rowsight.core.errors import InputError
from rowsight.core.files import write_text_atomic

#: Largest detections file read, bytes.
MAX_COCO_BYTES = 512 * 1024 * 1024
#: Largest image side accepted in a file, pixels.
MAX_SIDE_PX = 100_000

Rle = dict[str, list[int]]


# ------------------------------------------------------------------------------------------------ RLE
def rle_encode(mask: NDArray[np.bool_]) -> Rle:
    """Uncompressed COCO RLE of an ``(H, W)`` mask: ``{"size": [H, W], "counts": [zeros, ones, zeros, ...]}``.

    Runs are counted column-major (down the first column, then the next); the first run is of zeros.
    """
    m = np.asarray(mask, dtype=bool)
    if m.ndim != 2:
        raise InputError(None, "an (H, W) mask", f"shape {m.shape}")
    flat = m.ravel(order="F")
    if flat.size == 0:
        return {"size": [int(m.shape[0]), int(m.shape[1])], "counts": []}
    change = np.flatnonzero(flat[1:] != flat[:-1]) + 1
    counts = np.diff(np.concatenate([[0], change, [flat.size]])).tolist()
    if flat[0]:
        counts = [0, *counts]
    return {"size": [int(m.shape[0]), int(m.shape[1])], "counts": [int(c) for c in counts]}


def rle_decode(rle: Mapping[str, Any], source: str | Path | None = None,
               where: str = "segmentation") -> NDArray[np.bool_]:
    """The ``(H, W)`` bool mask of an uncompressed COCO RLE (see :func:`rle_encode`).

    Raises:
        InputError: ``size`` is not two sizes, or ``counts`` not non-negative integers summing to ``H × W``.
    """
    size, counts = rle.get("size"), rle.get("counts")
    if not (isinstance(size, list) and len(size) == 2 and all(_is_int(s) and 0 < s <= MAX_SIDE_PX for s in size)):
        raise InputError(source, f"{where}.size as [height, width]", short_repr(size))
    h, w = int(size[0]), int(size[1])
    if isinstance(counts, str):
        raise InputError(source, f"{where}.counts as a list of run lengths (uncompressed RLE)", "a compressed string")
    if not (isinstance(counts, list) and all(_is_int(c) and c >= 0 for c in counts) and sum(counts) == h * w):
        raise InputError(source, f"{where}.counts as non-negative run lengths summing to {h}x{w} = {h * w}",
                         short_repr(counts))
    flat = np.repeat(np.arange(len(counts)) % 2 == 1, counts)
    return flat.reshape((h, w), order="F")


def polygon_mask(polygon_px: NDArray[np.floating], size: tuple[int, int]) -> NDArray[np.bool_]:
    """The ``(H, W)`` mask of the pixels whose centres a polygon ``(K, 2)`` covers (pixels, edges at integers,
    as ``bbox``); *size* is ``(width, height)``."""
    from skimage.draw import polygon

    w, h = size
    pts = np.asarray(polygon_px, dtype=np.float64).reshape(-1, 2) - 0.5  # pixel-centre coordinates
    m = np.zeros((h, w), bool)
    rr, cc = polygon(pts[:, 1], pts[:, 0], shape=(h, w))
    m[rr, cc] = True
    return m


def _polygons_rle(seg: list[Any], source: Path, where: str, image: CocoImage) -> Rle:
    """COCO polygons ``[[x1, y1, x2, y2, x3, y3, ...], ...]`` (labelling tools' ground truth) as one RLE mask."""
    ok = all(isinstance(q, list) and len(q) >= 6 and len(q) % 2 == 0 and all(_is_num(v) for v in q) for q in seg)
    if not ok:
        raise InputError(source, f"{where} as an RLE object {{size, counts}} or polygons [[x1, y1, x2, y2, x3, y3, "
                         "...], ...] (3 points or more)", short_repr(seg))
    mask = np.zeros((image.height, image.width), bool)
    for q in seg:
        mask |= polygon_mask(np.asarray(q, dtype=np.float64), (image.width, image.height))
    return rle_encode(mask)


# ------------------------------------------------------------------------------------------------ records
@dataclass(frozen=True)
class CocoImage:
    """One image of a detections file (``id`` = rowsight's 1-based frame number; sizes in pixels)."""

    id: int
    file_name: str
    width: int
    height: int


@dataclass(frozen=True)
class CocoAnnotation:
    """One detection: ``bbox`` ``(left, top, width, height)`` px, ``area`` px², ``segmentation`` RLE or ``None``."""

    id: int
    image_id: int
    bbox: tuple[float, float, float, float]
    area: float
    score: float
    category_id: int
    segmentation: Rle | None = None


@dataclass(frozen=True)
class CocoDetections:
    """The contents of a detections file.

    Attributes:
        images: The images, in file order.
        annotations: The detections, in file order.
        categories: ``{category id: name}``.
    """

    images: tuple[CocoImage, ...]
    annotations: tuple[CocoAnnotation, ...]
    categories: Mapping[int, str] = field(default_factory=dict)

    def image(self, image_id: int) -> CocoImage:
        """The image with id *image_id* (``KeyError`` when there is none)."""
        for im in self.images:
            if im.id == image_id:
                return im
        raise KeyError(image_id)

    def to_detections(self, image_id: int) -> Detections:
        """The detections of one image (masks decoded when every one of its annotations has a segmentation)."""
        self.image(image_id)
        anns = [a for a in self.annotations if a.image_id == image_id]
        segs = [a.segmentation for a in anns if a.segmentation is not None]
        masks = np.stack([rle_decode(s) for s in segs]) if anns and len(segs) == len(anns) else None
        return Detections(
            xywh_to_xyxy(np.array([a.bbox for a in anns], dtype=np.float64).reshape(-1, 4)),
            scores=np.array([a.score for a in anns], dtype=np.float64),
            class_ids=np.array([a.category_id for a in anns], dtype=np.int64),
            masks=masks,
        )

    def as_dict(self) -> dict[str, Any]:
        """The JSON document."""
        anns = []
        for a in self.annotations:
            d: dict[str, Any] = {"id": a.id, "image_id": a.image_id, "bbox": [float(v) for v in a.bbox],
                                 "area": float(a.area), "score": float(a.score), "category_id": a.category_id,
                                 "iscrowd": 0}
            if a.segmentation is not None:
                d["segmentation"] = a.segmentation
            anns.append(d)
        return {"images": [{"id": i.id, "file_name": i.file_name, "width": i.width, "height": i.height}
                           for i in self.images],
                "annotations": anns,
                "categories": [{"id": k, "name": v} for k, v in sorted(self.categories.items())]}


class CocoWriter:
    """Collects detections image by image (masks are run-length encoded at once) and writes the file.

    Args:
        class_names: The detector's class names; category ``k`` is ``class_names[k]``.
    """

    def __init__(self, class_names: Sequence[str]) -> None:
        if not class_names:
            raise InputError(None, "at least one class name", "none")
        self.categories = {i: str(n) for i, n in enumerate(class_names)}
        self.images: list[CocoImage] = []
        self.annotations: list[CocoAnnotation] = []
        self._image_ids: set[int] = set()

    def add(self, image: CocoImage, detections: Detections) -> None:
        """Add one image and its detections (boxes in its pixels; ``class_ids`` index the class names).

        Raises:
            InputError: A class id without a name, an image id given twice, or masks of another size.
        """
        if image.id in self._image_ids:
            raise InputError(None, "each image once in a detections file", f"image id {image.id} twice")
        bad = [int(c) for c in detections.class_ids if int(c) not in self.categories]
        if bad:
            raise InputError(None, f"class ids 0..{len(self.categories) - 1} (the detector's class names)",
                             f"class id {bad[0]}")
        masks = detections.masks
        if masks is not None and len(detections) and masks.shape[1:] != (image.height, image.width):
            raise InputError(image.file_name, f"masks of the image's size {image.height}x{image.width}",
                             f"{masks.shape[1]}x{masks.shape[2]}")
        self.images.append(image)
        self._image_ids.add(image.id)
        xywh = xyxy_to_xywh(detections.xyxy)
        for k in range(len(detections)):
            rle = rle_encode(masks[k]) if masks is not None else None
            area = float(masks[k].sum()) if masks is not None else float(xywh[k, 2] * xywh[k, 3])
            x, y, w, h = (float(v) for v in xywh[k])
            self.annotations.append(CocoAnnotation(len(self.annotations) + 1, image.id, (x, y, w, h), area,
                                                   float(detections.scores[k]), int(detections.class_ids[k]), rle))

    def result(self) -> CocoDetections:
        """What has been added."""
        return CocoDetections(tuple(self.images), tuple(self.annotations), dict(self.categories))

    def write(self, path: str | Path) -> Path:
        """Write the file atomically; returns its path."""
        text = json.dumps(self.result().as_dict(), separators=(",", ":"), allow_nan=False)
        return write_text_atomic(path, text + "\n", "the detections")


def write_coco(path: str | Path, images: Sequence[CocoImage], detections: Sequence[Detections],
               class_names: Sequence[str]) -> Path:
    """Write one detections file for *images* and their *detections* (same order); see :class:`CocoWriter`."""
    if len(images) != len(detections):
        raise InputError(None, f"one Detections per image ({len(images)})", f"{len(detections)}")
    writer = CocoWriter(class_names)
    for im, det in zip(images, detections, strict=True):
        writer.add(im, det)
    return writer.write(path)


# ------------------------------------------------------------------------------------------------ reading
def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _list_of_objects(doc: Mapping[str, Any], key: str, p: Path) -> list[Mapping[str, Any]]:
    items = doc.get(key)
    if not isinstance(items, list):
        raise InputError(p, f"a list under {key!r}", short_repr(items))
    for i, it in enumerate(items):
        if not isinstance(it, Mapping):
            raise InputError(p, f"{key}[{i}] as an object", short_repr(it))
    return items


def _field(obj: Mapping[str, Any], key: str, ok: bool, p: Path, where: str, what: str) -> Any:
    if not ok:
        raise InputError(p, f"{where}.{key} as {what}", short_repr(obj.get(key)))
    return obj[key]


def _images(doc: Mapping[str, Any], p: Path) -> tuple[CocoImage, ...]:
    out: list[CocoImage] = []
    seen: set[int] = set()
    for i, im in enumerate(_list_of_objects(doc, "images", p)):
        w = f"images[{i}]"
        iid = _field(im, "id", _is_int(im.get("id")) and im["id"] not in seen, p, w, "an integer id used once")
        name = _field(im, "file_name", isinstance(im.get("file_name"), str), p, w, "a string")
        sizes = [_field(im, k, _is_int(im.get(k)) and 0 < im[k] <= MAX_SIDE_PX, p, w, f"a size in 1..{MAX_SIDE_PX} px")
                 for k in ("width", "height")]
        seen.add(iid)
        out.append(CocoImage(int(iid), str(name), int(sizes[0]), int(sizes[1])))
    return tuple(out)


def _categories(doc: Mapping[str, Any], p: Path) -> dict[int, str]:
    out: dict[int, str] = {}
    for i, c in enumerate(_list_of_objects(doc, "categories", p)):
        w = f"categories[{i}]"
        cid = _field(c, "id", _is_int(c.get("id")) and c["id"] not in out, p, w, "an integer id used once")
        name = _field(c, "name", isinstance(c.get("name"), str) and bool(c["name"].strip()), p, w, "a name")
        out[int(cid)] = str(name)
    return out


def _annotation(a: Mapping[str, Any], i: int, p: Path, images: Mapping[int, CocoImage],
                categories: Mapping[int, str], seen: set[int]) -> CocoAnnotation:
    w = f"annotations[{i}]"
    aid = _field(a, "id", _is_int(a.get("id")) and a["id"] not in seen, p, w, "an integer id used once")
    iid = _field(a, "image_id", _is_int(a.get("image_id")) and a["image_id"] in images, p, w,
                 "the id of an image in the file")
    box = a.get("bbox")
    ok_box = isinstance(box, list) and len(box) == 4 and all(_is_num(v) for v in box) and box[2] >= 0 and box[3] >= 0
    _field(a, "bbox", ok_box, p, w, "[x, y, width, height]: 4 finite numbers, width and height >= 0")
    cid = _field(a, "category_id", _is_int(a.get("category_id")) and a["category_id"] in categories, p, w,
                 "the id of a category in the file")
    score = 1.0  # ground-truth files have no scores
    if "score" in a:
        score = _field(a, "score", _is_num(a["score"]) and 0 <= a["score"] <= 1, p, w, "a score in [0, 1]")
    if "iscrowd" in a:
        _field(a, "iscrowd", _is_int(a["iscrowd"]) and a["iscrowd"] in (0, 1), p, w, "0 or 1")
    seg = a.get("segmentation")
    if isinstance(seg, list):  # polygons; [] (no segmentation) in many ground-truth files
        seg = _polygons_rle(seg, p, f"{w}.segmentation", images[iid]) if seg else None
    elif seg is not None:
        if not isinstance(seg, Mapping):
            raise InputError(p, f"{w}.segmentation as an RLE object {{size, counts}}", short_repr(seg))
        mask = rle_decode(seg, p, f"{w}.segmentation")
        im = images[iid]
        if mask.shape != (im.height, im.width):
            raise InputError(p, f"{w}.segmentation.size [{im.height}, {im.width}] (its image's)",
                             str(list(mask.shape)))
        seg = {"size": [int(s) for s in seg["size"]], "counts": [int(c) for c in seg["counts"]]}
    area = float(box[2] * box[3])
    if "area" in a:
        area = _field(a, "area", _is_num(a["area"]) and a["area"] >= 0, p, w, "a finite area >= 0")
    seen.add(aid)
    return CocoAnnotation(int(aid), int(iid), tuple(float(v) for v in box), float(area),  # type: ignore[arg-type]
                          float(score), int(cid), seg)


def read_coco(path: str | Path) -> CocoDetections:
    """Read and check a detections file (written by :class:`CocoWriter`, or any COCO file with RLE masks).

    ``score`` defaults to 1 and ``area`` to the box's when absent (ground-truth files); segmentations are
    uncompressed RLE or polygons (labelling tools' files: rasterised to RLE over the pixel centres they cover;
    ``[]`` is none); compressed RLE strings are refused.

    Raises:
        InputError: Missing, too large or invalid JSON, or a malformed entry: one line naming the file and the
            entry (``annotations[3].bbox``), what was expected and what came.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(p, "a COCO detections file (.json)", "a directory" if p.is_dir() else "no such file")
    try:
        text = read_text_limited(p, MAX_COCO_BYTES)
    except YamlLimitError:
        raise InputError(p, f"a detections file of at most {MAX_COCO_BYTES} bytes", "a larger file") from None
    except OSError as exc:
        raise InputError(p, "a readable detections file", exc.strerror or str(exc)) from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(p, "valid JSON", f"a syntax error at line {exc.lineno}") from None
    except RecursionError:
        raise InputError(p, "valid JSON", "nesting too deep") from None
    if not isinstance(doc, Mapping):
        raise InputError(p, "a JSON object with images, annotations and categories", type(doc).__name__)
    images = _images(doc, p)
    categories = _categories(doc, p)
    by_id = {im.id: im for im in images}
    seen: set[int] = set()
    anns = tuple(_annotation(a, i, p, by_id, categories, seen)
                 for i, a in enumerate(_list_of_objects(doc, "annotations", p)))
    return CocoDetections(images, anns, categories)


__all__ = ["MAX_COCO_BYTES", "CocoAnnotation", "CocoDetections", "CocoImage", "CocoWriter", "polygon_mask",
           "read_coco", "rle_decode", "rle_encode", "write_coco"]
